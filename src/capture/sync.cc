#include "capture/sync.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

int64_t MsToNs(double ms) { return static_cast<int64_t>(std::llround(ms * 1e6)); }

std::string Ms(int64_t ns) {
  std::ostringstream text;
  text.precision(1);
  text << std::fixed << double(ns) / 1e6 << " ms";
  return text.str();
}

double FullScale(const cv::Mat& image) { return image.depth() == CV_16U ? 65535.0 : 255.0; }

double MeanFraction(const cv::Mat& image) {
  const cv::Scalar mean = cv::mean(image);
  double sum = 0;
  for (int c = 0; c < image.channels(); ++c) sum += mean[c];
  return sum / image.channels() / FullScale(image);
}

}  // namespace

std::string SyncOptions::Check() const {
  STRIA_CHECK_OPTION_GE(latency_ms, 0.0);
  STRIA_CHECK_OPTION_GE(max_frames, 1);
  STRIA_CHECK_OPTION_GE(max_retries, 0);
  STRIA_CHECK_OPTION_GE(frame_shift, 0);
  return {};
}

std::string LatencyOptions::Check() const {
  STRIA_CHECK_OPTION_GE(trials, 1);
  STRIA_CHECK_OPTION_GE(max_frames, 2);
  STRIA_CHECK_OPTION_GT(threshold, 0.5);
  STRIA_CHECK_OPTION_LT(threshold, 1.0);
  STRIA_CHECK_OPTION(pattern_black != pattern_white, "pattern_black and pattern_white are the same image");
  return {};
}

SoftwareSync::SoftwareSync(SyncOptions options) : options_(options) { ThrowIfInvalid(options_, "SyncOptions"); }

SyncedFrame SoftwareSync::AcquireOne(Projector& projector, Camera& camera, int pattern) {
  const int64_t latency_ns = MsToNs(options_.latency_ms);
  SyncedFrame result;
  result.pattern = pattern;
  int64_t last_offset_ns = 0;
  for (int show = 1; show <= options_.max_retries + 1; ++show) {
    result.shows = show;
    result.shown = projector.Show(pattern);
    camera.Drain();
    for (int i = 0; i < options_.max_frames; ++i) {
      CapturedFrame frame = camera.Next();
      last_offset_ns = frame.exposure_start_ns - result.shown.shown_at_ns;
      if (frame.exposure_start_ns >= 0 && last_offset_ns >= latency_ns) {
        result.frame = std::move(frame);
        return result;
      }
      ++result.rejected_frames;
    }
    STRIA_LOG(Warning) << camera.Info().id << ": no frame exposed " << options_.latency_ms << " ms after pattern "
                       << pattern << " was shown within " << options_.max_frames << " frames; showing it again";
  }
  ThrowInputError(camera.Info().id,
                  "no frame exposed at least " + Ms(latency_ns) + " after pattern " + std::to_string(pattern) +
                      " was shown, in " + std::to_string(options_.max_retries + 1) + " shows of " +
                      std::to_string(options_.max_frames) + " frames (the last started " + Ms(last_offset_ns) +
                      " after the show)",
                  "Measure the latency again (stria devices --measure-latency) and set sync.latency_ms, or raise "
                  "sync.max_frames");
}

void SoftwareSync::Acquire(Projector& projector, Camera& camera, const std::vector<int>& patterns,
                           const std::function<void(const SyncedFrame&)>& on_frame) {
  for (int pattern : patterns) on_frame(AcquireOne(projector, camera, pattern));
}

HardwareTriggerSync::HardwareTriggerSync(SyncOptions options) : options_(options) {
  ThrowIfInvalid(options_, "SyncOptions");
}

