// The stria binary end to end, as an operator runs it: simulate, reconstruct, import, patterns, and the errors
// it gives for bad input (exit status 2 and a message naming the file).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "util/file_util.h"
#include "util/test_util.h"
#include "stria_runner.h"

namespace stria {
namespace {

namespace fs = std::filesystem;
using testing::HasSubstr;

double ReportNumber(const std::string& report_path, const std::string& key) {
  cv::FileStorage file(report_path, cv::FileStorage::READ | cv::FileStorage::FORMAT_JSON);
  EXPECT_TRUE(file.isOpened()) << report_path;
  const cv::FileNode node = file[key];
  EXPECT_FALSE(node.empty()) << key << " missing from " << report_path;
  return node.empty() ? std::nan("") : static_cast<double>(node);
}

TEST(CliTest, EveryCommandHelpOpensWithAWorkingExample) {
  for (const char* command : {"simulate", "reconstruct", "patterns", "import", "calibration import", "record",
                              "devices"}) {
    const StriaRun result = RunStria(std::string(command) + " --help");
    EXPECT_EQ(result.status, 0) << command << ":\n" << result.output;
    EXPECT_THAT(result.output, HasSubstr("Example")) << command;
    EXPECT_THAT(result.output, HasSubstr("stria ")) << command;
  }
  const StriaRun usage = RunStria("");
  EXPECT_EQ(usage.status, 1);
  EXPECT_THAT(usage.output, HasSubstr("stria simulate --scene plane"));
}

// `stria devices` lists every kind of device, saying "none" plainly where there is none (as on CI machines).
TEST(CliTest, DevicesListsEachKind) {
  const StriaRun result = RunStria("devices");
  EXPECT_EQ(result.status, 0) << result.output;
  EXPECT_THAT(result.output, HasSubstr("Cameras (V4L2):"));
  EXPECT_THAT(result.output, HasSubstr("Display outputs (XRandR):"));
  EXPECT_THAT(result.output, HasSubstr("USB projectors (DLP LightCrafter 4500, 0451:6401):"));
  const StriaRun latency = RunStria("devices --measure-latency");
  EXPECT_EQ(latency.status, 2);
  EXPECT_THAT(latency.output, HasSubstr("needs the station. Add --rig station.yaml"));
}

TEST(CliTest, SimulateThenReconstructAPlaneMeetsTheAccuracyTargets) {
  const std::string folder = MakeTestFolder();
  const std::string session = folder + "/plane";
  StriaRun result = RunStria("simulate --scene plane --out " + session);
  ASSERT_EQ(result.status, 0) << result.output;
  result = RunStria("reconstruct " + session + " --out " + session + "/reconstruction --fit-plane");
  ASSERT_EQ(result.status, 0) << result.output;
  EXPECT_THAT(result.output, HasSubstr("coverage"));
  for (const char* file : {"cloud.ply", "depth.tiff", "gap.tiff", "u.png", "v.png", "confidence.png", "depth.png",
                           "report.json"}) {
    EXPECT_TRUE(fs::exists(session + "/reconstruction/" + file)) << file;
  }
  const std::string report = session + "/reconstruction/report.json";
  EXPECT_GE(ReportNumber(report, "coverage"), 0.99);
  EXPECT_LE(ReportNumber(report, "u_rms_px"), 0.1);
  EXPECT_LE(ReportNumber(report, "v_rms_px"), 0.1);
  EXPECT_LE(ReportNumber(report, "gross_error_rate"), 0.001);
  EXPECT_LE(ReportNumber(report, "depth_rms_mm"), 0.15);
}

TEST(CliTest, BadInputGivesExitTwoAndNamesTheFile) {
  const std::string folder = MakeTestFolder();
  StriaRun result = RunStria("reconstruct " + folder + "/no-such-session --out " + folder + "/out");
  EXPECT_EQ(result.status, 2) << result.output;
  EXPECT_THAT(result.output, HasSubstr("no-such-session"));

  result = RunStria("reconstruct");
  EXPECT_EQ(result.status, 2);
  EXPECT_THAT(result.output, HasSubstr("missing argument SESSION"));

  result = RunStria("simulate --scene plane --out " + folder + "/s --bogus 3");
  EXPECT_EQ(result.status, 2);
  EXPECT_THAT(result.output, HasSubstr("unknown flag --bogus"));

  result = RunStria("patterns --projector 10 --out " + folder + "/p");
  EXPECT_EQ(result.status, 2);
  EXPECT_THAT(result.output, HasSubstr("not a size like 1024x768"));

  result = RunStria("calibration import " + folder + "/none.xml --format opencv-stereo --camera-size 640x480 "
               "--projector-size 800x600 --out " + folder + "/c.yaml");
  EXPECT_EQ(result.status, 2);
  EXPECT_THAT(result.output, HasSubstr("none.xml"));
}

// A copy of the simulated station (no turntable of its own: the operator is asked to turn it) in `folder`, column
// codes only to keep the recordings short; returns its path.
std::string ColumnCodeStation(const std::string& folder) {
  const std::string station = folder + "/station.yaml";
  WriteFileAtomic(station, ReadFile(SourceDir() + "/config/station.sim.yaml") +
                               "patterns:\n  family: gray\n  params: {rows: \"false\"}\n");
  return station;
}

// `stria record --views` at a station whose table the operator turns: it asks before each view, `q` stops with
// the views recorded kept, and --resume goes on from the first view missing.
TEST(CliTest, RecordATurntableScanAsksBeforeEachView) {
  const std::string folder = MakeTestFolder();
  const std::string station = ColumnCodeStation(folder);
  WriteFileAtomic(folder + "/first.txt", "\nq\n");
  WriteFileAtomic(folder + "/rest.txt", "\n");
  const std::string record = "record --rig " + station + " --out " + folder + "/scan --views 2 --first-deg 10";
  StriaRun result = RunStria(record + " < " + folder + "/first.txt");
  ASSERT_EQ(result.status, 0) << result.output;
  EXPECT_THAT(result.output, HasSubstr("turn the turntable to 10.0 deg (view 1 of 2) and press Enter"));
  EXPECT_THAT(result.output, HasSubstr("turn the turntable to 190.0 deg (view 2 of 2)"));
  EXPECT_THAT(result.output, HasSubstr("the session holds 1 of 2 views; go on with the same command and --resume"));
  result = RunStria(record + " --resume < " + folder + "/rest.txt");
  ASSERT_EQ(result.status, 0) << result.output;
  EXPECT_THAT(result.output, HasSubstr("view 0 is recorded already"));
  EXPECT_EQ(CountOccurrences(result.output, "turn the turntable to"), 1u) << result.output;
  EXPECT_THAT(result.output, HasSubstr("stria calibrate-turntable --session BOARD"));
  const std::string manifest = ReadFile(folder + "/scan/session.yaml");
  EXPECT_THAT(manifest, HasSubstr("view: 1, timestamp_ns:"));
  EXPECT_THAT(manifest, HasSubstr("turntable_deg: 190}"));
  EXPECT_THAT(manifest, HasSubstr("status: complete"));
}

// `stria scan --rig`: the views are recorded at the station first (the same prompts, stop and --resume), and a
// session whose turntable axis is unknown is refused before any fusing, saying how to get the axis.
TEST(CliTest, ScanAtTheStationRecordsFirstAndNeedsTheAxis) {
  const std::string folder = MakeTestFolder();
  const std::string station = ColumnCodeStation(folder);
  WriteFileAtomic(folder + "/stop.txt", "q\n");
  WriteFileAtomic(folder + "/two.txt", "\n\n");
  const std::string scan = "scan --rig " + station + " --views 2 --out " + folder + "/scan";
  StriaRun result = RunStria(scan + " < " + folder + "/stop.txt");
  ASSERT_EQ(result.status, 0) << result.output;
  EXPECT_THAT(result.output, HasSubstr("0 views recorded into " + folder + "/scan/session (it holds 0 of 2)"));
  EXPECT_THAT(result.output, HasSubstr("go on with the same command and --resume"));
  result = RunStria(scan + " --resume < " + folder + "/two.txt");
  EXPECT_EQ(result.status, 2) << result.output;
  EXPECT_EQ(CountOccurrences(result.output, "turn the turntable to"), 2u) << result.output;
  EXPECT_THAT(result.output, HasSubstr(folder + "/scan/session: has no turntable axis"));
  EXPECT_THAT(result.output, HasSubstr("pass the axis file with --axis"));
  result = RunStria("scan --out " + folder + "/x");
  EXPECT_EQ(result.status, 2) << result.output;
  EXPECT_THAT(result.output, HasSubstr("needs --session (a recorded session) or --rig"));
}

TEST(CliTest, PatternsWritesTheSequenceForAnyProjectorSize) {
  const std::string folder = MakeTestFolder() + "/patterns";
  const StriaRun result = RunStria("patterns --projector 912x1140 --out " + folder);
  ASSERT_EQ(result.status, 0) << result.output;
  // 912 columns need 10 bits, 1140 rows 11: (10 + 11) * 2 + white + black.
  EXPECT_EQ(ListFiles(folder, {".png"}).size(), 44u);
  EXPECT_TRUE(fs::exists(folder + "/00_white.png"));
  EXPECT_TRUE(fs::exists(folder + "/02_col_b9.png"));
}

TEST(CliTest, ImportedPatternImagesReplayAsASessionWithoutCopying) {
  // The projector's own images, written in OpenCV order, stand in for a perfect camera looking at it.
  const std::string folder = MakeTestFolder();
  StriaRun result = RunStria("patterns --projector 64x48 --order opencv --out " + folder + "/images");
  ASSERT_EQ(result.status, 0) << result.output;
  result = RunStria("import --from opencv-graycode --images " + folder + "/images --projector 64x48 --out " + folder +
               "/session");
  ASSERT_EQ(result.status, 0) << result.output;
  EXPECT_FALSE(fs::exists(folder + "/session/frames"));
  EXPECT_THAT(ReadFile(folder + "/session/session.yaml"), HasSubstr("../images/"));

  // 128 columns need 7 bits, so 28 images are expected where the folder holds 26.
  result = RunStria("import --from opencv-graycode --images " + folder + "/images --projector 128x48 --out " + folder +
               "/session2");
  EXPECT_EQ(result.status, 2);
  EXPECT_THAT(result.output, HasSubstr("holds 26 images, but OpenCV's Gray code for a 128x48 projector has 28"));
}

// stria calibrate on a recorded session: bad input names the folder or the flag, and nothing is written.
TEST(CliTest, CalibrateSessionBadInput) {
  const std::string folder = MakeTestFolder();
  StriaRun result = RunStria("calibrate --session " + folder + "/none --board 9x7 --square 20 --out " + folder +
                              "/rig.yaml --non-interactive");
  EXPECT_EQ(result.status, 2) << result.output;
  EXPECT_THAT(result.output, HasSubstr(folder + "/none"));
  result = RunStria("calibrate --session " + folder + " --board 9by7 --square 20 --out " + folder +
                    "/rig.yaml --non-interactive");
  EXPECT_EQ(result.status, 2) << result.output;
  EXPECT_THAT(result.output, HasSubstr("'9by7' is not a board size"));
  EXPECT_FALSE(fs::exists(folder + "/rig.yaml"));
}

}  // namespace
}  // namespace stria
