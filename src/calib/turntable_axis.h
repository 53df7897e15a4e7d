// Turntable-axis calibration from a board on the turntable (docs/carving.md, "Calibrating the turntable axis"):
// a chessboard fixed to the turntable (standing or lying on it) is photographed at N turntable angles with the
// calibrated camera. Each view's board pose camera_from_board_k comes from its corners (solvePnP on the
// undistorted corner rays); the turntable turns the board about one fixed axis, so every pair of poses (i, j)
// gives camera_from_board_j = Turn_ij camera_from_board_i, with Turn_ij a rotation R_ij about the axis through
// a point p: x -> R_ij (x - p) + p. The fit, in closed form over all pose pairs:
//   direction u: the unit vector minimising sum |(R_ij - I) u|^2 (the eigenvector of the least eigenvalue);
//   point p:     least squares of (I - R_ij) p = t_j - R_ij t_i over all pairs, fixed along u by
//                u . p = u . c (c the centroid of the board's corners over the views: p is the axis point nearest
//                to the board, at the plate's height for a board lying on it);
//   angles:      each view's turn about u from the first used view (the angle of R_k R_0^T projected on u).
// The sign of u makes the fitted angles follow the session's recorded turntable_deg (when they differ between
// views), else makes the second used view's angle positive. Residuals (rotation and translation) and
// leave-one-view-out (jackknife) uncertainties are reported.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/board_detect.h"
#include "geometry/calibration.h"
#include "geometry/rigid3.h"
#include "geometry/turntable.h"

namespace stria {

struct TurntableAxisOptions {
  BoardDetectOptions detect;
  int min_views = 3;                 // views with a board pose needed
  double min_pair_angle_deg = 5;     // pose pairs turned less than this are left out (their axis is ill-defined)
  double max_view_rms_px = 2;        // a view whose board pose reprojects worse than this (pixels RMS) is left out

  std::string Check() const;
};

struct TurntableViewFit {
  int view = 0;
  bool used = false;
  std::string reason;               // why not used ("" when used)
  double recorded_deg = 0;          // the session's turntable_deg
  double angle_deg = 0;             // fitted turn from the first used view, about the fitted axis
  Rigid3d camera_from_board;        // when a board was found
  double reprojection_rms_px = 0;   // of the board pose
};

struct TurntableAxisFit {
  TurntableAxis axis;               // direction unit; point as in the header comment, camera frame, mm
  std::vector<TurntableViewFit> views;
  int used_views = 0;
  int pairs = 0;                    // pose pairs in the fit
  double rotation_rms_deg = 0;      // RMS angle between each pair's relative rotation and the fitted turn
  double translation_rms_mm = 0;    // RMS of |(I - R_ij) p - (t_j - R_ij t_i)| over the pairs
  double direction_sigma_deg = 0;   // leave-one-view-out (jackknife) standard error of the direction
  double point_sigma_mm = 0;        // the same for the point, across the axis (its distance from the fitted line)

  std::string BriefReport() const;
};

// The fit from known board poses (views[k].camera_from_board of the views with `used` set; the others are kept
// as they are). `board_points` are the board's corners in the board frame (for the centroid). Throws InputError
// naming `where` when fewer than options.min_views views are used or no pair turns by min_pair_angle_deg.
TurntableAxisFit FitTurntableAxis(std::vector<TurntableViewFit> views, const std::vector<Eigen::Vector3d>& board_points,
                                  const TurntableAxisOptions& options, const std::string& where);

// The board pose of one view from its detected corners (camera pixels, board.Corners() order) with the
// calibrated camera: solvePnP on the undistorted rays, then the reprojection RMS in pixels. False when the pose
// cannot be found (degenerate corners).
bool BoardPoseFromCorners(const LensModel& camera, const ChessboardSpec& board,
                          const std::vector<Eigen::Vector2d>& corners, Rigid3d* camera_from_board, double* rms_px);

// Calibrates the axis from a session at `folder` (capture/session.h): every view shows the board on the
// turntable; its all-white frame (pattern named "white") is searched for the board. Views without a board, or
// with a poor pose, are reported and left out. Throws InputError naming the folder when the session cannot be
// read, has no white pattern, or too few views give a pose (the message lists each view's reason).
TurntableAxisFit CalibrateTurntableAxis(const std::string& folder, const RigCalibration& rig,
                                        const ChessboardSpec& board, const TurntableAxisOptions& options);

// axis.yaml: the session key `turntable: {point_x_mm, ..., axis_z}` (docs/session-format.md, ready to paste into
// a session.yaml), then the fit's residuals and uncertainties and each view's result.
void WriteTurntableAxisFile(const std::string& path, const TurntableAxisFit& fit);
// Reads the `turntable` key of an axis.yaml (or of a session.yaml). Throws InputError naming the file.
TurntableAxis ReadTurntableAxisFile(const std::string& path);

// Writes `axis` into the session at `folder` (its session.yaml's `turntable` key, rewritten atomically; a known
// plate_z_mm is kept), so that stria carve / fuse / scan pose its views with it. Throws InputError naming the
// folder when it holds no readable session.
void ApplyTurntableAxis(const std::string& folder, const TurntableAxis& axis);

}  // namespace stria
