#include "capture/v4l2_camera.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "util/error.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr int64_t kNsPerSecond = 1'000'000'000;

std::string CString(const uint8_t* text, size_t size) {
  const char* begin = reinterpret_cast<const char*>(text);
  return std::string(begin, strnlen(begin, size));
}

// Bits of data in a 16-bit container, 0 for 8-bit and compressed formats.
int SixteenBitDepth(uint32_t fourcc) {
  switch (fourcc) {
    case V4L2_PIX_FMT_Y10:
    case V4L2_PIX_FMT_SRGGB10:
    case V4L2_PIX_FMT_SBGGR10:
    case V4L2_PIX_FMT_SGRBG10:
    case V4L2_PIX_FMT_SGBRG10:
      return 10;
    case V4L2_PIX_FMT_Y12:
    case V4L2_PIX_FMT_SRGGB12:
    case V4L2_PIX_FMT_SBGGR12:
    case V4L2_PIX_FMT_SGRBG12:
    case V4L2_PIX_FMT_SGBRG12:
      return 12;
    case V4L2_PIX_FMT_Y16:
    case V4L2_PIX_FMT_SRGGB16:
    case V4L2_PIX_FMT_SBGGR16:
    case V4L2_PIX_FMT_SGRBG16:
    case V4L2_PIX_FMT_SGBRG16:
      return 16;
    default:
      return 0;
  }
}

// OpenCV's Bayer codes name the pattern from the second row and column, so V4L2's RGGB is OpenCV's BG.
int BayerToGrey(uint32_t fourcc) {
  switch (fourcc) {
    case V4L2_PIX_FMT_SRGGB8: case V4L2_PIX_FMT_SRGGB10: case V4L2_PIX_FMT_SRGGB12: case V4L2_PIX_FMT_SRGGB16:
      return cv::COLOR_BayerBG2GRAY;
    case V4L2_PIX_FMT_SBGGR8: case V4L2_PIX_FMT_SBGGR10: case V4L2_PIX_FMT_SBGGR12: case V4L2_PIX_FMT_SBGGR16:
      return cv::COLOR_BayerRG2GRAY;
    case V4L2_PIX_FMT_SGRBG8: case V4L2_PIX_FMT_SGRBG10: case V4L2_PIX_FMT_SGRBG12: case V4L2_PIX_FMT_SGRBG16:
      return cv::COLOR_BayerGB2GRAY;
    case V4L2_PIX_FMT_SGBRG8: case V4L2_PIX_FMT_SGBRG10: case V4L2_PIX_FMT_SGBRG12: case V4L2_PIX_FMT_SGBRG16:
      return cv::COLOR_BayerGR2GRAY;
    default:
      return -1;
  }
}

bool IsColourFormat(uint32_t fourcc) {
  return fourcc == V4L2_PIX_FMT_YUYV || fourcc == V4L2_PIX_FMT_MJPEG || fourcc == V4L2_PIX_FMT_JPEG ||
         BayerToGrey(fourcc) >= 0;
}

// The BGR demosaicing code of a Bayer format (the grey code's pattern), -1 for others.
int BayerToBgr(uint32_t fourcc) {
  switch (BayerToGrey(fourcc)) {
    case cv::COLOR_BayerBG2GRAY: return cv::COLOR_BayerBG2BGR;
    case cv::COLOR_BayerRG2GRAY: return cv::COLOR_BayerRG2BGR;
    case cv::COLOR_BayerGB2GRAY: return cv::COLOR_BayerGB2BGR;
    case cv::COLOR_BayerGR2GRAY: return cv::COLOR_BayerGR2BGR;
    default: return -1;
  }
}

bool IsSupported(uint32_t fourcc) {
  return fourcc == V4L2_PIX_FMT_GREY || fourcc == V4L2_PIX_FMT_YUYV || fourcc == V4L2_PIX_FMT_MJPEG ||
         fourcc == V4L2_PIX_FMT_JPEG || SixteenBitDepth(fourcc) > 0 || BayerToGrey(fourcc) >= 0;
}

std::string ControlName(uint32_t id) {
  switch (id) {
    case V4L2_CID_EXPOSURE_AUTO: return "auto_exposure";
    case V4L2_CID_EXPOSURE_AUTO_PRIORITY: return "exposure_dynamic_framerate";
    case V4L2_CID_EXPOSURE_ABSOLUTE: return "exposure_time_absolute";
    case V4L2_CID_AUTOGAIN: return "gain_automatic";
    case V4L2_CID_GAIN: return "gain";
    case V4L2_CID_AUTO_WHITE_BALANCE: return "white_balance_automatic";
    case V4L2_CID_WHITE_BALANCE_TEMPERATURE: return "white_balance_temperature";
    case V4L2_CID_FOCUS_AUTO: return "focus_automatic_continuous";
    case V4L2_CID_FOCUS_ABSOLUTE: return "focus_absolute";
    case V4L2_CID_BACKLIGHT_COMPENSATION: return "backlight_compensation";
    case V4L2_CID_POWER_LINE_FREQUENCY: return "power_line_frequency";
    default: return "control " + std::to_string(id);
  }
}

}  // namespace

