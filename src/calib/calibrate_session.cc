#include "calib/calibrate_session.h"

#include <cmath>
#include <sstream>

#include <algorithm>

#include <opencv2/imgproc.hpp>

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

int BlackIndex(const GrayCodeOptions& code) {
  const std::vector<GrayFrame> frames = GrayCodeFrames(code);
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].kind == GrayFrame::Kind::kBlack) return static_cast<int>(i);
  }
  return -1;
}

double PixelValue(const cv::Mat& image, int x, int y) {
  return image.depth() == CV_16U ? image.at<uint16_t>(y, x) : image.at<uint8_t>(y, x);
}

// Decoded pixels on a grid inside the hull of the board's corners, white squares only (SessionCalibrationOptions::
// dense_samples).
std::vector<ViewObservation::DenseSample> DenseBoardSamples(const CodeMap& codes, const cv::Mat& white,
                                                            const cv::Mat& black,
                                                            const std::vector<Eigen::Vector2d>& corners, int target) {
  std::vector<ViewObservation::DenseSample> samples;
  if (target <= 0 || corners.size() < 3 || !codes.HasU() || !codes.HasV()) return samples;
  std::vector<cv::Point2f> points, hull;
  for (const Eigen::Vector2d& c : corners) points.emplace_back(static_cast<float>(c.x()), static_cast<float>(c.y()));
  cv::convexHull(points, hull);
  const double area = cv::contourArea(hull);
  if (area <= 0) return samples;
  const int stride = std::max(1, static_cast<int>(std::sqrt(area / target)));
  const cv::Rect box = cv::boundingRect(hull) & cv::Rect(0, 0, codes.u.cols, codes.u.rows);
  struct Candidate {
    ViewObservation::DenseSample sample;
    double contrast;
  };
  std::vector<Candidate> candidates;
  for (int y = box.y + stride / 2; y < box.y + box.height; y += stride) {
    for (int x = box.x + stride / 2; x < box.x + box.width; x += stride) {
      if (cv::pointPolygonTest(hull, cv::Point2f(static_cast<float>(x), static_cast<float>(y)), false) <= 0) continue;
      if (codes.label.at<uint8_t>(y, x) != static_cast<uint8_t>(CodeLabel::kValid)) continue;
      const float u = codes.u.at<float>(y, x), v = codes.v.at<float>(y, x);
      if (!std::isfinite(u) || !std::isfinite(v)) continue;
      const double contrast = black.empty() ? PixelValue(white, x, y) : PixelValue(white, x, y) - PixelValue(black, x, y);
      candidates.push_back({{Eigen::Vector2d(x, y), Eigen::Vector2d(u, v)}, contrast});
    }
  }
  if (candidates.empty()) return samples;
  std::vector<double> contrasts;
  for (const Candidate& c : candidates) contrasts.push_back(c.contrast);
  const size_t rank = contrasts.size() * 9 / 10;
  std::nth_element(contrasts.begin(), contrasts.begin() + static_cast<std::ptrdiff_t>(rank), contrasts.end());
  const double threshold = 0.5 * contrasts[rank];
  for (const Candidate& c : candidates) {
    if (c.contrast >= threshold) samples.push_back(c.sample);
  }
  return samples;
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
  STRIA_CHECK_OPTION_GE(dense_samples, 0);
  return {};
}

PoseCheck ObservePose(const std::vector<cv::Mat>& frames, const GrayCodeOptions& code, const ChessboardSpec& board,
                      const SessionCalibrationOptions& options, int view, const std::string& where) {
  ThrowIfInvalid(options, "SessionCalibrationOptions");
  CheckSequence(code, where);
  PoseCheck check;
  check.view = view;
  check.detection = DetectBoard(frames[WhiteIndex(code)], board, options.detect);
  if (check.detection.status != BoardStatus::kFound) {
    check.reason = check.detection.reason;
    return check;
  }
  const CodeMap codes = DecodeGray(code, frames, options.decode);
  const std::vector<ProjectorCorner> corners = ProjectorCorners(codes, check.detection.corners, options.corners);
  ViewObservation& observation = check.observation;
  observation.view = view;
  // One entry per board corner; a partial ChArUco view marks the corners it did not see.
  const size_t n = static_cast<size_t>(board.NumCorners());
  const bool partial = check.detection.corners.size() < n;
  observation.camera.assign(n, Eigen::Vector2d::Zero());
  observation.projector.assign(n, Eigen::Vector2d::Zero());
  observation.projector_valid.assign(n, false);
  if (partial) observation.camera_valid.assign(n, false);
  std::string first_reason;
  for (size_t i = 0; i < corners.size(); ++i) {
    const ProjectorCorner& corner = corners[i];
    const size_t k = static_cast<size_t>(check.detection.ids[i]);
    STRIA_CHECK_LT(k, n);
    observation.camera[k] = check.detection.corners[i];
    if (partial) observation.camera_valid[k] = true;
    observation.projector[k] = corner.pixel;
    observation.projector_valid[k] = corner.valid;
    if (corner.valid) {
      ++check.projector_corners;
      check.mean_homography_rms_px += corner.fit_rms_px;
    } else if (first_reason.empty()) {
      first_reason = corner.reason;
    }
  }
  if (check.projector_corners > 0) check.mean_homography_rms_px /= check.projector_corners;
  // Of the corners the camera saw (all of a chessboard's).
  const int seen = static_cast<int>(check.detection.corners.size());
  const int needed = static_cast<int>(std::ceil(options.min_projector_corner_fraction * seen));
  if (check.projector_corners < std::max(needed, options.calibrate.min_projector_corners)) {
    std::ostringstream reason;
    reason << "only " << check.projector_corners << " of " << seen
           << " corners have a projector position (first problem: " << first_reason
           << "): check that the projector lights the whole board and the exposure";
    check.reason = reason.str();
    return check;
  }
  const int black = BlackIndex(code);
  observation.dense = DenseBoardSamples(codes, frames[WhiteIndex(code)], black >= 0 ? frames[black] : cv::Mat(),
                                        check.detection.corners, options.dense_samples);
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
