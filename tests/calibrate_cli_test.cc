// `stria calibrate`'s flags: one parser for both paths (a recorded session without questions, the wizard), a
// --help that lists every flag, and --dense (the decoded board pixels as plane-constrained observations) through
// both paths on the simulated rig scaled by 0.5, checked against the rig's truth.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "geometry/calibration.h"
#include "sim/sim_rig.h"
#include "util/test_util.h"
#include "stria_runner.h"

namespace stria {
namespace {

TEST(CalibrateCli, HelpListsTheFlagsOfBothPaths) {
  const StriaRun result = RunStria("calibrate --help");
  ASSERT_EQ(result.status, 0) << result.output;
  EXPECT_EQ(result.output.find("stria calibrate: "), 0u) << result.output;
  EXPECT_LT(result.output.find("Example"), 300u) << result.output;
  for (const char* flag : {"--session", "--rig", "--board", "--square", "--out", "--non-interactive", "--loss",
                           "--loss-scale", "--fix-k3", "--fix-tangential", "--fix-principal-point", "--min-views",
                           "--dense", "--dense-samples", "--no-cross-validation", "--report", "--poses", "--seed",
                           "--noise", "--scale", "--supersampling", "--measure-response", "--latency-margin",
                           "--record-out", "--overwrite", "--partial-poses", "--turntable", "--turntable-views",
                           "--turntable-first-deg", "--turntable-step-deg", "--corners"}) {
    EXPECT_NE(result.output.find(std::string("\n  ") + flag + " "), std::string::npos) << flag;
  }
}

// The file's camera and projector against the truth of the half-size rig: focal lengths within 0.3 %, principal
// points within 8 px and within 3 of the file's own sigmas (a few poses leave them at a few px).
void ExpectNearTruth(const RigCalibration& read) {
  const RigCalibration truth = ScaledSimCalibration(0.5);
  const std::array<double, 9> cam = read.camera.Params(), cam_true = truth.camera.Params();
  const std::array<double, 9> proj = read.projector.Params(), proj_true = truth.projector.Params();
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(cam[i], cam_true[i], i < 2 ? 0.003 * cam_true[i] : 8.0) << "camera parameter " << i;
    EXPECT_NEAR(cam[i], cam_true[i], 3 * read.run.camera_sigma[i]) << "camera parameter " << i;
    EXPECT_NEAR(proj[i], proj_true[i], i < 2 ? 0.003 * proj_true[i] : 8.0) << "projector parameter " << i;
    std::printf("parameter %d: camera error %.3f px (sigma %.3f), projector error %.3f px (sigma %.3f)\n", i,
                cam[i] - cam_true[i], read.run.camera_sigma[i], proj[i] - proj_true[i], read.run.projector_sigma[i]);
  }
}

TEST(CalibrateCli, DenseThroughTheSessionPathAndTheWizard) {
  const std::string folder = MakeTestFolder();
  const std::string session = folder + "/poses";
  // Two rays a pixel per axis: one biases the corners of a session this small (fx 0.7 % off, measured). Under the
  // sanitizers one ray (rendering dominates there) and the comparisons with the truth of this path are left out.
  StriaRun result = RunStria("simulate --scene board --poses 5 --square 20 --rig-scale 0.5 --supersampling " +
                             std::string(kSanitizedBuild ? "1" : "2") + " --out " + session);
  ASSERT_EQ(result.status, 0) << result.output;
  // A recorded session, no questions.
  const std::string out = folder + "/rig.yaml";
  result = RunStria("calibrate --session " + session + " --board 9x7 --square 20 --out " + out +
                    " --min-views 3 --no-cross-validation --non-interactive --dense --dense-samples 300");
  ASSERT_EQ(result.status, 0) << result.output;
  std::printf("%s", result.output.c_str());
  EXPECT_NE(result.output.find("dense plane-constrained samples "), std::string::npos) << result.output;
  if (!kSanitizedBuild) ExpectNearTruth(ReadCalibration(out));

  // The wizard (poses from the simulated rig, no terminal) takes the same flags: --dense and --fix-k3 reach it.
  const std::string wizard_out = folder + "/wizard.yaml";
  result = RunStria("calibrate --rig sim --scale 0.5 --poses 5 --supersampling 1 --board 9x7 --square 20 --out " +
                    wizard_out + " --min-views 3 --no-cross-validation --non-interactive --dense --fix-k3");
  ASSERT_EQ(result.status, 0) << result.output;
  EXPECT_NE(result.output.find("dense plane-constrained samples "), std::string::npos) << result.output;
  const RigCalibration wizard = ReadCalibration(wizard_out);
  EXPECT_EQ(wizard.camera.dist[4], 0.0);
  EXPECT_EQ(wizard.projector.dist[4], 0.0);
  ExpectNearTruth(wizard);

  // Bad values name the command and the option.
  result = RunStria("calibrate --session " + session + " --board 9x7 --square 20 --out " + out +
                    " --non-interactive --dense-samples -1");
  EXPECT_EQ(result.status, 2) << result.output;
  EXPECT_NE(result.output.find("stria calibrate: invalid option: dense_samples"), std::string::npos)
      << result.output;
  result = RunStria("calibrate --session " + session + " --board 9x7 --out " + out + " --non-interactive");
  EXPECT_EQ(result.status, 2) << result.output;
  EXPECT_NE(result.output.find("stria calibrate --square: no square size given"), std::string::npos)
      << result.output;
}

}  // namespace
}  // namespace stria