std::string V4l2CameraOptions::Check() const {
  STRIA_CHECK_OPTION(!device.empty(), "device is empty; give the camera's path (/dev/v4l/by-id/... or /dev/videoN)");
  STRIA_CHECK_OPTION_GT(width, 0);
  STRIA_CHECK_OPTION_GT(height, 0);
  STRIA_CHECK_OPTION(!pixel_formats.empty(), "pixel_formats is empty; list at least one (GREY, YUYV, MJPG ...)");
  for (const std::string& fourcc : pixel_formats) {
    STRIA_CHECK_OPTION(IsSupported(StringToFourcc(fourcc)),
                       "pixel_formats holds '" + fourcc + "'; Stria reads GREY, Y10, Y12, Y16, YUYV, Bayer, MJPG");
  }
  STRIA_CHECK_OPTION_GT(fps, 0.0);
  STRIA_CHECK_OPTION_GE(num_buffers, 2);
  STRIA_CHECK_OPTION_LE(num_buffers, 8);
  STRIA_CHECK_OPTION_LE(power_line_frequency, 2);
  STRIA_CHECK_OPTION_GT(frame_timeout_ms, 0);
  STRIA_CHECK_OPTION_GE(max_stream_restarts, 0);
  STRIA_CHECK_OPTION_GE(settle_frames, 0);
  return {};
}

bool IsColourV4l2Format(const std::string& fourcc) { return IsColourFormat(StringToFourcc(fourcc)); }

cv::Mat ConvertV4l2Buffer(const uint8_t* data, size_t bytesused, const V4l2Format& format, bool colour) {
  const uint32_t fourcc = StringToFourcc(format.fourcc);
  STRIA_CHECK(!colour || IsColourFormat(fourcc)) << "colour conversion of " << format.fourcc;
  const int w = format.width;
  const int h = format.height;
  if (fourcc == V4L2_PIX_FMT_MJPEG || fourcc == V4L2_PIX_FMT_JPEG) {
    if (bytesused == 0) return {};
    const cv::Mat encoded(1, static_cast<int>(bytesused), CV_8UC1, const_cast<uint8_t*>(data));
    cv::Mat decoded;
    try {
      decoded = cv::imdecode(encoded, colour ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE);
    } catch (const cv::Exception&) {
      return {};
    }
    if (decoded.rows != h || decoded.cols != w) return {};
    return decoded;
  }
  const int depth16 = SixteenBitDepth(fourcc);
  const int bytes_per_pixel = (depth16 > 0 || fourcc == V4L2_PIX_FMT_YUYV) ? 2 : 1;
  const size_t stride = std::max<size_t>(format.bytesperline, static_cast<size_t>(w) * bytes_per_pixel);
  if (bytesused < stride * (h - 1) + static_cast<size_t>(w) * bytes_per_pixel) return {};
  if (fourcc == V4L2_PIX_FMT_YUYV && colour) {
    const cv::Mat packed(h, w, CV_8UC2, const_cast<uint8_t*>(data), stride);
    cv::Mat bgr;
    cv::cvtColor(packed, bgr, cv::COLOR_YUV2BGR_YUYV);
    return bgr;
  }
  if (fourcc == V4L2_PIX_FMT_YUYV) {
    cv::Mat grey(h, w, CV_8UC1);
    for (int y = 0; y < h; ++y) {
      const uint8_t* row = data + stride * y;
      uint8_t* out = grey.ptr<uint8_t>(y);
      for (int x = 0; x < w; ++x) out[x] = row[2 * x];
    }
    return grey;
  }
  cv::Mat raw;
  if (depth16 > 0) {
    raw.create(h, w, CV_16UC1);
    const int shift = 16 - depth16;
    for (int y = 0; y < h; ++y) {
      const uint8_t* row = data + stride * y;
      uint16_t* out = raw.ptr<uint16_t>(y);
      for (int x = 0; x < w; ++x) {
        const uint16_t v = static_cast<uint16_t>(row[2 * x] | (row[2 * x + 1] << 8));
        out[x] = static_cast<uint16_t>(v << shift);
      }
    }
  } else {
    raw = cv::Mat(h, w, CV_8UC1, const_cast<uint8_t*>(data), stride).clone();
  }
  const int bayer = colour ? BayerToBgr(fourcc) : BayerToGrey(fourcc);
  if (bayer < 0) return raw;
  cv::Mat grey;
  cv::cvtColor(raw, grey, bayer);
  return grey;
}

