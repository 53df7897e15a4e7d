#include "capture/session.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/camera.h"
#include "pattern/gray_code.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/test_util.h"

namespace stria {
namespace {

namespace fs = std::filesystem;
using testing::HasSubstr;
using testing::Not;

constexpr int kCameraWidth = 12;
constexpr int kCameraHeight = 9;
// 8x2 projector, column and row codes with inverses, white and black first: 2 + 2*3 + 2*1 patterns.
constexpr int kProjectorWidth = 8;
constexpr int kProjectorHeight = 2;
constexpr int kNumPatterns = 10;

PatternSequenceSpec SmallGraySpec() {
  GrayCodeOptions options;
  options.projector_width = kProjectorWidth;
  options.projector_height = kProjectorHeight;
  return ToSpec(options);
}

SessionManifest TestManifest(int bit_depth = 8, int channels = 1) {
  SessionManifest manifest;
  manifest.camera.id = "test camera";
  manifest.camera.width = kCameraWidth;
  manifest.camera.height = kCameraHeight;
  manifest.camera.bit_depth = bit_depth;
  manifest.camera.channels = channels;
  manifest.projector.id = "test projector";
  manifest.projector.width = kProjectorWidth;
  manifest.projector.height = kProjectorHeight;
  manifest.patterns = SmallGraySpec();
  return manifest;
}

cv::Mat RandomImage(const CameraInfo& camera, uint64_t seed) {
  const int depth = camera.bit_depth == 16 ? CV_16U : CV_8U;
  cv::Mat image(camera.height, camera.width, CV_MAKETYPE(depth, camera.channels));
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, camera.bit_depth == 16 ? 65536 : 256);
  return image;
}

bool Identical(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && cv::norm(a, b, cv::NORM_INF) == 0.0;
}

// 1-based line of the first line of `text` that contains `needle`, 0 when none does.
int LineOf(const std::string& text, const std::string& needle) {
  const size_t at = text.find(needle);
  if (at == std::string::npos) return 0;
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "'" << from << "' not in the manifest";
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// The patterns section a person would write for SmallGraySpec().
std::string PatternsYaml() {
  std::string yaml = "patterns:\n  family: gray\n";
  for (const auto& [key, value] : SmallGraySpec().params) yaml += "  " + key + ": " + value + "\n";
  return yaml;
}

// A manifest written by hand, with only the keys it needs.
std::string HandManifest(const std::string& frames) {
  return "stria_session: 1\n"
         "camera:\n"
         "  width: 12\n"
         "  height: 9\n"
         "  bit_depth: 8\n"
         "  channels: 1\n"
         "projector:\n"
         "  width: 8\n"
         "  height: 2\n" +
         PatternsYaml() + "frames:\n" + frames;
}

const std::string kTwoFrames =
    "  - {file: frames/a.png, pattern: 0}\n"
    "  - {file: frames/b.png, pattern: 1, view: 0}\n";

struct RecordedSession {
  std::map<std::pair<int, int>, cv::Mat> images;  // by (view, pattern)
  std::vector<std::pair<int, int>> order;          // (view, pattern) in recording order
};

// Writes every pattern of each view, in a shuffled order, and finishes the session.
RecordedSession RecordSession(const std::string& folder, const SessionManifest& manifest, int num_views) {
  RecordedSession recorded;
  SessionWriter writer(folder, manifest);
  for (int view = 0; view < num_views; ++view) {
    std::vector<int> patterns(kNumPatterns);
    std::iota(patterns.begin(), patterns.end(), 0);
    std::shuffle(patterns.begin(), patterns.end(), TestRng());
    for (const int pattern : patterns) {
      const cv::Mat image = RandomImage(manifest.camera, TestRng()());
      writer.AddFrame(pattern, image, view, 1000 * static_cast<int64_t>(recorded.order.size()), 30.0 * view);
      recorded.images[{view, pattern}] = image;
      recorded.order.emplace_back(view, pattern);
    }
  }
  writer.Finish();
  return recorded;
}

// A complete one-view session written with plain file writes (no fsync): a fixture for the reader's tests.
void WriteSessionFixture(const std::string& folder, SessionManifest manifest) {
  MakeDirectories(folder + "/frames");
  for (int pattern = 0; pattern < kNumPatterns; ++pattern) {
    std::vector<unsigned char> png;
    ASSERT_TRUE(cv::imencode(".png", RandomImage(manifest.camera, TestRng()()), png));
    FrameRecord frame;
    frame.file = "frames/f" + std::to_string(pattern) + ".png";
    frame.pattern = pattern;
    std::ofstream(folder + "/" + frame.file, std::ios::binary).write(reinterpret_cast<const char*>(png.data()),
                                                                     static_cast<std::streamsize>(png.size()));
    manifest.frames.push_back(frame);
  }
  manifest.status = SessionStatus::kComplete;
  std::ofstream(folder + "/session.yaml") << ManifestToYaml(manifest);
}

std::string FrameFile(const Session& session, int view, int pattern) {
  for (const FrameRecord& frame : session.manifest().frames) {
    if (frame.view == view && frame.pattern == pattern) return session.FramePath(frame);
  }
  ADD_FAILURE() << "no frame of view " << view << " pattern " << pattern;
  return {};
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream stream(path, std::ios::binary | std::ios::trunc);
  stream << bytes;
}

TEST(ManifestTest, YamlRoundTripKeepsEveryField) {
  SessionManifest manifest = TestManifest(16, 3);
  manifest.camera.id = "/dev/video0 (Logitech C920, serial 12: AB)";
  manifest.camera.exposure_us = 8333.25;
  manifest.camera.gain = 0.1;
  manifest.camera.pixel_format = "RGGB";
  manifest.projector.id = "null";
  manifest.status = SessionStatus::kPartial;
  manifest.status_reason = "camera unplugged: /dev/video0";
  manifest.ground_truth = "ground_truth";
  manifest.calibration = "../calib/rig.yaml";
  manifest.created = "2026-01-02T03:04:05Z";
  manifest.software = "stria 0.1.0";
  manifest.notes = "line one\nline two: with colon\n  - and a dash\n# hash";
  manifest.frames.push_back({"frames/v0_000_white.png", 0, 0, 1234567890123456789, 0.1});
  manifest.frames.push_back({"../images/my scan #2.png", 9, 7, -1, -359.875});

  const SessionManifest back = ParseManifest(ManifestToYaml(manifest), "memory");
  EXPECT_EQ(back.format_version, 1);
  EXPECT_EQ(back.status, SessionStatus::kPartial);
  EXPECT_EQ(back.status_reason, manifest.status_reason);
  EXPECT_EQ(back.ground_truth, manifest.ground_truth);
  EXPECT_EQ(back.calibration, manifest.calibration);
  EXPECT_EQ(back.created, manifest.created);
  EXPECT_EQ(back.software, manifest.software);
  EXPECT_EQ(back.notes, manifest.notes);
  EXPECT_EQ(back.camera.id, manifest.camera.id);
  EXPECT_EQ(back.camera.width, kCameraWidth);
  EXPECT_EQ(back.camera.height, kCameraHeight);
  EXPECT_EQ(back.camera.bit_depth, 16);
  EXPECT_EQ(back.camera.channels, 3);
  EXPECT_EQ(back.camera.pixel_format, "RGGB");
  EXPECT_EQ(ParseManifest(ManifestToYaml(TestManifest(16, 3)), "memory").camera.pixel_format, "");  // unknown
  EXPECT_EQ(back.camera.exposure_us, 8333.25);
  EXPECT_EQ(back.camera.gain, 0.1);  // exact: doubles are written in their shortest round-trip form
  EXPECT_EQ(back.projector.id, "null");
  EXPECT_EQ(back.projector.width, kProjectorWidth);
  EXPECT_EQ(back.projector.height, kProjectorHeight);
  EXPECT_EQ(back.patterns.family, "gray");
  EXPECT_EQ(back.patterns.params, manifest.patterns.params);
  ASSERT_EQ(back.frames.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back.frames[i].file, manifest.frames[i].file);
    EXPECT_EQ(back.frames[i].pattern, manifest.frames[i].pattern);
    EXPECT_EQ(back.frames[i].view, manifest.frames[i].view);
    EXPECT_EQ(back.frames[i].timestamp_ns, manifest.frames[i].timestamp_ns);
    EXPECT_EQ(back.frames[i].turntable_deg, manifest.frames[i].turntable_deg);
  }
}

TEST(ManifestTest, TurntableRoundTripsAndDefaultsToUnknown) {
  SessionManifest manifest = TestManifest(8, 1);
  EXPECT_FALSE(ParseManifest(ManifestToYaml(manifest), "memory").turntable.known);
  manifest.turntable.known = true;
  manifest.turntable.point_mm[0] = 1.5;
  manifest.turntable.point_mm[2] = 512.25;
  manifest.turntable.axis[2] = -0.3;
  manifest.turntable.has_plate = true;
  manifest.turntable.plate_z_mm = -49.5;
  const std::string yaml = ManifestToYaml(manifest);
  const SessionManifest back = ParseManifest(yaml, "memory");
  ASSERT_TRUE(back.turntable.known);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(back.turntable.point_mm[i], manifest.turntable.point_mm[i]);
    EXPECT_EQ(back.turntable.axis[i], manifest.turntable.axis[i]);
  }
  EXPECT_TRUE(back.turntable.has_plate);
  EXPECT_EQ(back.turntable.plate_z_mm, -49.5);
  // A zero axis names the key.
  const std::string zero = Replace(Replace(yaml, "axis_y: -1", "axis_y: 0"), "axis_z: -0.3", "axis_z: 0");
  EXPECT_THAT(InputErrorText([&] { ParseManifest(zero, "s.yaml"); }), HasSubstr("zero axis direction"));
}

