#include "capture/sync.h"

#include <linux/videodev2.h>

#include <map>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "capture/fake_v4l2_device.h"
#include "capture/v4l2_camera.h"
#include "util/test_util.h"

namespace stria {
namespace {

using ::testing::HasSubstr;

constexpr int64_t kMs = 1'000'000;

// The grey level of pattern k in the fake scene (-1 = nothing shown yet: black).
int Level(int pattern) { return pattern < 0 ? 5 : 30 + 7 * pattern; }

// A projector on the virtual clock whose light changes `latency_ns` after Show returns (the ground truth the
// policies do not know). In sequence mode (a LightCrafter in trigger mode) Show(0) starts the whole sequence:
// pattern j is lit during camera frame j after the start, as if each pattern triggered one exposure.
class TimelineProjector final : public Projector {
 public:
  TimelineProjector(VirtualClock* clock, const FakeV4l2Device* device, int64_t latency_ns, bool sequence_mode)
      : clock_(clock), device_(device), latency_ns_(latency_ns), sequence_mode_(sequence_mode) {}
  ProjectorInfo Info() const override { return {"timeline", 64, 48}; }
  void Load(const std::vector<cv::Mat>& patterns) override { count_ = static_cast<int>(patterns.size()); }
  int NumLoaded() const override { return count_; }
  ShowResult Show(int index) override {
    STRIA_CHECK(index >= 0 && index < count_);
    const int64_t now = clock_->NowNs();
    if (sequence_mode_) {
      sequence_start_ = device_->NextExposureStartNs(now + latency_ns_);
    } else {
      changes_[now + latency_ns_] = index;
    }
    clock_->Advance(2 * kMs);  // the time a show takes
    return {index, now, ShowTimeSource::kVirtual};
  }
  // What is lit at `time_ns`.
  int LitAt(int64_t time_ns) const {
    if (sequence_mode_) {
      if (sequence_start_ < 0 || time_ns < sequence_start_) return -1;
      const int64_t j = (time_ns - sequence_start_) / device_->frame_period_ns();
      return j < count_ ? static_cast<int>(j) : -1;
    }
    auto it = changes_.upper_bound(time_ns);
    return it == changes_.begin() ? -1 : std::prev(it)->second;
  }

