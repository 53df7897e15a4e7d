#include <filesystem>
#include <fstream>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "capture/session.h"
#include "pattern/colour_stripes.h"
#include "pipeline/reconstruct.h"
#include "sim/sim_rig.h"
#include "util/test_util.h"

namespace stria {
namespace {

using testing::HasSubstr;

ColourStripeOptions HalfPattern() {
  ColourStripeOptions pattern;
  pattern.projector_width = 512;
  pattern.projector_height = 384;
  pattern.stripe_width_px = 4;
  return pattern;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// simulate -> reconstruct of a colour-stripe session: labels and depth against the truth, in report.json too.
TEST(ReconstructColourTest, SphereSessionIsReconstructedAndReported) {
  const std::string folder = MakeTestFolder();
  SimRigOptions options;
  options.rig = ScaledSimCalibration(0.5);
  options.scene.name = "sphere";
  ColourStripeOptions pattern = HalfPattern();
  pattern.calibration_frames = true;
  SimulateSession(options, ToSpec(pattern), folder + "/session");
  const ReconstructSummary summary = Reconstruct(folder + "/session", folder + "/out");
  std::printf("%s\n", summary.BriefReport().c_str());
  ASSERT_TRUE(summary.has_colour_labels);
  EXPECT_GE(summary.colour_labels.label_accuracy, 0.99);
  EXPECT_LE(summary.colour_labels.wrong_label_rate, 0.005);
  EXPECT_GT(summary.points, 20000);
  ASSERT_TRUE(summary.has_truth);
  ASSERT_FALSE(summary.evaluation.surfaces.empty());
  const SurfaceEvaluation& sphere = summary.evaluation.surfaces[0];
  EXPECT_EQ(sphere.kind, "sphere");
  EXPECT_LT(std::abs(sphere.radius_error_mm), 0.1);
  EXPECT_LT(sphere.fit_rms_mm, 0.1);
  const std::string report = ReadText(folder + "/out/report.json");
  EXPECT_THAT(report, HasSubstr("\"label_accuracy\""));
  EXPECT_THAT(report, HasSubstr("\"wrong_label_rate\""));
  EXPECT_TRUE(std::filesystem::exists(folder + "/out/cloud.ply"));
}

// A session that says colour-stripes but holds grey frames.
TEST(ReconstructColourTest, GreyFramesAreRefused) {
  const std::string folder = MakeTestFolder();
  SimRigOptions options;
  options.rig = ScaledSimCalibration(0.5);
  const SimRig rig(options);
  SessionManifest manifest;
  manifest.camera.id = manifest.projector.id = "sim";
  manifest.camera.width = options.rig.camera.width;
  manifest.camera.height = options.rig.camera.height;
  manifest.camera.bit_depth = 8;
  manifest.camera.channels = 1;
  manifest.projector.width = 512;
  manifest.projector.height = 384;
  manifest.patterns = ToSpec(HalfPattern());
  SessionWriter writer(folder + "/session", manifest);
  writer.AddFrame(0, rig.Render(cv::Mat(), 0));
  writer.Finish();
  WriteCalibration(folder + "/calibration.yaml", options.rig);
  ReconstructOptions reconstruct;
  reconstruct.calibration_path = folder + "/calibration.yaml";
  const std::string message = InputErrorText([&] { Reconstruct(folder + "/session", folder + "/out", reconstruct); });
  EXPECT_THAT(message, HasSubstr("view 0 pattern 0 (stripes): the image has 1 channel(s); colour stripes need an "
                                 "8- or 16-bit 3-channel (BGR) camera image"));
}

}  // namespace
}  // namespace stria
