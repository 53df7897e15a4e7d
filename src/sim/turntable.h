// Multi-view turntable sessions from the simulated rig: the object on a turntable (sim_rig.h
// SimSceneOptions::turntable*), turned to N angles, each view rendered as the full pattern sequence into one
// session, with ground truth per view and the object's own mesh in the turntable frame (docs/session-format.md,
// docs/conventions.md "turntable frame").
#pragma once

#include <string>

#include "capture/session.h"
#include "geometry/mesh.h"
#include "geometry/turntable.h"
#include "pattern/pattern_sequence.h"
#include "sim/sim_rig.h"

namespace stria {

struct TurntableSimOptions {
  int views = 12;         // views at angles first_deg + 360 k / views, k = 0 .. views - 1
  double first_deg = 0;   // angle of view 0, degrees
  // The empty-scene capture (the disc and the backdrop without the object, session key `empty_scene`):
  // "none", "white" (pattern 0 only) or "all" (every pattern of the sequence).
  std::string empty_scene = "none";

  std::string Check() const;
};

// The turntable axis of `scene` (its turntable_point_mm and turntable_axis).
TurntableAxis SceneTurntableAxis(const SimSceneOptions& scene);

// The object alone (no disc, no backdrop) in the turntable frame, mm: what a model of the scan is compared with.
// Throws InputError for a missing or bad mesh file.
TriangleMesh TurntableObjectMesh(const SimSceneOptions& scene);

// The manifest's turntable of a simulated turntable session: the scene's axis, and the plate at the lowest
// turntable-frame z of `object` (TurntableObjectMesh(scene)).
TurntableInfo SimTurntableInfo(const SimSceneOptions& scene, const TriangleMesh& object);

// Writes the ground truth of one turntable view into <truth_folder>/view_<view>/: WriteGroundTruth's maps of
// `rig` and camera_from_turntable.yaml (CameraFromTurntable(axis, angle_deg); format below).
void WriteTurntableViewTruth(const std::string& truth_folder, int view, const SimRig& rig, const TurntableAxis& axis,
                             double angle_deg);

// Renders `turntable.views` views of options.scene (which must be an object; `turntable` is set here) into one
// session at `folder`: frames of view k carry view = k and turntable_deg = its angle (noise draw
// k * patterns + pattern), the manifest the turntable axis. ground_truth/ holds calibration.yaml, object.ply
// (TurntableObjectMesh) and per view view_<k>/ with WriteGroundTruth's maps and camera_from_turntable.yaml
// (`rotation`: 9 numbers row-major, `translation`: 3 numbers mm, `angle_deg`). The manifest's ground_truth is
// "ground_truth". The empty-scene frames (turntable.empty_scene) use noise draws views * patterns + pattern.
// Shows a progress line. Throws InputError like SimulateSession.
void SimulateTurntableSession(const SimRigOptions& options, const TurntableSimOptions& turntable,
                              const PatternSequenceSpec& patterns, const std::string& folder, bool overwrite = false);

// A chessboard fixed to the turntable, for calibrating the axis (calib/turntable_axis.h): the "board" scene
// (options.scene's board_cols, board_rows, board_square_mm) at camera_from_board = CameraFromTurntable(axis,
// angle) * turntable_from_board, the axis that of options.scene (turntable_point_mm, turntable_axis).
struct TurntableBoardSimOptions {
  int views = 9;             // angles first_deg + step_deg k, k = 0 .. views - 1
  double first_deg = -60;
  double step_deg = 15;
  // The board in the turntable frame; default (identity rotation): StandingBoard(scene, 20) is used.
  Rigid3d turntable_from_board;
  bool standing_default = true;  // use StandingBoard(scene, 20 mm) instead of turntable_from_board

  std::string Check() const;
};

// A board standing upright on the turntable, facing the camera at angle 0 when the axis is the default (up in
// the image): its printed side faces -y of the turntable frame (toward the camera), offset_mm before the axis,
// its centre at the axis point's height.
Rigid3d StandingBoard(const SimSceneOptions& scene, double offset_mm);

// The pose of the default standing board (StandingBoard(scene, 20 mm)) with the turntable at `angle_deg`, about
// the scene's turntable axis.
Rigid3d CameraFromTurntableBoard(const SimSceneOptions& scene, double angle_deg);

// Renders the board at every angle (all patterns; view k's frames carry turntable_deg = its angle, noise draw
// k * patterns + pattern) into one session at `folder`, with ground_truth/calibration.yaml and
// ground_truth/turntable_axis.yaml (the true axis as the session key `turntable: {...}`, plus each view's angle).
// The manifest records no turntable key: the axis is what is to be calibrated. Throws InputError like
// SimulateSession.
void SimulateTurntableBoardSession(const SimRigOptions& options, const TurntableBoardSimOptions& board,
                                   const PatternSequenceSpec& patterns, const std::string& folder,
                                   bool overwrite = false);

}  // namespace stria
