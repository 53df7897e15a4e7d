#include "capture/fake_v4l2_device.h"

#include <linux/videodev2.h>
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <deque>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "util/error.h"

namespace stria {
namespace {

constexpr int64_t kOffsetStride = 0x1000000;  // mmap offset of buffer i = i * stride (page aligned)

void CopyName(char* destination, size_t size, const std::string& text) {
  std::memset(destination, 0, size);
  std::memcpy(destination, text.data(), std::min(size - 1, text.size()));
}

int BytesPerPixel(uint32_t fourcc) {
  switch (fourcc) {
    case V4L2_PIX_FMT_Y16:
    case V4L2_PIX_FMT_YUYV:
      return 2;
    default:
      return 1;
  }
}

// The BGR channel (0 blue, 1 green, 2 red) behind the colour filter at (y, x) of an 8-bit Bayer format, -1 for
// other formats.
int BayerChannel(uint32_t fourcc, int y, int x) {
  const char* pattern = nullptr;  // the 2x2 tile, row by row
  switch (fourcc) {
    case V4L2_PIX_FMT_SRGGB8: pattern = "RGGB"; break;
    case V4L2_PIX_FMT_SBGGR8: pattern = "BGGR"; break;
    case V4L2_PIX_FMT_SGRBG8: pattern = "GRBG"; break;
    case V4L2_PIX_FMT_SGBRG8: pattern = "GBRG"; break;
    default: return -1;
  }
  const char filter = pattern[2 * (y % 2) + x % 2];
  return filter == 'B' ? 0 : (filter == 'G' ? 1 : 2);
}

// Pixel x of a YUYV row from BGR (BT.601, studio range: what OpenCV's COLOR_YUV2BGR_YUYV inverts): its luma, and
// the chroma of its pair (U at even x, V at odd x) from the pair's mean colour.
void EncodeYuyvPixel(const cv::Mat& bgr, int y, int x, uint8_t* row) {
  const auto at = [&](int column) {
    const cv::Vec3b p = bgr.at<cv::Vec3b>(y, std::min(column, bgr.cols - 1));
    return cv::Vec3d(p[2], p[1], p[0]);  // r, g, b
  };
  const cv::Vec3d own = at(x);
  const int first = x - x % 2;
  const cv::Vec3d pair = 0.5 * (at(first) + at(first + 1));
  const auto clamp8 = [](double v) { return static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L)); };
  row[2 * x] = clamp8(16 + 0.257 * own[0] + 0.504 * own[1] + 0.098 * own[2]);
  row[2 * x + 1] = x % 2 == 0 ? clamp8(128 - 0.148 * pair[0] - 0.291 * pair[1] + 0.439 * pair[2])
                              : clamp8(128 + 0.439 * pair[0] - 0.368 * pair[1] - 0.071 * pair[2]);
}

cv::Mat DefaultSource(int64_t /*exposure_start_ns*/, int64_t sequence, cv::Size size) {
  cv::Mat image(size, CV_8UC1);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) image.at<uint8_t>(y, x) = static_cast<uint8_t>((x + sequence) & 0xff);
  }
  return image;
}

}  // namespace

std::vector<FakeV4l2Control> DefaultUvcControls() {
  std::vector<FakeV4l2Control> c;
  c.push_back({V4L2_CID_EXPOSURE_AUTO, "Auto Exposure", V4L2_CTRL_TYPE_MENU, 0, 3, 1, V4L2_EXPOSURE_APERTURE_PRIORITY,
               0, 0, {V4L2_EXPOSURE_MANUAL, V4L2_EXPOSURE_APERTURE_PRIORITY}});
  c.push_back({V4L2_CID_EXPOSURE_ABSOLUTE, "Exposure Time, Absolute", V4L2_CTRL_TYPE_INTEGER, 3, 2047, 1, 250,
               V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, {}});
  c.push_back({V4L2_CID_EXPOSURE_AUTO_PRIORITY, "Exposure, Dynamic Framerate", V4L2_CTRL_TYPE_BOOLEAN, 0, 1, 1, 1,
               0, 0, {}});
  c.push_back({V4L2_CID_AUTOGAIN, "Gain, Automatic", V4L2_CTRL_TYPE_BOOLEAN, 0, 1, 1, 1, 0, 0, {}});
  c.push_back({V4L2_CID_GAIN, "Gain", V4L2_CTRL_TYPE_INTEGER, 0, 255, 1, 0, V4L2_CID_AUTOGAIN, 0, {}});
  c.push_back({V4L2_CID_AUTO_WHITE_BALANCE, "White Balance, Automatic", V4L2_CTRL_TYPE_BOOLEAN, 0, 1, 1, 1, 0, 0,
               {}});
  c.push_back({V4L2_CID_WHITE_BALANCE_TEMPERATURE, "White Balance Temperature", V4L2_CTRL_TYPE_INTEGER, 2800, 6500,
               10, 4000, V4L2_CID_AUTO_WHITE_BALANCE, 0, {}});
  c.push_back({V4L2_CID_FOCUS_AUTO, "Focus, Automatic Continuous", V4L2_CTRL_TYPE_BOOLEAN, 0, 1, 1, 1, 0, 0, {}});
  c.push_back({V4L2_CID_FOCUS_ABSOLUTE, "Focus, Absolute", V4L2_CTRL_TYPE_INTEGER, 0, 250, 5, 0, V4L2_CID_FOCUS_AUTO,
               0, {}});
  c.push_back({V4L2_CID_BACKLIGHT_COMPENSATION, "Backlight Compensation", V4L2_CTRL_TYPE_INTEGER, 0, 1, 1, 1, 0, 0,
               {}});
  c.push_back({V4L2_CID_POWER_LINE_FREQUENCY, "Power Line Frequency", V4L2_CTRL_TYPE_MENU, 0, 2, 1, 2, 0, 0, {}});
  return c;
}

