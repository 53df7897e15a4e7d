// A V4L2 capture device as a Camera: opened by path (a stable /dev/v4l/by-id link is preferred), configured to
// what the driver accepts, streaming through 3-4 mmap buffers, with manual exposure, gain, white balance and focus
// set in the order drivers need. Every system call goes through V4l2Io, so the same code runs against the kernel,
// the fake device of the tests and vivid in a QEMU guest.
//
// Controls: the auto switches first, then the values they guard, each stage as one VIDIOC_S_EXT_CTRLS per control
// class (camera class: auto exposure, exposure time, focus; user class: gain, white balance, backlight, power
// line), read back with VIDIOC_G_EXT_CTRLS. A failed call is taken apart by its error_idx: = count (a value
// refused while checking, nothing written) writes each control on its own to find which; < count (that control's
// write failed, the ones before it were written) reports it and writes the rest again. A driver without extended
// controls (ENOTTY) gets VIDIOC_S_CTRL / G_CTRL. Each control ends kSet, kAdjusted, kMissing or kFailed.
//
// Error policy (the kernel's codes, as measured on vivid; ../shared/notes/hardware-io.md §1.2):
//   EINTR  from an ioctl: retried; from poll: the cancel flag is checked, then the wait goes on.
//   EAGAIN from DQBUF: back to poll.
//   a buffer with V4L2_BUF_FLAG_ERROR: re-queued and skipped (counted in stats().corrupt_frames).
//   EIO    from DQBUF or QBUF: the stream is restarted (STREAMOFF, munmap, REQBUFS 0, then set up again), at most
//          options.max_stream_restarts times per camera; then InputError.
//   ENODEV from any call, or poll's POLLHUP: DeviceGoneError "<device>: camera disconnected (ENODEV) ...".
//   no frame within options.frame_timeout_ms: InputError naming the device.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "capture/camera.h"
#include "capture/clock.h"
#include "capture/v4l2_io.h"

namespace stria {

struct V4l2CameraOptions {
  std::string device;  // /dev/v4l/by-id/usb-...-video-index0 (stable across reboots) or /dev/videoN
  int width = 1280;    // pixels requested; the driver's choice is used (format().width)
  int height = 720;    // pixels requested
  // Pixel formats in order of preference; the first the device offers is used. GREY, Y10, Y12, Y16, YUYV,
  // Bayer (RGGB BA81 (BGGR) GRBG GBRG, and their 16-bit forms RG16 BYR2 GR16 GB16), MJPG (lossy; last resort).
  std::vector<std::string> pixel_formats = {"GREY", "Y16", "Y12", "Y10", "YUYV", "RGGB", "BA81", "GRBG",
                                            "GBRG", "MJPG"};
  double fps = 30;            // frames per second requested; the driver's choice is used (format().fps)
  // Colour frames (BGR: CV_8UC3, CV_16UC3 from 16-bit Bayer) for colour patterns. Only the colour formats of
  // pixel_formats are then tried (YUYV, Bayer, MJPG); a device or a list with none of them is refused naming the
  // device. The recorder sets it for colour-stripe sequences.
  bool colour = false;
  int num_buffers = 4;        // mmap buffers, in [2, 8]; 3-4 keep stale frames few
  double exposure_us = -1;    // manual exposure time in microseconds (V4L2 unit is 100 us); < 0 = leave it
  int gain = -1;              // manual gain in the device's units; < 0 = leave it
  int white_balance_k = -1;   // manual white balance temperature in kelvin; < 0 = leave it
  int focus = -1;             // manual focus in the device's units; < 0 = leave it
  bool backlight_compensation_off = true;  // set BACKLIGHT_COMPENSATION = 0 when the device has it
  int power_line_frequency = -1;  // 0 disabled, 1 = 50 Hz, 2 = 60 Hz; < 0 = leave it
  int frame_timeout_ms = 2000;    // longest wait for one frame, in milliseconds
  int max_stream_restarts = 3;    // EIO recoveries allowed per camera
  int settle_frames = 2;          // frames discarded after the controls are set