std::vector<V4l2DeviceDescription> ListV4l2Devices(V4l2Io& io) {
  std::vector<std::string> nodes;
  for (const std::string& name : io.ListFolder("/dev")) {
    if (name.rfind("video", 0) == 0) nodes.push_back("/dev/" + name);
  }
  std::vector<std::pair<std::string, std::string>> links;  // (link, target)
  for (const std::string& name : io.ListFolder("/dev/v4l/by-id")) {
    const std::string link = "/dev/v4l/by-id/" + name;
    links.emplace_back(link, io.ResolveLink(link));
  }
  std::vector<V4l2DeviceDescription> devices;
  for (const std::string& node : nodes) {
    V4l2DeviceDescription d;
    d.path = node;
    for (const auto& [link, target] : links) {
      if (target == node) d.by_id = link;
    }
    const int fd = io.Open(node, O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
      d.error = "cannot open: " + ErrnoName(fd);
      devices.push_back(d);
      continue;
    }
    v4l2_capability cap{};
    if (const int r = io.Ioctl(fd, VIDIOC_QUERYCAP, &cap); r < 0) {
      d.error = "VIDIOC_QUERYCAP failed: " + ErrnoName(r);
    } else {
      d.card = CString(cap.card, sizeof(cap.card));
      d.driver = CString(cap.driver, sizeof(cap.driver));
      d.bus_info = CString(cap.bus_info, sizeof(cap.bus_info));
      const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
      d.is_capture = (caps & V4L2_CAP_VIDEO_CAPTURE) && (caps & V4L2_CAP_STREAMING);
    }
    for (uint32_t i = 0; d.is_capture; ++i) {
      v4l2_fmtdesc desc{};
      desc.index = i;
      desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (io.Ioctl(fd, VIDIOC_ENUM_FMT, &desc) < 0) break;
      V4l2DeviceDescription::Format format;
      format.fourcc = FourccToString(desc.pixelformat);
      for (uint32_t j = 0;; ++j) {
        v4l2_frmsizeenum size{};
        size.index = j;
        size.pixel_format = desc.pixelformat;
        if (io.Ioctl(fd, VIDIOC_ENUM_FRAMESIZES, &size) < 0) break;
        std::ostringstream text;
        if (size.type != V4L2_FRMSIZE_TYPE_DISCRETE) {
          text << size.stepwise.min_width << "x" << size.stepwise.min_height << " to " << size.stepwise.max_width
               << "x" << size.stepwise.max_height;
          format.sizes.push_back(text.str());
          break;
        }
        text << size.discrete.width << "x" << size.discrete.height;
        for (uint32_t k = 0;; ++k) {
          v4l2_frmivalenum interval{};
          interval.index = k;
          interval.pixel_format = desc.pixelformat;
          interval.width = size.discrete.width;
          interval.height = size.discrete.height;
          if (io.Ioctl(fd, VIDIOC_ENUM_FRAMEINTERVALS, &interval) < 0 ||
              interval.type != V4L2_FRMIVAL_TYPE_DISCRETE || interval.discrete.numerator == 0) {
            break;
          }
          text << (k == 0 ? "@" : ",")
               << double(interval.discrete.denominator) / interval.discrete.numerator;
        }
        format.sizes.push_back(text.str());
      }
      d.formats.push_back(format);
    }
    v4l2_queryctrl query{};
    query.id = V4L2_CTRL_FLAG_NEXT_CTRL;
    while (d.is_capture && io.Ioctl(fd, VIDIOC_QUERYCTRL, &query) >= 0) {
      if (!(query.flags & V4L2_CTRL_FLAG_DISABLED) && query.type != V4L2_CTRL_TYPE_CTRL_CLASS) {
        V4l2DeviceDescription::Control control;
        control.name = CString(query.name, sizeof(query.name));
        control.id = query.id;
        control.minimum = query.minimum;
        control.maximum = query.maximum;
        control.step = query.step;
        control.default_value = query.default_value;
        control.inactive = (query.flags & V4L2_CTRL_FLAG_INACTIVE) != 0;
        v4l2_control value{};
        value.id = query.id;
        if (io.Ioctl(fd, VIDIOC_G_CTRL, &value) >= 0) control.value = value.value;
        d.controls.push_back(control);
      }
      query.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
    }
    io.Close(fd);
    devices.push_back(d);
  }
  return devices;
}

bool WaitForV4l2Device(V4l2Io& io, Clock& clock, const std::string& path, int timeout_ms, int poll_ms) {
  STRIA_CHECK(timeout_ms >= 0 && poll_ms > 0) << timeout_ms << " " << poll_ms;
  const int64_t deadline = clock.NowNs() + int64_t{timeout_ms} * 1'000'000;
  while (true) {
    const int fd = io.Open(path, O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd >= 0) {
      io.Close(fd);
      return true;
    }
    if (clock.NowNs() >= deadline) return false;
    clock.SleepNs(std::min<int64_t>(int64_t{poll_ms} * 1'000'000, deadline - clock.NowNs()));
  }
}

