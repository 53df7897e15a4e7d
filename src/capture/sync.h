// Camera-projector synchronisation: which camera frame saw which pattern.
//
// SoftwareSync (a display projector, a free-running camera): after Show(k), drain the frames already queued, then
// accept the first frame whose exposure started at least `latency_ms` after the pattern was shown. A frame that
// does not qualify is discarded; after `max_frames` discarded frames the pattern is shown again, at most
// `max_retries` times, then InputError names the camera and says what to do.
//
// HardwareTriggerSync (LightCrafter TRIG_OUT wired to the camera's trigger input): Show(0) starts the projector's
// own sequence, each pattern triggers one exposure, so frames map to patterns by order: pattern = frames since the
// sequence start - `frame_shift`. The sequence start is the first frame exposed at least `latency_ms` after the
// start was shown; a gap in the camera's sequence numbers (a lost trigger or frame) makes the mapping unsafe, so
// the sequence is restarted (a resync) and only the patterns still missing are kept, at most `max_retries` times.
//
// Both take the latency from the station file, measured with MeasureLatency (`stria devices --measure-latency`).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "capture/camera.h"
#include "capture/clock.h"
#include "capture/projector.h"

namespace stria {

struct SyncOptions {
  double latency_ms = 100;  // from Show() returning to the pattern being fully on the output, as seen by the camera
  int max_frames = 12;      // SoftwareSync: frames examined per Show before showing the pattern again
  int max_retries = 2;      // re-shows (software) or sequence restarts (hardware) before giving up
  int frame_shift = 0;      // HardwareTriggerSync: frames between the sequence start and pattern 0

  std::string Check() const;
};

// One accepted frame and the show it belongs to.
struct SyncedFrame {
  int pattern = 0;
  CapturedFrame frame;
  ShowResult shown;
  int rejected_frames = 0;  // frames discarded for this pattern (too early, or before a resync)
  int shows = 1;            // times the pattern (software) or the sequence (hardware) was shown
};

class SyncPolicy {
 public:
  virtual ~SyncPolicy() = default;
  // Captures patterns `patterns` (indices into the projector's loaded set), calling `on_frame` for each as soon as
  // it is accepted (so a recorder writes it at once). Frames arrive in `patterns` order for SoftwareSync and in
  // sequence order for HardwareTriggerSync. Throws InputError when a pattern cannot be captured, and whatever
  // the camera or projector throws (DeviceGoneError when the camera is unplugged).
  virtual void Acquire(Projector& projector, Camera& camera, const std::vector<int>& patterns,
                       const std::function<void(const SyncedFrame&)>& on_frame) = 0;
  virtual std::string Name() const = 0;
};

class SoftwareSync final : public SyncPolicy {
 public:
  explicit SoftwareSync(SyncOptions options);
  void Acquire(Projector& projector, Camera& camera, const std::vector<int>& patterns,
               const std::function<void(const SyncedFrame&)>& on_frame) override;
  std::string Name() const override { return "software"; }
  // One pattern: the frame that saw it.
  SyncedFrame AcquireOne(Projector& projector, Camera& camera, int pattern);

 private:
  SyncOptions options_;
};

class HardwareTriggerSync final : public SyncPolicy {
 public:
  explicit HardwareTriggerSync(SyncOptions options);
  // `patterns` must be a sorted set of indices of the loaded sequence; the whole sequence runs each time.
  void Acquire(Projector& projector, Camera& camera, const std::vector<int>& patterns,
               const std::function<void(const SyncedFrame&)>& on_frame) override;
  std::string Name() const override { return "hardware"; }

 private:
  SyncOptions options_;
};

// "software" or "hardware" (InputError naming `where` otherwise).
std::unique_ptr<SyncPolicy> MakeSyncPolicy(const std::string& kind, const SyncOptions& options,
                                           const std::string& where);

struct LatencyOptions {
  int trials = 10;            // black -> white changes timed
  int max_frames = 30;        // frames examined per change before giving up
  double threshold = 0.9;     // a frame is "white" at this fraction of the way from the black to the white mean
  int pattern_black = 0;      // indices of a black and a white image in the projector's loaded set
  int pattern_white = 1;

  std::string Check() const;
};

struct LatencyResult {
  std::vector<double> latencies_ms;  // per trial: exposure start of the first white frame - shown at
  double median_ms = 0;
  double max_ms = 0;
  double recommended_ms = 0;  // for SyncOptions::latency_ms: the largest measured value rounded up to 1 ms
};

// Measures the projector-to-camera latency by showing black and white alternately (`options.trials` times) and
// timing, from each white Show, the exposure start of the first frame that is white. That frame started exposing
// after the change reached the camera, so each value is an upper bound of the true latency (by at most a frame
// period). Throws InputError naming the camera when black and white do not differ (is the projector aimed at the
// camera's view?) or a white frame does not come within max_frames.
LatencyResult MeasureLatency(Projector& projector, Camera& camera, const LatencyOptions& options);

}  // namespace stria
