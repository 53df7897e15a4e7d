#include "capture/station.h"

#include <algorithm>
#include <set>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "util/error.h"
#include "util/file_util.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

// Reads the keys of one section, naming the file, the key and its line in every error.
class Section {
 public:
  Section(const YAML::Node& node, std::string name, std::string where)
      : node_(node), name_(std::move(name)), where_(std::move(where)) {
    if (node_ && !node_.IsMap()) Fail(node_, "is not a map of keys");
  }
  bool present() const { return static_cast<bool>(node_); }

  template <typename T>
  void Get(const std::string& key, T* value, const char* expected) {
    known_.insert(key);
    if (!node_) return;
    const YAML::Node child = node_[key];
    if (!child) return;
    try {
      *value = child.as<T>();
    } catch (const YAML::Exception&) {
      Fail(child, "'" + Key(key) + "' is not " + expected);
    }
  }
  void Child(const std::string& key) { known_.insert(key); }
  // The value of `key`, or an undefined node (false in a condition) when the section or the key is absent.
  YAML::Node Node(const std::string& key) const { return node_ ? node_[key] : YAML::Node()["absent"]; }

  // Warns about keys the section does not know (a typo would otherwise be silently ignored).
  void WarnUnknown() const {
    if (!node_) return;
    for (const auto& entry : node_) {
      const std::string key = entry.first.as<std::string>();
      if (known_.count(key) == 0) {
        STRIA_LOG(Warning) << where_ << ":" << entry.first.Mark().line + 1 << ": unknown key '" << Key(key)
                           << "' ignored";
      }
    }
  }
  [[noreturn]] void Fail(const YAML::Node& at, const std::string& problem) const {
    ThrowInputError(where_ + ":" + std::to_string(at.Mark().line + 1), problem,
                    "Fix the station file (config/station.example.yaml documents every key)");
  }
  std::string Key(const std::string& key) const { return name_ + "." + key; }

 private:
  YAML::Node node_;
  std::string name_;
  std::string where_;
  std::set<std::string> known_;
};

FakeFaultKind ParseFaultKind(const std::string& text, const Section& section, const YAML::Node& at) {
  if (text == "eintr") return FakeFaultKind::kDqbufEintr;
  if (text == "eagain") return FakeFaultKind::kDqbufEagain;
  if (text == "poll_eintr") return FakeFaultKind::kPollEintr;
  if (text == "error") return FakeFaultKind::kErrorFlag;
  if (text == "eio") return FakeFaultKind::kEio;
  if (text == "enodev") return FakeFaultKind::kEnodev;
  if (text == "drop") return FakeFaultKind::kDrop;
  section.Fail(at, "sim.faults: unknown kind '" + text + "' (eintr, eagain, poll_eintr, error, eio, enodev, drop)");
}

template <typename Options>
void CheckOptions(const Options& options, const std::string& where, const std::string& section) {
  const std::string violation = options.Check();
  if (!violation.empty()) ThrowInputError(where, section + ": " + violation, "Fix the station file");
}

}  // namespace

