// Multi-view turntable sessions from the simulated rig: the object on a turntable (sim_rig.h
// SimSceneOptions::turntable*), turned to N angles, each view rendered as the full pattern sequence into one
// session, with ground truth per view and the object's own mesh in the turntable frame (docs/session-format.md,
// docs/conventions.md "turntable frame").
#pragma once

#include <string>

#include "geometry/mesh.h"
#include "geometry/turntable.h"
#include "pattern/pattern_sequence.h"
#include "sim/sim_rig.h"

namespace stria {

struct TurntableSimOptions {
  int views = 12;         // views at angles first_deg + 360 k / views, k = 0 .. views - 1
  double first_deg = 0;   // angle of view 0, degrees

  std::string Check() const;
};

// The turntable axis of `scene` (its turntable_point_mm and turntable_axis).
TurntableAxis SceneTurntableAxis(const SimSceneOptions& scene);

// The object alone (no disc, no backdrop) in the turntable frame, mm: what a model of the scan is compared with.
// Throws InputError for a missing or bad mesh file.
TriangleMesh TurntableObjectMesh(const SimSceneOptions& scene);

// Renders `turntable.views` views of options.scene (which must be an object; `turntable` is set here) into one
// session at `folder`: frames of view k carry view = k and turntable_deg = its angle (noise draw
// k * patterns + pattern), the manifest the turntable axis. ground_truth/ holds calibration.yaml, object.ply
// (TurntableObjectMesh) and per view view_<k>/ with WriteGroundTruth's maps and camera_from_turntable.yaml
// (`rotation`: 9 numbers row-major, `translation`: 3 numbers mm, `angle_deg`). The manifest's ground_truth is
// "ground_truth". Shows a progress line. Throws InputError like SimulateSession.
void SimulateTurntableSession(const SimRigOptions& options, const TurntableSimOptions& turntable,
                              const PatternSequenceSpec& patterns, const std::string& folder, bool overwrite = false);

}  // namespace stria
