#include "capture/v4l2_output_projector.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "util/error.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr int kFeederPollMs = 200;  // the feeder re-checks its stop descriptor at least this often

std::string CString(const uint8_t* text, size_t size) {
  const char* begin = reinterpret_cast<const char*>(text);
  return std::string(begin, strnlen(begin, size));
}

bool IsRgb(uint32_t fourcc) {
  return fourcc == V4L2_PIX_FMT_RGB24 || fourcc == V4L2_PIX_FMT_BGR24 || fourcc == V4L2_PIX_FMT_XBGR32;
}

bool IsWritable(uint32_t fourcc) {
  return fourcc == V4L2_PIX_FMT_GREY || fourcc == V4L2_PIX_FMT_YUYV || IsRgb(fourcc);
}

int BytesPerPixel(uint32_t fourcc) {
  switch (fourcc) {
    case V4L2_PIX_FMT_YUYV: return 2;
    case V4L2_PIX_FMT_RGB24: case V4L2_PIX_FMT_BGR24: return 3;
    case V4L2_PIX_FMT_XBGR32: return 4;
    default: return 1;
  }
}

}  // namespace

std::string V4l2OutputProjectorOptions::Check() const {
  STRIA_CHECK_OPTION(!device.empty(), "device is empty; give the output node (/dev/videoN)");
  STRIA_CHECK_OPTION_GT(width, 0);
  STRIA_CHECK_OPTION_GT(height, 0);
  STRIA_CHECK_OPTION(!pixel_formats.empty(), "pixel_formats is empty; give GREY, YUYV, RGB3, BGR3 or XR24");
  for (const std::string& f : pixel_formats) {
    STRIA_CHECK_OPTION(IsWritable(StringToFourcc(f)),
                       "pixel format '" + f + "' cannot be written; use GREY, YUYV, RGB3, BGR3 or XR24");
  }
  STRIA_CHECK_OPTION_GE(num_buffers, 2);
  STRIA_CHECK_OPTION(num_buffers <= 8, "num_buffers must be at most 8");
  STRIA_CHECK_OPTION_GT(show_timeout_ms, 0);
  return {};
}

V4l2OutputProjector::V4l2OutputProjector(V4l2OutputProjectorOptions options, V4l2Io* io, Clock* clock)
    : options_(std::move(options)) {
  ThrowIfInvalid(options_, "V4l2OutputProjectorOptions");
  if (io == nullptr) owned_io_ = std::make_unique<SystemV4l2Io>();
  if (clock == nullptr) owned_clock_ = std::make_unique<MonotonicClock>();
  io_ = io != nullptr ? io : owned_io_.get();
  clock_ = clock != nullptr ? clock : owned_clock_.get();
  fd_ = OpenV4l2Node(*io_, options_.device, "video output",
                     "Check the path with `stria devices` (output nodes are listed as not capture nodes)");
  stop_fd_ = io_->EventFd();
  STRIA_CHECK_GE(stop_fd_, 0) << ErrnoName(stop_fd_);
  try {
    Configure();
    MapBuffers();
  } catch (...) {
    Release();
    throw;
  }
}

V4l2OutputProjector::~V4l2OutputProjector() { Release(); }

int V4l2OutputProjector::Xioctl(unsigned long request, void* arg) {
  while (true) {
    const int result = io_->Ioctl(fd_, request, arg);
    if (result != -EINTR) return result;
  }
}

void V4l2OutputProjector::ThrowSystemError(const std::string& what, int error) const {
  if (error == -ENODEV || error == ENODEV) {
    ThrowInputError(options_.device, "output disconnected (ENODEV) during " + what,
                    "Reconnect it and record again; frames already captured are kept");
  }
  ThrowInputError(options_.device, what + " failed: " + ErrnoName(error));
}

