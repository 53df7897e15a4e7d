// A multi-view turntable session opened for the stages that combine its views (carve, fuse): the session, where
// its per-view reconstructions live, the rig, and every view's depth map with its pose. Views not reconstructed
// yet are reconstructed first.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "capture/session.h"
#include "geometry/calibration.h"
#include "geometry/rigid3.h"
#include "geometry/turntable.h"
#include "pipeline/reconstruct.h"

namespace stria {

struct TurntableView {
  int view = 0;
  double turntable_deg = 0;      // the view's turntable angle (manifest)
  Rigid3d camera_from_turntable;  // CameraFromTurntable(axis, turntable_deg)
  std::string folder;            // <reconstruction>/view_<k>
  cv::Mat depth;                 // CV_32FC1 of the camera's size, mm, NaN where nothing was decoded
  int decoded_pixels = 0;        // finite depths
};

struct TurntableScan {
  std::string session_folder;
  std::string reconstruction;  // the folder of view_<k>/
  SessionManifest manifest;
  TurntableAxis axis;
  RigCalibration rig;
  std::vector<TurntableView> views;  // in the session's view order
};

// Opens the session at `path` (a session folder, or a reconstruction folder inside one: then its parent is the
// session and `path` the reconstruction; `reconstruction`, when not empty, overrides either; by default
// <session>/reconstruction), reads the rig (reconstruct.calibration_path, else the session's calibration) and each
// view's depth.tiff, reconstructing with `reconstruct` (its view set per view) the views that have none. Throws
// InputError naming the folder or file when `path` is neither, the session has no turntable axis or no
// calibration, or a depth map is not a float32 map of the camera's size.
TurntableScan OpenTurntableScan(const std::string& path, const std::string& reconstruction,
                                ReconstructOptions reconstruct);

}  // namespace stria
