// The camera interface of the capture layer. Real devices (V4L2) come with the devices issue; ReplayCamera plays
// a recorded session back through the same interface, bit for bit.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "capture/session.h"
#include "util/error.h"

namespace stria {

// What a device's timestamp marks (V4L2_BUF_FLAG_TSTAMP_SRC_SOE / _EOF).
enum class TimestampSource { kUnknown, kStartOfExposure, kEndOfFrame };

struct CapturedFrame {
  cv::Mat image;
  int64_t timestamp_ns = -1;
  int64_t sequence = 0;  // frame counter of the device
  TimestampSource timestamp_source = TimestampSource::kUnknown;
  // When the exposure began (CLOCK_MONOTONIC), -1 = unknown: the timestamp itself for start-of-exposure stamps;
  // for end-of-frame stamps the timestamp minus the exposure time and one frame period of readout (an early
  // estimate, so a sync policy errs toward rejecting a frame).
  int64_t exposure_start_ns = -1;
};

// The device disappeared (a V4L2 camera unplugged: ENODEV). The message names the device; frames already
// written stay on disk.
class DeviceGoneError : public InputError {
 public:
  using InputError::InputError;
};

class Camera {
 public:
  virtual ~Camera() = default;
  virtual CameraInfo Info() const = 0;
  // Discards frames already queued (captured before the current pattern was shown).
  virtual void Drain() = 0;
  // The next frame. Throws InputError naming the device when it cannot deliver one (unplugged, end of replay).
  virtual CapturedFrame Next() = 0;
};

// Plays back the frames of one view of a session in the order they were recorded (the manifest's order), bit
// for bit; `sequence` counts from 0. Next() after the last frame throws InputError
// "<session folder>: replay has no more frames". The session must outlive the camera.
class ReplayCamera final : public Camera {
 public:
  // Throws InputError naming the session folder when the view has no frames.
  ReplayCamera(const Session& session, int view);
  CameraInfo Info() const override;
  void Drain() override {}
  CapturedFrame Next() override;

 private:
  const Session& session_;
  std::vector<FrameRecord> frames_;
  size_t next_ = 0;
};

}  // namespace stria
