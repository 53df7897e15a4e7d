// A V4L2 video output node as a Projector: each pattern is written into mmap buffers queued on the output, the
// way a display shows it. In CI this is the kernel's vivid driver, whose output loops back into its capture node
// (a virtual projector feeding a virtual camera, docs/devices.md); at a station it can drive any V4L2 output
// (an HDMI transmitter, a video-output bridge). Every system call goes through V4l2Io, as for V4l2Camera.
//
// An output shows a buffer for one frame period and then hands it back; with nothing queued it has nothing to
// show (vivid's loop then falls back to its own test pattern). So after the first Show() a feeder thread keeps the
// queue full: it waits (poll POLLOUT) for a buffer the output is done with, fills it with the pattern of the
// latest Show() and queues it again. Show(k) returns when the first buffer holding pattern k has been queued;
// `shown_at_ns` is the clock read just after that QBUF (ShowTimeSource::kAfterSubmit). The buffers queued before
// it (at most num_buffers - 1) are shown first: this queue depth is part of the latency the sync policy's
// `latency_ms` must cover (MeasureLatency measures it with the rest).
//
// Errors: a path that does not open, a node without VIDEO_OUTPUT + STREAMING, no pixel format of the list (with
// `colour`: no RGB format), or a
// failing ioctl give InputError naming the device and what to do. ENODEV or POLLERR/POLLHUP in the feeder end it;
// the next Show() throws InputError "<device>: output disconnected (ENODEV) ...". A Show() whose pattern the
// output does not take within show_timeout_ms throws InputError (the output stalled).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "capture/clock.h"
#include "capture/projector.h"
#include "capture/v4l2_io.h"

namespace stria {

struct V4l2OutputProjectorOptions {
  std::string device;  // the output node, /dev/videoN
  int width = 1280;    // pixels requested; the driver's choice is used (Info().width)
  int height = 720;    // pixels requested
  // Pixel formats in order of preference; the first the output offers is used. GREY (8-bit), YUYV (the
  // pattern as luma, chroma 128), RGB3 (RGB24: bytes R G B), BGR3 (BGR24: B G R), XR24 (XBGR32: B G R and an
  // unused byte). On GREY and YUYV colour patterns are written as their grey (BT.601 luma); on the RGB formats
  // grey patterns as equal channels.
  std::vector<std::string> pixel_formats = {"GREY", "YUYV", "RGB3", "BGR3", "XR24"};
  // Colour patterns (colour stripes): only the RGB formats of pixel_formats are tried, and an output that
  // offers none of them (or a list without one) is refused naming what it offers.
  bool colour = false;
  int num_buffers = 3;           // mmap buffers, in [2, 8]; fewer = less queue latency
  int show_timeout_ms = 2000;    // longest wait for the output to take a pattern, in milliseconds

  std::string Check() const;
};

class V4l2OutputProjector final : public Projector {
 public:
  // Opens and configures the output (format, buffers mapped); streaming starts at the first Show(). `io` and
  // `clock` must outlive the projector (nullptr = the real system calls and CLOCK_MONOTONIC); `io` must allow
  // calls from two threads. Throws InputError naming the device (see above).
  explicit V4l2OutputProjector(V4l2OutputProjectorOptions options, V4l2Io* io = nullptr, Clock* clock = nullptr);
  ~V4l2OutputProjector() override;
  V4l2OutputProjector(const V4l2OutputProjector&) = delete;
  V4l2OutputProjector& operator=(const V4l2OutputProjector&) = delete;

  // id "v4l2-output:<card> (<device>)", the size the driver agreed to.
  ProjectorInfo Info() const override;
  void Load(const std::vector<cv::Mat>& patterns) override;
  ShowResult Show(int index) override;
  int NumLoaded() const override;

  const std::string& fourcc() const { return fourcc_name_; }
  int bytesperline() const { return bytesperline_; }
  // Buffers queued by the feeder after the first Show() (for tests and logs).
  int64_t requeued_buffers() const;

 private:
  struct MappedBuffer {
    void* address = nullptr;
    size_t length = 0;
  };
  int Xioctl(unsigned long request, void* arg);  // retries EINTR
  void Configure();
  void MapBuffers();
  void Release();  // stops the feeder and streaming, unmaps, frees the buffers, closes
  // Fills buffer `index` with pattern `pattern` and queues it: 0 or -errno.
  int Queue(uint32_t index, int pattern);
  void Feed();
  [[noreturn]] void ThrowSystemError(const std::string& what, int error) const;

  V4l2OutputProjectorOptions options_;
  std::unique_ptr<V4l2Io> owned_io_;
  std::unique_ptr<Clock> owned_clock_;
  V4l2Io* io_;
  Clock* clock_;
  int fd_ = -1;
  int stop_fd_ = -1;
  std::string card_;
  uint32_t fourcc_ = 0;
  std::string fourcc_name_;
  int width_ = 0;
  int height_ = 0;
  int bytesperline_ = 0;
  size_t sizeimage_ = 0;
  std::vector<MappedBuffer> buffers_;
  std::vector<std::vector<uint8_t>> images_;  // the loaded patterns, laid out in the output's format
  bool streaming_ = false;
  std::thread feeder_;

  mutable std::mutex mutex_;          // guards what follows (shared with the feeder)
  std::condition_variable queued_;    // a buffer was queued, or the feeder ended
  int current_ = -1;                  // the pattern of the latest Show()
  int64_t generation_ = 0;            // Show() count; the feeder reports the generation it queued
  int64_t queued_generation_ = -1;
  int64_t queued_at_ns_ = -1;
  int64_t requeued_ = 0;
  std::string feeder_error_;          // why the feeder ended (an InputError message), "" while it runs
};

}  // namespace stria
