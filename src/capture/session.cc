#include "capture/session.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <type_traits>
#include <utility>

#include <yaml-cpp/yaml.h>

#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/logging.h"
#include "util/time_util.h"

namespace stria {
namespace {

namespace fs = std::filesystem;

constexpr int kFormatVersion = 1;
constexpr const char* kFormatKey = "stria_session";
constexpr const char* kFramesFolder = "frames";
constexpr const char* kFixManifest = "Fix the manifest (docs/session-format.md) and try again";
constexpr const char* kRecordingReason = "recording in progress";
constexpr const char* kClosedReason = "writer closed before Finish";
constexpr int kMaxMissingListed = 5;

std::string Quoted(const std::string& text) { return "'" + text + "'"; }

int Line(const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  return mark.is_null() ? 0 : mark.line + 1;
}

[[noreturn]] void ThrowManifestError(const std::string& where, const YAML::Node& node,
                                     const std::string& problem) {
  const int line = Line(node);
  ThrowInputError(where, (line > 0 ? "line " + std::to_string(line) + ": " : std::string()) + problem,
                  kFixManifest);
}

// Reads a YAML scalar as T, or throws naming the key, its text and the expected kind.
template <typename T>
T Convert(const YAML::Node& node, const std::string& key, const std::string& where, const char* kind) {
  if (!node.IsScalar()) ThrowManifestError(where, node, "key " + Quoted(key) + " must be " + kind);
  try {
    return node.as<T>();
  } catch (const YAML::BadConversion&) {
    ThrowManifestError(where, node, "key " + Quoted(key) + " is " + Quoted(node.Scalar()) + "; must be " + kind);
  }
}

// One YAML map of the manifest: rejects repeated keys, converts values with messages naming the dotted key
// path and the line, and warns about keys nobody asked for (typos, fields of a newer format).
class MapReader {
 public:
  MapReader(const YAML::Node& node, std::string path, const std::string& where)
      : node_(node), path_(std::move(path)), where_(where) {
    if (!node_.IsMap()) {
      ThrowManifestError(where_, node_,
                         (path_.empty() ? std::string("the manifest") : "key " + Quoted(path_)) +
                             " must be a map of keys");
    }
    std::map<std::string, int> lines;
    for (const auto& entry : node_) {
      const std::string key = entry.first.Scalar();
      const auto [first, inserted] = lines.emplace(key, Line(entry.first));
      if (!inserted) {
        ThrowManifestError(where_, entry.first,
                           "key " + Quoted(KeyPath(key)) + " appears twice (first at line " +
                               std::to_string(first->second) + ")");
      }
    }
  }

