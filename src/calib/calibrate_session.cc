#include "calib/calibrate_session.h"

#include <cmath>
#include <sstream>

#include "capture/session.h"
#include "util/error.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

int WhiteIndex(const GrayCodeOptions& code) {
  const std::vector<GrayFrame> frames = GrayCodeFrames(code);
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].kind == GrayFrame::Kind::kWhite) return static_cast<int>(i);
  }
  return -1;
}

void CheckSequence(const GrayCodeOptions& code, const std::string& where) {
  if (!code.columns || !code.rows) {
    ThrowInputError(where, "the Gray-code sequence lacks " + std::string(code.columns ? "row" : "column") + " codes",
                    "Record calibration poses with both column and row codes");
  }
  if (WhiteIndex(code) < 0) {
    ThrowInputError(where, "the Gray-code sequence has no white frame to find the board in",
                    "Record calibration poses with white and black frames");
  }
}

}  // namespace

std::string SessionCalibrationOptions::Check() const {
  std::string violation = detect.Check();
  if (!violation.empty()) return "detect." + violation;
  violation = decode.Check();
  if (!violation.empty()) return "decode." + violation;
  violation = corners.Check();
  if (!violation.empty()) return "corners." + violation;
  violation = calibrate.Check();
  if (!violation.empty()) return "calibrate." + violation;
  STRIA_CHECK_OPTION_GE(min_projector_corner_fraction, 0.0);
  STRIA_CHECK_OPTION_LE(min_projector_corner_fraction, 1.0);
  return {};
}

PoseCheck ObservePose(const std::vector<cv::Mat>& frames, const GrayCodeOptions& code, const ChessboardSpec& board,
                      const SessionCalibrationOptions& options, int view, const std::string& where) {
  ThrowIfInvalid(options, "SessionCalibrationOptions");
  CheckSequence(code, where);
  PoseCheck check;
  check.view = view;
  check.detection = DetectChessboard(frames[WhiteIndex(code)], board, options.detect);
  if (check.detection.status != BoardStatus::kFound) {
    check.reason = check.detection.reason;
    return check;
  }
  const CodeMap codes = DecodeGray(code, frames, options.decode);
  const std::vector<ProjectorCorner> corners = ProjectorCorners(codes, check.detection.corners, options.corners);
  ViewObservation& observation = check.observation;
  observation.view = view;
  observation.camera = check.detection.corners;
  std::string first_reason;
  for (const ProjectorCorner& corner : corners) {
    observation.projector.push_back(corner.pixel);
    observation.projector_valid.push_back(corner.valid);
    if (corner.valid) {
      ++check.projector_corners;
      check.mean_homography_rms_px += corner.fit_rms_px;
    } else if (first_reason.empty()) {
      first_reason = corner.reason;
    }
  }
  if (check.projector_corners > 0) check.mean_homography_rms_px /= check.projector_corners;
  const int needed = static_cast<int>(std::ceil(options.min_projector_corner_fraction * board.NumCorners()));
  if (check.projector_corners < std::max(needed, options.calibrate.min_projector_corners)) {
    std::ostringstream reason;
    reason << "only " << check.projector_corners << " of " << board.NumCorners()
           << " corners have a projector position (first problem: " << first_reason
           << "): check that the projector lights the whole board and the exposure";
    check.reason = reason.str();
    return check;
  }
  check.usable = true;
  return check;
}

SessionCalibration CalibrateSession(const std::string& folder, const ChessboardSpec& board,
                                    const SessionCalibrationOptions& options) {
  ThrowIfInvalid(options, "SessionCalibrationOptions");
  const Session session = Session::Open(folder);
  const SessionManifest& manifest = session.manifest();
  if (manifest.patterns.family != "gray") {
    ThrowInputError(folder, "the session's patterns are '" + manifest.patterns.family + "', not Gray codes",
                    "Record calibration poses with --pattern gray");
  }
  const GrayCodeOptions code = GrayCodeOptionsFromSpec(manifest.patterns);
  CheckSequence(code, folder);
  SessionCalibration out;
  CalibrationData data(board, manifest.camera.width, manifest.camera.height, manifest.projector.width,
                       manifest.projector.height);
  for (const int view : session.Views()) {
    const std::vector<cv::Mat> frames = session.ReadView(view);
    PoseCheck check = ObservePose(frames, code, board, options, view, folder);
    if (check.usable) {
      data.AddView(check.observation);
      STRIA_LOG(Info) << "pose " << view << ": board found, " << check.projector_corners << " of "
                      << board.NumCorners() << " projector corners (local homography RMS "
                      << check.mean_homography_rms_px << " px)";
    } else {
      STRIA_LOG(Warning) << "pose " << view << " left out: " << check.reason;
    }
    out.poses.push_back(std::move(check));
  }
  if (data.NumViews() < options.calibrate.min_views) {
    std::ostringstream problem;
    problem << "only " << data.NumViews() << " of " << out.poses.size()
            << " poses are usable, a calibration needs at least " << options.calibrate.min_views;
    for (const PoseCheck& pose : out.poses) {
      if (!pose.usable) problem << "; pose " << pose.view << ": " << pose.reason;
    }
    ThrowInputError(folder, problem.str(),
                    "Capture more board poses (about 10 to 20, tilted in different directions, covering the whole "
                    "image of both devices)");
  }
  out.result = data.Solve(options.calibrate, folder);
  return out;
}

}  // namespace stria
