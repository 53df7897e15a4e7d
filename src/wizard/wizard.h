// The calibration wizard: the steps `stria calibrate` walks an operator through, as a state machine that a
// terminal front end (tools/calibrate_wizard.cc), a script or a test drives:
//   exposure check (white and black frames: no clipping, enough contrast, advice)
//   -> Capture a pose from a PoseSource -> feedback (board found or why not, residuals, coverage of the camera and
//      projector images as grids, board tilts seen, what is still missing)
//   -> Accept / Reject / Redo (retake the same pose)  ... repeated ...
//   -> Solve (calib/calibrate.h) -> the brief report (RMS per device, worst view, outliers, sigmas, verdict)
//   -> the full report (PNG coverage maps and residual plots, a per-view table) -> the calibration file.
// The wizard holds no terminal code; every step returns values the front end prints.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "calib/calibrate.h"
#include "calib/calibrate_session.h"
#include "wizard/pose_source.h"

namespace stria {

struct ExposureOptions {
  double clip_level = 0.98;             // a white-frame pixel at or above this fraction of full scale is clipped
  double max_clipped_fraction = 0.002;  // of the lit pixels (white - black above min_lit)
  double min_contrast = 0.15;           // the 90th percentile of white - black, fraction of full scale
  double min_lit = 0.05;                // white - black above this: the pixel is lit by the projector
  double max_black_level = 0.5;         // the median black-frame level of lit pixels: above it, too much ambient

  std::string Check() const;
};

struct ExposureCheck {
  bool ok = false;
  double clipped_fraction = 0;  // of the lit pixels, clipped in the white frame
  double contrast = 0;          // 90th percentile of white - black, fraction of full scale
  double black_level = 0;       // median black level of lit pixels, fraction of full scale
  double lit_fraction = 0;      // of the image
  std::string advice;           // "" when ok; else what to change
};

// Checks a white and a black frame of the same view (CV_8UC1 or CV_16UC1, same size: a caller bug otherwise).
ExposureCheck CheckExposure(const cv::Mat& white, const cv::Mat& black, const ExposureOptions& options = {});

// Which cells of a device's image the accepted poses covered: count[r * cols + c] = poses whose board (the convex
// hull of its corners in that device) contains the cell's centre.
struct CoverageGrid {
  int cols = 8, rows = 6;
  int width = 0, height = 0;  // the device image
  std::vector<int> count;

  int CoveredCells() const;
  // Rows of characters, one per cell: '.' uncovered, '1'..'9' poses, '#' ten or more.
  std::string Text() const;
  // The image regions (of a 3 x 3 split: "top left", ..., "centre", ...) less than half of whose cells are covered.
  std::vector<std::string> MissingRegions() const;
};

// Tilt of the board in the camera image, from the foreshortening of its outline: the relative length difference of
// its left and right edges (turn about its vertical axis) and of its top and bottom edges (about its horizontal
// axis). The outline is the board's four outer inner corners: detected, or (a ChArUco board in partial view) mapped
// into the image by a board-plane homography fitted to the corners it saw, by their ids. A pose counts as tilted in a direction when the difference exceeds TiltOptions::min_foreshortening.
enum class Tilt { kFlat, kLeft, kRight, kUp, kDown };
const char* TiltName(Tilt tilt);
constexpr int kNumTilts = 5;

struct PoseFeedback {
  int view = 0;
  std::string label;
  PoseCheck check;                     // board found, projector corners, reason
  int board_corners = 0;               // the board's inner corners (a partial ChArUco view detects fewer)
  ExposureCheck exposure;
  double camera_homography_rms_px = -1;  // board-plane homography fit to the camera corners (lens distortion and
                                         // corner noise); -1 when the board was not found
  std::vector<Tilt> tilts;             // directions this pose shows (kFlat alone when none)
  double turn_lr = 0, turn_ud = 0;     // the foreshortening measures (signed relative differences)
  std::string Text() const;            // the operator's summary of the pose
};

struct WizardOptions {
  ChessboardSpec board;
  SessionCalibrationOptions calibration;
  ExposureOptions exposure;
  int grid_cols = 8, grid_rows = 6;   // coverage grid per device
  double min_foreshortening = 0.06;   // a tilt counts from this relative edge-length difference
  int recommended_poses = 12;         // the wizard suggests solving from here on

  std::string Check() const;
};

class CalibrationWizard {
 public:
  // `source` must outlive the wizard.
  CalibrationWizard(const WizardOptions& options, PoseSource* source);

  // Captures the next pose (it becomes the pending pose, replacing one not yet accepted or rejected) and checks
  // it. Returns false when the source has no more poses.
  bool Capture(PoseFeedback* feedback);
  // Retakes the pending pose (the last one when none is pending). Returns false when the source cannot retake.
  bool Redo(PoseFeedback* feedback);
  bool HasPending() const { return has_pending_; }
  // Accepts the pending pose: false (and the pose stays pending) when it is not usable (see its reason).
  // Throws InternalError when nothing is pending.
  bool Accept();
  void Reject();  // drops the pending pose (InternalError when nothing is pending)

  int Accepted() const { return static_cast<int>(accepted_.size()); }
  int Rejected() const { return rejected_; }
  const CoverageGrid& camera_coverage() const { return camera_coverage_; }
  const CoverageGrid& projector_coverage() const { return projector_coverage_; }
  const std::array<int, kNumTilts>& tilt_counts() const { return tilt_counts_; }
  // The coverage maps side by side and the tilts seen, as text.
  std::string CoverageText() const;
  // What the accepted poses still lack (regions of each device, tilts, pose count); empty when nothing.
  std::vector<std::string> Missing() const;

  // Solves with the accepted poses. Throws InputError naming the source when fewer than the minimum are accepted.
  const CalibrationResult& Solve();
  bool Solved() const { return solved_; }
  const CalibrationResult& result() const { return result_; }
  // CalibrationReport(result) and the coverage still missing.
  std::string BriefReport() const;
  // Writes to `folder`: report.txt (brief report, per-view table, coverage), views.csv, residuals.csv (every
  // board corner of the used views in each device: observed position and residual = projected - observed, px,
  // against the final solution; the rejected observations included), camera_coverage.png,
  // projector_coverage.png, camera_residuals.png, projector_residuals.png. After Solve.
  void WriteFullReport(const std::string& folder) const;
  // Writes the calibration file (with the run report). Throws InputError naming `path` when the solve failed:
  // a failed calibration is never written.
  void WriteCalibrationFile(const std::string& path) const;

 private:
  void Check(const CapturedPose& pose, PoseFeedback* feedback);
  void EnsureData();
  WizardOptions options_;
  PoseSource* source_;
  std::unique_ptr<CalibrationData> data_;
  std::vector<PoseFeedback> accepted_;
  PoseFeedback pending_;
  bool has_pending_ = false;
  int rejected_ = 0;
  CoverageGrid camera_coverage_, projector_coverage_;
  std::array<int, kNumTilts> tilt_counts_{};
  CalibrationResult result_;
  bool solved_ = false;
};

}  // namespace stria