void V4l2OutputProjector::Configure() {
  v4l2_capability cap{};
  if (const int r = Xioctl(VIDIOC_QUERYCAP, &cap); r < 0) {
    ThrowInputError(options_.device, "not a V4L2 device (VIDIOC_QUERYCAP: " + ErrnoName(r) + ")",
                    "Give a /dev/videoN output node; `stria devices` lists the nodes");
  }
  card_ = CString(cap.card, sizeof(cap.card));
  const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_OUTPUT)) {
    ThrowInputError(options_.device, "is not a video output node",
                    "Give the output node of the device (`stria devices` marks capture nodes; the output is "
                    "another /dev/videoN)");
  }
  if (!(caps & V4L2_CAP_STREAMING)) {
    ThrowInputError(options_.device, "does not support streaming I/O", "Use an output whose driver streams");
  }
  std::vector<uint32_t> offered;
  for (uint32_t i = 0;; ++i) {
    v4l2_fmtdesc desc{};
    desc.index = i;
    desc.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    if (Xioctl(VIDIOC_ENUM_FMT, &desc) < 0) break;
    offered.push_back(desc.pixelformat);
  }
  uint32_t chosen = 0;
  bool any_rgb_asked = false;
  for (const std::string& name : options_.pixel_formats) {
    const uint32_t f = StringToFourcc(name);
    if (options_.colour && !IsRgb(f)) continue;  // colour patterns need an RGB format
    any_rgb_asked = true;
    if (std::find(offered.begin(), offered.end(), f) != offered.end()) {
      chosen = f;
      break;
    }
  }
  if (chosen == 0) {
    std::string list;
    for (uint32_t f : offered) list += (list.empty() ? "" : " ") + FourccToString(f);
    if (options_.colour) {
      ThrowInputError(options_.device,
                      "colour patterns (colour stripes) need an RGB output format, but " +
                          std::string(any_rgb_asked ? "it offers none of those asked for"
                                                    : "projector.pixel_formats names none (RGB3, BGR3, XR24)") +
                          " (it has: " + (list.empty() ? std::string("none") : list) + ")",
                      any_rgb_asked ? "Use an output that takes RGB3, BGR3 or XR24, or project Gray code"
                                    : "Add RGB3, BGR3 or XR24 to projector.pixel_formats in the station file");
    }
    ThrowInputError(options_.device, "offers none of the pixel formats asked for (it has: " +
                                         (list.empty() ? std::string("none") : list) + ")",
                    "Stria writes GREY, YUYV, RGB3, BGR3 or XR24; use an output that takes one of them");
  }
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  fmt.fmt.pix.width = static_cast<uint32_t>(options_.width);
  fmt.fmt.pix.height = static_cast<uint32_t>(options_.height);
  fmt.fmt.pix.pixelformat = chosen;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (const int r = Xioctl(VIDIOC_S_FMT, &fmt); r < 0) ThrowSystemError("VIDIOC_S_FMT", r);
  fourcc_ = fmt.fmt.pix.pixelformat;  // what the driver chose
  if (!IsWritable(fourcc_) || (options_.colour && !IsRgb(fourcc_))) {
    ThrowInputError(options_.device, "the driver chose pixel format " + FourccToString(fourcc_) +
                                         ", which Stria cannot write", "Ask for another format");
  }
  fourcc_name_ = FourccToString(fourcc_);
  width_ = static_cast<int>(fmt.fmt.pix.width);
  height_ = static_cast<int>(fmt.fmt.pix.height);
  const int bytes_per_pixel = BytesPerPixel(fourcc_);
  bytesperline_ = std::max(static_cast<int>(fmt.fmt.pix.bytesperline), width_ * bytes_per_pixel);
  sizeimage_ = std::max<size_t>(fmt.fmt.pix.sizeimage, static_cast<size_t>(bytesperline_) * height_);
  if (width_ <= 0 || height_ <= 0) ThrowInputError(options_.device, "the driver gave an empty output format");
  if (width_ != options_.width || height_ != options_.height || fourcc_ != chosen) {
    STRIA_LOG(Warning) << options_.device << ": asked for " << options_.width << "x" << options_.height << " "
                       << FourccToString(chosen) << ", the output gives " << width_ << "x" << height_ << " "
                       << fourcc_name_;
  }
}

void V4l2OutputProjector::MapBuffers() {
  v4l2_requestbuffers request{};
  request.count = static_cast<uint32_t>(options_.num_buffers);
  request.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  request.memory = V4L2_MEMORY_MMAP;
  if (const int r = Xioctl(VIDIOC_REQBUFS, &request); r < 0) ThrowSystemError("VIDIOC_REQBUFS", r);
  if (request.count < 2) {
    ThrowInputError(options_.device, "the driver gave " + std::to_string(request.count) + " output buffers (2 needed)");
  }
  for (uint32_t i = 0; i < request.count; ++i) {
    v4l2_buffer buffer{};
    buffer.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    buffer.memory = V4L2_MEMORY_MMAP;
    buffer.index = i;
    if (const int r = Xioctl(VIDIOC_QUERYBUF, &buffer); r < 0) ThrowSystemError("VIDIOC_QUERYBUF", r);
    if (buffer.length < sizeimage_) {
      ThrowInputError(options_.device, "output buffer " + std::to_string(i) + " has " +
                                           std::to_string(buffer.length) + " bytes, the format needs " +
                                           std::to_string(sizeimage_));
    }
    int error = 0;
    void* address = io_->Mmap(buffer.length, fd_, buffer.m.offset, &error);
    if (address == nullptr) ThrowSystemError("mmap", error);
    buffers_.push_back({address, buffer.length});
  }
}