TEST(ManifestTest, HandWrittenManifestGetsDefaults) {
  const SessionManifest manifest = ParseManifest(HandManifest(kTwoFrames), "hand.yaml");
  EXPECT_EQ(manifest.status, SessionStatus::kComplete);
  EXPECT_EQ(manifest.status_reason, "");
  EXPECT_EQ(manifest.camera.id, "unknown");
  EXPECT_EQ(manifest.camera.exposure_us, -1.0);
  EXPECT_EQ(manifest.camera.gain, -1.0);
  EXPECT_EQ(manifest.projector.id, "unknown");
  EXPECT_EQ(manifest.ground_truth, "");
  EXPECT_EQ(manifest.calibration, "");
  ASSERT_EQ(manifest.frames.size(), 2u);
  EXPECT_EQ(manifest.frames[1].file, "frames/b.png");
  EXPECT_EQ(manifest.frames[1].pattern, 1);
  EXPECT_EQ(manifest.frames[0].view, 0);
  EXPECT_EQ(manifest.frames[0].timestamp_ns, -1);
  EXPECT_EQ(manifest.frames[0].turntable_deg, 0.0);

  const std::string no_depth =
      Replace(Replace(HandManifest(kTwoFrames), "  bit_depth: 8\n", ""), "  channels: 1\n", "");
  const SessionManifest defaults = ParseManifest(no_depth, "hand.yaml");
  EXPECT_EQ(defaults.camera.bit_depth, 8);
  EXPECT_EQ(defaults.camera.channels, 1);
}