  std::string Check() const;
};

// The format the driver agreed to.
struct V4l2Format {
  std::string fourcc;    // "GREY", "YUYV", ...
  int width = 0;         // pixels
  int height = 0;        // pixels
  int bytesperline = 0;  // bytes per row as the driver lays it out (may exceed width * bytes per pixel)
  int sizeimage = 0;     // bytes per buffer
  double fps = 0;        // frames per second (1 / timeperframe), 0 = the driver does not say
};

// The outcome of one control write.
struct V4l2ControlResult {
  std::string name;        // "exposure_time_absolute", ...
  uint32_t id = 0;         // V4L2_CID_*
  int32_t requested = 0;
  int32_t actual = 0;      // read back after the write
  enum class Status { kSet, kAdjusted, kMissing, kFailed } status = Status::kSet;
  std::string error;       // kFailed: the errno name ("EACCES (Permission denied)")
};

struct V4l2CameraStats {
  int64_t frames = 0;           // frames delivered by Next()
  int64_t corrupt_frames = 0;   // buffers with V4L2_BUF_FLAG_ERROR, skipped
  int64_t dropped_frames = 0;   // sequence numbers missing between delivered frames
  int64_t drained_frames = 0;   // frames discarded by Drain() and settling
  int stream_restarts = 0;      // EIO recoveries
  int64_t eintr_retries = 0;    // system calls retried after EINTR
};

// A capture device description for `stria devices`.
struct V4l2DeviceDescription {
  std::string path;       // /dev/videoN
  std::string by_id;      // /dev/v4l/by-id/... link to it, "" when none
  std::string card;       // the driver's name of the device
  std::string driver;
  std::string bus_info;
  bool is_capture = false;  // VIDEO_CAPTURE + STREAMING (metadata and output nodes are false)
  struct Format {
    std::string fourcc;
    std::vector<std::string> sizes;  // "1280x720@30,15" (discrete sizes with their frame rates) or a range
  };
  std::vector<Format> formats;
  struct Control {
    std::string name;
    uint32_t id = 0;
    int32_t minimum = 0, maximum = 0, step = 0, default_value = 0, value = 0;
    bool inactive = false;
  };
  std::vector<Control> controls;
  std::string error;  // why it could not be opened or queried, "" when it could
};

// Lists /dev/video* through `io` (with their /dev/v4l/by-id links). Never throws for a device that cannot be
// opened: its `error` says why.
std::vector<V4l2DeviceDescription> ListV4l2Devices(V4l2Io& io);

// Waits for a camera that was unplugged to come back: tries to open `path` (use the /dev/v4l/by-id link, which
// names the same camera after a replug while /dev/videoN may change) every `poll_ms` until it opens, for at most
// `timeout_ms` on `clock`. True when it opened (it is closed again at once), false when the time ran out. The
// kernel brings a node back only after every descriptor of the old one is closed: destroy the V4l2Camera first.
bool WaitForV4l2Device(V4l2Io& io, Clock& clock, const std::string& path, int timeout_ms, int poll_ms = 200);

// Converts one buffer to an image: GREY, YUYV (luma) and 8-bit Bayer (demosaiced to grey) give CV_8UC1; Y10,
// Y12, Y16 and 16-bit Bayer give CV_16UC1 scaled to the full 16-bit range; MJPG is decoded to grey CV_8UC1.
// With `colour` (a colour format only, IsColourV4l2Format): YUYV (BT.601, 4:2:2) and 8-bit Bayer (bilinear
// demosaicing) give BGR CV_8UC3, 16-bit Bayer CV_16UC3, MJPG is decoded to BGR CV_8UC3.
// Returns an empty Mat when the buffer is too short or does not decode (a corrupt frame).
cv::Mat ConvertV4l2Buffer(const uint8_t* data, size_t bytesused, const V4l2Format& format, bool colour = false);
// True for the formats that carry colour (YUYV, MJPG, JPEG, Bayer), by fourcc ("YUYV").
bool IsColourV4l2Format(const std::string& fourcc);

class V4l2Camera final : public Camera {
 public:
  // Opens, configures and starts streaming. `io` and `clock` must outlive the camera (nullptr = the real system
  // calls and CLOCK_MONOTONIC). Throws InputError naming the device when it does not exist or cannot be opened
  // (with what to do: the path, permissions and the video group), is not a streaming capture device (a UVC
  // metadata node, an output), offers none of options.pixel_formats (listing what it offers), or fails to stream.
  // Missing controls are reported in controls() and logged, not fatal.
  explicit V4l2Camera(V4l2CameraOptions options, V4l2Io* io = nullptr, Clock* clock = nullptr);
  ~V4l2Camera() override;
  V4l2Camera(const V4l2Camera&) = delete;
  V4l2Camera& operator=(const V4l2Camera&) = delete;

  CameraInfo Info() const override;
  // Dequeues and re-queues every frame already captured, without waiting.
  void Drain() override;
  // Waits for the next good frame (see the error policy above).
  CapturedFrame Next() override;
  // Makes a Next() waiting in another thread throw InputError "<device>: capture cancelled". Thread-safe.
  void Cancel();

  const V4l2Format& format() const { return format_; }
  const std::vector<V4l2ControlResult>& controls() const { return controls_; }
  const V4l2CameraStats& stats() const { return stats_; }
  const std::string& device() const { return options_.device; }

 private:
  struct MappedBuffer {
    void* address = nullptr;
    size_t length = 0;
  };
  int Xioctl(unsigned long request, void* arg);  // retries EINTR
  [[noreturn]] void ThrowSystemError(const std::string& what, int error);
  void Configure();
  void SetControls();
  // Writes controls_[i] (i in `group`, all of `control_class`) to their requested values, in order, and reads
  // them back into .actual; (*errors)[i] = 0 or the -errno of a refused write. ENODEV throws.
  void WriteControls(uint32_t control_class, const std::vector<size_t>& group, std::vector<int>* errors);
  void StartStreaming();
  void StopStreaming();
  void RestartStream(const std::string& why);
  void Requeue(uint32_t index);
  // Dequeues one buffer without waiting: true with the frame in *frame, false when none is ready. Skips
  // corrupt buffers; restarts on EIO.
  bool TryDequeue(CapturedFrame* frame, bool convert);

  V4l2CameraOptions options_;
  std::unique_ptr<V4l2Io> owned_io_;
  std::unique_ptr<Clock> owned_clock_;
  V4l2Io* io_;
  Clock* clock_;
  int fd_ = -1;
  int cancel_fd_ = -1;
  std::atomic<bool> cancelled_{false};
  std::string card_;
  std::string bus_info_;
  uint32_t fourcc_ = 0;
  V4l2Format format_;
  std::vector<V4l2ControlResult> controls_;
  std::vector<MappedBuffer> buffers_;
  bool streaming_ = false;
  int64_t last_sequence_ = -1;
  bool ext_controls_ = true;  // false once the driver answered VIDIOC_S_EXT_CTRLS with ENOTTY
  double exposure_us_ = -1;  // read back, -1 = unknown
  double gain_ = -1;
  V4l2CameraStats stats_;
};

}  // namespace stria
