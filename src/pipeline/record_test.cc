#include "pipeline/record.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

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

// Expects every frame of `view` to be exactly the noise-free quarter-size rig's render of its pattern, the rig
// showing `scene` (default: the stations' plane).
void ExpectViewIsTheRigsRender(const Session& session, int view, const SimSceneOptions& scene = SimSceneOptions()) {
  SimRigOptions rig_options;
  rig_options.rig = ScaledSimCalibration(0.25);
  rig_options.scene = scene;
  rig_options.photometry.noise_sigma = 0;
  const SimRig rig(rig_options);
  const std::vector<cv::Mat> frames = session.ReadView(view);
  const int n = NumPatterns(session.manifest().patterns);
  ASSERT_EQ(static_cast<int>(frames.size()), n);
  for (int k = 0; k < n; ++k) {
    const cv::Mat expected = rig.Render(RenderPattern(session.manifest().patterns, k), 0);
    EXPECT_EQ(cv::norm(frames[k], expected, cv::NORM_INF), 0) << "view " << view << ", pattern " << k;
  }
}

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
  ExpectViewIsTheRigsRender(session, 0);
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

// With reconnect_timeout_s the recorder survives an unplug: it closes the camera, waits for its path to return
// (the simulated camera comes back 1.5 s after it was closed), opens it again and captures what is missing; the
// session completes in one run and every frame is still exactly the rig's image of its pattern (noise 0).
TEST(RecordTest, UnplugWithReconnectCompletesTheScanInOneRun) {
  const std::string folder = MakeTestFolder();
  RecordOptions options;
  options.out = folder + "/session";
  options.reconnect_timeout_s = 5;
  const RecordSummary summary = RecordScan(
      // Column codes only (18 patterns) keep the test short; the unplug comes at pattern 7 or so.
      ParseStationConfig(SimStation(0, "  replug_after_ms: 1500\n  faults:\n    - {kind: enodev, sequence: 30}\n"
                                       "patterns:\n  family: gray\n  params: {rows: \"false\"}\n"),
                         "station.yaml"),
      options);
  std::printf("%s\n", summary.BriefReport().c_str());
  EXPECT_EQ(summary.reconnects, 1);
  const Session session = Session::Open(options.out);
  ASSERT_EQ(session.manifest().status, SessionStatus::kComplete);
  const int n = NumPatterns(session.manifest().patterns);
  EXPECT_EQ(summary.captured, n);
  ExpectViewIsTheRigsRender(session, 0);
  // Recorded in order, with the 1.5 s gap of the unplug between two consecutive frames.
  int64_t largest_gap = 0;
  for (size_t i = 1; i < session.manifest().frames.size(); ++i) {
    largest_gap = std::max(largest_gap,
                           session.manifest().frames[i].timestamp_ns - session.manifest().frames[i - 1].timestamp_ns);
  }
  EXPECT_GE(largest_gap, 1'500'000'000);
}

// A camera that does not come back within the timeout ends the scan like an unplug without reconnect, saying how
// long it waited; the frames stay in a partial session.
TEST(RecordTest, UnplugWithoutReturnEndsAfterTheReconnectTimeout) {
  const std::string folder = MakeTestFolder();
  RecordOptions options;
  options.out = folder + "/session";
  options.reconnect_timeout_s = 2;
  try {
    RecordScan(ParseStationConfig(SimStation(0.01, "  faults:\n    - {kind: enodev, sequence: 30}\n"), "station.yaml"),
               options);
    ADD_FAILURE() << "no DeviceGoneError";
  } catch (const DeviceGoneError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/dev/video0: camera unplugged and not back within 2 s"));
    EXPECT_THAT(e.what(), HasSubstr("--resume"));
  }
  const Session partial = Session::Open(options.out);
  EXPECT_EQ(partial.manifest().status, SessionStatus::kPartial);
  EXPECT_EQ(partial.manifest().status_reason, "camera unplugged: /dev/video0");
  EXPECT_GT(NumFrames(options.out), 0);
  RecordOptions bad = options;
  bad.reconnect_timeout_s = -1;
  EXPECT_THAT(bad.Check(), HasSubstr("reconnect_timeout_s"));
}

// A turntable scan at the station (the simulated table turns itself): each view is recorded at its angle into the
// one session, and every frame (noise 0) is exactly the simulated rig's image of its pattern with the box turned to
// that angle; the session knows the simulated table's axis and holds the truth of each view.
TEST(RecordTest, TurntableScanRecordsEachViewAtItsAngle) {
  const std::string folder = MakeTestFolder();
  const StationConfig station = ParseStationConfig(
      "camera:\n  kind: sim\n  device: /dev/video0\n  exposure_us: 10000\nprojector:\n  kind: sim\n"
      "sync:\n  policy: software\n  latency_ms: 70\n"
      "sim:\n  scene: box\n  scale: 0.25\n  latency_ms: 60\n  noise: 0\n  turntable: true\n"
      "patterns:\n  family: gray\n  params: {rows: \"false\"}\n",
      "station.yaml");
  RecordOptions options;
  options.out = folder + "/session";
  TurntableRecordOptions turntable;
  turntable.views = 2;
  turntable.first_deg = 30;
  turntable.step_deg = 90;
  std::vector<std::pair<int, double>> turns;
  const TurnTable turn = [&](int view, int views, double angle_deg) {
    EXPECT_EQ(views, 2);
    turns.emplace_back(view, angle_deg);
    return true;
  };
  ASSERT_EQ(RecordTurntableScan(station, options, turntable, turn).size(), 2u);
  EXPECT_EQ(turns, (std::vector<std::pair<int, double>>{{0, 30.0}, {1, 120.0}}));

  const Session session = Session::Open(options.out);
  ASSERT_EQ(session.manifest().status, SessionStatus::kComplete);
  EXPECT_EQ(session.Views(), (std::vector<int>{0, 1}));
  EXPECT_TRUE(session.manifest().turntable.known);
  EXPECT_EQ(session.manifest().turntable.axis[1], -1.0);
  EXPECT_EQ(session.manifest().turntable.point_mm[2], 500.0);
  for (const char* file : {"calibration.yaml", "object.ply", "view_0/depth.tiff", "view_1/camera_from_turntable.yaml"}) {
    EXPECT_TRUE(std::filesystem::exists(options.out + "/ground_truth/" + file)) << file;
  }
  for (int view = 0; view < 2; ++view) {
    const double angle = 30 + 90 * view;
    SimSceneOptions scene;
    scene.name = "box";
    scene.turntable = true;
    scene.turntable_deg = angle;
    ExpectViewIsTheRigsRender(session, view, scene);
    for (const FrameRecord& frame : session.manifest().frames) {
      if (frame.view == view) {
        EXPECT_EQ(frame.turntable_deg, angle);
      }
    }
  }
}

// Recording view by view: a view the session holds is refused (naming the folder and the view), a view with other
// patterns too; an operator who stops keeps the views recorded, and resume goes on from the first view missing.
TEST(RecordTest, TurntableViewsAreAddedStoppedAndResumed) {
  const std::string folder = MakeTestFolder();
  const std::string text = SimStation(0.01) + "patterns:\n  family: gray\n  params: {rows: \"false\"}\n";
  const StationConfig station = ParseStationConfig(text, "station.yaml");
  RecordOptions options;
  options.out = folder + "/session";
  TurntableRecordOptions turntable;
  turntable.views = 3;  // 0, 120, 240 degrees
  std::vector<int> turned;
  const TurnTable stop_at_second = [&](int view, int, double) {
    turned.push_back(view);
    return view < 1;
  };
  EXPECT_EQ(RecordTurntableScan(station, options, turntable, stop_at_second).size(), 1u);
  EXPECT_EQ(Session::Open(options.out).Views(), (std::vector<int>{0}));
  EXPECT_THAT(InputErrorText([&] { RecordScan(station, options); }),
              HasSubstr("session: already holds a session with view 0"));
  RecordOptions other = options;
  other.view = 1;
  EXPECT_THAT(InputErrorText([&] { RecordScan(ParseStationConfig(SimStation(0.01), "station.yaml"), other); }),
              HasSubstr("the session was recorded with other patterns or another camera size"));
  EXPECT_EQ(Session::Open(options.out).manifest().status, SessionStatus::kComplete);  // left as it was

  turned.clear();
  options.resume = true;
  const TurnTable go_on = [&](int view, int, double) {
    turned.push_back(view);
    return true;
  };
  EXPECT_EQ(RecordTurntableScan(station, options, turntable, go_on).size(), 2u);
  EXPECT_EQ(turned, (std::vector<int>{1, 2}));
  const Session session = Session::Open(options.out);
  EXPECT_EQ(session.manifest().status, SessionStatus::kComplete);
  EXPECT_EQ(session.Views(), (std::vector<int>{0, 1, 2}));
  EXPECT_FALSE(session.manifest().turntable.known);  // a station without a simulated table: the axis is calibrated
  for (const FrameRecord& frame : session.manifest().frames) EXPECT_EQ(frame.turntable_deg, 120.0 * frame.view);
}

// A colour-stripe sequence at the station: the colour camera delivers BGR frames (the sim camera through YUYV, as
// a UVC camera, or through an RGGB Bayer sensor), the session holds them with the camera's pixel format, and it
// reconstructs against the truth like a simulated one. The same scene simulated directly (every channel at every
// pixel) is the reference for the plane fit: the decoder places the edges by the format's colour sampling
// (decode/colour_stripe_decode.h ColourSampling), so the recorded plane must fit within 1.5x of the direct one.
// Before that (edges placed on the interpolated chroma as on a full-colour image) it was 8.5x.
class ColourRecordTest : public ::testing::TestWithParam<const char*> {};

TEST_P(ColourRecordTest, ColourStripeSessionIsRecordedInColourAndDecodes) {
  const std::string format = GetParam();
  const std::string folder = MakeTestFolder();
  const std::string text = SimStation(0.01) + "patterns:\n  family: colour-stripes\n  params:\n    stripe_width_px: 4\n";
  StationConfig station = ParseStationConfig(text, "station.yaml");
  station.camera.pixel_formats = {format};
  RecordOptions options;
  options.out = folder + "/session";
  const RecordSummary summary = RecordScan(station, options);
  std::printf("%s\n", summary.BriefReport().c_str());
  const Session session = Session::Open(options.out);
  ASSERT_EQ(session.manifest().status, SessionStatus::kComplete);
  EXPECT_EQ(session.manifest().camera.channels, 3);
  EXPECT_EQ(session.manifest().camera.pixel_format, format);
  EXPECT_EQ(session.manifest().patterns.family, "colour-stripes");
  EXPECT_EQ(session.manifest().patterns.params.at("projector_width"), "256");  // the projector's size
  EXPECT_EQ(session.manifest().patterns.params.at("stripe_width_px"), "4");
  const std::vector<cv::Mat> frames = session.ReadView(0);
  ASSERT_EQ(frames.size(), 1u);
  ASSERT_EQ(frames[0].type(), CV_8UC3);
  // The frame is the rig's render of the stripes, up to noise and the format's colour sampling at the edges.
  SimRigOptions rig_options;
  rig_options.rig = ScaledSimCalibration(0.25);
  rig_options.scene.name = "plane";
  rig_options.photometry.noise_sigma = 0;
  const SimRig rig(rig_options);
  const cv::Mat expected = rig.Render(RenderPattern(session.manifest().patterns, 0), 0);
  cv::Mat difference;
  cv::absdiff(frames[0], expected, difference);
  const cv::Scalar mean_difference = cv::mean(difference);
  std::printf("%s: recorded vs rendered: mean |difference| B %.2f G %.2f R %.2f DN\n", format.c_str(),
              mean_difference[0], mean_difference[1], mean_difference[2]);
  for (int c = 0; c < 3; ++c) EXPECT_LT(mean_difference[c], 8.0) << "channel " << c;

  const ReconstructSummary reconstructed = Reconstruct(options.out, folder + "/out");
  std::printf("%s\n", reconstructed.BriefReport().c_str());
  ASSERT_TRUE(reconstructed.has_colour_labels);
  EXPECT_GT(reconstructed.colour_labels.evaluated, 5000);
  EXPECT_GE(reconstructed.colour_labels.label_accuracy, 0.99);
  EXPECT_LE(reconstructed.colour_labels.wrong_label_rate, 0.005);
  ASSERT_FALSE(reconstructed.evaluation.surfaces.empty());

  // The same scene and pattern simulated directly.
  rig_options.photometry.noise_sigma = 0.01;
  SimulateSession(rig_options, session.manifest().patterns, folder + "/direct");
  const ReconstructSummary direct = Reconstruct(folder + "/direct", folder + "/direct_out");
  ASSERT_FALSE(direct.evaluation.surfaces.empty());
  const double recorded_rms = reconstructed.evaluation.surfaces[0].fit_rms_mm;
  const double direct_rms = direct.evaluation.surfaces[0].fit_rms_mm;
  std::printf("%s: plane fit RMS recorded %.3f mm, simulated directly %.3f mm (%.2fx); %d and %d points\n",
              format.c_str(), recorded_rms, direct_rms, recorded_rms / direct_rms,
              reconstructed.evaluation.surfaces[0].points, direct.evaluation.surfaces[0].points);
  EXPECT_LT(direct_rms, 0.2);
  EXPECT_LT(recorded_rms, 1.5 * direct_rms);
  EXPECT_GT(reconstructed.evaluation.surfaces[0].points, direct.evaluation.surfaces[0].points * 9 / 10);
}

INSTANTIATE_TEST_SUITE_P(Formats, ColourRecordTest, ::testing::Values("YUYV", "RGGB"));

// Colour stripes need a colour camera format and a projector that shows colour: clear errors naming the device
// or the station file and what to do.
TEST(RecordTest, ColourStripesOnAMonoSetupGiveClearErrors) {
  const std::string folder = MakeTestFolder();
  std::string text = SimStation(0.01) + "patterns:\n  family: colour-stripes\n";
  text.replace(text.find("  exposure_us"), 0, "  pixel_formats: [GREY, Y16]\n");
  RecordOptions options;
  options.out = folder + "/session";
  EXPECT_THAT(InputErrorText([&] { RecordScan(ParseStationConfig(text, "station.yaml"), options); }),
              HasSubstr("/dev/video0: colour frames were asked for (colour-stripe patterns) but camera.pixel_formats "
                        "names none of its colour formats"));
  const std::string lightcrafter =
      "camera:\n  kind: v4l2\n  device: /dev/video0\nprojector:\n  kind: lightcrafter\n"
      "patterns:\n  family: colour-stripes\n";
  EXPECT_THAT(InputErrorText([&] { RecordScan(ParseStationConfig(lightcrafter, "s.yaml"), options); }),
              HasSubstr("s.yaml: patterns.family colour-stripes needs a colour projector image, but the LightCrafter "
                        "backend projects 8-bit grey patterns. Use projector.kind display"));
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

TEST(RecordTest, V4l2OutputStationsParseAndOpenTheOutput) {
  const std::string text =
      "camera:\n  kind: v4l2\n  device: /dev/video0\nprojector:\n  kind: v4l2_output\n"
      "  device: /dev/stria-no-such-output\n  width: 640\n  height: 480\n  pixel_formats: [YUYV]\n  buffers: 2\n";
  const StationConfig station = ParseStationConfig(text, "s.yaml");
  EXPECT_EQ(station.projector_kind, "v4l2_output");
  EXPECT_EQ(station.v4l2_output.device, "/dev/stria-no-such-output");
  EXPECT_EQ(station.v4l2_output.width, 640);
  EXPECT_EQ(station.v4l2_output.height, 480);
  EXPECT_EQ(station.v4l2_output.pixel_formats, std::vector<std::string>{"YUYV"});
  EXPECT_EQ(station.v4l2_output.num_buffers, 2);
  RecordOptions options;
  options.out = MakeTestFolder() + "/session";
  EXPECT_THAT(InputErrorText([&] { RecordScan(station, options); }),
              HasSubstr("/dev/stria-no-such-output: cannot open the video output: ENOENT"));
  EXPECT_THAT(InputErrorText([&] {
                std::string bad = text;
                bad.replace(bad.find("[YUYV]"), 6, "[MJPG]");
                ParseStationConfig(bad, "s.yaml");
              }),
              HasSubstr("s.yaml: projector: pixel format 'MJPG' cannot be written; use GREY, YUYV, RGB3, BGR3 or XR24"));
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