// The ```yaml blocks of a Markdown file.
std::vector<std::string> YamlBlocks(const std::string& markdown) {
  const std::string open = "```yaml\n";
  const std::string close = "```";
  std::vector<std::string> blocks;
  for (size_t at = markdown.find(open); at != std::string::npos; at = markdown.find(open, at)) {
    at += open.size();
    const size_t end = markdown.find(close, at);
    if (end == std::string::npos) break;
    blocks.push_back(markdown.substr(at, end - at));
    at = end;
  }
  return blocks;
}

TEST(ManifestTest, DocumentedExamplesParse) {
  const std::string doc_path = SourceDir() + "/docs/session-format.md";
  const std::vector<std::string> blocks = YamlBlocks(ReadFile(doc_path));
  ASSERT_EQ(blocks.size(), 2u);

  const SessionManifest full = ParseManifest(blocks[0], doc_path);
  EXPECT_EQ(full.status, SessionStatus::kComplete);
  EXPECT_EQ(full.camera.width, 1280);
  EXPECT_EQ(full.camera.bit_depth, 16);
  EXPECT_EQ(full.calibration, "ground_truth/calibration.yaml");
  ASSERT_EQ(NumPatterns(full.patterns), 12);  // 8x4 projector: 2 + 2 * 3 + 2 * 2
  ASSERT_EQ(full.frames.size(), 12u);
  for (int i = 0; i < 12; ++i) {
    const FrameRecord& frame = full.frames[static_cast<size_t>(i)];
    EXPECT_EQ(frame.pattern, i);
    char index[8];
    std::snprintf(index, sizeof(index), "%03d", i);
    EXPECT_EQ(frame.file, "frames/v0_" + std::string(index) + "_" + PatternName(full.patterns, i) + ".png");
  }

  const SessionManifest hand = ParseManifest(blocks[1], doc_path);
  EXPECT_EQ(hand.status, SessionStatus::kComplete);
  EXPECT_EQ(hand.camera.channels, 1);
  ASSERT_EQ(NumPatterns(hand.patterns), 12);  // axis_order omitted: columns_first by default
  for (int i = 0; i < 12; ++i) EXPECT_EQ(PatternName(hand.patterns, i), PatternName(full.patterns, i));
  ASSERT_EQ(hand.frames.size(), 12u);
  EXPECT_EQ(hand.frames[11].file, "../../images/IMG_0111.png");
  EXPECT_EQ(hand.frames[11].view, 0);
}

struct BadManifestCase {
  std::string name;
  std::string yaml;
  std::vector<std::string> expected;  // substrings of the message besides the file name
};