struct FakeV4l2Device::Buffer {
  std::vector<uint8_t> memory;
  bool queued = false;
  bool done = false;
  bool mapped = false;
  uint32_t flags = 0;
  uint32_t bytesused = 0;
  int64_t sequence = 0;
  int64_t timestamp_ns = 0;
};

struct FakeV4l2Device::State {
  uint32_t fourcc = 0;
  int width = 0;
  int height = 0;
  int bytesperline = 0;
  int sizeimage = 0;
  int fps = 30;
  std::vector<int32_t> control_values;
  std::vector<Buffer> buffers;
  std::deque<int> queued;
  std::deque<int> done;
  bool streaming = false;
  bool eio = false;
  int64_t stream_start_ns = 0;
  int64_t next_frame = 0;  // index since STREAMON of the next frame to produce
};

FakeV4l2Device::FakeV4l2Device(FakeV4l2DeviceOptions options, VirtualClock* clock)
    : options_(std::move(options)), clock_(clock), source_(DefaultSource), state_(std::make_unique<State>()) {
  STRIA_CHECK(clock_ != nullptr);
  if (options_.formats.empty()) {
    const std::vector<cv::Size> sizes = {{640, 480}, {1280, 720}};
    for (uint32_t fourcc : {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y16, V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_SRGGB8,
                            V4L2_PIX_FMT_MJPEG}) {
      options_.formats.push_back({fourcc, sizes, {30, 15}});
    }
  }
  if (options_.controls.empty()) options_.controls = DefaultUvcControls();
  for (const FakeV4l2Control& control : options_.controls) state_->control_values.push_back(control.default_value);
  const FakeV4l2Format& first = options_.formats.front();
  STRIA_CHECK(!first.sizes.empty() && !first.frame_rates.empty());
  state_->fourcc = first.fourcc;
  state_->width = first.sizes.front().width;
  state_->height = first.sizes.front().height;
  state_->fps = first.frame_rates.front();
  state_->bytesperline = state_->width * BytesPerPixel(state_->fourcc) + options_.row_padding_bytes;
  state_->sizeimage = state_->bytesperline * state_->height;
}

FakeV4l2Device::~FakeV4l2Device() = default;

void FakeV4l2Device::Replug() {
  for (const auto& [fd, is_event] : fds_) STRIA_CHECK(is_event) << "Replug with descriptor " << fd << " open";
  gone_ = false;
  gone_closed_at_ns_ = -1;
  *state_ = State{};
  FakeV4l2Device fresh(options_, clock_);
  std::swap(state_, fresh.state_);
}

int FakeV4l2Device::ControlIndex(uint32_t id) const {
  for (size_t i = 0; i < options_.controls.size(); ++i) {
    if (options_.controls[i].id == id) return static_cast<int>(i);
  }
  return -1;
}

int FakeV4l2Device::ValidateControl(int index, int32_t* value) const {
  const FakeV4l2Control& control = options_.controls[index];
  if (control.auto_id != 0 && ControlValue(control.auto_id) != control.auto_manual_value) return -EACCES;
  int32_t v = *value;
  if (control.type == V4L2_CTRL_TYPE_MENU) {
    if (v < control.minimum || v > control.maximum) return -ERANGE;
    if (!control.menu_values.empty() &&
        std::find(control.menu_values.begin(), control.menu_values.end(), v) == control.menu_values.end()) {
      return -EINVAL;
    }
  } else {
    v = std::clamp(v, control.minimum, control.maximum);
    const int32_t step = std::max(control.step, 1);
    v = control.minimum + static_cast<int32_t>(std::lround(double(v - control.minimum) / step)) * step;
    if (v > control.maximum) v -= step;
  }
  *value = v;
  return 0;
}