  std::string KeyPath(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

  // Throws at the line of `key`'s value, or of this map when the key is absent.
  [[noreturn]] void Fail(const std::string& key, const std::string& problem) const {
    const YAML::Node value = node_[key];
    ThrowManifestError(where_, value.IsDefined() ? value : node_, problem);
  }

  YAML::Node Find(const std::string& key) {
    known_.insert(key);
    return node_[key];
  }

  YAML::Node Require(const std::string& key) {
    YAML::Node value = Find(key);
    if (!value.IsDefined()) Fail(key, "key " + Quoted(KeyPath(key)) + " is missing");
    return value;
  }

  template <typename T>
  T Required(const std::string& key, const char* kind) {
    return Convert<T>(Require(key), KeyPath(key), where_, kind);
  }

  int RequiredPositiveInt(const std::string& key) {
    const int number = Required<int>(key, "a positive integer");
    if (number <= 0) Fail(key, KeyPath(key) + " = " + std::to_string(number) + "; must be > 0");
    return number;
  }

  template <typename T>
  T Optional(const std::string& key, T fallback, const char* kind) {
    const YAML::Node value = Find(key);
    if (!value.IsDefined() || value.IsNull()) return fallback;
    const T result = Convert<T>(value, KeyPath(key), where_, kind);
    if constexpr (std::is_floating_point_v<T>) {
      if (!std::isfinite(result)) Fail(key, "key " + Quoted(KeyPath(key)) + " is not a finite number");
    }
    return result;
  }

  void WarnAboutUnknownKeys() const {
    for (const auto& entry : node_) {
      const std::string key = entry.first.Scalar();
      if (known_.count(key) == 0) {
        STRIA_LOG(Warning) << where_ << ": line " << Line(entry.first) << ": unknown key "
                           << Quoted(KeyPath(key)) << " ignored";
      }
    }
  }

  const YAML::Node& node() const { return node_; }

 private:
  YAML::Node node_;
  std::string path_;
  const std::string& where_;
  std::set<std::string> known_;
};

std::string StatusName(SessionStatus status) {
  return status == SessionStatus::kComplete ? "complete" : "partial";
}

SessionStatus ParseStatus(MapReader& top) {
  const std::string text = top.Optional<std::string>("status", "complete", "a string");
  if (text == "complete") return SessionStatus::kComplete;
  if (text == "partial") return SessionStatus::kPartial;
  top.Fail("status", "key 'status' is " + Quoted(text) + "; must be 'complete' or 'partial'");
}

CameraInfo ParseCamera(MapReader& reader) {
  CameraInfo camera;
  camera.id = reader.Optional<std::string>("id", camera.id, "a string");
  camera.width = reader.RequiredPositiveInt("width");
  camera.height = reader.RequiredPositiveInt("height");
  camera.bit_depth = reader.Optional<int>("bit_depth", camera.bit_depth, "an integer");
  if (camera.bit_depth != 8 && camera.bit_depth != 16) {
    reader.Fail("bit_depth", "camera.bit_depth = " + std::to_string(camera.bit_depth) + "; must be 8 or 16");
  }
  camera.channels = reader.Optional<int>("channels", camera.channels, "an integer");
  if (camera.channels != 1 && camera.channels != 3) {
    reader.Fail("channels",
                "camera.channels = " + std::to_string(camera.channels) + "; must be 1 (grey) or 3 (BGR)");
  }
  camera.pixel_format = reader.Optional<std::string>("pixel_format", camera.pixel_format, "a string");
  camera.exposure_us = reader.Optional<double>("exposure_us", camera.exposure_us, "a number");
  camera.gain = reader.Optional<double>("gain", camera.gain, "a number");
  reader.WarnAboutUnknownKeys();
  return camera;
}

ProjectorInfo ParseProjector(MapReader& reader) {
  ProjectorInfo projector;
  projector.id = reader.Optional<std::string>("id", projector.id, "a string");
  projector.width = reader.RequiredPositiveInt("width");
  projector.height = reader.RequiredPositiveInt("height");
  reader.WarnAboutUnknownKeys();
  return projector;
}

PatternSequenceSpec ParsePatterns(MapReader& reader, const std::string& where) {
  PatternSequenceSpec spec;
  spec.family = reader.Required<std::string>("family", "a string");
  for (const auto& entry : reader.node()) {
    const std::string key = entry.first.Scalar();
    if (key == "family") continue;
    if (!entry.second.IsScalar()) {
      ThrowManifestError(where, entry.second.IsDefined() && !entry.second.IsNull() ? entry.second : entry.first,
                         "key " + Quoted(reader.KeyPath(key)) + " must have a single value (a number or a word)");
    }
    spec.params[key] = entry.second.Scalar();
  }
  return spec;
}

int CheckedNumPatterns(const PatternSequenceSpec& spec, const YAML::Node& node, const std::string& where) {
  try {
    return NumPatterns(spec);
  } catch (const InputError& e) {
    ThrowManifestError(where, node, std::string("key 'patterns' does not give a valid sequence: ") + e.what());
  }
}

std::vector<FrameRecord> ParseFrames(const YAML::Node& node, const PatternSequenceSpec& patterns,
                                     int num_patterns, const std::string& where) {
  std::vector<FrameRecord> frames;
  if (node.IsNull()) return frames;
  if (!node.IsSequence()) {
    ThrowManifestError(where, node, "key 'frames' must be a list of {file, pattern, view, ...} entries");
  }
  std::map<std::pair<int, int>, int> line_of_view_pattern;
  for (size_t i = 0; i < node.size(); ++i) {
    const YAML::Node entry = node[i];
    MapReader reader(entry, "frames[" + std::to_string(i) + "]", where);
    FrameRecord frame;
    frame.file = reader.Required<std::string>("file", "a file path");
    if (frame.file.empty()) reader.Fail("file", "key " + Quoted(reader.KeyPath("file")) + " is empty");
    frame.pattern = reader.Required<int>("pattern", "an integer");
    if (frame.pattern < 0 || frame.pattern >= num_patterns) {
      reader.Fail("pattern", "frame " + Quoted(frame.file) + " shows pattern " + std::to_string(frame.pattern) +
                                 ", but the '" + patterns.family + "' sequence has patterns 0 to " +
                                 std::to_string(num_patterns - 1));
    }
    frame.view = reader.Optional<int>("view", frame.view, "an integer");
    if (frame.view < 0) {
      reader.Fail("view", "frame " + Quoted(frame.file) + " has view " + std::to_string(frame.view) +
                              "; views are numbered from 0");
    }
    frame.timestamp_ns = reader.Optional<int64_t>("timestamp_ns", frame.timestamp_ns, "an integer");
    frame.turntable_deg = reader.Optional<double>("turntable_deg", frame.turntable_deg, "a number");
    reader.WarnAboutUnknownKeys();
    const auto [first, inserted] = line_of_view_pattern.emplace(std::pair(frame.view, frame.pattern), Line(entry));
    if (!inserted) {
      ThrowManifestError(where, entry,
                         "frame " + Quoted(frame.file) + " repeats view " + std::to_string(frame.view) +
                             ", pattern " + std::to_string(frame.pattern) + " (" +
                             PatternName(patterns, frame.pattern) + ") already listed at line " +
                             std::to_string(first->second));
    }
    frames.push_back(std::move(frame));
  }
  return frames;
}

// The `empty_scene` list: {file, pattern} entries, each pattern at most once.
std::vector<FrameRecord> ParseEmptyScene(const YAML::Node& node, const PatternSequenceSpec& patterns,
                                         int num_patterns, const std::string& where) {
  std::vector<FrameRecord> frames;
  if (!node.IsDefined() || node.IsNull()) return frames;
  if (!node.IsSequence()) {
    ThrowManifestError(where, node, "key 'empty_scene' must be a list of {file, pattern} entries");
  }
  std::map<int, int> line_of_pattern;
  for (size_t i = 0; i < node.size(); ++i) {
    const YAML::Node entry = node[i];
    MapReader reader(entry, "empty_scene[" + std::to_string(i) + "]", where);
    FrameRecord frame;
    frame.file = reader.Required<std::string>("file", "a file path");
    if (frame.file.empty()) reader.Fail("file", "key " + Quoted(reader.KeyPath("file")) + " is empty");
    frame.pattern = reader.Required<int>("pattern", "an integer");
    if (frame.pattern < 0 || frame.pattern >= num_patterns) {
      reader.Fail("pattern", "empty-scene frame " + Quoted(frame.file) + " shows pattern " +
                                 std::to_string(frame.pattern) + ", but the '" + patterns.family +
                                 "' sequence has patterns 0 to " + std::to_string(num_patterns - 1));
    }
    reader.WarnAboutUnknownKeys();
    const auto [first, inserted] = line_of_pattern.emplace(frame.pattern, Line(entry));
    if (!inserted) {
      ThrowManifestError(where, entry,
                         "empty-scene frame " + Quoted(frame.file) + " repeats pattern " +
                             std::to_string(frame.pattern) + " already listed at line " +
                             std::to_string(first->second));
    }
    frames.push_back(std::move(frame));
  }
  return frames;
}

// Doubles in their shortest exact form ("0.1", not "0.10000000000000001").
std::string DoubleText(double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

// Keeps pattern names safe as parts of file names.
std::string FileNamePart(const std::string& name) {
  std::string part = name;
  for (char& c : part) {
    const bool safe = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
                      c == '_';
    if (!safe) c = '_';
  }
  return part;
}

std::string FrameFileName(int view, int pattern, const std::string& pattern_name) {
  char index[16];
  std::snprintf(index, sizeof(index), "%03d", pattern);
  return std::string(kFramesFolder) + "/v" + std::to_string(view) + "_" + index + "_" + FileNamePart(pattern_name) +
         ".png";
}

int BitDepthOf(const cv::Mat& image) {
  switch (image.depth()) {
    case CV_8U: return 8;
    case CV_16U: return 16;
    default: return -1;
  }
}

// Per view, which patterns have a frame.
std::map<int, std::vector<bool>> Coverage(const std::vector<FrameRecord>& frames, int num_patterns) {
  std::map<int, std::vector<bool>> coverage;
  for (const FrameRecord& frame : frames) {
    std::vector<bool>& present = coverage[frame.view];
    present.resize(static_cast<size_t>(num_patterns), false);
    present[static_cast<size_t>(frame.pattern)] = true;
  }
  return coverage;
}

std::string PartialReason(const SessionManifest& manifest) {
  return manifest.status_reason.empty() ? "no reason given" : manifest.status_reason;
}

std::string ManifestPath(const std::string& folder) { return (fs::path(folder) / kManifestName).string(); }

bool HoldsSession(const std::string& folder) {
  std::error_code error;
  if (fs::exists(ManifestPath(folder), error)) return true;
  const fs::path frames = fs::path(folder) / kFramesFolder;
  return fs::is_directory(frames, error) && !fs::is_empty(frames, error);
}

void RemoveOldSession(const std::string& folder) {
  const fs::path manifest = ManifestPath(folder);
  for (const fs::path& path : {manifest, fs::path(manifest.string() + ".tmp"), fs::path(folder) / kFramesFolder}) {
    std::error_code error;
    fs::remove_all(path, error);
    if (error) ThrowInputError(path.string(), "cannot remove the old session's file: " + error.message());
  }
}

}  // namespace

std::string ManifestToYaml(const SessionManifest& manifest) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << kFormatKey << YAML::Value << manifest.format_version;
  out << YAML::Key << "status" << YAML::Value << StatusName(manifest.status);
  out << YAML::Key << "status_reason" << YAML::Value << manifest.status_reason;
  out << YAML::Key << "created" << YAML::Value << manifest.created;
  out << YAML::Key << "software" << YAML::Value << manifest.software;
  out << YAML::Key << "notes" << YAML::Value << manifest.notes;