void HardwareTriggerSync::Acquire(Projector& projector, Camera& camera, const std::vector<int>& patterns,
                                  const std::function<void(const SyncedFrame&)>& on_frame) {
  const int total = projector.NumLoaded();
  STRIA_CHECK_GT(total, 0) << "load the sequence first";
  std::set<int> missing(patterns.begin(), patterns.end());
  for (int pattern : missing) STRIA_CHECK(pattern >= 0 && pattern < total) << pattern;
  const int64_t latency_ns = MsToNs(options_.latency_ms);
  std::string why;
  for (int show = 1; show <= options_.max_retries + 1 && !missing.empty(); ++show) {
    camera.Drain();
    const ShowResult start = projector.Show(0);  // starts the projector's sequence
    int64_t base = -1;
    int64_t previous = -1;
    int rejected = 0;
    while (true) {
      CapturedFrame frame = camera.Next();
      if (base < 0) {
        if (frame.exposure_start_ns < 0 || frame.exposure_start_ns - start.shown_at_ns < latency_ns) {
          if (++rejected > options_.max_frames) {
            why = "no frame exposed " + Ms(latency_ns) + " after the sequence start within " +
                  std::to_string(options_.max_frames) + " frames";
            break;
          }
          continue;
        }
        base = frame.sequence;
        previous = base - 1;
      }
      if (frame.sequence != previous + 1) {  // a lost frame or trigger: the order no longer tells the pattern
        why = "frame " + std::to_string(previous + 1) + " missing (camera sequence gap); resynchronising";
        STRIA_LOG(Warning) << camera.Info().id << ": " << why;
        break;
      }
      previous = frame.sequence;
      const int64_t index = frame.sequence - base - options_.frame_shift;
      if (index < 0) continue;
      if (index >= total) break;
      const int pattern = static_cast<int>(index);
      if (missing.count(pattern) != 0) {
        SyncedFrame synced;
        synced.pattern = pattern;
        synced.frame = std::move(frame);
        synced.shown = start;
        synced.shown.pattern = pattern;
        synced.rejected_frames = rejected;
        synced.shows = show;
        on_frame(synced);
        missing.erase(pattern);
      }
      if (pattern == total - 1 || missing.empty()) break;
    }
  }
  if (!missing.empty()) {
    ThrowInputError(camera.Info().id,
                    std::to_string(missing.size()) + " patterns not captured after " +
                        std::to_string(options_.max_retries + 1) + " sequence runs (" + why + ")",
                    "Check the trigger cable (TRIG_OUT to the camera's trigger input), sync.latency_ms and "
                    "sync.frame_shift");
  }
}

std::unique_ptr<SyncPolicy> MakeSyncPolicy(const std::string& kind, const SyncOptions& options,
                                           const std::string& where) {
  if (kind == "software") return std::make_unique<SoftwareSync>(options);
  if (kind == "hardware") return std::make_unique<HardwareTriggerSync>(options);
  ThrowInputError(where, "unknown sync policy '" + kind + "'", "Use 'software' or 'hardware'");
}

LatencyResult MeasureLatency(Projector& projector, Camera& camera, const LatencyOptions& options) {
  ThrowIfInvalid(options, "LatencyOptions");
  const std::string id = camera.Info().id;
  // Levels: the mean of the last of max_frames / 2 frames after each image (long past any latency).
  auto settle = [&](int pattern) {
    projector.Show(pattern);
    camera.Drain();
    double level = 0;
    for (int i = 0; i < options.max_frames / 2; ++i) level = MeanFraction(camera.Next().image);
    return level;
  };
  const double black = settle(options.pattern_black);
  const double white = settle(options.pattern_white);
  if (white - black < 0.04) {
    ThrowInputError(id,
                    "black and white differ by " + std::to_string(white - black) +
                        " of full scale; the latency cannot be measured",
                    "Aim the projector at the camera's view (a white wall), and check exposure and gain");
  }
  LatencyResult result;
  for (int trial = 0; trial < options.trials; ++trial) {
    projector.Show(options.pattern_black);
    camera.Drain();
    int frames = 0;
    while (MeanFraction(camera.Next().image) > black + (1 - options.threshold) * (white - black)) {
      if (++frames > options.max_frames) ThrowInputError(id, "the view did not turn black", "Check the projector");
    }
    const ShowResult shown = projector.Show(options.pattern_white);
    camera.Drain();
    for (frames = 0;; ++frames) {
      if (frames >= options.max_frames) {
        ThrowInputError(id, "no white frame within " + std::to_string(options.max_frames) + " frames of the show",
                        "Check that the projector shows the images (and raise max_frames for a slow output)");
      }
      const CapturedFrame frame = camera.Next();
      if (MeanFraction(frame.image) >= black + options.threshold * (white - black)) {
        result.latencies_ms.push_back(double(frame.exposure_start_ns - shown.shown_at_ns) / 1e6);
        break;
      }
    }
  }
  std::vector<double> sorted = result.latencies_ms;
  std::sort(sorted.begin(), sorted.end());
  result.median_ms = sorted[sorted.size() / 2];
  result.max_ms = sorted.back();
  result.recommended_ms = std::ceil(result.max_ms);
  return result;
}

}  // namespace stria