TEST(ManifestTest, BadManifestsNameFileLineKeyAndProblem) {
  const std::string where = "/data/s1/session.yaml";
  const std::string good = HandManifest(kTwoFrames);
  auto line = [](const std::string& yaml, const std::string& needle) {
    return "line " + std::to_string(LineOf(yaml, needle)) + ": ";
  };
  std::vector<BadManifestCase> cases;
  {
    const std::string yaml = Replace(good, "stria_session: 1", "stria_session: 2");
    cases.push_back({"format version", yaml, {"line 1: ", "unknown format version stria_session = 2"}});
  }
  cases.push_back({"no format key", Replace(good, "stria_session: 1\n", ""), {"key 'stria_session' is missing"}});
  {
    const std::string yaml = Replace(good, "  width: 12\n", "");
    cases.push_back({"camera width missing", yaml, {line(yaml, "  height: 9"), "key 'camera.width' is missing"}});
  }
  {
    const std::string yaml = Replace(good, "projector:\n  width: 8\n  height: 2\n", "");
    cases.push_back({"projector missing", yaml, {"key 'projector' is missing"}});
  }
  cases.push_back({"projector height missing", Replace(good, "  height: 2\n", ""),
                   {"key 'projector.height' is missing"}});
  {
    const std::string yaml = Replace(good, "  width: 12", "  width: abc");
    cases.push_back({"width not a number", yaml,
                     {line(yaml, "width: abc"), "key 'camera.width' is 'abc'; must be a positive integer"}});
  }
  cases.push_back({"width zero", Replace(good, "  width: 12", "  width: 0"), {"camera.width = 0; must be > 0"}});
  {
    const std::string yaml = Replace(good, "  bit_depth: 8", "  bit_depth: 12");
    cases.push_back(
        {"bit depth", yaml, {line(yaml, "bit_depth: 12"), "camera.bit_depth = 12; must be 8 or 16"}});
  }
  {
    const std::string yaml = Replace(good, "  channels: 1", "  channels: 2");
    cases.push_back({"channels", yaml, {line(yaml, "channels: 2"), "camera.channels = 2; must be 1 (grey) or 3"}});
  }
  {
    const std::string yaml = Replace(good, "family: gray", "family: sine");
    cases.push_back({"unknown family", yaml, {"key 'patterns' does not give a valid sequence", "'sine'"}});
  }
  {
    const std::string yaml = Replace(good, "projector_width: 8", "projector_width: wide");
    cases.push_back({"bad pattern parameter", yaml,
                     {"key 'patterns' does not give a valid sequence", "projector_width", "wide"}});
  }
  cases.push_back({"family missing", Replace(good, "  family: gray\n", ""), {"key 'patterns.family' is missing"}});
  {
    const std::string yaml = Replace(good, "{file: frames/b.png, pattern: 1", "{file: frames/b.png, pattern: 10");
    cases.push_back({"pattern past the sequence", yaml,
                     {line(yaml, "frames/b.png"), "frame 'frames/b.png' shows pattern 10",
                      "sequence has patterns 0 to 9"}});
  }
  {
    const std::string yaml = Replace(good, "{file: frames/a.png, pattern: 0", "{file: frames/a.png, pattern: -1");
    cases.push_back({"negative pattern", yaml, {line(yaml, "frames/a.png"), "shows pattern -1"}});
  }
  {
    const std::string yaml = Replace(good, "view: 0}", "view: -2}");
    cases.push_back({"negative view", yaml, {line(yaml, "view: -2"), "frame 'frames/b.png' has view -2"}});
  }
  {
    const std::string yaml = good + "  - {file: frames/c.png, pattern: 1}\n";
    cases.push_back({"duplicate frame", yaml,
                     {line(yaml, "frames/c.png"), "frame 'frames/c.png' repeats view 0, pattern 1",
                      "already listed at line " + std::to_string(LineOf(yaml, "frames/b.png"))}});
  }
  {
    const std::string yaml =
        Replace(good, "  - {file: frames/b.png, pattern: 1, view: 0}\n", "  - {file: frames/b.png, pattern: 1\n");
    cases.push_back({"malformed yaml", yaml, {"malformed YAML at line ", ", column "}});
  }
  {
    const std::string yaml = Replace(good, "  height: 9\n", "  height: 9\n    depth: 3\n");
    cases.push_back({"bad indentation", yaml,
                     {"malformed YAML at line " + std::to_string(LineOf(yaml, "depth: 3")) + ", column"}});
  }
  cases.push_back({"frames missing", Replace(good, "frames:\n" + kTwoFrames, ""), {"key 'frames' is missing"}});
  {
    const std::string yaml = Replace(good, "{file: frames/b.png, pattern: 1", "{pattern: 1");
    cases.push_back({"frame file missing", yaml, {line(yaml, "{pattern: 1"), "key 'frames[1].file' is missing"}});
  }
  cases.push_back({"frames not a list", Replace(good, "frames:\n" + kTwoFrames, "frames: 3\n"),
                   {"key 'frames' must be a list"}});
  cases.push_back({"bad status", "status: done\n" + good, {"line 1: ", "'complete' or 'partial'"}});
  {
    const std::string yaml = good + "camera:\n  width: 3\n";
    cases.push_back({"repeated key", yaml, {line(yaml, "camera:\n  width: 3"), "key 'camera' appears twice"}});
  }
  cases.push_back({"empty", "", {"the manifest is empty"}});
  cases.push_back({"not a map", "- 1\n- 2\n", {"the manifest must be a map of keys"}});

  for (const BadManifestCase& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string message = InputErrorText([&] { ParseManifest(c.yaml, where); });
    EXPECT_THAT(message, HasSubstr(where + ": "));
    for (const std::string& expected : c.expected) EXPECT_THAT(message, HasSubstr(expected));
  }
}

class SessionRoundTripTest : public testing::TestWithParam<std::pair<int, int>> {};