  const CameraInfo& camera = manifest.camera;
  out << YAML::Key << "camera" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "id" << YAML::Value << camera.id;
  out << YAML::Key << "width" << YAML::Value << camera.width;
  out << YAML::Key << "height" << YAML::Value << camera.height;
  out << YAML::Key << "bit_depth" << YAML::Value << camera.bit_depth;
  out << YAML::Key << "channels" << YAML::Value << camera.channels;
  if (!camera.pixel_format.empty()) out << YAML::Key << "pixel_format" << YAML::Value << camera.pixel_format;
  out << YAML::Key << "exposure_us" << YAML::Value << DoubleText(camera.exposure_us);
  out << YAML::Key << "gain" << YAML::Value << DoubleText(camera.gain);
  out << YAML::EndMap;

  out << YAML::Key << "projector" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "id" << YAML::Value << manifest.projector.id;
  out << YAML::Key << "width" << YAML::Value << manifest.projector.width;
  out << YAML::Key << "height" << YAML::Value << manifest.projector.height;
  out << YAML::EndMap;

  out << YAML::Key << "patterns" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "family" << YAML::Value << manifest.patterns.family;
  for (const auto& [key, value] : manifest.patterns.params) {
    STRIA_CHECK(key != "family" && !key.empty()) << "pattern parameter name '" << key << "'";
    out << YAML::Key << key << YAML::Value << value;
  }
  out << YAML::EndMap;