void V4l2OutputProjector::Release() {
  if (feeder_.joinable()) {
    const uint64_t one = 1;
    io_->Write(stop_fd_, &one, sizeof(one));
    feeder_.join();
  }
  if (streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    Xioctl(VIDIOC_STREAMOFF, &type);  // errors (ENODEV) change nothing here
    streaming_ = false;
  }
  if (stop_fd_ >= 0) {  // drain the stop counter so that a restarted feeder runs
    uint64_t count = 0;
    io_->Read(stop_fd_, &count, sizeof(count));
  }
  if (fd_ < 0) return;
  for (const MappedBuffer& b : buffers_) io_->Munmap(b.address, b.length);
  buffers_.clear();
  v4l2_requestbuffers request{};
  request.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  request.memory = V4L2_MEMORY_MMAP;
  Xioctl(VIDIOC_REQBUFS, &request);
  io_->Close(stop_fd_);
  io_->Close(fd_);
  stop_fd_ = -1;
  fd_ = -1;
}

ProjectorInfo V4l2OutputProjector::Info() const {
  return {"v4l2-output:" + card_ + " (" + options_.device + ")", width_, height_};
}

int V4l2OutputProjector::NumLoaded() const { return static_cast<int>(images_.size()); }

int64_t V4l2OutputProjector::requeued_buffers() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return requeued_;
}

void V4l2OutputProjector::Load(const std::vector<cv::Mat>& patterns) {
  for (const cv::Mat& p : patterns) {
    STRIA_CHECK(p.cols == width_ && p.rows == height_ && (p.type() == CV_8UC1 || p.type() == CV_8UC3))
        << "pattern " << p.cols << "x" << p.rows << " type " << p.type() << " for an output of " << width_ << "x"
        << height_;
  }
  // The feeder reads the images: stop it (and the stream) while they change. The next Show() restarts both.
  if (feeder_.joinable()) {
    const uint64_t one = 1;
    io_->Write(stop_fd_, &one, sizeof(one));
    feeder_.join();
    uint64_t count = 0;
    io_->Read(stop_fd_, &count, sizeof(count));
  }
  if (streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    if (const int r = Xioctl(VIDIOC_STREAMOFF, &type); r < 0) ThrowSystemError("VIDIOC_STREAMOFF", r);
    streaming_ = false;
  }
  images_.clear();
  for (const cv::Mat& pattern : patterns) {
    if (IsRgb(fourcc_)) {
      cv::Mat bgr = pattern;
      if (pattern.type() == CV_8UC1) cv::cvtColor(pattern, bgr, cv::COLOR_GRAY2BGR);
      std::vector<uint8_t> bytes(sizeimage_, 0);
      const int step = BytesPerPixel(fourcc_);
      const bool rgb_order = fourcc_ == V4L2_PIX_FMT_RGB24;  // RGB3: R G B; BGR3 and XR24: B G R (X)
      for (int y = 0; y < height_; ++y) {
        const uint8_t* row = bgr.ptr<uint8_t>(y);
        uint8_t* out = bytes.data() + static_cast<size_t>(y) * bytesperline_;
        for (int x = 0; x < width_; ++x, row += 3, out += step) {
          out[0] = rgb_order ? row[2] : row[0];
          out[1] = row[1];
          out[2] = rgb_order ? row[0] : row[2];
        }
      }
      images_.push_back(std::move(bytes));
      continue;
    }
    cv::Mat grey = pattern;
    if (pattern.type() == CV_8UC3) cv::cvtColor(pattern, grey, cv::COLOR_BGR2GRAY);
    std::vector<uint8_t> bytes(sizeimage_, fourcc_ == V4L2_PIX_FMT_YUYV ? 128 : 0);
    for (int y = 0; y < height_; ++y) {
      const uint8_t* row = grey.ptr<uint8_t>(y);
      uint8_t* out = bytes.data() + static_cast<size_t>(y) * bytesperline_;
      if (fourcc_ == V4L2_PIX_FMT_GREY) {
        std::memcpy(out, row, static_cast<size_t>(width_));
      } else {
        for (int x = 0; x < width_; ++x) out[2 * x] = row[x];  // YUYV: luma at even bytes, chroma stays 128
      }
    }
    images_.push_back(std::move(bytes));
  }
  std::lock_guard<std::mutex> lock(mutex_);
  current_ = -1;
  feeder_error_.clear();
}

