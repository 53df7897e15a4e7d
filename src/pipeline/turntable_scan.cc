#include "pipeline/turntable_scan.h"

#include <cmath>
#include <filesystem>

#include "util/error.h"
#include "util/image_io.h"
#include "util/logging.h"

namespace stria {
namespace {

namespace fs = std::filesystem;

bool IsFile(const fs::path& path) {
  std::error_code error;
  return fs::is_regular_file(path, error);
}

double ViewAngle(const SessionManifest& manifest, int view) {
  for (const FrameRecord& frame : manifest.frames) {
    if (frame.view == view) return frame.turntable_deg;
  }
  return 0;
}

}  // namespace

TurntableScan OpenTurntableScan(const std::string& path, const std::string& reconstruction,
                                ReconstructOptions reconstruct) {
  fs::path session_folder = path;
  fs::path views_folder = reconstruction;
  if (!IsFile(fs::path(path) / kManifestName)) {
    if (!IsFile(fs::path(path).parent_path() / kManifestName)) {
      ThrowInputError(path, "is neither a session (no session.yaml) nor a reconstruction inside one",
                      "Give the session folder or its reconstruction folder");
    }
    session_folder = fs::path(path).parent_path();
    if (views_folder.empty()) views_folder = path;
  }
  if (views_folder.empty()) views_folder = session_folder / "reconstruction";

  TurntableScan scan;
  scan.session_folder = session_folder.string();
  scan.reconstruction = views_folder.string();
  const Session session = Session::Open(scan.session_folder);
  scan.manifest = session.manifest();
  const SessionManifest& manifest = scan.manifest;
  if (!manifest.turntable.known) {
    ThrowInputError((session_folder / kManifestName).string(),
                    "has no turntable axis, so the poses of its views are unknown",
                    "Record on a calibrated turntable (stria simulate --views N does), or add the turntable key "
                    "(docs/session-format.md)");
  }
  scan.axis = TurntableAxis{Eigen::Vector3d(manifest.turntable.point_mm), Eigen::Vector3d(manifest.turntable.axis)};
  if (manifest.calibration.empty() && reconstruct.calibration_path.empty()) {
    ThrowInputError(scan.session_folder, "the session records no calibration",
                    "Record the rig's calibration with the session, or give one (--calibration)");
  }
  scan.rig = ReadCalibration(reconstruct.calibration_path.empty() ? (session_folder / manifest.calibration).string()
                                                                  : reconstruct.calibration_path);

  for (const int k : session.Views()) {
    TurntableView view;
    view.view = k;
    view.turntable_deg = ViewAngle(manifest, k);
    view.camera_from_turntable = CameraFromTurntable(scan.axis, view.turntable_deg);
    view.folder = (views_folder / ("view_" + std::to_string(k))).string();
    const fs::path depth_path = fs::path(view.folder) / "depth.tiff";
    if (!IsFile(depth_path)) {
      STRIA_LOG(Info) << "view " << k << " has no reconstruction in " << view.folder << "; reconstructing";
      reconstruct.view = k;
      Reconstruct(scan.session_folder, view.folder, reconstruct);
    }
    view.depth = ReadImage(depth_path.string());
    if (view.depth.type() != CV_32FC1 || view.depth.cols != scan.rig.camera.width ||
        view.depth.rows != scan.rig.camera.height) {
      ThrowInputError(depth_path.string(), "is not a float32 depth map of the camera's size",
                      "Reconstruct the view again");
    }
    for (int y = 0; y < view.depth.rows; ++y) {
      const float* row = view.depth.ptr<float>(y);
      for (int x = 0; x < view.depth.cols; ++x) view.decoded_pixels += std::isfinite(row[x]) ? 1 : 0;
    }
    scan.views.push_back(std::move(view));
  }
  return scan;
}

}  // namespace stria
