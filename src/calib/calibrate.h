// Camera-projector calibration from board observations: OpenCV's calibrateCamera (camera; projector as an
// inverse camera) and stereoCalibrate as the initial estimate, then one joint bundle adjustment with Ceres over
// camera and projector intrinsics (the lens model of geometry/lens_model.h, so the result projects exactly as
// src/geometry does), projector_from_camera and every board pose, with a robust loss, outlier-observation and
// bad-view rejection (reported in the result, never silent), parameter sigmas from the covariance, predicted
// projection uncertainty over each image and leave-one-pose-out cross-validation.
//
// Observations are added pose by pose (CalibrationData::AddView) so that an interactive wizard can check each
// pose as it is captured, then Solve once there are enough.
//
// RMS convention (as OpenCV prints it): the square root of the mean squared length of the 2-D residual vectors;
// the stereo RMS pools camera and projector residuals.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/board_detect.h"
#include "geometry/calibration.h"
#include "geometry/lens_model.h"
#include "geometry/rigid3.h"

namespace stria {

// The observations of one board pose. camera[k] and projector[k] belong to corner k of ChessboardSpec::Corners().
struct ViewObservation {
  int view = 0;                              // the session's view index (for reports)
  std::vector<Eigen::Vector2d> camera;       // one per board corner (a pose without a found board is not added)
  std::vector<Eigen::Vector2d> projector;    // same size as camera
  std::vector<bool> projector_valid;         // same size; false where the projector corner was rejected
  // Same size, or empty when every corner was seen (a chessboard). false where the camera did not see corner k
  // (a ChArUco board in partial view): camera[k] and projector[k] are then not used.
  std::vector<bool> camera_valid;

  bool CameraValid(size_t k) const { return camera_valid.empty() || camera_valid[k]; }

  // Optional dense observations: decoded board pixels, each a camera pixel centre and the projector position the
  // Gray code gave there (CalibrateOptions::dense uses them).
  struct DenseSample {
    Eigen::Vector2d camera;
    Eigen::Vector2d projector;
  };
  std::vector<DenseSample> dense;
};

enum class RobustLoss { kNone, kHuber, kCauchy };

struct CalibrateOptions {
  RobustLoss loss = RobustLoss::kHuber;
  double loss_scale_px = 1.0;      // where the robust loss leaves the quadratic regime, pixels
  bool fix_k3 = false;             // keep k3 at 0 (both devices)
  bool fix_tangential = false;     // keep p1, p2 at 0 (both devices)
  bool fix_principal_point = false;  // keep cx, cy at the image centre ((w - 1) / 2, (h - 1) / 2)
  // After a first solve, an observation whose residual length exceeds outlier_sigmas x its device's robust
  // residual sigma (from the median residual length) is rejected; then the problem is solved again.
  double outlier_sigmas = 5.0;
  // A view whose RMS (both devices) exceeds bad_view_factor x the median view RMS and min_bad_view_rms_px is
  // rejected as a whole.
  double bad_view_factor = 3.0;
  double min_bad_view_rms_px = 0.5;
  // A view more than this fraction of whose observations are outliers longer than min_bad_view_outlier_px is
  // rejected as a whole (checked first). The floor keeps a view whose corners are merely less precise than the
  // rest (with saddle-fitted corners the camera's sigma can be 0.02 px, and 5 sigma 0.1 px) from being rejected
  // as broken; its worst observations are still rejected one by one.
  double max_outlier_fraction = 0.2;
  double min_bad_view_outlier_px = 0.25;  // px
  int min_views = 3;                 // usable views needed
  int min_projector_corners = 10;    // a view with fewer valid projector corners is not used for the projector
  int max_iterations = 200;          // Ceres iterations per solve
  bool uncertainty = true;           // covariance, sigmas, projection uncertainty
  bool cross_validation = true;      // leave-one-pose-out
  int uncertainty_grid = 16;         // grid points per image axis for the projection uncertainty
  // Dense plane-constrained observations (ViewObservation::dense): each sample adds a projector residual, the
  // camera pixel's ray (through the camera lens) meets its pose's board plane and that point, projected into the
  // projector, is compared with the decoded position. They get their own robust sigma, weight and outlier
  // rejection (as the corners of a device); they do not enter the corner RMS figures, the view rejection or the
  // cross-validation. Their sigma is taken as independent per sample: on 20 rendered poses (docs/calibration.md)
  // the mean decoder error over blocks of neighbouring samples had 0.93-1.24 times the variance independence
  // predicts, and the parameters stayed within 3 reported sigmas of the truth.
  bool dense = false;