int V4l2OutputProjector::Queue(uint32_t index, int pattern) {
  STRIA_CHECK(index < buffers_.size()) << index;
  std::memcpy(buffers_[index].address, images_[static_cast<size_t>(pattern)].data(), sizeimage_);
  v4l2_buffer buffer{};
  buffer.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  buffer.memory = V4L2_MEMORY_MMAP;
  buffer.index = index;
  buffer.bytesused = static_cast<uint32_t>(sizeimage_);
  buffer.field = V4L2_FIELD_NONE;
  return Xioctl(VIDIOC_QBUF, &buffer);
}

ShowResult V4l2OutputProjector::Show(int index) {
  STRIA_CHECK(index >= 0 && index < NumLoaded()) << index << " of " << NumLoaded() << " loaded patterns";
  if (!streaming_) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!feeder_error_.empty()) throw InputError(feeder_error_);
    }
    for (uint32_t i = 0; i < buffers_.size(); ++i) {
      if (const int r = Queue(i, index); r < 0) ThrowSystemError("VIDIOC_QBUF", r);
    }
    int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    if (const int r = Xioctl(VIDIOC_STREAMON, &type); r < 0) ThrowSystemError("VIDIOC_STREAMON", r);
    streaming_ = true;
    const int64_t now = clock_->NowNs();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      current_ = index;
      ++generation_;
      queued_generation_ = generation_;
      queued_at_ns_ = now;
    }
    feeder_ = std::thread([this] { Feed(); });
    return {index, now, ShowTimeSource::kAfterSubmit};
  }
  std::unique_lock<std::mutex> lock(mutex_);
  if (!feeder_error_.empty()) throw InputError(feeder_error_);
  current_ = index;
  const int64_t generation = ++generation_;
  const bool taken = queued_.wait_for(lock, std::chrono::milliseconds(options_.show_timeout_ms), [&] {
    return queued_generation_ >= generation || !feeder_error_.empty();
  });
  if (!feeder_error_.empty()) throw InputError(feeder_error_);
  if (!taken) {
    ThrowInputError(options_.device, "the output took no buffer within " + std::to_string(options_.show_timeout_ms) +
                                         " ms (it stalled)",
                    "Check that the output is connected and running; raise show_timeout_ms for a slow output");
  }
  return {index, queued_at_ns_, ShowTimeSource::kAfterSubmit};
}

void V4l2OutputProjector::Feed() {
  const auto fail = [this](const std::string& message) {
    std::lock_guard<std::mutex> lock(mutex_);
    feeder_error_ = message;
    queued_.notify_all();
  };
  const auto fail_errno = [&](const std::string& what, int error) {
    if (error == -ENODEV || error == ENODEV) {
      fail(InputMessage(options_.device, "output disconnected (ENODEV) during " + what,
                        "Reconnect it and record again; frames already captured are kept"));
    } else {
      fail(InputMessage(options_.device, what + " failed: " + ErrnoName(error), "Check the output and record again"));
    }
  };
  while (true) {
    pollfd fds[2] = {{fd_, POLLOUT, 0}, {stop_fd_, POLLIN, 0}};
    const int r = io_->Poll(fds, 2, kFeederPollMs);
    if (r == -EINTR || r == 0) continue;
    if (r < 0) return fail_errno("poll", r);
    if (fds[1].revents & POLLIN) return;
    if ((fds[0].revents & POLLHUP) || ((fds[0].revents & POLLERR) && !(fds[0].revents & POLLOUT))) {
      // vivid's disconnect and an unplugged device: POLLERR | POLLHUP; the DQBUF below names the error.
      v4l2_buffer probe{};
      probe.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
      probe.memory = V4L2_MEMORY_MMAP;
      const int e = Xioctl(VIDIOC_DQBUF, &probe);
      return fail_errno("poll", e < 0 ? e : -ENODEV);
    }
    if (!(fds[0].revents & POLLOUT)) continue;
    v4l2_buffer buffer{};
    buffer.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    buffer.memory = V4L2_MEMORY_MMAP;
    const int d = Xioctl(VIDIOC_DQBUF, &buffer);
    if (d == -EAGAIN) continue;
    if (d < 0) return fail_errno("VIDIOC_DQBUF", d);
    int pattern = 0;
    int64_t generation = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      pattern = current_;
      generation = generation_;
    }
    if (const int q = Queue(buffer.index, pattern); q < 0) return fail_errno("VIDIOC_QBUF", q);
    const int64_t now = clock_->NowNs();
    std::lock_guard<std::mutex> lock(mutex_);
    queued_generation_ = generation;
    queued_at_ns_ = now;
    ++requeued_;
    queued_.notify_all();
  }
}

}  // namespace stria
