#include "pipeline/record.h"

#include <cstdio>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "capture/camera.h"
#include "capture/session.h"
#include "pattern/pattern_sequence.h"
#include "pipeline/reconstruct.h"
#include "sim/sim_rig.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/test_util.h"

namespace stria {
namespace {

using ::testing::HasSubstr;

// A simulated station: a plane at 500 mm on the quarter-size rig (camera 320x256, projector 256x192), a projector
// whose light lags 60 ms, software sync gated at 70 ms.
std::string SimStation(double noise, const std::string& extra_sim = "", double latency_ms = 70) {
  return "camera:\n  kind: sim\n  device: /dev/video0\n  exposure_us: 10000\n"
         "projector:\n  kind: sim\n"
         "sync:\n  policy: software\n  latency_ms: " + std::to_string(latency_ms) + "\n"
         "sim:\n  scene: plane\n  scale: 0.25\n  latency_ms: 60\n  noise: " + std::to_string(noise) + "\n" + extra_sim;
}

int NumFrames(const std::string& folder) { return static_cast<int>(Session::Open(folder).manifest().frames.size()); }

// With no noise, every recorded frame is exactly the simulated rig's image of the pattern it is filed under: the
// sync put the right pattern in each frame, none torn.
TEST(RecordTest, RecordedFramesAreTheRigsImagesOfTheirPatterns) {
  const std::string folder = MakeTestFolder();
  const StationConfig station = ParseStationConfig(SimStation(0), "station.yaml");
  RecordOptions options;
  options.out = folder + "/session";
  const RecordSummary summary = RecordScan(station, options);
  std::printf("%s\n", summary.BriefReport().c_str());
  const Session session = Session::Open(options.out);
  ASSERT_EQ(session.manifest().status, SessionStatus::kComplete);
  const int n = NumPatterns(session.manifest().patterns);
  EXPECT_EQ(summary.captured, n);
  SimRigOptions rig_options;
  rig_options.rig = ScaledSimCalibration(0.25);
  rig_options.photometry.noise_sigma = 0;
  const SimRig rig(rig_options);
  const std::vector<cv::Mat> frames = session.ReadView(0);
  ASSERT_EQ(static_cast<int>(frames.size()), n);
  for (int k = 0; k < n; ++k) {
    const cv::Mat expected = rig.Render(RenderPattern(session.manifest().patterns, k), 0);
    EXPECT_EQ(cv::norm(frames[k], expected, cv::NORM_INF), 0) << "pattern " << k;
  }
  for (const FrameRecord& frame : session.manifest().frames) EXPECT_GT(frame.timestamp_ns, 0);
}

// With sensor noise the recorded scan decodes like a simulated one.
TEST(RecordTest, RecordedSessionDecodesAgainstTruth) {
  const std::string folder = MakeTestFolder();
  RecordOptions options;
  options.out = folder + "/session";
  RecordScan(ParseStationConfig(SimStation(0.01), "station.yaml"), options);
  const ReconstructSummary summary = Reconstruct(options.out, folder + "/out");
  std::printf("%s\n", summary.BriefReport().c_str());
  ASSERT_TRUE(summary.has_truth);
  EXPECT_GE(summary.evaluation.coverage, 0.98);
  EXPECT_LE(summary.evaluation.u_rms_px, 0.15);
  EXPECT_LE(summary.evaluation.v_rms_px, 0.15);
  EXPECT_LE(summary.evaluation.gross_error_rate, 0.002);
}

// The camera is unplugged mid-scan: a clear error, the frames already written stay, the partial session opens and
// replays, and --resume completes it.
TEST(RecordTest, UnplugMidScanKeepsAValidPartialSessionThatResumes) {
  const std::string folder = MakeTestFolder();
  RecordOptions options;
  options.out = folder + "/session";
  const StationConfig unplugging =
      ParseStationConfig(SimStation(0.01, "  faults:\n    - {kind: enodev, sequence: 60}\n"), "station.yaml");
  try {
    RecordScan(unplugging, options);
    ADD_FAILURE() << "no DeviceGoneError";
  } catch (const DeviceGoneError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/dev/video0: camera disconnected (ENODEV)"));
  }
  const Session partial = Session::Open(options.out);
  EXPECT_EQ(partial.manifest().status, SessionStatus::kPartial);
  EXPECT_EQ(partial.manifest().status_reason, "camera unplugged: /dev/video0");
  const int written = NumFrames(options.out);
  const int n = NumPatterns(partial.manifest().patterns);
  EXPECT_GT(written, 0);
  EXPECT_LT(written, n);
  ReplayCamera replay(partial, 0);
  for (const FrameRecord& record : partial.manifest().frames) {
    const CapturedFrame frame = replay.Next();
    EXPECT_EQ(cv::norm(frame.image, ReadImage(partial.FramePath(record)), cv::NORM_INF), 0);
  }
  EXPECT_THAT(InputErrorText([&] { RecordScan(unplugging, options); }), HasSubstr("already holds a session"));

  options.resume = true;
  const RecordSummary resumed = RecordScan(ParseStationConfig(SimStation(0.01), "station.yaml"), options);
  EXPECT_EQ(resumed.already_present, written);
  EXPECT_EQ(resumed.captured, n - written);
  EXPECT_EQ(Session::Open(options.out).manifest().status, SessionStatus::kComplete);
  const ReconstructSummary summary = Reconstruct(options.out, folder + "/out");
  EXPECT_GE(summary.evaluation.coverage, 0.98);
  EXPECT_LE(summary.evaluation.u_rms_px, 0.15);
  EXPECT_THAT(InputErrorText([&] { RecordScan(ParseStationConfig(SimStation(0.01), "station.yaml"), options); }),
              HasSubstr("the session is complete; there is nothing to resume"));
}

// A sync that cannot be satisfied ends with the policy's message and a partial session.
TEST(RecordTest, SyncFailureLeavesAPartialSession) {
  const std::string folder = MakeTestFolder();
  std::string text = SimStation(0, "", 5000);
  text.replace(text.find("sync:\n"), 6, "sync:\n  max_frames: 3\n  max_retries: 0\n");
  RecordOptions options;
  options.out = folder + "/session";
  EXPECT_THAT(InputErrorText([&] { RecordScan(ParseStationConfig(text, "station.yaml"), options); }),
              HasSubstr("no frame exposed at least 5000.0 ms after pattern 0 was shown"));
  EXPECT_EQ(Session::Open(options.out).manifest().status, SessionStatus::kPartial);
}

TEST(RecordTest, StationFileErrorsNameTheFileAndLine) {
  EXPECT_THAT(InputErrorText([] { ParseStationConfig("camera:\n  kind: gopro\nprojector:\n  kind: sim\n", "s.yaml"); }),
              HasSubstr("s.yaml:2: camera.kind 'gopro' is not v4l2 or sim"));
  EXPECT_THAT(InputErrorText([] {
                ParseStationConfig("camera:\n  kind: v4l2\n  device: /dev/video0\n  fps: fast\nprojector:\n"
                                   "  kind: display\n",
                                   "s.yaml");
              }),
              HasSubstr("s.yaml:4: 'camera.fps' is not a number"));
  EXPECT_THAT(InputErrorText([] { ParseStationConfig("projector:\n  kind: sim\n", "s.yaml"); }),
              HasSubstr("s.yaml: has no 'camera' section"));
  EXPECT_THAT(InputErrorText([] {
                ParseStationConfig("camera:\n  kind: sim\nprojector:\n  kind: display\n", "s.yaml");
              }),
              HasSubstr("camera.kind and projector.kind must both be sim or neither"));
  EXPECT_THAT(InputErrorText([] {
                ParseStationConfig("camera:\n  kind: v4l2\n  device: /dev/video0\n  buffers: 1\nprojector:\n"
                                   "  kind: display\n  output: HDMI-1\n  output_width: 1024\n  output_height: 768\n",
                                   "s.yaml");
              }),
              HasSubstr("s.yaml: camera: num_buffers = 1; must be >= 2"));
}

TEST(RecordTest, TheExampleStationFileParses) {
  const StationConfig station = ReadStationConfig(SourceDir() + "/config/station.example.yaml");
  EXPECT_EQ(station.camera_kind, "v4l2");
  EXPECT_EQ(station.projector_kind, "display");
  EXPECT_EQ(station.sync_policy, "software");
  EXPECT_GT(station.sync.latency_ms, 0);
  const StationConfig sim = ReadStationConfig(SourceDir() + "/config/station.sim.yaml");
  EXPECT_EQ(sim.camera_kind, "sim");
}

TEST(RecordTest, MeasuredLatencyOfTheSimStationBoundsItsTruth) {
  const StationConfig station = ParseStationConfig(SimStation(0.01), "station.yaml");
  const MeasureLatencySummary summary = MeasureStationLatency(station, {});
  std::printf("latency: median %.1f ms, max %.1f ms, recommended %.0f ms (truth 60 ms)\n", summary.result.median_ms,
              summary.result.max_ms, summary.result.recommended_ms);
  for (double latency : summary.result.latencies_ms) {
    EXPECT_GE(latency, 60.0);  // the sim renders a frame pure or half-and-half, so a white one began after the change
    EXPECT_LE(latency, 60.0 + 1000.0 / 30 + 1e-6);
  }
}

}  // namespace
}  // namespace stria
