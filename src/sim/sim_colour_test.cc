// RGB renders of the simulated rig (colour patterns, colour albedo, cross-talk, texture) and the bar scene.
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "sim/sim_rig.h"

namespace stria {
namespace {

SimRigOptions Small(const std::string& scene) {
  SimRigOptions options;
  options.rig = ScaledSimCalibration(0.25);
  options.scene.name = scene;
  options.photometry.noise_sigma = 0;
  return options;
}

cv::Mat Uniform(const SimRigOptions& options, const cv::Scalar& value, int type) {
  return cv::Mat(options.rig.projector.height, options.rig.projector.width, type, value);
}

TEST(SimColourTest, WhiteColourRenderMatchesGreyRender) {
  const SimRigOptions options = Small("sphere");
  const SimRig rig(options);
  const cv::Mat grey = rig.Render(Uniform(options, cv::Scalar(255), CV_8UC1), 0);
  const cv::Mat colour = rig.Render(Uniform(options, cv::Scalar(255, 255, 255), CV_8UC3), 0);
  ASSERT_EQ(colour.type(), CV_8UC3);
  std::vector<cv::Mat> channels;
  cv::split(colour, channels);
  for (const cv::Mat& channel : channels) EXPECT_LE(cv::norm(channel, grey, cv::NORM_INF), 1.0);
}

TEST(SimColourTest, CrossTalkAndColourAlbedoScaleTheChannels) {
  SimRigOptions options = Small("plane");
  options.photometry.ambient = 0;
  options.photometry.camera_response << 0.9, 0.0, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0, 1.0;
  options.scene.albedo_rgb = Eigen::Vector3d(1.0, 1.0, 0.5);
  const SimRig rig(options);
  // Red light only: the camera's green sees 0.3 / 0.9 of its red; blue sees nothing.
  const cv::Mat red = rig.Render(Uniform(options, cv::Scalar(0, 0, 255), CV_8UC3), 0);
  // White light: blue is half of what green would be without cross-talk (albedo 0.5 in blue).
  const cv::Mat white = rig.Render(Uniform(options, cv::Scalar(255, 255, 255), CV_8UC3), 1);
  const int y = red.rows / 2, x = red.cols / 2;
  const cv::Vec3b r = red.at<cv::Vec3b>(y, x);
  const cv::Vec3b w = white.at<cv::Vec3b>(y, x);
  ASSERT_GT(r[2], 100);
  EXPECT_NEAR(r[1], r[2] * 0.3 / 0.9, 1.0);
  EXPECT_EQ(r[0], 0);
  EXPECT_NEAR(w[0], (w[1] / 1.3) * 0.5, 1.0);  // green = 1.3 x the green-only response (0.3 from red)
}

TEST(SimColourTest, CheckerTextureModulatesTheAlbedo) {
  SimRigOptions options = Small("plane");
  options.photometry.ambient = 0;
  options.scene.tilt_x_deg = options.scene.tilt_y_deg = 0;
  options.scene.texture = "checker";
  options.scene.texture_period_mm = 40;
  options.scene.texture_contrast = 0.5;
  const SimRig rig(options);
  const cv::Mat image = rig.Render(Uniform(options, cv::Scalar(255), CV_8UC1), 0);
  // Pixels whose centre ray hits a light square vs a dark one (away from square borders).
  double light = 0, dark = 0;
  int light_n = 0, dark_n = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const SimRayTrace trace = rig.TracePixel(Eigen::Vector2d(x, y));
      const double a = trace.point.x() / 40, b = trace.point.y() / 40;
      if (std::abs(a - std::round(a)) < 0.1 || std::abs(b - std::round(b)) < 0.1) continue;
      const bool odd = (static_cast<int64_t>(std::floor(a)) + static_cast<int64_t>(std::floor(b))) % 2 != 0;
      (odd ? dark : light) += image.at<uint8_t>(y, x);
      (odd ? dark_n : light_n) += 1;
    }
  }
  ASSERT_GT(light_n, 100);
  ASSERT_GT(dark_n, 100);
  EXPECT_NEAR((dark / dark_n) / (light / light_n), 0.5, 0.02);
}

TEST(SimColourTest, BarStandsBeforeTheBackdrop) {
  const SimRigOptions options = Small("bar");
  const SimRig rig(options);
  const GroundTruth& truth = rig.truth();
  const int y = truth.depth.rows / 2;
  // The image centre sees the bar's front face at 500 mm; far left the backdrop at 650 mm.
  const int centre = static_cast<int>(std::lround(options.rig.camera.cx));
  EXPECT_EQ(truth.surface_id.at<uint16_t>(y, centre), 1);
  EXPECT_NEAR(truth.depth.at<float>(y, centre), 500.0f, 1e-3f);
  EXPECT_NEAR(truth.depth.at<float>(y, 2), 650.0f, 1e-3f);
  EXPECT_EQ(truth.surface_id.at<uint16_t>(y, 2), 5);  // four bar faces, then the backdrop
}

}  // namespace
}  // namespace stria