  if (!manifest.ground_truth.empty()) out << YAML::Key << "ground_truth" << YAML::Value << manifest.ground_truth;
  if (!manifest.calibration.empty()) out << YAML::Key << "calibration" << YAML::Value << manifest.calibration;
  if (manifest.turntable.known) {
    const TurntableInfo& turntable = manifest.turntable;
    out << YAML::Key << "turntable" << YAML::Value << YAML::Flow << YAML::BeginMap;
    for (int i = 0; i < 3; ++i) {
      out << YAML::Key << std::string("point_") + "xyz"[i] + "_mm";
      out << YAML::Value << DoubleText(turntable.point_mm[i]);
    }
    for (int i = 0; i < 3; ++i) {
      out << YAML::Key << std::string("axis_") + "xyz"[i] << YAML::Value << DoubleText(turntable.axis[i]);
    }
    if (turntable.has_plate) out << YAML::Key << "plate_z_mm" << YAML::Value << DoubleText(turntable.plate_z_mm);
    out << YAML::EndMap;
  }

  if (!manifest.empty_scene.empty()) {
    out << YAML::Key << "empty_scene" << YAML::Value << YAML::BeginSeq;
    for (const FrameRecord& frame : manifest.empty_scene) {
      out << YAML::Flow << YAML::BeginMap;
      out << YAML::Key << "file" << YAML::Value << frame.file;
      out << YAML::Key << "pattern" << YAML::Value << frame.pattern;
      out << YAML::EndMap;
    }
    out << YAML::EndSeq;
  }