StationConfig ParseStationConfig(const std::string& yaml_text, const std::string& where) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::ParserException& e) {
    ThrowInputError(where + ":" + std::to_string(e.mark.line + 1), "malformed YAML: " + e.msg,
                    "Fix the station file");
  }
  if (!root.IsMap()) ThrowInputError(where, "is not a YAML map of sections (camera, projector, sync ...)");
  StationConfig config;
  config.path = where;

  Section camera(root["camera"], "camera", where);
  if (!camera.present()) ThrowInputError(where, "has no 'camera' section", "Add one (see config/station.example.yaml)");
  camera.Get("kind", &config.camera_kind, "a string");
  camera.Get("device", &config.camera.device, "a path");
  camera.Get("width", &config.camera.width, "an integer (pixels)");
  camera.Get("height", &config.camera.height, "an integer (pixels)");
  camera.Get("pixel_formats", &config.camera.pixel_formats, "a list of fourcc codes");
  camera.Get("fps", &config.camera.fps, "a number");
  camera.Get("buffers", &config.camera.num_buffers, "an integer");
  camera.Get("exposure_us", &config.camera.exposure_us, "a number (microseconds)");
  camera.Get("gain", &config.camera.gain, "an integer");
  camera.Get("white_balance_k", &config.camera.white_balance_k, "an integer (kelvin)");
  camera.Get("focus", &config.camera.focus, "an integer");
  camera.Get("backlight_compensation_off", &config.camera.backlight_compensation_off, "true or false");
  camera.Get("power_line_frequency", &config.camera.power_line_frequency, "0, 1 (50 Hz) or 2 (60 Hz)");
  camera.Get("frame_timeout_ms", &config.camera.frame_timeout_ms, "an integer (ms)");
  camera.Get("max_stream_restarts", &config.camera.max_stream_restarts, "an integer");
  camera.Get("settle_frames", &config.camera.settle_frames, "an integer");
  camera.WarnUnknown();
  if (config.camera_kind != "v4l2" && config.camera_kind != "sim") {
    camera.Fail(camera.Node("kind"), "camera.kind '" + config.camera_kind + "' is not v4l2 or sim");
  }

  Section projector(root["projector"], "projector", where);
  if (!projector.present()) ThrowInputError(where, "has no 'projector' section", "Add one");
  projector.Get("kind", &config.projector_kind, "a string");
  projector.Get("output", &config.display.output, "an XRandR output name");
  projector.Get("output_x", &config.display.output_x, "an integer (pixels)");
  projector.Get("output_y", &config.display.output_y, "an integer (pixels)");
  projector.Get("output_width", &config.display.output_width, "an integer (pixels)");
  projector.Get("output_height", &config.display.output_height, "an integer (pixels)");
  projector.Get("region_x", &config.display.region_x, "an integer (pixels)");
  projector.Get("region_y", &config.display.region_y, "an integer (pixels)");
  projector.Get("region_width", &config.display.region_width, "an integer (pixels)");
  projector.Get("region_height", &config.display.region_height, "an integer (pixels)");
  int exposure_us = static_cast<int>(config.lightcrafter.exposure_us);
  int period_us = static_cast<int>(config.lightcrafter.period_us);
  int led[3] = {config.lightcrafter.led_red, config.lightcrafter.led_green, config.lightcrafter.led_blue};
  projector.Get("exposure_us", &exposure_us, "an integer (microseconds)");
  projector.Get("period_us", &period_us, "an integer (microseconds)");
  projector.Get("led_red", &led[0], "an integer 0-255");
  projector.Get("led_green", &led[1], "an integer 0-255");
  projector.Get("led_blue", &led[2], "an integer 0-255");
  projector.Get("device", &config.v4l2_output.device, "a path (v4l2_output: the output node)");
  projector.Get("width", &config.v4l2_output.width, "an integer (pixels)");
  projector.Get("height", &config.v4l2_output.height, "an integer (pixels)");
  projector.Get("pixel_formats", &config.v4l2_output.pixel_formats,
                "a list of fourcc codes (GREY, YUYV, RGB3, BGR3, XR24)");
  projector.Get("buffers", &config.v4l2_output.num_buffers, "an integer");
  projector.Get("show_timeout_ms", &config.v4l2_output.show_timeout_ms, "an integer (ms)");
  projector.WarnUnknown();
  config.lightcrafter.exposure_us = static_cast<uint32_t>(std::max(exposure_us, 0));
  config.lightcrafter.period_us = static_cast<uint32_t>(std::max(period_us, 0));
  config.lightcrafter.led_red = static_cast<uint8_t>(std::clamp(led[0], 0, 255));
  config.lightcrafter.led_green = static_cast<uint8_t>(std::clamp(led[1], 0, 255));
  config.lightcrafter.led_blue = static_cast<uint8_t>(std::clamp(led[2], 0, 255));
  if (config.projector_kind != "display" && config.projector_kind != "lightcrafter" &&
      config.projector_kind != "v4l2_output" && config.projector_kind != "sim") {
    projector.Fail(projector.Node("kind"), "projector.kind '" + config.projector_kind +
                                               "' is not display, lightcrafter, v4l2_output or sim");
  }
  if ((config.camera_kind == "sim") != (config.projector_kind == "sim")) {
    ThrowInputError(where, "camera.kind and projector.kind must both be sim or neither",
                    "The simulated camera sees only the simulated projector");
  }

  Section sync(root["sync"], "sync", where);
  sync.Get("policy", &config.sync_policy, "software or hardware");
  sync.Get("latency_ms", &config.sync.latency_ms, "a number (ms)");
  sync.Get("max_frames", &config.sync.max_frames, "an integer");
  sync.Get("max_retries", &config.sync.max_retries, "an integer");
  sync.Get("frame_shift", &config.sync.frame_shift, "an integer");
  sync.WarnUnknown();
  if (config.sync_policy != "software" && config.sync_policy != "hardware") {
    sync.Fail(sync.Node("policy"), "sync.policy '" + config.sync_policy + "' is not software or hardware");
  }

  Section patterns(root["patterns"], "patterns", where);
  config.patterns.family = "gray";
  patterns.Get("family", &config.patterns.family, "a pattern family name");
  patterns.Get("params", &config.patterns.params, "a map of strings");
  patterns.WarnUnknown();

  if (const YAML::Node calibration = root["calibration"]) {
    try {
      config.calibration = calibration.as<std::string>();
    } catch (const YAML::Exception&) {
      camera.Fail(calibration, "'calibration' is not a path");
    }
  }

  Section sim(root["sim"], "sim", where);
  SimStationConfig& s = config.sim;
  sim.Get("scene", &s.scene, "a scene name");
  sim.Get("distance_mm", &s.distance_mm, "a number (mm)");
  sim.Get("scale", &s.scale, "a number");
  sim.Get("noise", &s.noise, "a number");
  sim.Get("latency_ms", &s.latency_ms, "a number (ms)");
  sim.Get("fps", &s.fps, "an integer");
  sim.Get("timestamp_soe", &s.timestamp_soe, "true or false");
  sim.Get("replug_after_ms", &s.replug_after_ms, "a number (ms; -1 = never)");
  sim.Get("seed", &s.seed, "an integer");
  sim.Get("camera_gamma", &s.camera_gamma, "a number");
  sim.Get("turntable", &s.turntable, "true or false");
  if (const YAML::Node axis = sim.Node("turntable_axis")) {
    std::vector<double> values;
    sim.Get("turntable_axis", &values, "a list of 3 numbers");
    if (values.size() != 3 || !(values[0] * values[0] + values[1] * values[1] + values[2] * values[2] > 0)) {
      sim.Fail(axis, "sim.turntable_axis must be 3 numbers, not all zero (up in the image: [0, -1, 0])");
    }
    std::copy(values.begin(), values.end(), s.turntable_axis.begin());
  } else {
    sim.Child("turntable_axis");
  }
  sim.Child("faults");
  if (const YAML::Node faults = sim.Node("faults")) {
    if (!faults.IsSequence()) sim.Fail(faults, "sim.faults is not a list");
    for (const YAML::Node& entry : faults) {
      Section fault(entry, "sim.faults[]", where);
      std::string kind;
      FakeFault f;
      fault.Get("kind", &kind, "a string");
      fault.Get("sequence", &f.sequence, "an integer (frame sequence number)");
      fault.Get("count", &f.count, "an integer");
      fault.WarnUnknown();
      f.kind = ParseFaultKind(kind, sim, entry);
      s.faults.push_back(f);
    }
  }
  sim.WarnUnknown();
  for (const auto& entry : root) {
    const std::string key = entry.first.as<std::string>();
    // "response" is written by stria calibrate --measure-response (src/wizard/response.h); nothing reads it yet.
    if (key != "camera" && key != "projector" && key != "sync" && key != "patterns" && key != "calibration" &&
        key != "sim" && key != "response") {
      STRIA_LOG(Warning) << where << ":" << entry.first.Mark().line + 1 << ": unknown section '" << key
                         << "' ignored";
    }
  }

  if (config.camera_kind == "sim") {
    if (config.camera.device.empty()) config.camera.device = "/dev/video0";
    if (!(s.scale > 0 && s.scale <= 1)) sim.Fail(sim.Node("scale"), "sim.scale must be in (0, 1]");
    if (s.fps <= 0) sim.Fail(sim.Node("fps"), "sim.fps must be > 0");
    if (s.latency_ms < 0) sim.Fail(sim.Node("latency_ms"), "sim.latency_ms must be >= 0");
    if (!(s.camera_gamma > 0)) sim.Fail(sim.Node("camera_gamma"), "sim.camera_gamma must be > 0");
    if (s.turntable && (s.scene == "plane" || s.scene == "step" || s.scene == "vgroove")) {
      sim.Fail(sim.Node("turntable"), "sim.turntable needs an object or the board on the table, not the '" +
                                          s.scene + "' scene (use sphere, box, bunny or board)");
    }
  } else {
    CheckOptions(config.camera, where, "camera");
  }
  if (config.projector_kind == "display") CheckOptions(config.display, where, "projector");
  if (config.projector_kind == "lightcrafter") CheckOptions(config.lightcrafter, where, "projector");
  if (config.projector_kind == "v4l2_output") CheckOptions(config.v4l2_output, where, "projector");
  CheckOptions(config.sync, where, "sync");
  return config;
}

StationConfig ReadStationConfig(const std::string& path) {
  return ParseStationConfig(ReadFile(path), path);
}

}  // namespace stria