TEST_P(SessionRoundTripTest, FramesComeBackBitForBitThroughReadViewAndReplay) {
  const auto [bit_depth, channels] = GetParam();
  const std::string folder = MakeTestFolder() + "/session";
  const SessionManifest manifest = TestManifest(bit_depth, channels);
  const RecordedSession recorded = RecordSession(folder, manifest, 2);

  const Session session = Session::Open(folder);
  EXPECT_EQ(session.manifest().status, SessionStatus::kComplete);
  EXPECT_EQ(session.manifest().status_reason, "");
  EXPECT_EQ(session.manifest().camera.id, "test camera");
  EXPECT_EQ(session.manifest().patterns.params, manifest.patterns.params);
  EXPECT_THAT(session.manifest().software, HasSubstr("stria "));
  EXPECT_EQ(session.manifest().created.size(), std::string("2026-01-02T03:04:05Z").size());
  EXPECT_EQ(session.Views(), (std::vector<int>{0, 1}));
  for (const int view : {0, 1}) {
    const std::vector<cv::Mat> images = session.ReadView(view, "reading");
    ASSERT_EQ(images.size(), static_cast<size_t>(kNumPatterns));
    for (int pattern = 0; pattern < kNumPatterns; ++pattern) {
      EXPECT_TRUE(Identical(images[static_cast<size_t>(pattern)], recorded.images.at({view, pattern})))
          << "view " << view << " pattern " << pattern;
    }
  }
  for (const FrameRecord& frame : session.manifest().frames) {
    EXPECT_EQ(frame.turntable_deg, 30.0 * frame.view);
    EXPECT_EQ(frame.file.rfind("frames/v" + std::to_string(frame.view) + "_", 0), 0u) << frame.file;
  }

  ReplayCamera camera(session, 1);
  EXPECT_EQ(camera.Info().width, kCameraWidth);
  EXPECT_EQ(camera.Info().bit_depth, bit_depth);
  EXPECT_EQ(camera.Info().channels, channels);
  int64_t sequence = 0;
  for (size_t i = 0; i < recorded.order.size(); ++i) {
    if (recorded.order[i].first != 1) continue;
    const CapturedFrame frame = camera.Next();
    EXPECT_TRUE(Identical(frame.image, recorded.images.at(recorded.order[i]))) << "replayed frame " << sequence;
    EXPECT_EQ(frame.timestamp_ns, 1000 * static_cast<int64_t>(i));
    EXPECT_EQ(frame.sequence, sequence++);
  }
  EXPECT_EQ(sequence, kNumPatterns);
  EXPECT_EQ(InputErrorText([&] { camera.Next(); }).rfind(folder + ": replay has no more frames", 0), 0u);
  EXPECT_THAT(InputErrorText([&] { ReplayCamera(session, 5); }), HasSubstr("has no frames of view 5"));
}

INSTANTIATE_TEST_SUITE_P(DepthsAndChannels, SessionRoundTripTest,
                         testing::Values(std::make_pair(8, 1), std::make_pair(16, 1), std::make_pair(8, 3),
                                         std::make_pair(16, 3)));

TEST(SessionTest, FrameFilesAreNamedByViewPatternIndexAndName) {
  const std::string folder = MakeTestFolder();
  SessionWriter writer(folder, TestManifest());
  writer.AddFrame(3, RandomImage(writer.manifest().camera, 1), 2);
  // Pattern 3 of [white, black, col_b2, col_b2_inv, ...].
  EXPECT_EQ(writer.manifest().frames.at(0).file, "frames/v2_003_col_b2_inv.png");
  EXPECT_TRUE(fs::is_regular_file(folder + "/frames/v2_003_col_b2_inv.png"));
  writer.Abort("test done");
}

TEST(SessionTest, ReplaysThirdPartyImagesThroughRelativePaths) {
  const std::string root = MakeTestFolder();
  MakeDirectories(root + "/images");
  const std::string folder = root + "/sessions/scan1";
  MakeDirectories(folder);
  CameraInfo camera;
  camera.width = kCameraWidth;
  camera.height = kCameraHeight;
  std::vector<cv::Mat> images;
  std::string frames;
  for (int pattern = 0; pattern < kNumPatterns; ++pattern) {
    images.push_back(RandomImage(camera, TestRng()()));
    const std::string name = "IMG_" + std::to_string(100 + pattern) + ".png";
    WritePng(root + "/images/" + name, images.back());
    frames += "  - {file: ../../images/" + name + ", pattern: " + std::to_string(pattern) + "}\n";
  }
  WriteFileAtomic(folder + "/session.yaml", HandManifest(frames));

  const Session session = Session::Open(folder);
  EXPECT_EQ(session.manifest().status, SessionStatus::kComplete);
  EXPECT_EQ(session.FramePath(session.manifest().frames[0]), folder + "/../../images/IMG_100.png");
  const std::vector<cv::Mat> read = session.ReadView(0);
  ASSERT_EQ(read.size(), images.size());
  for (size_t i = 0; i < images.size(); ++i) EXPECT_TRUE(Identical(read[i], images[i])) << "pattern " << i;
  ReplayCamera replay(session, 0);
  for (size_t i = 0; i < images.size(); ++i) EXPECT_TRUE(Identical(replay.Next().image, images[i]));
}

TEST(SessionTest, OpenReportsAMissingFrameFileAndItsPattern) {
  const std::string folder = MakeTestFolder() + "/session";
  WriteSessionFixture(folder, TestManifest());
  const std::string missing = FrameFile(Session::Open(folder), 0, 5);
  fs::remove(missing);
  const std::string message = InputErrorText([&] { Session::Open(folder); });
  EXPECT_THAT(message, HasSubstr(missing + ": frame file is missing"));
  EXPECT_THAT(message, HasSubstr("view 0, pattern 5 " + PatternName(SmallGraySpec(), 5)));
}

TEST(SessionTest, OpenReportsAMissingFolderOrManifest) {
  const std::string folder = MakeTestFolder();
  EXPECT_THAT(InputErrorText([&] { Session::Open(folder + "/nowhere"); }),
              HasSubstr(folder + "/nowhere: session folder does not exist"));
  EXPECT_THAT(InputErrorText([&] { Session::Open(folder); }),
              HasSubstr(folder + "/session.yaml: session manifest is missing"));
  WriteFileAtomic(folder + "/session.yaml", "stria_session: 1\ncamera: [\n");
  EXPECT_THAT(InputErrorText([&] { Session::Open(folder); }),
              HasSubstr(folder + "/session.yaml: malformed YAML at line 3"));
}

