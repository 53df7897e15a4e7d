// Simulated calibration sessions: a planar chessboard (SimSceneOptions' "board" scene) at random poses that keep
// it whole in both the camera's and the projector's image, each pose a view of one multi-view session with the
// full pattern sequence; with the ground truth of every pose (camera_from_board) and of every inner corner
// (its exact camera and projector pixel through the true lenses).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/calibration.h"
#include "geometry/rigid3.h"
#include "pattern/pattern_sequence.h"
#include "sim/sim_rig.h"

namespace stria {

struct BoardPoseOptions {
  int poses = 20;                  // number of poses (views)
  double min_distance_mm = 300;    // distance of the board's centre from the camera
  double max_distance_mm = 500;
  double min_tilt_deg = 20;        // tilt of the board's normal away from the camera's view ray, uniform in
  double max_tilt_deg = 60;        // [min, max], about a random axis in the board's plane
  double centre_fraction = 0.8;    // the board's centre lies on a camera ray through the middle fraction of the image
  double max_roll_deg = 15;        // rotation of the board in its plane, uniform in [-max, max]
  double min_projector_cosine = 0.3;  // the board faces the projector at least this much (n . l)
  double margin_px = 8;            // the board's outline (margin included) stays this far inside both images
  // The last `partial_poses` poses leave part of the board out of the camera's image: between partial_min_visible
  // and partial_max_visible of the inner corners lie inside it (margin_px from its edge), and every one of those
  // inside the projector's image too. A ChArUco board still gives the corners in view; a chessboard is lost.
  // Their centre lies on a ray through the whole image (and a little beyond), not only its middle.
  int partial_poses = 0;
  double partial_min_visible = 0.4;
  double partial_max_visible = 0.8;
  uint64_t seed = 7;

  std::string Check() const;
};

// The truth of one pose.
struct BoardPoseTruth {
  Rigid3d camera_from_board;
  std::vector<Eigen::Vector2d> camera_corners;     // inner corners, row by row (i fastest), camera pixels (a
                                                   // partial pose's may lie outside the image)
  std::vector<Eigen::Vector2d> projector_corners;  // the same corners in projector pixels
};

struct BoardTruth {
  int cols = 0, rows = 0;  // inner corners per row, per column
  double square_mm = 0;
  double marker_mm = 0;    // > 0: a ChArUco board (SimSceneOptions::board_marker_mm) with `dictionary`
  std::string dictionary;
  std::vector<BoardPoseTruth> poses;
  RigCalibration calibration;
};

// The board's inner corners in the board frame (z = 0), row by row, i fastest: (i s, j s, 0).
std::vector<Eigen::Vector3d> BoardCorners(int cols, int rows, double square_mm);

// Random poses of the board `scene` describes (board_cols, board_rows, board_square_mm) for the rig `rig`,
// deterministic in options.seed. Throws InputError naming the options when no pose fits after many tries
// (board too large for the images at these distances).
BoardTruth RandomBoardPoses(const RigCalibration& rig, const SimSceneOptions& scene, const BoardPoseOptions& options);

// Renders every pattern at every pose of `truth` (the scene of `options` with name "board" and each pose; pattern
// i of view k uses noise draw k * 1000 + i) into one session at `folder` (view k = pose k), with
// ground_truth/calibration.yaml and ground_truth/board.yaml (WriteBoardTruth). Shows a progress line.
void SimulateBoardSession(const SimRigOptions& options, const PatternSequenceSpec& patterns, const BoardTruth& truth,
                          const std::string& folder, bool overwrite = false);

// board.yaml: cols, rows, square_mm, (ChArUco: marker_mm, dictionary), poses: [{camera_from_board_R (9 numbers, row-major), camera_from_board_t,
// camera_corners, projector_corners (flat x y lists)}]. Read throws InputError naming the file and the key.
void WriteBoardTruth(const std::string& path, const BoardTruth& truth);
BoardTruth ReadBoardTruth(const std::string& path);

}  // namespace stria
