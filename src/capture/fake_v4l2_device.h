// A fake V4L2 capture device behind V4l2Io, for deterministic tests of V4l2Camera, the sync policies and the
// record command. It models what the kernel's drivers do, as measured on vivid and read from uvcvideo
// (../shared/notes/hardware-io.md §1-2):
//  - formats: S_FMT/TRY_FMT adjust the request to the nearest listed size of the format (an unknown fourcc gets
//    the first format), bytesperline may be padded; S_PARM picks the nearest listed frame interval;
//  - controls: QUERYCTRL/G_CTRL/S_CTRL and the extended G/S/TRY_EXT_CTRLS (one control class per call, or
//    which = 0; error_idx as the kernel sets it: = count when S_EXT_CTRLS fails validation and nothing changed,
//    = the control for G/TRY and for a failing write, the controls before it written); values are clamped to the
//    range and rounded to the step (as the control framework does); a manual control is inactive (EACCES, as
//    recent uvcvideo) while its auto control is on; missing controls give EINVAL; a driver without extended
//    controls (ENOTTY) and a control whose hardware write fails can be scripted;
//  - MMAP streaming: REQBUFS (the count is clamped to [2, 8]), QUERYBUF, mmap, QBUF, DQBUF (EAGAIN when empty,
//    as with O_NONBLOCK), STREAMON/STREAMOFF; frames whose buffer queue is empty are dropped (a sequence gap);
//  - a virtual clock (capture/clock.h): frame n starts exposing at stream start + n * period and is ready one
//    period later; Poll advances the clock to the next ready frame instead of sleeping; timestamps are start of
//    exposure (SOE) or end of frame (EOF);
//  - a fault script: EINTR or EAGAIN from a DQBUF, EINTR from a poll, an ERROR-flagged buffer, EIO (fatal until
//    STREAMOFF), ENODEV (the device is gone for every call after), dropped frames.
// Frame content comes from a FrameSource called with the exposure start, so a fake projector on the same clock
// decides what the camera sees.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "capture/clock.h"
#include "capture/v4l2_io.h"

namespace stria {

struct FakeV4l2Format {
  uint32_t fourcc = 0;                         // e.g. StringToFourcc("GREY")
  std::vector<cv::Size> sizes;                 // discrete frame sizes, in pixels
  std::vector<int> frame_rates = {30};         // frames per second offered (intervals 1/fps)
};

struct FakeV4l2Control {
  uint32_t id = 0;          // V4L2_CID_*
  std::string name;
  uint32_t type = 1;        // V4L2_CTRL_TYPE_INTEGER (1), BOOLEAN (2), MENU (3)
  int32_t minimum = 0;
  int32_t maximum = 1;
  int32_t step = 1;
  int32_t default_value = 0;
  uint32_t auto_id = 0;         // the auto control that makes this one inactive while on (0 = none)
  int32_t auto_manual_value = 0;  // the auto control's value meaning "manual" (V4L2_EXPOSURE_MANUAL = 1)
  std::vector<int32_t> menu_values;  // MENU only: the accepted values (empty = every value in range)
};

enum class FakeFaultKind {
  kDqbufEintr,   // the DQBUF that would deliver frame `sequence` fails once with EINTR
  kDqbufEagain,  // ... once with EAGAIN although Poll said ready
  kPollEintr,    // the first Poll once frame `sequence` is next fails with EINTR
  kErrorFlag,    // frame `sequence` is delivered with V4L2_BUF_FLAG_ERROR
  kEio,          // the DQBUF of frame `sequence` fails with EIO; QBUF/DQBUF fail with EIO until STREAMOFF
  kEnodev,       // from the DQBUF of frame `sequence` on, every call fails with ENODEV (unplugged)
  kDrop,         // `count` frames from `sequence` on are lost (a sequence gap)
};

struct FakeFault {
  FakeFaultKind kind = FakeFaultKind::kDqbufEintr;
  int64_t sequence = 0;  // the frame's sequence number (counting from 0 at each STREAMON)
  int count = 1;         // kDrop only
};

struct FakeV4l2DeviceOptions {
  std::string path = "/dev/video0";
  std::string by_id = "/dev/v4l/by-id/usb-Fake_Camera_0001-video-index0";  // a link to `path`; "" = none
  std::string card = "Fake Camera";
  std::string driver = "fakecam";
  std::string bus_info = "usb-0000:00:14.0-1";
  std::vector<FakeV4l2Format> formats;     // empty = GREY, Y16, YUYV, RGGB, MJPG at 640x480 and 1280x720
  std::vector<FakeV4l2Control> controls;   // empty = a UVC camera's set (DefaultUvcControls)
  int row_padding_bytes = 0;               // added to bytesperline
  bool timestamp_soe = true;               // V4L2_BUF_FLAG_TSTAMP_SRC_SOE (uvcvideo) or EOF (vivid's default)
  bool metadata_node = false;              // the device is a UVC metadata node (no VIDEO_CAPTURE)
  // After an unplug (kEnodev) the device comes back by itself this many milliseconds (virtual clock) after its
  // last descriptor was closed, as a replugged camera's node and by-id link return; -1 = only Replug() does it.
  double replug_after_ms = -1;
  bool ext_controls = true;  // false: G/S/TRY_EXT_CTRLS give ENOTTY (a driver with only G_CTRL/S_CTRL)
  // Controls whose hardware write fails (after validation) with the given -errno, e.g. {V4L2_CID_GAIN, -EIO}.
  std::map<uint32_t, int> control_write_errors;
};

// The controls of a typical UVC webcam: auto exposure (menu, manual = 1), exposure time absolute (3..2047, unit
// 100 us), exposure dynamic framerate, gain (0..255), white balance auto + temperature (2800..6500), focus auto +
// absolute (0..250, step 5), backlight compensation, power line frequency.
std::vector<FakeV4l2Control> DefaultUvcControls();

class FakeV4l2Device final : public V4l2Io {
 public:
  // Content of a frame (grey CV_8UC1 or CV_16UC1, or BGR CV_8UC3 or CV_16UC3, at the current size) exposed from
  // `exposure_start_ns`. Colour content is encoded as a colour sensor would: YUYV (BT.601 studio range, chroma
  // of each pixel pair), Bayer (the filter's channel at each site), MJPG (colour JPEG); GREY and Y16 get its luma.
  using FrameSource = std::function<cv::Mat(int64_t exposure_start_ns, int64_t sequence, cv::Size size)>;