// Records a one-view session, replaces pattern 4's file by `bytes`, and returns ReadView's message.
std::string ReadViewErrorAfterReplacingFrame(const std::string& bytes, std::string* frame_path) {
  const std::string folder = MakeTestFolder() + "/session";
  WriteSessionFixture(folder, TestManifest());
  *frame_path = FrameFile(Session::Open(folder), 0, 4);
  WriteBytes(*frame_path, bytes);
  const Session session = Session::Open(folder);
  return InputErrorText([&] { session.ReadView(0); });
}

std::string PngBytes(const cv::Mat& image) {
  const std::string path = (fs::temp_directory_path() / "stria_capture_test_png_bytes.png").string();
  WritePng(path, image);
  const std::string bytes = ReadFile(path);
  fs::remove(path);
  return bytes;
}

TEST(SessionTest, ReadViewReportsATruncatedPng) {
  CameraInfo camera;
  camera.width = kCameraWidth;
  camera.height = kCameraHeight;
  const std::string png = PngBytes(RandomImage(camera, 7));
  std::string path;
  const std::string message = ReadViewErrorAfterReplacingFrame(png.substr(0, png.size() / 2), &path);
  EXPECT_THAT(message, HasSubstr(path + ": image is unreadable or truncated"));
}

TEST(SessionTest, ReadViewReportsAnUnreadablePng) {
  std::string garbage(600, '\0');
  for (char& c : garbage) c = static_cast<char>(TestRng()() & 0xff);
  std::string path;
  const std::string message = ReadViewErrorAfterReplacingFrame(garbage, &path);
  EXPECT_THAT(message, HasSubstr(path + ": image is unreadable or truncated"));
}

TEST(SessionTest, ReadViewReportsAWrongSize) {
  std::string path;
  const std::string message = ReadViewErrorAfterReplacingFrame(PngBytes(cv::Mat(4, 5, CV_8UC1, cv::Scalar(3))), &path);
  EXPECT_THAT(message, HasSubstr(path + ": image is 5x4, expected 12x9"));
}

TEST(SessionTest, ReadViewReportsAWrongBitDepthOrChannels) {
  std::string path;
  const std::string depth =
      ReadViewErrorAfterReplacingFrame(PngBytes(cv::Mat(kCameraHeight, kCameraWidth, CV_16UC1, cv::Scalar(3))), &path);
  EXPECT_THAT(depth, HasSubstr(path + ": image has 16-bit samples, expected 8-bit"));
  const std::string channels =
      ReadViewErrorAfterReplacingFrame(PngBytes(cv::Mat(kCameraHeight, kCameraWidth, CV_8UC3, cv::Scalar(3))), &path);
  EXPECT_THAT(channels, HasSubstr(path + ": image has 3 channels, expected 1"));
}

TEST(SessionWriterTest, RecordingSessionIsPartialOnDiskUntilFinished) {
  const std::string folder = MakeTestFolder();
  SessionWriter writer(folder, TestManifest());
  const auto on_disk = [&] { return ParseManifest(ReadFile(folder + "/session.yaml"), "session.yaml"); };
  EXPECT_EQ(on_disk().status, SessionStatus::kPartial);
  EXPECT_EQ(on_disk().status_reason, "recording in progress");
  EXPECT_TRUE(on_disk().frames.empty());
  for (int pattern = 0; pattern < kNumPatterns; ++pattern) {
    writer.AddFrame(pattern, RandomImage(writer.manifest().camera, static_cast<uint64_t>(pattern) + 1));
    EXPECT_EQ(on_disk().frames.size(), static_cast<size_t>(pattern) + 1);
    EXPECT_EQ(on_disk().status, SessionStatus::kPartial);
  }
  writer.Finish();
  EXPECT_EQ(on_disk().status, SessionStatus::kComplete);
  EXPECT_EQ(on_disk().status_reason, "");
  EXPECT_FALSE(fs::exists(folder + "/session.yaml.tmp"));
}

// The empty-scene capture: written beside the frames, listed under `empty_scene`, read back by pattern; not
// required by Finish; a repeated pattern or a missing file is reported by name.
TEST(SessionWriterTest, EmptySceneFramesRoundTrip) {
  const std::string folder = MakeTestFolder();
  SessionWriter writer(folder, TestManifest());
  for (int pattern = 0; pattern < kNumPatterns; ++pattern) {
    writer.AddFrame(pattern, RandomImage(writer.manifest().camera, static_cast<uint64_t>(pattern) + 1));
  }
  const cv::Mat white = RandomImage(writer.manifest().camera, 101);
  writer.AddEmptySceneFrame(0, white);
  writer.Finish();
  const Session session = Session::Open(folder);
  ASSERT_EQ(session.manifest().empty_scene.size(), 1u);
  EXPECT_EQ(session.manifest().empty_scene[0].file, "frames/empty_000_" + PatternName(session.manifest().patterns, 0) +
                                                        ".png");
  const std::vector<cv::Mat> empty = session.ReadEmptyScene();
  ASSERT_EQ(empty.size(), static_cast<size_t>(kNumPatterns));
  EXPECT_EQ(cv::norm(empty[0], white, cv::NORM_INF), 0);
  for (int pattern = 1; pattern < kNumPatterns; ++pattern) EXPECT_TRUE(empty[static_cast<size_t>(pattern)].empty());
  EXPECT_EQ(session.Views(), std::vector<int>{0});  // the empty scene is not a view

  const std::string yaml = ReadFile(folder + "/session.yaml");
  const std::string twice =
      Replace(yaml, "  - {file: frames/empty_000", "  - {file: a.png, pattern: 0}\n  - {file: frames/empty_000");
  EXPECT_THAT(InputErrorText([&] { ParseManifest(twice, "s.yaml"); }),
              HasSubstr("empty-scene frame 'frames/empty_000"));
  fs::remove(folder + "/" + session.manifest().empty_scene[0].file);
  EXPECT_THAT(InputErrorText([&] { Session::Open(folder); }),
              HasSubstr("empty-scene frame file is missing (pattern 0"));
}