  out << YAML::Key << "frames" << YAML::Value;
  if (manifest.frames.empty()) {
    out << YAML::Flow << YAML::BeginSeq << YAML::EndSeq;
  } else {
    out << YAML::BeginSeq;
    for (const FrameRecord& frame : manifest.frames) {
      out << YAML::Flow << YAML::BeginMap;
      out << YAML::Key << "file" << YAML::Value << frame.file;
      out << YAML::Key << "pattern" << YAML::Value << frame.pattern;
      out << YAML::Key << "view" << YAML::Value << frame.view;
      out << YAML::Key << "timestamp_ns" << YAML::Value << frame.timestamp_ns;
      out << YAML::Key << "turntable_deg" << YAML::Value << DoubleText(frame.turntable_deg);
      out << YAML::EndMap;
    }
    out << YAML::EndSeq;
  }
  out << YAML::EndMap;
  STRIA_CHECK(out.good()) << out.GetLastError();
  return std::string(out.c_str()) + "\n";
}

SessionManifest ParseManifest(const std::string& yaml_text, const std::string& where) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    ThrowInputError(where,
                    "malformed YAML at line " + std::to_string(e.mark.line + 1) + ", column " +
                        std::to_string(e.mark.column + 1) + ": " + e.msg,
                    kFixManifest);
  }
  if (!root.IsDefined() || root.IsNull()) ThrowInputError(where, "the manifest is empty", kFixManifest);

  try {
    MapReader top(root, "", where);
    SessionManifest manifest;
    manifest.format_version = top.Required<int>(kFormatKey, "an integer");
    if (manifest.format_version != kFormatVersion) {
      top.Fail(kFormatKey, "unknown format version " + std::string(kFormatKey) + " = " +
                               std::to_string(manifest.format_version) + "; this Stria reads version " +
                               std::to_string(kFormatVersion));
    }
    manifest.status = ParseStatus(top);
    manifest.status_reason = top.Optional<std::string>("status_reason", "", "a string");
    manifest.created = top.Optional<std::string>("created", "", "a string");
    manifest.software = top.Optional<std::string>("software", "", "a string");
    manifest.notes = top.Optional<std::string>("notes", "", "a string");

    MapReader camera(top.Require("camera"), "camera", where);
    manifest.camera = ParseCamera(camera);
    MapReader projector(top.Require("projector"), "projector", where);
    manifest.projector = ParseProjector(projector);
    MapReader patterns(top.Require("patterns"), "patterns", where);
    manifest.patterns = ParsePatterns(patterns, where);
    const int num_patterns = CheckedNumPatterns(manifest.patterns, patterns.node(), where);

    manifest.ground_truth = top.Optional<std::string>("ground_truth", "", "a folder path");
    manifest.calibration = top.Optional<std::string>("calibration", "", "a file path");
    const YAML::Node turntable_node = top.Find("turntable");
    if (turntable_node.IsDefined() && !turntable_node.IsNull()) {
      MapReader turntable(turntable_node, "turntable", where);
      TurntableInfo& info = manifest.turntable;
      info.known = true;
      for (int i = 0; i < 3; ++i) {
        info.point_mm[i] = turntable.Required<double>(std::string("point_") + "xyz"[i] + "_mm", "a number");
        info.axis[i] = turntable.Required<double>(std::string("axis_") + "xyz"[i], "a number");
      }
      for (int i = 0; i < 3; ++i) {
        if (!std::isfinite(info.point_mm[i]) || !std::isfinite(info.axis[i])) {
          turntable.Fail("axis_x", "key 'turntable' has a value that is not a finite number");
        }
      }
      if (info.axis[0] == 0 && info.axis[1] == 0 && info.axis[2] == 0) {
        turntable.Fail("axis_x", "key 'turntable' has a zero axis direction; give the axis as a non-zero vector");
      }
      const YAML::Node plate = turntable.Find("plate_z_mm");
      if (plate.IsDefined() && !plate.IsNull()) {
        info.has_plate = true;
        info.plate_z_mm = turntable.Optional<double>("plate_z_mm", 0.0, "a number");
      }
      turntable.WarnAboutUnknownKeys();
    }
    manifest.empty_scene = ParseEmptyScene(top.Find("empty_scene"), manifest.patterns, num_patterns, where);
    manifest.frames = ParseFrames(top.Require("frames"), manifest.patterns, num_patterns, where);
    top.WarnAboutUnknownKeys();
    return manifest;
  } catch (const YAML::Exception& e) {
    ThrowInputError(where, std::string("cannot be read: ") + e.what(), kFixManifest);
  }
}