V4l2Camera::V4l2Camera(V4l2CameraOptions options, V4l2Io* io, Clock* clock) : options_(std::move(options)) {
  ThrowIfInvalid(options_, "V4l2CameraOptions");
  if (io == nullptr) owned_io_ = std::make_unique<SystemV4l2Io>();
  if (clock == nullptr) owned_clock_ = std::make_unique<MonotonicClock>();
  io_ = io != nullptr ? io : owned_io_.get();
  clock_ = clock != nullptr ? clock : owned_clock_.get();
  fd_ = OpenV4l2Node(*io_, options_.device, "camera", "Check the path with `stria devices`");
  cancel_fd_ = io_->EventFd();
  STRIA_CHECK_GE(cancel_fd_, 0) << ErrnoName(cancel_fd_);
  try {
    Configure();
    SetControls();
    StartStreaming();
    for (int i = 0; i < options_.settle_frames; ++i) Next();
    stats_.drained_frames += stats_.frames;
    stats_.frames = 0;
  } catch (...) {
    StopStreaming();
    io_->Close(cancel_fd_);
    io_->Close(fd_);
    throw;
  }
}

V4l2Camera::~V4l2Camera() {
  StopStreaming();
  if (cancel_fd_ >= 0) io_->Close(cancel_fd_);
  if (fd_ >= 0) io_->Close(fd_);
}

int V4l2Camera::Xioctl(unsigned long request, void* arg) {
  while (true) {
    const int result = io_->Ioctl(fd_, request, arg);
    if (result != -EINTR) return result;
    ++stats_.eintr_retries;
  }
}

void V4l2Camera::ThrowSystemError(const std::string& what, int error) {
  if (error == -ENODEV || error == ENODEV) {
    throw DeviceGoneError(InputMessage(options_.device, "camera disconnected (ENODEV) during " + what,
                                       "Reconnect it and resume the scan; frames already captured are kept"));
  }
  ThrowInputError(options_.device, what + " failed: " + ErrnoName(error));
}

void V4l2Camera::Configure() {
  v4l2_capability cap{};
  if (const int r = Xioctl(VIDIOC_QUERYCAP, &cap); r < 0) {
    ThrowInputError(options_.device, "not a V4L2 device (VIDIOC_QUERYCAP: " + ErrnoName(r) + ")",
                    "Give a /dev/videoN capture node; `stria devices` lists them");
  }
  card_ = CString(cap.card, sizeof(cap.card));
  bus_info_ = CString(cap.bus_info, sizeof(cap.bus_info));
  const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    const bool meta = (caps & V4L2_CAP_META_CAPTURE) != 0;
    ThrowInputError(options_.device,
                    meta ? "is a metadata node, not a video capture node" : "is not a video capture device",
                    meta ? "UVC cameras create two nodes; use the other one (usually the even /dev/videoN, "
                           "by-id ...-video-index0)"
                         : "Give a capture node; `stria devices` lists them");
  }
  if (!(caps & V4L2_CAP_STREAMING)) {
    ThrowInputError(options_.device, "does not support streaming I/O", "Use a camera whose driver streams (UVC does)");
  }

  std::vector<uint32_t> offered;
  for (uint32_t i = 0;; ++i) {
    v4l2_fmtdesc desc{};
    desc.index = i;
    desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(VIDIOC_ENUM_FMT, &desc) < 0) break;
    offered.push_back(desc.pixelformat);
  }
  uint32_t chosen = 0;
  for (const std::string& wanted : options_.pixel_formats) {
    if (options_.colour && !IsColourFormat(StringToFourcc(wanted))) continue;
    if (std::find(offered.begin(), offered.end(), StringToFourcc(wanted)) != offered.end()) {
      chosen = StringToFourcc(wanted);
      break;
    }
  }
  if (chosen == 0) {
    std::string list;
    for (uint32_t fourcc : offered) list += (list.empty() ? "" : ", ") + FourccToString(fourcc);
    if (options_.colour) {
      const bool mono = std::none_of(offered.begin(), offered.end(), IsColourFormat);
      ThrowInputError(options_.device,
                      mono ? "colour frames were asked for (colour-stripe patterns) but it is a mono camera (it "
                             "offers: " + list + ")"
                           : "colour frames were asked for (colour-stripe patterns) but camera.pixel_formats "
                             "names none of its colour formats (it offers: " + list + ")",
                      mono ? "Record colour stripes with a colour camera (YUYV, Bayer or MJPG), or project Gray "
                             "code (patterns.family gray) with this one"
                           : "Add YUYV, a Bayer format or MJPG to camera.pixel_formats in the station file");
    }
    ThrowInputError(options_.device, "offers none of the requested pixel formats (it offers: " + list + ")",
                    "Add one of those to camera.pixel_formats in the station file");
  }

  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  fmt.fmt.pix.width = static_cast<uint32_t>(options_.width);
  fmt.fmt.pix.height = static_cast<uint32_t>(options_.height);
  fmt.fmt.pix.pixelformat = chosen;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (const int r = Xioctl(VIDIOC_S_FMT, &fmt); r < 0) {
    if (r == -EBUSY) {
      ThrowInputError(options_.device, "VIDIOC_S_FMT: " + ErrnoName(r), "Another program streams from it; close it");
    }
    ThrowSystemError("VIDIOC_S_FMT", r);
  }
  fourcc_ = fmt.fmt.pix.pixelformat;  // what the driver chose
  if (!IsSupported(fourcc_)) {
    ThrowInputError(options_.device, "the driver chose pixel format " + FourccToString(fourcc_) +
                                         ", which Stria cannot read", "Request another format");
  }
  format_.fourcc = FourccToString(fourcc_);
  format_.width = static_cast<int>(fmt.fmt.pix.width);
  format_.height = static_cast<int>(fmt.fmt.pix.height);
  format_.bytesperline = static_cast<int>(fmt.fmt.pix.bytesperline);
  format_.sizeimage = static_cast<int>(fmt.fmt.pix.sizeimage);
  if (format_.width != options_.width || format_.height != options_.height || fourcc_ != chosen) {
    STRIA_LOG(Warning) << options_.device << ": asked for " << options_.width << "x" << options_.height << " "
                       << FourccToString(chosen) << ", the driver gives " << format_.width << "x" << format_.height
                       << " " << format_.fourcc;
  }

  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (Xioctl(VIDIOC_G_PARM, &parm) >= 0 && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator = static_cast<uint32_t>(std::lround(options_.fps * 1000));
    if (const int r = Xioctl(VIDIOC_S_PARM, &parm); r < 0) ThrowSystemError("VIDIOC_S_PARM", r);
  }
  if (parm.parm.capture.timeperframe.numerator != 0) {
    format_.fps = double(parm.parm.capture.timeperframe.denominator) / parm.parm.capture.timeperframe.numerator;
  }
  if (format_.fps > 0 && std::abs(format_.fps - options_.fps) > 0.01) {
    STRIA_LOG(Warning) << options_.device << ": asked for " << options_.fps << " fps, the driver gives "
                       << format_.fps;
  }
}