  std::string Check() const;
};

struct ViewReport {
  int view = 0;
  bool used = true;
  std::string reason;               // why not used
  int camera_points = 0, projector_points = 0;  // inlier observations
  int camera_outliers = 0, projector_outliers = 0;
  double rms_camera_px = 0, rms_projector_px = 0, rms_px = 0;  // inliers; rms_px pools both devices
  double heldout_rms_px = -1;       // leave-one-out: this view reprojected with the calibration from the others
};

struct CalibrationResult {
  bool ok = false;
  std::string failure;              // when !ok: the solver's failure, for the operator
  RigCalibration calibration;       // rms_* filled
  std::vector<Rigid3d> camera_from_board;  // per input view (identity when not used)
  std::vector<ViewReport> views;    // per input view
  int outliers = 0;                 // rejected observations over all views
  int views_rejected = 0;
  int num_residuals = 0, num_parameters = 0;  // scalar residuals and free parameters of the final problem
  double sigma_camera_px = 0, sigma_projector_px = 0;  // estimated per-coordinate observation noise
  int dense_points = 0, dense_outliers = 0;  // CalibrateOptions::dense: inlier and rejected dense samples
  double sigma_dense_px = 0, rms_dense_px = 0;  // their noise estimate and RMS (projector pixels)

  // 1-sigma uncertainties (0 where fixed), order of LensModel::Params (fx fy cx cy k1 k2 p1 p2 k3).
  std::array<double, LensModel::kNumParams> camera_sigma{}, projector_sigma{};
  Eigen::Vector3d rotation_sigma_deg = Eigen::Vector3d::Zero();  // projector_from_camera, angle-axis components
  Eigen::Vector3d translation_sigma_mm = Eigen::Vector3d::Zero();
  // Predicted 1-sigma projection uncertainty (sqrt of the trace of the 2x2 covariance, i.e. the RMS length of
  // the 2-D error) over a grid on each device's image, for points at the boards' mean depth. As in mrcal, a point
  // is anchored to the boards: fixed in every used view's board frame, mapped into the device through each pose
  // and averaged, then projected; its covariance comes from the full covariance of intrinsics, extrinsics and
  // poses (so errors that a pose change absorbs do not count as projection error).
  double camera_projection_sigma_max_px = 0, camera_projection_sigma_mean_px = 0;
  double projector_projection_sigma_max_px = 0, projector_projection_sigma_mean_px = 0;

  // What the OpenCV initialisation reported (calibrateCamera per device, stereoCalibrate with fixed intrinsics),
  // over all observations before any rejection.
  double opencv_rms_camera_px = -1, opencv_rms_projector_px = -1, opencv_rms_stereo_px = -1;

  double training_rms_px = 0;       // pooled RMS of the used views (= calibration.rms_stereo_px)
  double heldout_rms_px = -1;       // pooled RMS of every held-out view (cross_validation), -1 when not run
  std::string solver_report;        // Ceres' BriefReport of the final solve
};

// Accumulates poses; Solve may be called at any time (it throws InputError while there are too few poses).
class CalibrationData {
 public:
  CalibrationData(const ChessboardSpec& board, int camera_width, int camera_height, int projector_width,
                  int projector_height);

  // Adds one pose's observations (sizes must equal the board's corner count: a caller bug otherwise).
  void AddView(const ViewObservation& view);
  int NumViews() const { return static_cast<int>(views_.size()); }
  const std::vector<ViewObservation>& views() const { return views_; }
  const ChessboardSpec& board() const { return board_; }

  // Initialises with OpenCV and refines jointly with Ceres. Throws InputError naming `where` (the session) when
  // fewer than options.min_views poses have the board or enough projector corners. A solver failure gives
  // ok = false with the reason (never a calibration to write).
  CalibrationResult Solve(const CalibrateOptions& options, const std::string& where = "calibration") const;

 private:
  ChessboardSpec board_;
  int camera_width_, camera_height_, projector_width_, projector_height_;
  std::vector<ViewObservation> views_;
};

// A human-readable summary in the spirit of Ceres' BriefReport: RMS per device, worst view, outliers, sigmas,
// cross-validation, and a verdict (good enough, or what to do).
std::string CalibrationReport(const CalibrationResult& result);

}  // namespace stria
