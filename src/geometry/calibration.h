// A camera-projector rig's calibration and its file (YAML in OpenCV FileStorage form, docs/calibration-format.md).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "geometry/lens_model.h"
#include "geometry/rigid3.h"

namespace stria {

// What a calibration run (stria calibrate) reports about itself; optional keys of the file, written when
// `present`. RMS values are RMS of 2-D residual lengths (docs/calibration-format.md).
struct CalibrationRunInfo {
  bool present = false;
  std::string board;                  // e.g. "chessboard 9x7 inner corners, 32.75 mm squares"
  std::vector<int> views;             // the session views used
  std::vector<double> view_rms_px;    // per used view, camera and projector residuals pooled
  std::array<double, LensModel::kNumParams> camera_sigma{};     // 1-sigma, LensModel::Params order; 0 = fixed
  std::array<double, LensModel::kNumParams> projector_sigma{};
  std::array<double, 3> rotation_sigma_deg{};   // projector_from_camera, angle-axis components
  std::array<double, 3> translation_sigma_mm{};
  double heldout_rms_px = -1;         // leave-one-pose-out RMS, -1 = not run
  int outliers = 0;                   // rejected observations
};

struct RigCalibration {
  LensModel camera;
  LensModel projector;
  Rigid3d projector_from_camera;  // X_projector = R X_camera + t, t in mm

  // Residual summary from the calibration that made this file; negative when unknown (e.g. imported).
  double rms_camera_px = -1;
  double rms_projector_px = -1;
  double rms_stereo_px = -1;
  std::string source;  // who made it: "stria simulate", "imported from <file>", ...
  CalibrationRunInfo run;  // optional report of the calibration run

  std::string Check() const;  // "" when valid
};

// Writes `calibration` to `path` (.yaml) atomically with the keys camera_size, camera_K, camera_dist,
// projector_size, projector_K, projector_dist, projector_from_camera_R, projector_from_camera_t (mm),
// the rms_* keys when known, source, created (ISO date) and stria_version; when calibration.run.present also
// board, view_ids, view_rms_px, camera_sigma, projector_sigma, projector_from_camera_R_sigma_deg,
// projector_from_camera_t_sigma_mm, heldout_rms_px and outliers (read back by ReadCalibration when present).
void WriteCalibration(const std::string& path, const RigCalibration& calibration);

// Reads a file written by WriteCalibration (or by hand in the same form: the "%YAML:1.0" line may be left out,
// and matrices may be plain sequences of numbers or of rows; XML and JSON FileStorage files read too). Throws
// InputError naming the file and the missing or malformed key: wrong matrix shape, skew in K, R not a rotation
// (|det R - 1| or an entry of RᵀR - I above 1e-6), or an invalid lens (LensModel::Check).
RigCalibration ReadCalibration(const std::string& path);

// Options for importing an OpenCV stereo calibration (cv::stereoCalibrate convention X_proj = R X_cam + T).
struct OpenCvStereoImportOptions {
  int camera_width = 0, camera_height = 0;        // pixels; required (the files rarely hold them)
  int projector_width = 0, projector_height = 0;  // pixels; required
  double translation_scale = 1.0;  // multiplies T, for files whose T is in board squares or metres
  std::string Check() const;
};

// What the importer found: the calibration, and which key it used for each quantity ("camera K from
// 'cam_int'"), so the operator can see that the file was read as meant.
struct OpenCvStereoImport {
  RigCalibration calibration;
  std::string keys_used;
};

// Reads an OpenCV FileStorage file (XML, YAML or JSON) with camera and projector K and distortion and R, T.
// Accepts the common key names: camera K from cam_int|camera_matrix|cameraMatrix|K1|M1|camera_K, camera
// distortion from cam_dist|dist_coeffs|distCoeffs|D1|camera_dist, projector K from proj_int|projector_matrix|
// K2|M2|projector_K, its distortion from proj_dist|D2|projector_dist, R from R|rotation|roration, T from
// T|translation; R may be a 3x3 matrix or a 3-vector (Rodrigues), T a 3x1 or 1x3 vector (multiplied by
// translation_scale). Distortion vectors may hold 4 (k3 = 0), 5, or 8 or more coefficients (the first five are
// used; keys_used says when nonzero ones beyond k3 were dropped). A scalar 'rms' (cv::stereoCalibrate's RMS, as
// kamino410/procam-calibration writes it) becomes rms_stereo_px; the other rms_* stay -1. The sizes come from
// the options. keys_used holds one line per quantity, each ending in '\n'. Throws InputError naming the file and
// the quantity that has no key it knows, or the key whose value is malformed (wrong shape, skew in K, R not a
// rotation).
OpenCvStereoImport ImportOpenCvStereo(const std::string& path, const OpenCvStereoImportOptions& options);

}  // namespace stria