TEST(SessionWriterTest, UnfinishedSessionOpensPartialAndNamesTheMissingPattern) {
  const std::string folder = MakeTestFolder();
  std::vector<cv::Mat> written;
  {
    SessionWriter writer(folder, TestManifest());
    for (int pattern = 0; pattern < 6; ++pattern) {
      written.push_back(RandomImage(writer.manifest().camera, TestRng()()));
      writer.AddFrame(pattern, written.back());
    }
  }
  const Session session = Session::Open(folder);
  EXPECT_EQ(session.manifest().status, SessionStatus::kPartial);
  EXPECT_EQ(session.manifest().status_reason, "writer closed before Finish");
  ASSERT_EQ(session.manifest().frames.size(), 6u);
  for (const FrameRecord& frame : session.manifest().frames) {
    EXPECT_TRUE(Identical(ReadImage(session.FramePath(frame)), written.at(static_cast<size_t>(frame.pattern))));
  }
  const std::string message = InputErrorText([&] { session.ReadView(0); });
  EXPECT_THAT(message, HasSubstr(folder + "/session.yaml: view 0 has no frame of pattern 6 (" +
                                 PatternName(SmallGraySpec(), 6) + ")"));
  EXPECT_THAT(message, HasSubstr("the session is partial: writer closed before Finish"));
  EXPECT_THAT(message, HasSubstr("Re-record view 0"));
  EXPECT_THAT(InputErrorText([&] { session.ReadView(3); }), HasSubstr("has no frames of view 3"));
}

TEST(SessionWriterTest, FinishRequiresEveryPatternOfEveryViewAndAbortKeepsTheReason) {
  const std::string folder = MakeTestFolder();
  SessionWriter writer(folder, TestManifest());
  EXPECT_THAT(InputErrorText([&] { writer.Finish(); }), HasSubstr("the session has no frames"));
  for (int view = 0; view < 2; ++view) {
    for (int pattern = 0; pattern < kNumPatterns; ++pattern) {
      if (view == 1 && pattern == 2) continue;
      writer.AddFrame(pattern, RandomImage(writer.manifest().camera, 3), view);
    }
  }
  const std::string message = InputErrorText([&] { writer.Finish(); });
  EXPECT_THAT(message, HasSubstr(folder + ": 1 frame is missing: view 1 pattern 2 (" +
                                 PatternName(SmallGraySpec(), 2) + ")"));
  writer.Abort("camera unplugged: /dev/video0");
  const Session session = Session::Open(folder);
  EXPECT_EQ(session.manifest().status, SessionStatus::kPartial);
  EXPECT_EQ(session.manifest().status_reason, "camera unplugged: /dev/video0");
  EXPECT_EQ(session.manifest().frames.size(), static_cast<size_t>(2 * kNumPatterns - 1));
  EXPECT_EQ(session.ReadView(0).size(), static_cast<size_t>(kNumPatterns));
  EXPECT_THAT(InputErrorText([&] { session.ReadView(1); }), HasSubstr("view 1 has no frame of pattern 2"));
}

TEST(SessionWriterTest, AddFrameRejectsImagesThatDoNotMatchTheCamera) {
  const std::string folder = MakeTestFolder();
  SessionWriter writer(folder, TestManifest());
  const CameraInfo& camera = writer.manifest().camera;
  EXPECT_THROW(writer.AddFrame(0, cv::Mat(kCameraHeight, kCameraWidth + 1, CV_8UC1)), InternalError);
  EXPECT_THROW(writer.AddFrame(0, cv::Mat(kCameraHeight, kCameraWidth, CV_16UC1)), InternalError);
  EXPECT_THROW(writer.AddFrame(0, cv::Mat(kCameraHeight, kCameraWidth, CV_8UC3)), InternalError);
  EXPECT_THROW(writer.AddFrame(kNumPatterns, RandomImage(camera, 1)), InternalError);
  EXPECT_THROW(writer.AddFrame(0, RandomImage(camera, 1), -1), InternalError);
  writer.AddFrame(0, RandomImage(camera, 1));
  EXPECT_THROW(writer.AddFrame(0, RandomImage(camera, 2)), InternalError);
  EXPECT_EQ(writer.manifest().frames.size(), 1u);
  writer.Abort("test done");
  EXPECT_THROW(writer.AddFrame(1, RandomImage(camera, 1)), InternalError);
}