int32_t FakeV4l2Device::ControlValue(uint32_t id) const {
  for (size_t i = 0; i < options_.controls.size(); ++i) {
    if (options_.controls[i].id == id) return state_->control_values[i];
  }
  STRIA_CHECK(false) << "no control " << id;
  return 0;
}

int64_t FakeV4l2Device::frame_period_ns() const { return 1'000'000'000LL / state_->fps; }

int64_t FakeV4l2Device::NextExposureStartNs(int64_t time_ns) const {
  const int64_t period = frame_period_ns();
  const int64_t start = state_->stream_start_ns;
  if (time_ns <= start) return start;
  return start + (time_ns - start + period - 1) / period * period;
}

const FakeFault* FakeV4l2Device::FindFault(FakeFaultKind kind, int64_t sequence) const {
  for (const FakeFault& fault : faults_) {
    if (fault.kind != kind) continue;
    if (kind == FakeFaultKind::kDrop) {
      if (sequence >= fault.sequence && sequence < fault.sequence + fault.count) return &fault;
    } else if (kind == FakeFaultKind::kEnodev || kind == FakeFaultKind::kPollEintr) {
      if (sequence >= fault.sequence) return &fault;
    } else if (sequence == fault.sequence) {
      return &fault;
    }
  }
  return nullptr;
}

void FakeV4l2Device::ConsumeFault(FakeFaultKind kind, int64_t sequence) {
  const FakeFault* fault = FindFault(kind, sequence);
  if (fault != nullptr) faults_.erase(faults_.begin() + (fault - faults_.data()));
}

void FakeV4l2Device::FillBuffer(Buffer& buffer, int64_t sequence, int64_t exposure_start_ns) {
  State& s = *state_;
  cv::Mat content = source_(exposure_start_ns, sequence, cv::Size(s.width, s.height));
  STRIA_CHECK(content.rows == s.height && content.cols == s.width &&
              (content.channels() == 1 || content.channels() == 3));
  cv::Mat bgr8;  // colour content, 8 bits
  if (content.channels() == 3) {
    if (content.depth() == CV_16U) {
      content.convertTo(bgr8, CV_8U, 1.0 / 257.0);
    } else {
      bgr8 = content;
    }
    cv::Mat luma;
    cv::cvtColor(content, luma, cv::COLOR_BGR2GRAY);  // what a grey format shows of a colour scene
    content = luma;
  }
  cv::Mat grey8;
  cv::Mat grey16;
  if (content.depth() == CV_16U) {
    grey16 = content;
    content.convertTo(grey8, CV_8U, 1.0 / 257.0);
  } else {
    grey8 = content;
    content.convertTo(grey16, CV_16U, 257.0);
  }
  std::fill(buffer.memory.begin(), buffer.memory.end(), 0);
  buffer.bytesused = static_cast<uint32_t>(s.sizeimage);
  for (int y = 0; y < s.height; ++y) {
    uint8_t* row = buffer.memory.data() + static_cast<size_t>(y) * s.bytesperline;
    for (int x = 0; x < s.width; ++x) {
      switch (s.fourcc) {
        case V4L2_PIX_FMT_Y16: {
          const uint16_t v = grey16.at<uint16_t>(y, x);
          row[2 * x] = static_cast<uint8_t>(v & 0xff);
          row[2 * x + 1] = static_cast<uint8_t>(v >> 8);
          break;
        }
        case V4L2_PIX_FMT_YUYV:
          if (bgr8.empty()) {
            row[2 * x] = grey8.at<uint8_t>(y, x);
            row[2 * x + 1] = 128;
          } else {
            EncodeYuyvPixel(bgr8, y, x, row);
          }
          break;
        default: {  // GREY and Bayer: a grey scene gives the same value behind every colour filter
          const int channel = bgr8.empty() ? -1 : BayerChannel(s.fourcc, y, x);
          row[x] = channel < 0 ? grey8.at<uint8_t>(y, x) : bgr8.at<cv::Vec3b>(y, x)[channel];
        }
      }
    }
  }
  if (s.fourcc == V4L2_PIX_FMT_MJPEG) {
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", bgr8.empty() ? grey8 : bgr8, jpeg, {cv::IMWRITE_JPEG_QUALITY, 98});
    STRIA_CHECK_LE(jpeg.size(), buffer.memory.size());
    std::copy(jpeg.begin(), jpeg.end(), buffer.memory.begin());
    buffer.bytesused = static_cast<uint32_t>(jpeg.size());
  }
  const int64_t period = frame_period_ns();
  buffer.sequence = sequence;
  buffer.timestamp_ns = options_.timestamp_soe ? exposure_start_ns : exposure_start_ns + period;
  buffer.flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_DONE |
                 (options_.timestamp_soe ? V4L2_BUF_FLAG_TSTAMP_SRC_SOE : V4L2_BUF_FLAG_TSTAMP_SRC_EOF);
  if (FindFault(FakeFaultKind::kErrorFlag, sequence) != nullptr) {
    buffer.flags |= V4L2_BUF_FLAG_ERROR;
    ConsumeFault(FakeFaultKind::kErrorFlag, sequence);
  }
}

void FakeV4l2Device::Produce() {
  State& s = *state_;
  if (!s.streaming || s.eio || gone_) return;
  const int64_t period = frame_period_ns();
  while (s.stream_start_ns + (s.next_frame + 1) * period <= clock_->NowNs()) {
    const int64_t sequence = s.next_frame++;
    ++next_sequence_;
    if (FindFault(FakeFaultKind::kDrop, sequence) != nullptr) continue;
    if (s.queued.empty()) continue;  // no buffer: the driver drops the frame
    const int index = s.queued.front();
    s.queued.pop_front();
    Buffer& buffer = s.buffers[index];
    FillBuffer(buffer, sequence, s.stream_start_ns + sequence * period);
    buffer.queued = false;
    buffer.done = true;
    s.done.push_back(index);
  }
}

bool FakeV4l2Device::MaybeReplug() {
  if (!gone_) return true;
  if (options_.replug_after_ms < 0 || gone_closed_at_ns_ < 0) return false;
  if (clock_->NowNs() < gone_closed_at_ns_ + static_cast<int64_t>(options_.replug_after_ms * 1e6)) return false;
  Replug();
  return true;
}

int FakeV4l2Device::Open(const std::string& path, int /*flags*/) {
  if (path != options_.path && (options_.by_id.empty() || path != options_.by_id)) return -ENOENT;
  if (!MaybeReplug()) return -ENOENT;
  const int fd = next_fd_++;
  fds_[fd] = false;
  return fd;
}

int FakeV4l2Device::Close(int fd) {
  if (fds_.erase(fd) == 0) return -EBADF;
  eventfd_counters_.erase(fd);
  if (gone_ && gone_closed_at_ns_ < 0 &&
      std::none_of(fds_.begin(), fds_.end(), [](const auto& entry) { return !entry.second; })) {
    gone_closed_at_ns_ = clock_->NowNs();
  }
  return 0;
}

int FakeV4l2Device::Ioctl(int fd, unsigned long request, void* arg) {
  const auto it = fds_.find(fd);
  if (it == fds_.end() || it->second) return -EBADF;
  if (gone_) return -ENODEV;
  return DeviceIoctl(request, arg);
}

int FakeV4l2Device::DeviceIoctl(unsigned long request, void* arg) {
  State& s = *state_;
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* cap = static_cast<v4l2_capability*>(arg);
      std::memset(cap, 0, sizeof(*cap));
      CopyName(reinterpret_cast<char*>(cap->driver), sizeof(cap->driver), options_.driver);
      CopyName(reinterpret_cast<char*>(cap->card), sizeof(cap->card), options_.card);
      CopyName(reinterpret_cast<char*>(cap->bus_info), sizeof(cap->bus_info), options_.bus_info);
      cap->device_caps = (options_.metadata_node ? V4L2_CAP_META_CAPTURE : V4L2_CAP_VIDEO_CAPTURE) |
                         V4L2_CAP_STREAMING;
      cap->capabilities = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING |
                          V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* desc = static_cast<v4l2_fmtdesc*>(arg);
      if (desc->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || desc->index >= options_.formats.size()) return -EINVAL;
      const uint32_t fourcc = options_.formats[desc->index].fourcc;
      desc->pixelformat = fourcc;
      desc->flags = fourcc == V4L2_PIX_FMT_MJPEG ? V4L2_FMT_FLAG_COMPRESSED : 0;
      CopyName(reinterpret_cast<char*>(desc->description), sizeof(desc->description), FourccToString(fourcc));
      return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto* size = static_cast<v4l2_frmsizeenum*>(arg);
      for (const FakeV4l2Format& format : options_.formats) {
        if (format.fourcc != size->pixel_format) continue;
        if (size->index >= format.sizes.size()) return -EINVAL;
        size->type = V4L2_FRMSIZE_TYPE_DISCRETE;
        size->discrete.width = static_cast<uint32_t>(format.sizes[size->index].width);
        size->discrete.height = static_cast<uint32_t>(format.sizes[size->index].height);
        return 0;
      }
      return -EINVAL;
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
      auto* interval = static_cast<v4l2_frmivalenum*>(arg);
      for (const FakeV4l2Format& format : options_.formats) {
        if (format.fourcc != interval->pixel_format) continue;
        if (interval->index >= format.frame_rates.size()) return -EINVAL;
        interval->type = V4L2_FRMIVAL_TYPE_DISCRETE;
        interval->discrete.numerator = 1;
        interval->discrete.denominator = static_cast<uint32_t>(format.frame_rates[interval->index]);
        return 0;
      }
      return -EINVAL;
    }
    case VIDIOC_G_FMT:
    case VIDIOC_S_FMT:
    case VIDIOC_TRY_FMT: {
      auto* format = static_cast<v4l2_format*>(arg);
      if (format->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
      v4l2_pix_format& pix = format->fmt.pix;
      if (request != VIDIOC_G_FMT) {
        if (request == VIDIOC_S_FMT && !s.buffers.empty()) return -EBUSY;
        const FakeV4l2Format* chosen = &options_.formats.front();
        for (const FakeV4l2Format& candidate : options_.formats) {
          if (candidate.fourcc == pix.pixelformat) chosen = &candidate;
        }
        cv::Size best = chosen->sizes.front();
        int64_t best_cost = -1;
        for (const cv::Size& size : chosen->sizes) {
          const int64_t cost = std::abs(static_cast<int64_t>(size.width) - pix.width) +
                               std::abs(static_cast<int64_t>(size.height) - pix.height);
          if (best_cost < 0 || cost < best_cost) {
            best_cost = cost;
            best = size;
          }
        }
        const int bytesperline = best.width * BytesPerPixel(chosen->fourcc) + options_.row_padding_bytes;
        const int sizeimage = chosen->fourcc == V4L2_PIX_FMT_MJPEG ? best.width * best.height * 2
                                                                   : bytesperline * best.height;
        if (request == VIDIOC_S_FMT) {
          s.fourcc = chosen->fourcc;
          s.width = best.width;
          s.height = best.height;
          s.bytesperline = chosen->fourcc == V4L2_PIX_FMT_MJPEG ? 0 : bytesperline;
          s.sizeimage = sizeimage;
          if (std::find(chosen->frame_rates.begin(), chosen->frame_rates.end(), s.fps) == chosen->frame_rates.end()) {
            s.fps = chosen->frame_rates.front();
          }
        } else {
          std::memset(&pix, 0, sizeof(pix));
          pix.pixelformat = chosen->fourcc;
          pix.width = static_cast<uint32_t>(best.width);
          pix.height = static_cast<uint32_t>(best.height);
          pix.bytesperline = chosen->fourcc == V4L2_PIX_FMT_MJPEG ? 0 : static_cast<uint32_t>(bytesperline);
          pix.sizeimage = static_cast<uint32_t>(sizeimage);
          pix.field = V4L2_FIELD_NONE;
          return 0;
        }
      }
      std::memset(&pix, 0, sizeof(pix));
      pix.pixelformat = s.fourcc;
      pix.width = static_cast<uint32_t>(s.width);
      pix.height = static_cast<uint32_t>(s.height);
      pix.bytesperline = static_cast<uint32_t>(s.bytesperline);
      pix.sizeimage = static_cast<uint32_t>(s.sizeimage);
      pix.field = V4L2_FIELD_NONE;
      return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      auto* parm = static_cast<v4l2_streamparm*>(arg);
      if (parm->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
      if (request == VIDIOC_S_PARM) {
        if (s.streaming) return -EBUSY;
        const v4l2_fract asked = parm->parm.capture.timeperframe;
        const double asked_fps = asked.numerator == 0 ? 0.0 : double(asked.denominator) / asked.numerator;
        for (const FakeV4l2Format& format : options_.formats) {
          if (format.fourcc != s.fourcc) continue;
          int best = format.frame_rates.front();
          for (int fps : format.frame_rates) {
            if (std::abs(fps - asked_fps) < std::abs(best - asked_fps)) best = fps;
          }
          s.fps = best;
        }
      }
      std::memset(&parm->parm, 0, sizeof(parm->parm));
      parm->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      parm->parm.capture.timeperframe.numerator = 1;
      parm->parm.capture.timeperframe.denominator = static_cast<uint32_t>(s.fps);
      return 0;
    }
    case VIDIOC_QUERYCTRL: {
      auto* query = static_cast<v4l2_queryctrl*>(arg);
      const bool next = (query->id & V4L2_CTRL_FLAG_NEXT_CTRL) != 0;
      const uint32_t id = query->id & ~(V4L2_CTRL_FLAG_NEXT_CTRL | V4L2_CTRL_FLAG_NEXT_COMPOUND);
      int found = -1;
      for (size_t i = 0; i < options_.controls.size(); ++i) {
        const uint32_t cid = options_.controls[i].id;
        if (next ? (cid > id && (found < 0 || cid < options_.controls[found].id)) : cid == id) {
          found = static_cast<int>(i);
        }
      }
      if (found < 0) return -EINVAL;
      const FakeV4l2Control& control = options_.controls[found];
      std::memset(query, 0, sizeof(*query));
      query->id = control.id;
      query->type = control.type;
      CopyName(reinterpret_cast<char*>(query->name), sizeof(query->name), control.name);
      query->minimum = control.minimum;
      query->maximum = control.maximum;
      query->step = control.step;
      query->default_value = control.default_value;
      if (control.auto_id != 0 && ControlValue(control.auto_id) != control.auto_manual_value) {
        query->flags |= V4L2_CTRL_FLAG_INACTIVE;
      }
      return 0;
    }
    case VIDIOC_G_CTRL:
    case VIDIOC_S_CTRL: {
      auto* value = static_cast<v4l2_control*>(arg);
      const int i = ControlIndex(value->id);
      if (i < 0) return -EINVAL;
      if (request == VIDIOC_G_CTRL) {
        value->value = state_->control_values[i];
        return 0;
      }
      control_log_.push_back("S_CTRL " + std::to_string(value->id) + " " + std::to_string(value->value));
      int32_t v = value->value;
      if (const int r = ValidateControl(i, &v); r < 0) return r;
      if (const auto it = options_.control_write_errors.find(value->id); it != options_.control_write_errors.end()) {
        return it->second;
      }
      state_->control_values[i] = v;
      value->value = v;
      return 0;
    }
    case VIDIOC_G_EXT_CTRLS:
    case VIDIOC_TRY_EXT_CTRLS:
    case VIDIOC_S_EXT_CTRLS: {
      // The kernel's rules (VIDIOC_G_EXT_CTRLS documentation; v4l2-ioctl.c and the control framework): every
      // control of the class asked for (which = 0 takes any), else EINVAL with error_idx = count for G and S and
      // the control for TRY; an unknown id or a refused value fails the whole call before anything changes, with
      // error_idx = count for S and the control for G and TRY; a failing hardware write gives error_idx = that
      // control, the ones before it written.
      if (!options_.ext_controls) return -ENOTTY;
      auto* controls = static_cast<v4l2_ext_controls*>(arg);
      const bool set = request == VIDIOC_S_EXT_CTRLS;
      const uint32_t count = controls->count;
      if (count > 0 && controls->controls == nullptr) return -EFAULT;
      std::vector<int> index(count);
      std::vector<int32_t> values(count);
      for (uint32_t k = 0; k < count; ++k) {
        const v4l2_ext_control& control = controls->controls[k];
        int r = 0;
        index[k] = ControlIndex(control.id);
        if (controls->which != V4L2_CTRL_WHICH_CUR_VAL && V4L2_CTRL_ID2WHICH(control.id) != controls->which) {
          controls->error_idx = request == VIDIOC_TRY_EXT_CTRLS ? k : count;
          return -EINVAL;
        }
        if (index[k] < 0) {
          r = -EINVAL;
        } else if (request != VIDIOC_G_EXT_CTRLS) {
          values[k] = control.value;
          r = ValidateControl(index[k], &values[k]);
        }
        if (r < 0) {
          controls->error_idx = set ? count : k;
          return r;
        }
      }
      for (uint32_t k = 0; k < count; ++k) {
        v4l2_ext_control& control = controls->controls[k];
        if (request == VIDIOC_G_EXT_CTRLS) {
          control.value = state_->control_values[index[k]];
          continue;
        }
        if (set) {
          control_log_.push_back("S_EXT_CTRLS " + std::to_string(control.id) + " " + std::to_string(control.value));
          if (const auto it = options_.control_write_errors.find(control.id);
              it != options_.control_write_errors.end()) {
            controls->error_idx = k;
            return it->second;
          }
          state_->control_values[index[k]] = values[k];
        }
        control.value = values[k];
      }
      return 0;
    }
    case VIDIOC_REQBUFS: {
      auto* request_buffers = static_cast<v4l2_requestbuffers*>(arg);
      if (request_buffers->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || request_buffers->memory != V4L2_MEMORY_MMAP) {
        return -EINVAL;
      }
      if (s.streaming) return -EBUSY;
      for (const Buffer& buffer : s.buffers) {
        if (buffer.mapped) return -EBUSY;
      }
      s.buffers.clear();
      s.queued.clear();
      s.done.clear();
      if (request_buffers->count == 0) return 0;
      request_buffers->count = std::clamp<uint32_t>(request_buffers->count, 2, 8);
      s.buffers.resize(request_buffers->count);
      for (Buffer& buffer : s.buffers) buffer.memory.assign(static_cast<size_t>(s.sizeimage), 0);
      return 0;
    }
    case VIDIOC_QUERYBUF:
    case VIDIOC_QBUF:
    case VIDIOC_DQBUF: {
      auto* buf = static_cast<v4l2_buffer*>(arg);
      if (buf->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || buf->memory != V4L2_MEMORY_MMAP) return -EINVAL;
      if (request == VIDIOC_DQBUF) {
        if (s.eio) return -EIO;
        Produce();
        if (!s.streaming) return -EINVAL;
        if (s.done.empty()) return -EAGAIN;
        const int index = s.done.front();
        const int64_t sequence = s.buffers[index].sequence;
        if (FindFault(FakeFaultKind::kEnodev, sequence) != nullptr) {
          ConsumeFault(FakeFaultKind::kEnodev, sequence);  // unplugged once; gone_ keeps every call failing
          gone_ = true;
          return -ENODEV;
        }
        if (FindFault(FakeFaultKind::kEio, sequence) != nullptr) {
          ConsumeFault(FakeFaultKind::kEio, sequence);
          s.eio = true;
          return -EIO;
        }
        for (FakeFaultKind kind : {FakeFaultKind::kDqbufEintr, FakeFaultKind::kDqbufEagain}) {
          if (FindFault(kind, sequence) != nullptr) {
            ConsumeFault(kind, sequence);
            return kind == FakeFaultKind::kDqbufEintr ? -EINTR : -EAGAIN;
          }
        }
        s.done.pop_front();
        Buffer& buffer = s.buffers[index];
        buffer.done = false;
        std::memset(buf, 0, sizeof(*buf));
        buf->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        buf->memory = V4L2_MEMORY_MMAP;
        buf->index = static_cast<uint32_t>(index);
        buf->bytesused = buffer.bytesused;
        buf->flags = buffer.flags & ~V4L2_BUF_FLAG_DONE;
        buf->field = V4L2_FIELD_NONE;
        buf->sequence = static_cast<uint32_t>(buffer.sequence);
        buf->timestamp.tv_sec = buffer.timestamp_ns / 1'000'000'000;
        buf->timestamp.tv_usec = (buffer.timestamp_ns % 1'000'000'000) / 1000;
        buf->length = static_cast<uint32_t>(buffer.memory.size());
        buf->m.offset = static_cast<uint32_t>(index * kOffsetStride);
        return 0;
      }
      if (buf->index >= s.buffers.size()) return -EINVAL;
      Buffer& buffer = s.buffers[buf->index];
      if (request == VIDIOC_QUERYBUF) {
        buf->length = static_cast<uint32_t>(buffer.memory.size());
        buf->m.offset = static_cast<uint32_t>(buf->index * kOffsetStride);
        buf->flags = (buffer.mapped ? V4L2_BUF_FLAG_MAPPED : 0) | (buffer.queued ? V4L2_BUF_FLAG_QUEUED : 0);
        return 0;
      }
      if (s.eio) return -EIO;
      if (buffer.queued || buffer.done) return -EINVAL;
      buffer.queued = true;
      s.queued.push_back(static_cast<int>(buf->index));
      return 0;
    }
    case VIDIOC_STREAMON:
    case VIDIOC_STREAMOFF: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
      if (request == VIDIOC_STREAMON) {
        if (s.buffers.empty()) return -EINVAL;
        if (s.streaming) return 0;
        s.streaming = true;
        s.stream_start_ns = clock_->NowNs();
        s.next_frame = 0;
        ++num_streamons_;
        return 0;
      }
      s.streaming = false;
      s.eio = false;
      s.queued.clear();
      s.done.clear();
      for (Buffer& buffer : s.buffers) buffer.queued = buffer.done = false;
      return 0;
    }
    default:
      return -ENOTTY;
  }
}

void* FakeV4l2Device::Mmap(size_t length, int fd, int64_t offset, int* error) {
  const auto it = fds_.find(fd);
  *error = 0;
  if (it == fds_.end() || it->second) *error = -EBADF;
  else if (gone_) *error = -ENODEV;
  const int64_t index = offset / kOffsetStride;
  if (*error == 0 && (offset % kOffsetStride != 0 || index < 0 ||
                      index >= static_cast<int64_t>(state_->buffers.size()) ||
                      length > state_->buffers[index].memory.size())) {
    *error = -EINVAL;
  }
  if (*error != 0) return nullptr;
  Buffer& buffer = state_->buffers[index];
  if (!buffer.mapped) ++num_mapped_;
  buffer.mapped = true;
  return buffer.memory.data();
}

int FakeV4l2Device::Munmap(void* address, size_t /*length*/) {
  for (Buffer& buffer : state_->buffers) {
    if (buffer.mapped && buffer.memory.data() == address) {
      buffer.mapped = false;
      --num_mapped_;
      return 0;
    }
  }
  return -EINVAL;
}

int FakeV4l2Device::Poll(pollfd* fds, size_t count, int timeout_ms) {
  if (FindFault(FakeFaultKind::kPollEintr, next_sequence_) != nullptr) {
    ConsumeFault(FakeFaultKind::kPollEintr, next_sequence_);
    return -EINTR;
  }
  STRIA_CHECK(timeout_ms >= 0) << "the fake device cannot wait forever on a virtual clock";
  const int64_t deadline = clock_->NowNs() + static_cast<int64_t>(timeout_ms) * 1'000'000;
  State& s = *state_;
  while (true) {
    Produce();
    int ready = 0;
    for (size_t i = 0; i < count; ++i) {
      fds[i].revents = 0;
      const auto it = fds_.find(fds[i].fd);
      if (it == fds_.end()) {
        fds[i].revents = POLLNVAL;
      } else if (it->second) {
        if (eventfd_counters_[fds[i].fd] > 0) fds[i].revents = static_cast<short>(fds[i].events & POLLIN);
      } else if (gone_) {
        fds[i].revents = POLLERR | POLLHUP;
      } else if (s.eio || !s.streaming) {
        fds[i].revents = POLLERR;
      } else if (!s.done.empty()) {
        fds[i].revents = static_cast<short>(fds[i].events & (POLLIN | POLLRDNORM));
      }
      if (fds[i].revents != 0) ++ready;
    }
    if (ready > 0) return ready;
    const int64_t next_ready = s.stream_start_ns + (s.next_frame + 1) * frame_period_ns();
    if (s.streaming && next_ready <= deadline) {
      clock_->Advance(next_ready - clock_->NowNs());
      continue;
    }
    clock_->Advance(deadline - clock_->NowNs());
    return 0;
  }
}

int FakeV4l2Device::EventFd() {
  const int fd = next_fd_++;
  fds_[fd] = true;
  eventfd_counters_[fd] = 0;
  return fd;
}

int64_t FakeV4l2Device::Write(int fd, const void* data, size_t size) {
  const auto it = fds_.find(fd);
  if (it == fds_.end() || !it->second || size != 8) return -EINVAL;
  uint64_t value = 0;
  std::memcpy(&value, data, 8);
  eventfd_counters_[fd] += value;
  return 8;
}

int64_t FakeV4l2Device::Read(int fd, void* data, size_t size) {
  const auto it = fds_.find(fd);
  if (it == fds_.end() || !it->second || size != 8) return -EINVAL;
  uint64_t& counter = eventfd_counters_[fd];
  if (counter == 0) return -EAGAIN;
  std::memcpy(data, &counter, 8);
  counter = 0;
  return 8;
}

std::vector<std::string> FakeV4l2Device::ListFolder(const std::string& folder) {
  auto base = [](const std::string& path) { return path.substr(path.find_last_of('/') + 1); };
  auto parent = [](const std::string& path) { return path.substr(0, path.find_last_of('/')); };
  if (!MaybeReplug()) return {};
  if (folder == parent(options_.path)) return {base(options_.path)};
  if (!options_.by_id.empty() && folder == parent(options_.by_id)) return {base(options_.by_id)};
  return {};
}

std::string FakeV4l2Device::ResolveLink(const std::string& path) {
  return !options_.by_id.empty() && path == options_.by_id ? options_.path : std::string();
}

}  // namespace stria
