// The station file (config/station.example.yaml documents every key): which camera, which projector, how they
// are synchronised and what is projected. `kind: sim` devices make the simulated rig the station (the recorder
// renders, through the real V4L2 camera code on a fake device, what the simulated projector shows), so the whole
// recording path runs in tests and on machines without devices.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "capture/display_projector.h"
#include "capture/dlpc350_projector.h"
#include "capture/fake_v4l2_device.h"
#include "capture/sync.h"
#include "capture/v4l2_camera.h"
#include "capture/v4l2_output_projector.h"
#include "pattern/pattern_sequence.h"

namespace stria {

// The simulated station (camera.kind / projector.kind "sim").
struct SimStationConfig {
  std::string scene = "plane";  // a SimSceneOptions name (plane, sphere, box, step, vgroove, bunny)
  double distance_mm = 500;     // of the scene's centre
  double scale = 0.25;          // ScaledSimCalibration scale of the default rig (1 = 1280x1024 camera)
  double noise = 0.01;          // sensor noise sigma, fraction of full scale
  double latency_ms = 60;       // the simulated projector's true latency (the sync policy must not know it)
  int fps = 30;                 // the simulated camera's frame rate
  bool timestamp_soe = true;    // start-of-exposure (uvcvideo) or end-of-frame (vivid) timestamps
  std::vector<FakeFault> faults;  // fault script of the simulated camera (kind: eintr|eagain|error|eio|enodev|drop)
  double replug_after_ms = -1;    // after an enodev fault the camera comes back this long after it was closed (-1 = never)
  uint64_t seed = 1;
  double camera_gamma = 1.0;      // the simulated camera's gamma (output = linear^(1/gamma)); the grey ramp finds it
  // A turntable under the scene, turned to each recorded view's angle (`stria record --views N`): an object scene
  // (sphere, box, bunny) stands on its disc, the board scene stands upright 20 mm before the axis (for calibrating
  // the axis). The axis runs through (0, 0, distance_mm) along turntable_axis (camera frame, not zero).
  bool turntable = false;
  std::array<double, 3> turntable_axis = {0, -1, 0};
};

struct StationConfig {
  std::string path;  // the file it was read from (for messages)

  std::string camera_kind = "v4l2";  // v4l2 | sim
  V4l2CameraOptions camera;

  std::string projector_kind = "display";  // display | lightcrafter | v4l2_output | sim
  DisplayProjectorOptions display;
  Dlpc350ProjectorOptions lightcrafter;
  V4l2OutputProjectorOptions v4l2_output;  // a V4L2 output node (vivid's loop in CI)

  std::string sync_policy = "software";  // software | hardware
  SyncOptions sync;

  // What is projected; family "gray" by default with the projector's size. `params` override GrayCodeOptions
  // keys as in a session manifest.
  PatternSequenceSpec patterns;
  std::string calibration;  // a calibration file recorded with every scan ("" = none)

  SimStationConfig sim;
};

// Reads a station file. Throws InputError naming the file, the key and its line for a missing or malformed
// value, an unknown kind or key group, or options whose Check() fails.
StationConfig ReadStationConfig(const std::string& path);
StationConfig ParseStationConfig(const std::string& yaml_text, const std::string& where);

}  // namespace stria
