// Calibration from a recorded session (capture/session.h): every view is one board pose with a full Gray-code
// sequence (columns and rows; white and black). Per pose: the board is found in the white frame, the sequence
// decoded (decode/gray_decode.h, sub-pixel) and each corner's projector position taken from a local homography
// (board_detect.h); then the joint calibration (calibrate.h). ObservePose is the per-pose step a wizard calls
// right after capturing a pose.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "calib/board_detect.h"
#include "calib/calibrate.h"
#include "decode/gray_decode.h"
#include "pattern/gray_code.h"

namespace stria {

struct SessionCalibrationOptions {
  BoardDetectOptions detect;
  GrayDecodeOptions decode;
  ProjectorCornerOptions corners;
  CalibrateOptions calibrate;
  // A pose with fewer valid projector corners than this fraction of the corners the camera found (all of a
  // chessboard's, those in view of a ChArUco board) is reported as unusable.
  double min_projector_corner_fraction = 0.5;
  // Dense board samples per pose for CalibrateOptions::dense (ViewObservation::dense; 0 = none): decoded pixels
  // on a regular grid inside the hull of the board's corners, on its white squares only (white - black at least
  // half the pose's 90th percentile there: the black squares decode with a tenth of the contrast).
  int dense_samples = 400;

  std::string Check() const;
};

// What one pose gave, and why it is (not) usable.
struct PoseCheck {
  int view = 0;
  bool usable = false;
  std::string reason;              // "" when usable; else for the operator
  BoardDetection detection;
  int projector_corners = 0;       // valid projector corners
  double mean_homography_rms_px = 0;  // over valid corners
  ViewObservation observation;     // filled when the board was found
};

// Checks one pose: frames[i] shows GrayCodeFrames(code)[i]; the sequence must have columns, rows and a white
// frame (else InputError naming `where`).
PoseCheck ObservePose(const std::vector<cv::Mat>& frames, const GrayCodeOptions& code, const ChessboardSpec& board,
                      const SessionCalibrationOptions& options, int view, const std::string& where);

struct SessionCalibration {
  std::vector<PoseCheck> poses;
  CalibrationResult result;
};

// Opens the session at `folder`, checks every view and solves with the usable ones. Throws InputError naming the
// folder when it is not a Gray-code session with columns, rows and white frames, or when too few poses are usable
// (the message lists every pose's reason).
SessionCalibration CalibrateSession(const std::string& folder, const ChessboardSpec& board,
                                    const SessionCalibrationOptions& options);

}  // namespace stria