  // `clock` must outlive the device. The default source draws a horizontal ramp offset by the sequence.
  FakeV4l2Device(FakeV4l2DeviceOptions options, VirtualClock* clock);
  ~FakeV4l2Device() override;

  void SetFrameSource(FrameSource source) { source_ = std::move(source); }
  void AddFault(const FakeFault& fault) { faults_.push_back(fault); }
  // Plugs the device back in after kEnodev (only once every descriptor was closed, like the kernel).
  void Replug();

  // What happened, for tests.
  // The control writes, in order, with the value asked for: "S_CTRL <id> <value>" for every S_CTRL of a control
  // the device has (also a refused one), "S_EXT_CTRLS <id> <value>" for each control an S_EXT_CTRLS call that
  // passed validation wrote, up to and including one whose write failed.
  const std::vector<std::string>& control_log() const { return control_log_; }
  int num_streamons() const { return num_streamons_; }
  int num_open_fds() const { return static_cast<int>(fds_.size()); }
  int num_mapped() const { return num_mapped_; }
  int64_t frames_produced() const { return next_sequence_; }
  int32_t ControlValue(uint32_t id) const;
  int64_t frame_period_ns() const;
  // The exposure start of the first frame of the current stream that starts at or after `time_ns`.
  int64_t NextExposureStartNs(int64_t time_ns) const;
  const FakeV4l2DeviceOptions& options() const { return options_; }

  int Open(const std::string& path, int flags) override;
  int Close(int fd) override;
  int Ioctl(int fd, unsigned long request, void* arg) override;
  void* Mmap(size_t length, int fd, int64_t offset, int* error) override;
  int Munmap(void* address, size_t length) override;
  int Poll(pollfd* fds, size_t count, int timeout_ms) override;
  int EventFd() override;
  int64_t Write(int fd, const void* data, size_t size) override;
  int64_t Read(int fd, void* data, size_t size) override;
  std::vector<std::string> ListFolder(const std::string& folder) override;
  std::string ResolveLink(const std::string& path) override;

 private:
  struct Buffer;
  struct State;
  int DeviceIoctl(unsigned long request, void* arg);
  int ControlIndex(uint32_t id) const;                  // -1 when the device lacks it
  int ValidateControl(int index, int32_t* value) const;  // clamps and rounds *value; 0 or -errno
  void Produce();  // makes every frame ready by now
  void FillBuffer(Buffer& buffer, int64_t sequence, int64_t exposure_start_ns);
  const FakeFault* FindFault(FakeFaultKind kind, int64_t sequence) const;
  void ConsumeFault(FakeFaultKind kind, int64_t sequence);

  FakeV4l2DeviceOptions options_;
  VirtualClock* clock_;
  FrameSource source_;
  std::vector<FakeFault> faults_;
  std::unique_ptr<State> state_;
  std::map<int, bool> fds_;  // descriptor -> is an eventfd
  std::map<int, uint64_t> eventfd_counters_;
  int next_fd_ = 100;
  bool gone_ = false;
  int64_t gone_closed_at_ns_ = -1;  // when the last device descriptor closed after the unplug
  bool MaybeReplug();               // options_.replug_after_ms: true when the device is (back) in
  int num_streamons_ = 0;
  int num_mapped_ = 0;
  int64_t next_sequence_ = 0;
  std::vector<std::string> control_log_;
};

}  // namespace stria
