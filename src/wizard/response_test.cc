// Projector response and latency on the simulated rig, against its known camera gamma and projector latency.
#include "wizard/response.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>

#include "capture/station.h"
#include "pipeline/record.h"
#include "sim/sim_rig.h"
#include "util/file_util.h"
#include "util/test_util.h"

namespace stria {
namespace {

SimRigOptions PlaneRig(double gamma) {
  SimRigOptions options;
  options.rig = ScaledSimCalibration(0.25);
  options.scene.name = "plane";
  options.photometry.camera_gamma = gamma;
  options.photometry.noise_sigma = 0.01;
  options.photometry.supersampling = 1;
  options.threads = 2;
  return options;
}

// The fitted gamma equals the simulator's camera gamma (its projector is linear), within 2 %, with 1 % sensor
// noise, ambient light and 8-bit quantisation.
TEST(Response, RecoversTheSimulatedGamma) {
  for (const double gamma : {1.0, 2.2, 0.6}) {
    const SimRig rig(PlaneRig(gamma));
    int frame = 0;
    const ShowAndCapture capture = [&](const cv::Mat& image) { return rig.Render(image, frame++); };
    const ResponseCurve curve = MeasureResponse(capture, rig.options().rig.projector.width,
                                                rig.options().rig.projector.height, ResponseOptions(), "sim");
    EXPECT_NEAR(curve.gamma, gamma, 0.02 * gamma) << "true gamma " << gamma;
    std::printf("response: true gamma %.3f, measured %.4f (fit RMS %.5f, %d pixels)\n", gamma, curve.gamma,
                curve.fit_rms, curve.pixels);
    EXPECT_LT(curve.fit_rms, 0.01);
    EXPECT_GT(curve.pixels, 1000);
    ASSERT_EQ(curve.values.size(), 17u);
    for (size_t i = 1; i < curve.values.size(); ++i) EXPECT_GT(curve.values[i], curve.values[i - 1]);
  }
}

TEST(Response, DarkSceneSaysWhatToDo) {
  const ShowAndCapture capture = [](const cv::Mat& image) { return cv::Mat(image.size(), CV_8UC1, cv::Scalar(3)); };
  const std::string message =
      InputErrorText([&] { MeasureResponse(capture, 64, 48, ResponseOptions(), "/dev/video0"); });
  EXPECT_NE(message.find("/dev/video0: only 0 camera pixels are lit"), std::string::npos) << message;
  EXPECT_NE(message.find("Aim the projector"), std::string::npos) << message;
}

TEST(Latency, NearestRankPercentileAndMargin) {
  std::vector<double> values;
  for (int i = 1; i <= 20; ++i) values.push_back(i);
  const LatencyEstimate estimate = EstimateLatency(values, 5.5);
  EXPECT_EQ(estimate.trials, 20);
  EXPECT_DOUBLE_EQ(estimate.p95_ms, 19);
  EXPECT_DOUBLE_EQ(estimate.recommended_ms, 25);
}

StationConfig SimStation(double latency_ms) {
  return ParseStationConfig("camera:\n  kind: sim\n  device: /dev/video0\n  exposure_us: 10000\nprojector:\n"
                            "  kind: sim\nsync:\n  policy: software\n  latency_ms: 200\nsim:\n  scene: plane\n"
                            "  scale: 0.25\n  latency_ms: " +
                                std::to_string(latency_ms) + "\n  fps: 30\n",
                            "test station");
}

// The grey ramp through a station's devices (the real capture path: fake V4L2 camera, software sync against the
// simulated projector's 60 ms lag) finds the station camera's gamma within 2 %, as the direct render does.
TEST(Response, StationRampRecoversTheCameraGamma) {
  StationConfig station = SimStation(60);
  station.sim.camera_gamma = 2.2;
  const ResponseCurve curve = MeasureStationResponse(station, ResponseOptions());
  std::printf("station response: true gamma 2.2, measured %.4f (fit RMS %.5f, %d pixels)\n", curve.gamma,
              curve.fit_rms, curve.pixels);
  EXPECT_NEAR(curve.gamma, 2.2, 0.02 * 2.2);
  EXPECT_LT(curve.fit_rms, 0.01);
  ASSERT_EQ(curve.values.size(), 17u);
  for (size_t i = 1; i < curve.values.size(); ++i) EXPECT_GT(curve.values[i], curve.values[i - 1]);
  // The station file's key reaches the simulated camera.
  EXPECT_DOUBLE_EQ(ParseStationConfig("camera: {kind: sim}\nprojector: {kind: sim}\nsim: {camera_gamma: 1.8}\n",
                                      "s.yaml")
                       .sim.camera_gamma,
                   1.8);
}

// The simulated projector lags a known 60 ms; the camera runs at 30 fps with start-of-exposure timestamps, so each
// trial measures the latency plus at most one frame period (capture/sync.h MeasureLatency).
TEST(Latency, SimulatedStationKnownLatency) {
  const double truth = 60;
  LatencyOptions options;
  options.trials = 12;
  const MeasureLatencySummary summary = MeasureStationLatency(SimStation(truth), options);
  ASSERT_EQ(summary.result.latencies_ms.size(), 12u);
  const LatencyEstimate estimate = EstimateLatency(summary.result.latencies_ms, 10);
  std::printf("latency: true %.1f ms, median %.2f, p95 %.2f, recommended %.0f ms (margin 10 ms)\n", truth,
              estimate.median_ms, estimate.p95_ms, estimate.recommended_ms);
  EXPECT_GE(estimate.p95_ms, truth);
  EXPECT_LE(estimate.p95_ms, truth + 1000.0 / 30 + 1);
  EXPECT_GE(estimate.recommended_ms, truth + 10);
  EXPECT_LE(estimate.recommended_ms, truth + 10 + 1000.0 / 30 + 2);
}

// The measurements land in the station file, comments and other keys kept, and the station reads back with the
// new latency; a second update replaces the response section instead of adding one.
TEST(Latency, StationFileUpdate) {
  const std::string folder = MakeTestFolder();
  const std::string path = folder + "/station.yaml";
  WriteFileAtomic(path, ReadFile(SourceDir() + "/config/station.sim.yaml"));
  ResponseCurve curve;
  curve.levels = {0, 0.5, 1};
  curve.values = {0.1, 0.4, 0.8};
  curve.gamma = 2.2;
  curve.pixels = 500;
  LatencyEstimate latency = EstimateLatency({61, 64, 70}, 10);
  UpdateStationResponse(path, curve, latency);
  curve.gamma = 2.3;
  latency = EstimateLatency({61, 64, 75}, 10);
  UpdateStationResponse(path, curve, latency);
  const std::string text = ReadFile(path);
  EXPECT_NE(text.find("# A simulated station"), std::string::npos);
  EXPECT_EQ(text.find("response:"), text.rfind("response:")) << text;
  EXPECT_NE(text.find("gamma: 2.3"), std::string::npos) << text;
  EXPECT_NE(text.find("latency_p95_ms: 75"), std::string::npos) << text;
  const StationConfig station = ReadStationConfig(path);
  EXPECT_DOUBLE_EQ(station.sync.latency_ms, 85);
  EXPECT_DOUBLE_EQ(station.sim.latency_ms, 60);  // the sim section's own latency_ms is left alone
  EXPECT_EQ(station.sim.scene, "plane");
}

}  // namespace
}  // namespace stria