void V4l2Camera::SetControls() {
  // Auto first, then the value: drivers refuse (EACCES) writes to a control its auto mode makes inactive. So the
  // writes go in two stages, the auto switches and then the values, and within a stage one VIDIOC_S_EXT_CTRLS per
  // control class (auto exposure and focus are camera-class controls, gain and white balance user-class ones).
  struct Write {
    uint32_t id;
    int32_t value;
    int stage;  // 0: an auto switch or a plain setting, 1: a value its auto switch guards
  };
  std::vector<Write> writes;
  if (options_.exposure_us >= 0) {
    writes.push_back({V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, 0});
    writes.push_back({V4L2_CID_EXPOSURE_AUTO_PRIORITY, 0, 0});
    writes.push_back({V4L2_CID_EXPOSURE_ABSOLUTE, static_cast<int32_t>(std::lround(options_.exposure_us / 100)), 1});
  }
  if (options_.gain >= 0) {
    writes.push_back({V4L2_CID_AUTOGAIN, 0, 0});
    writes.push_back({V4L2_CID_GAIN, options_.gain, 1});
  }
  if (options_.white_balance_k >= 0) {
    writes.push_back({V4L2_CID_AUTO_WHITE_BALANCE, 0, 0});
    writes.push_back({V4L2_CID_WHITE_BALANCE_TEMPERATURE, options_.white_balance_k, 1});
  }
  if (options_.focus >= 0) {
    writes.push_back({V4L2_CID_FOCUS_AUTO, 0, 0});
    writes.push_back({V4L2_CID_FOCUS_ABSOLUTE, options_.focus, 1});
  }
  if (options_.backlight_compensation_off) writes.push_back({V4L2_CID_BACKLIGHT_COMPENSATION, 0, 0});
  if (options_.power_line_frequency >= 0) {
    writes.push_back({V4L2_CID_POWER_LINE_FREQUENCY, options_.power_line_frequency, 0});
  }

  // Which controls the device has (QUERYCTRL); the missing ones are reported and skipped.
  std::vector<v4l2_queryctrl> queries;
  std::vector<size_t> present;  // indices into controls_
  for (const Write& write : writes) {
    V4l2ControlResult result;
    result.id = write.id;
    result.name = ControlName(write.id);
    result.requested = write.value;
    v4l2_queryctrl query{};
    query.id = write.id;
    const int q = Xioctl(VIDIOC_QUERYCTRL, &query);
    if (q == -ENODEV) ThrowSystemError("VIDIOC_QUERYCTRL", q);
    if (q < 0 || (query.flags & V4L2_CTRL_FLAG_DISABLED)) {
      result.status = V4l2ControlResult::Status::kMissing;
      STRIA_LOG(Warning) << options_.device << ": has no control " << result.name << "; left as it is";
    } else {
      present.push_back(controls_.size());
    }
    queries.push_back(query);
    controls_.push_back(result);
  }

  std::vector<int> errors(controls_.size(), 0);  // per control: 0 written, else -errno
  for (int stage = 0; stage < 2; ++stage) {
    for (const uint32_t control_class : {static_cast<uint32_t>(V4L2_CTRL_CLASS_CAMERA),
                                         static_cast<uint32_t>(V4L2_CTRL_CLASS_USER)}) {
      std::vector<size_t> group;
      for (const size_t i : present) {
        if (writes[i].stage == stage && V4L2_CTRL_ID2CLASS(writes[i].id) == control_class) group.push_back(i);
      }
      if (!group.empty()) WriteControls(control_class, group, &errors);
    }
  }

  for (const size_t i : present) {
    V4l2ControlResult& result = controls_[i];
    const int32_t value = writes[i].value;
    if (errors[i] < 0) {
      result.status = V4l2ControlResult::Status::kFailed;
      result.error = ErrnoName(errors[i]);
      STRIA_LOG(Warning) << options_.device << ": setting " << result.name << " = " << value << " failed: "
                         << result.error << " (it reads " << result.actual << ")";
    } else if (result.actual != value) {
      result.status = V4l2ControlResult::Status::kAdjusted;
      STRIA_LOG(Warning) << options_.device << ": " << result.name << " = " << value << " became " << result.actual
                         << " (range " << queries[i].minimum << ".." << queries[i].maximum << " step "
                         << queries[i].step << ")";
    }
    if (result.id == V4L2_CID_EXPOSURE_ABSOLUTE && errors[i] == 0) exposure_us_ = 100.0 * result.actual;
    if (result.id == V4L2_CID_GAIN && errors[i] == 0) gain_ = result.actual;
  }
}