TEST(SessionWriterTest, RefusesAnExistingSessionUnlessOverwriteAndThenKeepsOtherFiles) {
  const std::string folder = MakeTestFolder();
  RecordSession(folder, TestManifest(), 1);
  const std::string old_frame = FrameFile(Session::Open(folder), 0, 0);
  WriteFileAtomic(folder + "/notes.txt", "keep me");
  MakeDirectories(folder + "/ground_truth");
  WriteFileAtomic(folder + "/ground_truth/u.tiff", "keep me too");

  EXPECT_THAT(InputErrorText([&] { SessionWriter(folder, TestManifest()); }),
              HasSubstr(folder + ": already holds a session"));
  EXPECT_TRUE(fs::exists(old_frame));

  SessionWriter writer(folder, TestManifest(16, 1), /*overwrite=*/true);
  EXPECT_FALSE(fs::exists(old_frame));
  EXPECT_TRUE(fs::is_empty(folder + "/frames"));
  EXPECT_EQ(ReadFile(folder + "/notes.txt"), "keep me");
  EXPECT_EQ(ReadFile(folder + "/ground_truth/u.tiff"), "keep me too");
  const SessionManifest on_disk = ParseManifest(ReadFile(folder + "/session.yaml"), "session.yaml");
  EXPECT_EQ(on_disk.camera.bit_depth, 16);
  EXPECT_TRUE(on_disk.frames.empty());
  writer.Abort("test done");
}

TEST(SessionWriterTest, FramesFolderWithoutManifestCountsAsASession) {
  const std::string folder = MakeTestFolder();
  MakeDirectories(folder + "/frames");
  WriteFileAtomic(folder + "/frames/v0_000_white.png", "stale");
  EXPECT_THAT(InputErrorText([&] { SessionWriter(folder, TestManifest()); }), HasSubstr("already holds a session"));
}

// The image the crash test's writer records for (view, pattern).
cv::Mat CrashImage(int view, int pattern) {
  CameraInfo camera;
  camera.width = kCameraWidth;
  camera.height = kCameraHeight;
  camera.bit_depth = 16;
  return RandomImage(camera, 1 + static_cast<uint64_t>(view * kNumPatterns + pattern));
}

// Child process: records views until killed, writing one byte to `signal_fd` after each frame.
[[noreturn]] void RecordUntilKilled(const std::string& folder, int signal_fd) {
  constexpr unsigned kSafetyAlarmS = 20;
  alarm(kSafetyAlarmS);
  try {
    SessionWriter writer(folder, TestManifest(16, 1));
    for (int view = 0;; ++view) {
      for (int pattern = 0; pattern < kNumPatterns; ++pattern) {
        writer.AddFrame(pattern, CrashImage(view, pattern), view, view * kNumPatterns + pattern);
        const char byte = 'f';
        if (write(signal_fd, &byte, 1) != 1) _exit(2);
      }
    }
  } catch (...) {
    _exit(3);
  }
}

TEST(SessionCrashTest, KilledWriterLeavesAValidPartialSession) {
  constexpr int kRuns = 6;
  const std::string root = MakeTestFolder();
  for (int run = 0; run < kRuns; ++run) {
    SCOPED_TRACE("run " + std::to_string(run));
    const std::string folder = root + "/run" + std::to_string(run);
    int fds[2];
    ASSERT_EQ(pipe(fds), 0);
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      close(fds[0]);
      RecordUntilKilled(folder, fds[1]);
    }
    close(fds[1]);
    const int frames_to_wait = 1 + 3 * run;
    int frames_seen = 0;
    char byte;
    while (frames_seen < frames_to_wait && read(fds[0], &byte, 1) == 1) ++frames_seen;
    // Kill at a different moment of the next frame's write in each run.
    std::this_thread::sleep_for(std::chrono::microseconds(TestRng()() % 3000));
    kill(child, SIGKILL);
    int status = 0;
    ASSERT_EQ(waitpid(child, &status, 0), child);
    close(fds[0]);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the writer ended by itself with status " << WEXITSTATUS(status);
    ASSERT_EQ(frames_seen, frames_to_wait);

    const Session session = Session::Open(folder);
    EXPECT_EQ(session.manifest().status, SessionStatus::kPartial);
    EXPECT_EQ(session.manifest().status_reason, "recording in progress");
    const std::vector<FrameRecord>& frames = session.manifest().frames;
    EXPECT_GE(frames.size(), static_cast<size_t>(frames_seen));
    for (size_t i = 0; i < frames.size(); ++i) {
      const FrameRecord& frame = frames[i];
      EXPECT_EQ(frame.view * kNumPatterns + frame.pattern, static_cast<int>(i)) << frame.file;
      EXPECT_THAT(frame.file, Not(HasSubstr(".tmp")));
      EXPECT_TRUE(fs::is_regular_file(session.FramePath(frame))) << frame.file;
      EXPECT_TRUE(Identical(ReadImage(session.FramePath(frame), {kCameraWidth, kCameraHeight, 16, 1}),
                            CrashImage(frame.view, frame.pattern)))
          << frame.file;
    }
  }
}

}  // namespace
}  // namespace stria