SessionWriter::SessionWriter(const std::string& folder, SessionManifest manifest, bool overwrite)
    : folder_(folder), manifest_(std::move(manifest)) {
  const CameraInfo& camera = manifest_.camera;
  STRIA_CHECK(manifest_.frames.empty()) << "a new session starts without frames";
  STRIA_CHECK_GT(camera.width, 0);
  STRIA_CHECK_GT(camera.height, 0);
  STRIA_CHECK(camera.bit_depth == 8 || camera.bit_depth == 16) << camera.bit_depth;
  STRIA_CHECK(camera.channels == 1 || camera.channels == 3) << camera.channels;
  STRIA_CHECK_GT(manifest_.projector.width, 0);
  STRIA_CHECK_GT(manifest_.projector.height, 0);
  num_patterns_ = NumPatterns(manifest_.patterns);
  manifest_.format_version = kFormatVersion;
  if (manifest_.created.empty()) manifest_.created = UtcNowIso8601();
  if (manifest_.software.empty()) manifest_.software = std::string("stria ") + STRIA_VERSION;

  if (HoldsSession(folder_)) {
    if (!overwrite) {
      ThrowInputError(folder_, "already holds a session",
                      "Choose another folder, or allow overwriting (which replaces its session.yaml and frames/)");
    }
    RemoveOldSession(folder_);
  }
  MakeDirectories((fs::path(folder_) / kFramesFolder).string());
  manifest_.status = SessionStatus::kPartial;
  manifest_.status_reason = kRecordingReason;
  WriteManifest();
}

SessionWriter::SessionWriter(const std::string& folder, Resume) : folder_(folder) {
  manifest_ = Session::Open(folder_).manifest();
  if (manifest_.status == SessionStatus::kComplete) {
    ThrowInputError(folder_, "the session is complete; there is nothing to resume", "Record into a new folder");
  }
  num_patterns_ = NumPatterns(manifest_.patterns);
  manifest_.status_reason = kRecordingReason;
  WriteManifest();
}

SessionWriter::SessionWriter(const std::string& folder, AddViews) : folder_(folder) {
  manifest_ = Session::Open(folder_).manifest();
  num_patterns_ = NumPatterns(manifest_.patterns);
  manifest_.status = SessionStatus::kPartial;
  manifest_.status_reason = kRecordingReason;
  WriteManifest();
}

SessionWriter::~SessionWriter() {
  if (closed_) return;
  try {
    manifest_.status = SessionStatus::kPartial;
    manifest_.status_reason = kClosedReason;
    WriteManifest();
  } catch (const std::exception& e) {
    STRIA_LOG(Warning) << folder_ << ": could not mark the unfinished session partial: " << e.what();
  }
}

void SessionWriter::AddFrame(int pattern, const cv::Mat& image, int view, int64_t timestamp_ns,
                             double turntable_deg) {
  const CameraInfo& camera = manifest_.camera;
  STRIA_CHECK(!closed_) << "AddFrame after Finish or Abort";
  STRIA_CHECK(pattern >= 0 && pattern < num_patterns_) << "pattern " << pattern << " of " << num_patterns_;
  STRIA_CHECK_GE(view, 0);
  STRIA_CHECK(std::isfinite(turntable_deg));
  STRIA_CHECK(image.cols == camera.width && image.rows == camera.height)
      << "image " << image.cols << "x" << image.rows << ", camera " << camera.width << "x" << camera.height;
  STRIA_CHECK_EQ(BitDepthOf(image), camera.bit_depth);
  STRIA_CHECK_EQ(image.channels(), camera.channels);
  for (const FrameRecord& frame : manifest_.frames) {
    STRIA_CHECK(frame.view != view || frame.pattern != pattern)
        << "view " << view << " already has a frame of pattern " << pattern;
  }

  FrameRecord frame;
  frame.file = FrameFileName(view, pattern, PatternName(manifest_.patterns, pattern));
  frame.pattern = pattern;
  frame.view = view;
  frame.timestamp_ns = timestamp_ns;
  frame.turntable_deg = turntable_deg;
  WritePng((fs::path(folder_) / frame.file).string(), image);
  manifest_.frames.push_back(std::move(frame));
  try {
    WriteManifest();
  } catch (...) {
    manifest_.frames.pop_back();
    throw;
  }
}