void V4l2Camera::WriteControls(uint32_t control_class, const std::vector<size_t>& group, std::vector<int>* errors) {
  const auto single = [&](size_t i) {  // one control on its own: S_EXT_CTRLS with one entry, or S_CTRL
    if (ext_controls_) {
      v4l2_ext_control control{};
      control.id = controls_[i].id;
      control.value = controls_[i].requested;
      v4l2_ext_controls request{};
      request.which = control_class;
      request.count = 1;
      request.controls = &control;
      const int r = Xioctl(VIDIOC_S_EXT_CTRLS, &request);
      if (r != -ENOTTY) return r;
      ext_controls_ = false;
    }
    v4l2_control control{};
    control.id = controls_[i].id;
    control.value = controls_[i].requested;
    return Xioctl(VIDIOC_S_CTRL, &control);
  };

  // All of the group in one call. On failure error_idx says what happened (kernel docs, VIDIOC_S_EXT_CTRLS):
  // = count: the values were refused while being checked and nothing was written, so each control is written on
  // its own to learn which; < count: the controls before it were written, that one failed, the rest go again.
  size_t begin = 0;
  while (begin < group.size() && ext_controls_) {
    std::vector<v4l2_ext_control> batch(group.size() - begin);
    for (size_t k = 0; k < batch.size(); ++k) {
      batch[k].id = controls_[group[begin + k]].id;
      batch[k].value = controls_[group[begin + k]].requested;
    }
    v4l2_ext_controls request{};
    request.which = control_class;
    request.count = static_cast<uint32_t>(batch.size());
    request.controls = batch.data();
    request.error_idx = request.count;  // a driver that fails without setting it gets the one-by-one path
    const int r = Xioctl(VIDIOC_S_EXT_CTRLS, &request);
    if (r == -ENODEV) ThrowSystemError("VIDIOC_S_EXT_CTRLS", r);
    if (r == -ENOTTY) {
      STRIA_LOG(Info) << options_.device << ": no extended controls (VIDIOC_S_EXT_CTRLS: ENOTTY); using VIDIOC_S_CTRL";
      ext_controls_ = false;
      break;
    }
    if (r >= 0) {
      begin = group.size();
      break;
    }
    if (request.error_idx < request.count) {
      (*errors)[group[begin + request.error_idx]] = r;
      begin += request.error_idx + 1;
      continue;
    }
    for (; begin < group.size(); ++begin) (*errors)[group[begin]] = single(group[begin]);
  }
  for (; begin < group.size(); ++begin) {
    const int r = single(group[begin]);
    if (r == -ENODEV) ThrowSystemError("VIDIOC_S_CTRL", r);
    (*errors)[group[begin]] = r;
  }
  for (const size_t i : group) {
    if ((*errors)[i] == -ENODEV) ThrowSystemError("VIDIOC_S_EXT_CTRLS", (*errors)[i]);
  }

  // Read back what the driver made of them: G_EXT_CTRLS for the group, else G_CTRL each.
  std::vector<v4l2_ext_control> readback(group.size());
  for (size_t k = 0; k < group.size(); ++k) readback[k].id = controls_[group[k]].id;
  v4l2_ext_controls request{};
  request.which = control_class;
  request.count = static_cast<uint32_t>(readback.size());
  request.controls = readback.data();
  if (ext_controls_ && Xioctl(VIDIOC_G_EXT_CTRLS, &request) >= 0) {
    for (size_t k = 0; k < group.size(); ++k) controls_[group[k]].actual = readback[k].value;
    return;
  }
  for (const size_t i : group) {
    v4l2_control control{};
    control.id = controls_[i].id;
    const int r = Xioctl(VIDIOC_G_CTRL, &control);
    if (r == -ENODEV) ThrowSystemError("VIDIOC_G_CTRL", r);
    if (r >= 0) controls_[i].actual = control.value;
  }
}