 private:
  VirtualClock* clock_;
  const FakeV4l2Device* device_;
  int64_t latency_ns_;
  bool sequence_mode_;
  int count_ = 0;
  std::map<int64_t, int> changes_;  // time the light changes -> pattern
  int64_t sequence_start_ = -1;
};

// A camera rig: the left half of a frame shows what was lit when its exposure began, the right half what was lit
// when it ended, so a frame that straddles a change is visibly torn.
struct SyncRig {
  SyncRig(int64_t latency_ns, bool sequence_mode, bool soe = true)
      : device(DeviceOptions(soe), &clock), projector(&clock, &device, latency_ns, sequence_mode) {
    device.SetFrameSource([this](int64_t start, int64_t, cv::Size size) {
      const int64_t exposure = device.ControlValue(V4L2_CID_EXPOSURE_ABSOLUTE) * 100'000;
      cv::Mat image(size, CV_8UC1);
      image.colRange(0, size.width / 2) = Level(projector.LitAt(start));
      image.colRange(size.width / 2, size.width) = Level(projector.LitAt(start + exposure - 1));
      return image;
    });
    projector.Load(std::vector<cv::Mat>(20));
    V4l2CameraOptions options;
    options.device = "/dev/video0";
    options.width = 64;
    options.height = 48;
    options.exposure_us = 10000;
    camera = std::make_unique<V4l2Camera>(options, &device, &clock);
  }
  static FakeV4l2DeviceOptions DeviceOptions(bool soe) {
    FakeV4l2DeviceOptions options;
    options.formats = {{StringToFourcc("GREY"), {{64, 48}}, {30}}};
    options.timestamp_soe = soe;
    return options;
  }
  // The pattern a frame shows cleanly, or -2 when it is torn or matches no pattern.
  static int SeenPattern(const cv::Mat& image) {
    const int left = image.at<uint8_t>(0, 0);
    const int right = image.at<uint8_t>(0, image.cols - 1);
    if (left != right) return -2;
    for (int k = -1; k < 20; ++k) {
      if (Level(k) == left) return k;
    }
    return -2;
  }
  VirtualClock clock;
  FakeV4l2Device device;
  TimelineProjector projector;
  std::unique_ptr<V4l2Camera> camera;
};

std::vector<int> AllPatterns() {
  std::vector<int> patterns(20);
  for (int i = 0; i < 20; ++i) patterns[i] = i;
  return patterns;
}

// With the measured latency every frame shows exactly its pattern, for start-of-exposure and end-of-frame stamps.
TEST(SyncTest, SoftwareSyncWithTheTrueLatencySeesEveryPatternCleanly) {
  for (const bool soe : {true, false}) {
    SCOPED_TRACE(soe ? "SOE" : "EOF");
    SyncRig rig(70 * kMs, false, soe);
    SyncOptions options;
    options.latency_ms = 70;
    SoftwareSync sync(options);
    int count = 0;
    sync.Acquire(rig.projector, *rig.camera, AllPatterns(), [&](const SyncedFrame& synced) {
      EXPECT_EQ(SyncRig::SeenPattern(synced.frame.image), synced.pattern);
      EXPECT_GE(synced.frame.exposure_start_ns - synced.shown.shown_at_ns, 70 * kMs);
      EXPECT_EQ(synced.shows, 1);
      EXPECT_EQ(synced.pattern, count++);
    });
    EXPECT_EQ(count, 20);
  }
}

// The gate is what makes it right: without it (latency 0) frames show the previous pattern or are torn.
TEST(SyncTest, SoftwareSyncWithoutTheLatencyGetsWrongFrames) {
  SyncRig rig(70 * kMs, false);
  SyncOptions options;
  options.latency_ms = 0;
  SoftwareSync sync(options);
  int wrong = 0;
  sync.Acquire(rig.projector, *rig.camera, AllPatterns(), [&](const SyncedFrame& synced) {
    if (SyncRig::SeenPattern(synced.frame.image) != synced.pattern) ++wrong;
  });
  EXPECT_EQ(wrong, 20);
}

TEST(SyncTest, SoftwareSyncGivesUpWithAClearError) {
  SyncRig rig(70 * kMs, false);
  SyncOptions options;
  options.latency_ms = 1000;  // longer than max_frames frames at 30 fps
  options.max_frames = 5;
  options.max_retries = 1;
  SoftwareSync sync(options);
  EXPECT_THAT(InputErrorText([&] { sync.AcquireOne(rig.projector, *rig.camera, 3); }),
              HasSubstr("/dev/video0 (Fake Camera, usb-0000:00:14.0-1): no frame exposed at least 1000.0 ms after "
                        "pattern 3 was shown, in 2 shows of 5 frames"));
  SyncOptions bad;
  bad.max_frames = 0;
  EXPECT_THAT(InputErrorText([&] { SoftwareSync s(bad); }), HasSubstr("max_frames = 0; must be >= 1"));
  EXPECT_THAT(InputErrorText([&] { MakeSyncPolicy("blind", {}, "station.yaml"); }),
              HasSubstr("station.yaml: unknown sync policy 'blind'"));
}

TEST(SyncTest, HardwareTriggerMapsFramesToPatternsByOrder) {
  SyncRig rig(40 * kMs, true);
  SyncOptions options;
  options.latency_ms = 40;
  HardwareTriggerSync sync(options);
  int count = 0;
  sync.Acquire(rig.projector, *rig.camera, AllPatterns(), [&](const SyncedFrame& synced) {
    EXPECT_EQ(SyncRig::SeenPattern(synced.frame.image), synced.pattern);
    EXPECT_EQ(synced.shows, 1);
    ++count;
  });
  EXPECT_EQ(count, 20);
}

TEST(SyncTest, HardwareTriggerResynchronisesAfterASequenceGap) {
  SyncRig rig(40 * kMs, true);
  // Frames are lost in the middle of the first run (the run starts a few frames after now).
  rig.device.AddFault({FakeFaultKind::kDrop, rig.device.frames_produced() + 12, 2});
  SyncOptions options;
  options.latency_ms = 40;
  HardwareTriggerSync sync(options);
  std::map<int, int> shows;
  sync.Acquire(rig.projector, *rig.camera, AllPatterns(), [&](const SyncedFrame& synced) {
    EXPECT_EQ(SyncRig::SeenPattern(synced.frame.image), synced.pattern);
    EXPECT_EQ(shows.count(synced.pattern), 0u);
    shows[synced.pattern] = synced.shows;
  });
  ASSERT_EQ(shows.size(), 20u);
  EXPECT_EQ(shows[0], 1);
  EXPECT_EQ(shows[19], 2);  // after the gap, the rest came from the second run
}

// The measured latency bounds the truth from above by less than a frame period, and sync with it is clean.
TEST(SyncTest, MeasuredLatencyBoundsTheTruthAndWorks) {
  SyncRig rig(70 * kMs, false);
  LatencyOptions options;
  options.pattern_black = 0;  // levels 30 and 163: the darkest and the brightest image of the fake scene
  options.pattern_white = 19;
  const LatencyResult result = MeasureLatency(rig.projector, *rig.camera, options);
  ASSERT_EQ(result.latencies_ms.size(), 10u);
  const double period_ms = rig.device.frame_period_ns() / 1e6;
  for (double latency : result.latencies_ms) {
    EXPECT_GE(latency, 70.0);
    EXPECT_LT(latency, 70.0 + period_ms + 1e-6);
  }
  SyncOptions sync_options;
  sync_options.latency_ms = result.recommended_ms;
  SoftwareSync sync(sync_options);
  sync.Acquire(rig.projector, *rig.camera, AllPatterns(), [&](const SyncedFrame& synced) {
    EXPECT_EQ(SyncRig::SeenPattern(synced.frame.image), synced.pattern);
  });
}

TEST(SyncTest, LatencyNeedsContrast) {
  SyncRig rig(70 * kMs, false);
  LatencyOptions options;
  options.pattern_black = 0;
  options.pattern_white = 1;  // levels 30 and 37: 2.7% of full scale
  EXPECT_THAT(InputErrorText([&] { MeasureLatency(rig.projector, *rig.camera, options); }),
              HasSubstr("the latency cannot be measured. Aim the projector at the camera's view"));
}

}  // namespace
}  // namespace stria