void SessionWriter::AddEmptySceneFrame(int pattern, const cv::Mat& image) {
  const CameraInfo& camera = manifest_.camera;
  STRIA_CHECK(!closed_) << "AddEmptySceneFrame after Finish or Abort";
  STRIA_CHECK(pattern >= 0 && pattern < num_patterns_) << "pattern " << pattern << " of " << num_patterns_;
  STRIA_CHECK(image.cols == camera.width && image.rows == camera.height)
      << "image " << image.cols << "x" << image.rows << ", camera " << camera.width << "x" << camera.height;
  STRIA_CHECK_EQ(BitDepthOf(image), camera.bit_depth);
  STRIA_CHECK_EQ(image.channels(), camera.channels);
  for (const FrameRecord& frame : manifest_.empty_scene) {
    STRIA_CHECK(frame.pattern != pattern) << "the empty scene already has a frame of pattern " << pattern;
  }
  char index[16];
  std::snprintf(index, sizeof(index), "%03d", pattern);
  FrameRecord frame;
  frame.file = std::string(kFramesFolder) + "/empty_" + index + "_" +
               FileNamePart(PatternName(manifest_.patterns, pattern)) + ".png";
  frame.pattern = pattern;
  WritePng((fs::path(folder_) / frame.file).string(), image);
  manifest_.empty_scene.push_back(std::move(frame));
  try {
    WriteManifest();
  } catch (...) {
    manifest_.empty_scene.pop_back();
    throw;
  }
}

void SessionWriter::Finish() {
  STRIA_CHECK(!closed_) << "Finish after Finish or Abort";
  if (manifest_.frames.empty()) {
    ThrowInputError(folder_, "the session has no frames", "Record at least one view before finishing");
  }
  std::string missing;
  int num_missing = 0;
  for (const auto& [view, present] : Coverage(manifest_.frames, num_patterns_)) {
    for (int pattern = 0; pattern < num_patterns_; ++pattern) {
      if (present[static_cast<size_t>(pattern)]) continue;
      if (num_missing++ < kMaxMissingListed) {
        missing += std::string(missing.empty() ? "" : ", ") + "view " + std::to_string(view) + " pattern " +
                   std::to_string(pattern) + " (" + PatternName(manifest_.patterns, pattern) + ")";
      }
    }
  }
  if (num_missing > 0) {
    if (num_missing > kMaxMissingListed) missing += ", ...";
    ThrowInputError(folder_,
                    std::to_string(num_missing) + (num_missing == 1 ? " frame is" : " frames are") + " missing: " +
                        missing,
                    "Record the missing frames, or Abort to keep the session partial");
  }
  manifest_.status = SessionStatus::kComplete;
  manifest_.status_reason.clear();
  WriteManifest();
  closed_ = true;
}

void SessionWriter::Abort(const std::string& reason) {
  STRIA_CHECK(!closed_) << "Abort after Finish or Abort";
  manifest_.status = SessionStatus::kPartial;
  manifest_.status_reason = reason.empty() ? std::string("aborted") : reason;
  WriteManifest();
  closed_ = true;
}

void SessionWriter::WriteManifest() { WriteFileAtomic(ManifestPath(folder_), ManifestToYaml(manifest_)); }