void V4l2Camera::StartStreaming() {
  v4l2_requestbuffers request{};
  request.count = static_cast<uint32_t>(options_.num_buffers);
  request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  request.memory = V4L2_MEMORY_MMAP;
  if (const int r = Xioctl(VIDIOC_REQBUFS, &request); r < 0) ThrowSystemError("VIDIOC_REQBUFS", r);
  if (request.count < 2) ThrowInputError(options_.device, "the driver gave " + std::to_string(request.count) + " buffers");
  buffers_.assign(request.count, MappedBuffer{});
  for (uint32_t i = 0; i < request.count; ++i) {
    v4l2_buffer buf{};
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    buf.index = i;
    if (const int r = Xioctl(VIDIOC_QUERYBUF, &buf); r < 0) ThrowSystemError("VIDIOC_QUERYBUF", r);
    int error = 0;
    void* address = io_->Mmap(buf.length, fd_, buf.m.offset, &error);
    if (address == nullptr) ThrowSystemError("mmap", error);
    buffers_[i] = {address, buf.length};
  }
  for (uint32_t i = 0; i < request.count; ++i) {
    v4l2_buffer buf{};
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    buf.index = i;
    if (const int r = Xioctl(VIDIOC_QBUF, &buf); r < 0) ThrowSystemError("VIDIOC_QBUF", r);
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (const int r = Xioctl(VIDIOC_STREAMON, &type); r < 0) ThrowSystemError("VIDIOC_STREAMON", r);
  streaming_ = true;
  last_sequence_ = -1;
}

void V4l2Camera::StopStreaming() {
  // Best effort: after ENODEV every call fails, and the descriptor is closed anyway.
  if (fd_ < 0) return;
  if (streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    Xioctl(VIDIOC_STREAMOFF, &type);
    streaming_ = false;
  }
  for (const MappedBuffer& buffer : buffers_) {
    if (buffer.address != nullptr) io_->Munmap(buffer.address, buffer.length);
  }
  if (!buffers_.empty()) {
    v4l2_requestbuffers request{};
    request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    request.memory = V4L2_MEMORY_MMAP;
    Xioctl(VIDIOC_REQBUFS, &request);
  }
  buffers_.clear();
}

void V4l2Camera::RestartStream(const std::string& why) {
  if (stats_.stream_restarts >= options_.max_stream_restarts) {
    ThrowInputError(options_.device,
                    "streaming failed (" + why + ") " + std::to_string(stats_.stream_restarts + 1) +
                        " times; restarts exhausted",
                    "Check the cable and USB bandwidth (a lower resolution or frame rate, another port)");
  }
  ++stats_.stream_restarts;
  STRIA_LOG(Warning) << options_.device << ": " << why << "; restarting the stream (" << stats_.stream_restarts
                     << " of " << options_.max_stream_restarts << ")";
  StopStreaming();
  StartStreaming();
}

void V4l2Camera::Requeue(uint32_t index) {
  v4l2_buffer buf{};
  buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  buf.memory = V4L2_MEMORY_MMAP;
  buf.index = index;
  const int r = Xioctl(VIDIOC_QBUF, &buf);
  if (r == -EIO) {
    RestartStream("VIDIOC_QBUF: " + ErrnoName(r));
  } else if (r < 0) {
    ThrowSystemError("VIDIOC_QBUF", r);
  }
}

bool V4l2Camera::TryDequeue(CapturedFrame* frame, bool convert) {
  while (true) {
    v4l2_buffer buf{};
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    const int r = Xioctl(VIDIOC_DQBUF, &buf);
    if (r == -EAGAIN) return false;
    if (r == -EIO) {
      RestartStream("VIDIOC_DQBUF: " + ErrnoName(r));
      continue;
    }
    if (r < 0) ThrowSystemError("VIDIOC_DQBUF", r);
    if (buf.index >= buffers_.size()) continue;  // an index the driver never gave: ignore it
    const int64_t sequence = buf.sequence;
    if (last_sequence_ >= 0 && sequence > last_sequence_ + 1) stats_.dropped_frames += sequence - last_sequence_ - 1;
    last_sequence_ = sequence;
    if (buf.flags & V4L2_BUF_FLAG_ERROR) {
      ++stats_.corrupt_frames;
      STRIA_LOG(Debug) << options_.device << ": frame " << sequence << " flagged corrupt; skipped";
      Requeue(buf.index);
      continue;
    }
    frame->sequence = sequence;
    if (convert) {
      const MappedBuffer& mapped = buffers_[buf.index];
      frame->image = ConvertV4l2Buffer(static_cast<const uint8_t*>(mapped.address),
                                       std::min<size_t>(buf.bytesused, mapped.length), format_, options_.colour);
      if (frame->image.empty()) {
        ++stats_.corrupt_frames;
        Requeue(buf.index);
        continue;
      }
    }
    const int64_t period_ns = format_.fps > 0 ? static_cast<int64_t>(kNsPerSecond / format_.fps) : 0;
    if ((buf.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
      frame->timestamp_ns = static_cast<int64_t>(buf.timestamp.tv_sec) * kNsPerSecond +
                            static_cast<int64_t>(buf.timestamp.tv_usec) * 1000;
      frame->timestamp_source = (buf.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE
                                    ? TimestampSource::kStartOfExposure
                                    : TimestampSource::kEndOfFrame;
    } else {  // no usable device clock: the dequeue time, an end-of-frame bound
      frame->timestamp_ns = clock_->NowNs();
      frame->timestamp_source = TimestampSource::kEndOfFrame;
    }
    if (frame->timestamp_source == TimestampSource::kStartOfExposure) {
      frame->exposure_start_ns = frame->timestamp_ns;
    } else {
      const int64_t exposure_ns = exposure_us_ >= 0 ? static_cast<int64_t>(exposure_us_ * 1000) : period_ns;
      frame->exposure_start_ns = frame->timestamp_ns - exposure_ns - period_ns;
    }
    Requeue(buf.index);
    return true;
  }
}

void V4l2Camera::Drain() {
  CapturedFrame frame;
  while (TryDequeue(&frame, false)) ++stats_.drained_frames;
}

CapturedFrame V4l2Camera::Next() {
  const int64_t deadline = clock_->NowNs() + static_cast<int64_t>(options_.frame_timeout_ms) * 1'000'000;
  CapturedFrame frame;
  while (true) {
    if (cancelled_.load()) {
      cancelled_ = false;
      ThrowInputError(options_.device, "capture cancelled");
    }
    if (TryDequeue(&frame, true)) {
      ++stats_.frames;
      return frame;
    }
    const int64_t left_ms = (deadline - clock_->NowNs() + 999'999) / 1'000'000;
    if (left_ms <= 0) {
      ThrowInputError(options_.device,
                      "no frame within " + std::to_string(options_.frame_timeout_ms) + " ms",
                      "Check that the camera streams (cable, USB bandwidth, lighting for auto modes), or raise "
                      "camera.frame_timeout_ms");
    }
    pollfd fds[2] = {{fd_, POLLIN | POLLPRI, 0}, {cancel_fd_, POLLIN, 0}};
    const int r = io_->Poll(fds, 2, static_cast<int>(left_ms));
    if (r == -EINTR) {
      ++stats_.eintr_retries;
      continue;
    }
    if (r < 0) ThrowSystemError("poll", r);
    if (fds[1].revents & POLLIN) {
      uint64_t count = 0;
      io_->Read(cancel_fd_, &count, sizeof(count));
    }
    if (fds[0].revents & POLLHUP) ThrowSystemError("poll", ENODEV);
    // POLLERR, POLLIN or a timeout: the next DQBUF tells which (EIO, ENODEV, a frame, or EAGAIN).
  }
}

void V4l2Camera::Cancel() {
  cancelled_ = true;
  const uint64_t one = 1;
  io_->Write(cancel_fd_, &one, sizeof(one));
}

CameraInfo V4l2Camera::Info() const {
  CameraInfo info;
  info.id = options_.device + " (" + card_ + (bus_info_.empty() ? "" : ", " + bus_info_) + ")";
  info.width = format_.width;
  info.height = format_.height;
  info.bit_depth = SixteenBitDepth(fourcc_) > 0 ? 16 : 8;
  info.channels = options_.colour ? 3 : 1;
  info.pixel_format = FourccToString(fourcc_);
  info.exposure_us = exposure_us_;
  info.gain = gain_;
  return info;
}

}  // namespace stria