Session Session::Open(const std::string& folder) {
  std::error_code error;
  if (!fs::is_directory(folder, error)) {
    ThrowInputError(folder, fs::exists(folder, error) ? "is not a folder" : "session folder does not exist",
                    "Give the folder that holds session.yaml");
  }
  const std::string manifest_path = ManifestPath(folder);
  if (!fs::is_regular_file(manifest_path, error)) {
    ThrowInputError(manifest_path, "session manifest is missing",
                    "A session folder needs session.yaml; for a folder of images, write one by hand "
                    "(docs/session-format.md)");
  }
  Session session;
  session.folder_ = folder;
  session.manifest_ = ParseManifest(ReadFile(manifest_path), manifest_path);
  for (const FrameRecord& frame : session.manifest_.empty_scene) {
    const std::string path = session.FramePath(frame);
    if (!fs::is_regular_file(path, error)) {
      ThrowInputError(path,
                      "empty-scene frame file is missing (pattern " + std::to_string(frame.pattern) + " " +
                          PatternName(session.manifest_.patterns, frame.pattern) + ", listed in " + manifest_path +
                          ")",
                      "Restore the file, or remove its entry from 'empty_scene'");
    }
  }
  for (const FrameRecord& frame : session.manifest_.frames) {
    const std::string path = session.FramePath(frame);
    if (!fs::is_regular_file(path, error)) {
      ThrowInputError(path,
                      "frame file is missing (view " + std::to_string(frame.view) + ", pattern " +
                          std::to_string(frame.pattern) + " " +
                          PatternName(session.manifest_.patterns, frame.pattern) + ", listed in " + manifest_path +
                          ")",
                      "Restore the file, or re-record the view");
    }
  }
  if (session.manifest_.status == SessionStatus::kPartial) {
    STRIA_LOG(Warning) << folder << ": the session is partial (" << PartialReason(session.manifest_) << ")";
  }
  return session;
}

std::vector<int> Session::Views() const {
  std::set<int> views;
  for (const FrameRecord& frame : manifest_.frames) views.insert(frame.view);
  return {views.begin(), views.end()};
}

std::string Session::FramePath(const FrameRecord& frame) const {
  return (fs::path(folder_) / frame.file).string();
}

std::vector<cv::Mat> Session::ReadView(int view, const std::string& progress) const {
  const std::string manifest_path = ManifestPath(folder_);
  const int num_patterns = NumPatterns(manifest_.patterns);
  std::vector<const FrameRecord*> by_pattern(static_cast<size_t>(num_patterns), nullptr);
  for (const FrameRecord& frame : manifest_.frames) {
    if (frame.view != view) continue;
    const FrameRecord*& slot = by_pattern[static_cast<size_t>(frame.pattern)];
    if (slot != nullptr) {
      ThrowInputError(manifest_path, "view " + std::to_string(view) + " has two frames of pattern " +
                                         std::to_string(frame.pattern) + ": " + slot->file + " and " + frame.file,
                      kFixManifest);
    }
    slot = &frame;
  }
  const std::string partial_note =
      manifest_.status == SessionStatus::kPartial ? " (the session is partial: " + PartialReason(manifest_) + ")" : "";
  if (std::all_of(by_pattern.begin(), by_pattern.end(), [](const FrameRecord* f) { return f == nullptr; })) {
    std::string views;
    for (const int v : Views()) views += (views.empty() ? "" : ", ") + std::to_string(v);
    ThrowInputError(manifest_path, "has no frames of view " + std::to_string(view) + partial_note,
                    "Views recorded: " + (views.empty() ? std::string("none") : views));
  }
  for (int pattern = 0; pattern < num_patterns; ++pattern) {
    if (by_pattern[static_cast<size_t>(pattern)] != nullptr) continue;
    ThrowInputError(manifest_path,
                    "view " + std::to_string(view) + " has no frame of pattern " + std::to_string(pattern) + " (" +
                        PatternName(manifest_.patterns, pattern) + ")" + partial_note,
                    "Re-record view " + std::to_string(view));
  }

  const ImageExpectation expected{manifest_.camera.width, manifest_.camera.height, manifest_.camera.bit_depth,
                                  manifest_.camera.channels};
  std::optional<Progress> bar;
  if (!progress.empty()) bar.emplace(progress, num_patterns);
  std::vector<cv::Mat> images;
  images.reserve(by_pattern.size());
  for (const FrameRecord* frame : by_pattern) {
    images.push_back(ReadImage(FramePath(*frame), expected));
    if (bar) bar->Update(static_cast<int64_t>(images.size()));
  }
  return images;
}

std::vector<cv::Mat> Session::ReadEmptyScene() const {
  std::vector<cv::Mat> images;
  if (manifest_.empty_scene.empty()) return images;
  images.resize(static_cast<size_t>(NumPatterns(manifest_.patterns)));
  const ImageExpectation expected{manifest_.camera.width, manifest_.camera.height, manifest_.camera.bit_depth,
                                  manifest_.camera.channels};
  for (const FrameRecord& frame : manifest_.empty_scene) {
    images[static_cast<size_t>(frame.pattern)] = ReadImage(FramePath(frame), expected);
  }
  return images;
}

}  // namespace stria
