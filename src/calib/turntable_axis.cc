#include "calib/turntable_axis.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "capture/session.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRadToDeg = 180 / kPi;

double RotationAngle(const Eigen::Matrix3d& rotation) {
  return std::acos(std::clamp((rotation.trace() - 1) / 2, -1.0, 1.0));
}

// The signed angle of `rotation` about the unit axis `u`: its rotation vector projected on u.
double TurnAbout(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& u) {
  const Eigen::AngleAxisd angle_axis(rotation);
  return angle_axis.angle() * angle_axis.axis().dot(u);
}

struct Solution {
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  int pairs = 0;
};

// The closed-form fit over the pose pairs of `poses` (camera_from_board); centroid fixes the point along the axis.
bool Solve(const std::vector<Rigid3d>& poses, const Eigen::Vector3d& centroid, double min_pair_rad,
           Solution* solution) {
  Eigen::Matrix3d rotation_normal = Eigen::Matrix3d::Zero();
  std::vector<std::pair<size_t, size_t>> pairs;
  for (size_t i = 0; i < poses.size(); ++i) {
    for (size_t j = i + 1; j < poses.size(); ++j) {
      const Eigen::Matrix3d relative = poses[j].rotation * poses[i].rotation.transpose();
      if (RotationAngle(relative) < min_pair_rad) continue;
      const Eigen::Matrix3d a = relative - Eigen::Matrix3d::Identity();
      rotation_normal += a.transpose() * a;
      pairs.emplace_back(i, j);
    }
  }
  if (pairs.empty()) return false;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(rotation_normal);
  const Eigen::Vector3d u = eigen.eigenvectors().col(0).normalized();
  Eigen::Matrix3d normal = u * u.transpose();
  Eigen::Vector3d rhs = u * u.dot(centroid);
  for (const auto& [i, j] : pairs) {
    const Eigen::Matrix3d relative = poses[j].rotation * poses[i].rotation.transpose();
    const Eigen::Matrix3d a = Eigen::Matrix3d::Identity() - relative;
    const Eigen::Vector3d b = poses[j].translation - relative * poses[i].translation;
    normal += a.transpose() * a;
    rhs += a.transpose() * b;
  }
  solution->direction = u;
  solution->point = normal.ldlt().solve(rhs);
  solution->pairs = static_cast<int>(pairs.size());
  return true;
}

Eigen::Vector3d Centroid(const std::vector<Rigid3d>& poses, const std::vector<Eigen::Vector3d>& board_points) {
  Eigen::Vector3d board_centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& point : board_points) board_centroid += point;
  if (!board_points.empty()) board_centroid /= static_cast<double>(board_points.size());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Rigid3d& pose : poses) centroid += pose * board_centroid;
  return centroid / static_cast<double>(poses.size());
}

double DistanceToLine(const Eigen::Vector3d& point, const Eigen::Vector3d& line_point, const Eigen::Vector3d& u) {
  const Eigen::Vector3d offset = point - line_point;
  return (offset - offset.dot(u) * u).norm();
}

std::string Number(double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

}  // namespace

std::string TurntableAxisOptions::Check() const {
  const std::string detect_violation = detect.Check();
  if (!detect_violation.empty()) return "detect: " + detect_violation;
  STRIA_CHECK_OPTION_GE(min_views, 3);
  STRIA_CHECK_OPTION_GT(min_pair_angle_deg, 0.0);
  STRIA_CHECK_OPTION_LT(min_pair_angle_deg, 180.0);
  STRIA_CHECK_OPTION_GT(max_view_rms_px, 0.0);
  return "";
}

std::string TurntableAxisFit::BriefReport() const {
  std::ostringstream out;
  char line[320];
  std::snprintf(line, sizeof(line),
                "turntable axis from %d of %zu views (%d pose pairs):\n"
                "  direction (%.6f, %.6f, %.6f) +- %.3f deg, point (%.3f, %.3f, %.3f) mm +- %.3f mm across the axis\n"
                "  residuals: rotation %.4f deg RMS, translation %.4f mm RMS",
                used_views, views.size(), pairs, axis.direction.x(), axis.direction.y(), axis.direction.z(),
                direction_sigma_deg, axis.point_mm.x(), axis.point_mm.y(), axis.point_mm.z(), point_sigma_mm,
                rotation_rms_deg, translation_rms_mm);
  out << line;
  for (const TurntableViewFit& view : views) {
    if (view.used) {
      std::snprintf(line, sizeof(line), "\n  view %d: turned %.3f deg (recorded %.3f), pose RMS %.3f px", view.view,
                    view.angle_deg, view.recorded_deg, view.reprojection_rms_px);
    } else {
      std::snprintf(line, sizeof(line), "\n  view %d: not used: %s", view.view, view.reason.c_str());
    }
    out << line;
  }
  return out.str();
}

TurntableAxisFit FitTurntableAxis(std::vector<TurntableViewFit> views, const std::vector<Eigen::Vector3d>& board_points,
                                  const TurntableAxisOptions& options, const std::string& where) {
  ThrowIfInvalid(options, "TurntableAxisOptions");
  TurntableAxisFit fit;
  std::vector<Rigid3d> poses;
  std::vector<size_t> used;
  for (size_t k = 0; k < views.size(); ++k) {
    if (!views[k].used) continue;
    poses.push_back(views[k].camera_from_board);
    used.push_back(k);
  }
  std::string reasons;
  for (const TurntableViewFit& view : views) {
    if (!view.used) reasons += "\n  view " + std::to_string(view.view) + ": " + view.reason;
  }
  if (static_cast<int>(poses.size()) < options.min_views) {
    ThrowInputError(where,
                    "only " + std::to_string(poses.size()) + " views give a board pose; the turntable axis needs " +
                        std::to_string(options.min_views) + reasons,
                    "Record more turntable angles with the whole board in view");
  }
  const double min_pair_rad = options.min_pair_angle_deg / kRadToDeg;
  const Eigen::Vector3d centroid = Centroid(poses, board_points);
  Solution solution;
  if (!Solve(poses, centroid, min_pair_rad, &solution)) {
    ThrowInputError(where,
                    "no two views are turned by " + Number(options.min_pair_angle_deg) +
                        " degrees or more: the board did not turn about an axis",
                    "Turn the turntable between the views (e.g. 15 degrees a step)");
  }
  Eigen::Vector3d u = solution.direction;

  // Angles from the first used view; the sign follows the recorded angles when they vary.
  std::vector<double> angles(poses.size(), 0);
  for (size_t m = 0; m < poses.size(); ++m) {
    angles[m] = TurnAbout(poses[m].rotation * poses[0].rotation.transpose(), u);
  }
  double agreement = 0;
  for (size_t m = 0; m < poses.size(); ++m) {
    agreement += angles[m] * (views[used[m]].recorded_deg - views[used[0]].recorded_deg);
  }
  bool flip = agreement < 0;
  if (agreement == 0) {
    for (size_t m = 1; m < poses.size(); ++m) {
      if (std::abs(angles[m]) >= min_pair_rad) {
        flip = angles[m] < 0;
        break;
      }
    }
  }
  if (flip) {
    u = -u;
    for (double& angle : angles) angle = -angle;
  }
  fit.axis.direction = u;
  fit.axis.point_mm = solution.point;
  fit.pairs = solution.pairs;
  fit.used_views = static_cast<int>(poses.size());
  for (size_t m = 0; m < poses.size(); ++m) views[used[m]].angle_deg = angles[m] * kRadToDeg;

  // Residuals over the pairs.
  double rotation_sum = 0, translation_sum = 0;
  int count = 0;
  for (size_t i = 0; i < poses.size(); ++i) {
    for (size_t j = i + 1; j < poses.size(); ++j) {
      const Eigen::Matrix3d relative = poses[j].rotation * poses[i].rotation.transpose();
      if (RotationAngle(relative) < min_pair_rad) continue;
      const Eigen::Matrix3d turn = AxisAngle(u, angles[j] - angles[i]);
      rotation_sum += std::pow(RotationAngle(relative * turn.transpose()) * kRadToDeg, 2);
      const Eigen::Vector3d residual = (Eigen::Matrix3d::Identity() - relative) * solution.point -
                                       (poses[j].translation - relative * poses[i].translation);
      translation_sum += residual.squaredNorm();
      ++count;
    }
  }
  fit.rotation_rms_deg = std::sqrt(rotation_sum / count);
  fit.translation_rms_mm = std::sqrt(translation_sum / count);

  // Leave-one-view-out: the jackknife's standard errors.
  if (poses.size() > static_cast<size_t>(options.min_views)) {
    double direction_sum = 0, point_sum = 0;
    int runs = 0;
    for (size_t leave = 0; leave < poses.size(); ++leave) {
      std::vector<Rigid3d> subset;
      for (size_t m = 0; m < poses.size(); ++m) {
        if (m != leave) subset.push_back(poses[m]);
      }
      Solution partial;
      if (!Solve(subset, centroid, min_pair_rad, &partial)) continue;
      const double cosine = std::min(1.0, std::abs(partial.direction.dot(u)));
      direction_sum += std::pow(std::acos(cosine) * kRadToDeg, 2);
      point_sum += std::pow(DistanceToLine(partial.point, solution.point, u), 2);
      ++runs;
    }
    if (runs > 1) {
      const double factor = static_cast<double>(runs - 1) / runs;
      fit.direction_sigma_deg = std::sqrt(factor * direction_sum);
      fit.point_sigma_mm = std::sqrt(factor * point_sum);
    }
  }
  fit.views = std::move(views);
  return fit;
}

bool BoardPoseFromCorners(const LensModel& camera, const ChessboardSpec& board,
                          const std::vector<Eigen::Vector2d>& corners, Rigid3d* camera_from_board, double* rms_px) {
  const std::vector<Eigen::Vector3d> model = board.Corners();
  if (corners.size() != model.size() || corners.size() < 4) return false;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> normalised;
  for (size_t k = 0; k < corners.size(); ++k) {
    Eigen::Vector3d ray;
    if (!camera.Unproject(corners[k], &ray)) return false;
    object.emplace_back(model[k].x(), model[k].y(), model[k].z());
    normalised.emplace_back(ray.x() / ray.z(), ray.y() / ray.z());
  }
  cv::Mat rvec, tvec;
  if (!cv::solvePnP(object, normalised, cv::Mat::eye(3, 3, CV_64F), cv::Mat(), rvec, tvec, false,
                    cv::SOLVEPNP_ITERATIVE)) {
    return false;
  }
  cv::Mat rotation;
  cv::Rodrigues(rvec, rotation);
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r(i, j) = rotation.at<double>(i, j);
  }
  *camera_from_board = Rigid3d(r, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
  double sum = 0;
  for (size_t k = 0; k < corners.size(); ++k) {
    Eigen::Vector2d pixel;
    if (!camera.Project(*camera_from_board * model[k], &pixel)) return false;
    sum += (pixel - corners[k]).squaredNorm();
  }
  *rms_px = std::sqrt(sum / static_cast<double>(corners.size()));
  return true;
}

TurntableAxisFit CalibrateTurntableAxis(const std::string& folder, const RigCalibration& rig,
                                        const ChessboardSpec& board, const TurntableAxisOptions& options) {
  ThrowIfInvalid(options, "TurntableAxisOptions");
  ThrowIfInvalid(board, "ChessboardSpec");
  const Session session = Session::Open(folder);
  const SessionManifest& manifest = session.manifest();
  int white = -1;
  for (int i = 0; i < NumPatterns(manifest.patterns); ++i) {
    if (PatternName(manifest.patterns, i) == "white") white = i;
  }
  if (white < 0) {
    ThrowInputError(folder, "its pattern sequence has no all-white frame to find the board in",
                    "Record the board views with a sequence that has a white frame (e.g. the Gray code)");
  }
  if (manifest.camera.width != rig.camera.width || manifest.camera.height != rig.camera.height) {
    ThrowInputError(folder,
                    "its camera is " + std::to_string(manifest.camera.width) + "x" +
                        std::to_string(manifest.camera.height) + ", the calibration's " +
                        std::to_string(rig.camera.width) + "x" + std::to_string(rig.camera.height),
                    "Give the calibration of the camera that recorded the session");
  }
  const ImageExpectation expected{manifest.camera.width, manifest.camera.height, manifest.camera.bit_depth,
                                  manifest.camera.channels};
  std::vector<TurntableViewFit> views;
  const std::vector<int> indices = session.Views();
  Progress progress("Finding the board on the turntable", static_cast<int64_t>(indices.size()));
  for (const int view : indices) {
    TurntableViewFit fit;
    fit.view = view;
    const FrameRecord* frame = nullptr;
    for (const FrameRecord& record : manifest.frames) {
      if (record.view == view && record.pattern == white) frame = &record;
    }
    if (frame == nullptr) {
      fit.reason = "no white frame";
    } else {
      fit.recorded_deg = frame->turntable_deg;
      cv::Mat image = ReadImage(session.FramePath(*frame), expected);
      if (image.channels() == 3) {
        cv::Mat grey;
        cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
        image = grey;
      }
      const BoardDetection detection = DetectChessboard(image, board, options.detect);
      if (detection.status != BoardStatus::kFound) {
        fit.reason = std::string("board ") + BoardStatusName(detection.status) +
                     (detection.reason.empty() ? "" : ": " + detection.reason);
      } else if (!BoardPoseFromCorners(rig.camera, board, detection.corners, &fit.camera_from_board,
                                       &fit.reprojection_rms_px)) {
        fit.reason = "no board pose from the corners";
      } else if (fit.reprojection_rms_px > options.max_view_rms_px) {
        fit.reason = "the board pose reprojects with " + Number(fit.reprojection_rms_px) + " px RMS (limit " +
                     Number(options.max_view_rms_px) + "): wrong calibration or a bent board";
      } else {
        fit.used = true;
      }
    }
    views.push_back(fit);
    progress.Update(static_cast<int64_t>(views.size()));
  }
  progress.Finish();
  return FitTurntableAxis(std::move(views), board.Corners(), options, folder);
}

void WriteTurntableAxisFile(const std::string& path, const TurntableAxisFit& fit) {
  std::ostringstream out;
  out << "# Turntable axis from a board on the turntable (stria calibrate-turntable), camera frame, mm.\n"
      << "# The `turntable` line is the session key of docs/session-format.md.\n";
  out << "turntable: {point_x_mm: " << Number(fit.axis.point_mm.x()) << ", point_y_mm: "
      << Number(fit.axis.point_mm.y()) << ", point_z_mm: " << Number(fit.axis.point_mm.z())
      << ", axis_x: " << Number(fit.axis.direction.x()) << ", axis_y: " << Number(fit.axis.direction.y())
      << ", axis_z: " << Number(fit.axis.direction.z()) << "}\n";
  out << "used_views: " << fit.used_views << "\npairs: " << fit.pairs << "\n";
  out << "direction_sigma_deg: " << Number(fit.direction_sigma_deg) << "\n";
  out << "point_sigma_mm: " << Number(fit.point_sigma_mm) << "\n";
  out << "rotation_rms_deg: " << Number(fit.rotation_rms_deg) << "\n";
  out << "translation_rms_mm: " << Number(fit.translation_rms_mm) << "\n";
  out << "views:\n";
  for (const TurntableViewFit& view : fit.views) {
    out << "  - {view: " << view.view << ", used: " << (view.used ? "true" : "false")
        << ", recorded_deg: " << Number(view.recorded_deg);
    if (view.used) {
      out << ", angle_deg: " << Number(view.angle_deg) << ", pose_rms_px: " << Number(view.reprojection_rms_px);
    } else {
      out << ", reason: \"" << view.reason << "\"";
    }
    out << "}\n";
  }
  WriteFileAtomic(path, out.str());
}

TurntableAxis ReadTurntableAxisFile(const std::string& path) {
  const std::string text = ReadFile(path);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    ThrowInputError(path, "malformed YAML at line " + std::to_string(e.mark.line + 1) + ": " + e.msg,
                    "Write it with stria calibrate-turntable");
  }
  const YAML::Node node = root.IsMap() ? root["turntable"] : YAML::Node();
  if (!node.IsDefined() || !node.IsMap()) {
    ThrowInputError(path, "has no 'turntable' map", "Write it with stria calibrate-turntable");
  }
  TurntableAxis axis;
  const char* keys[6] = {"point_x_mm", "point_y_mm", "point_z_mm", "axis_x", "axis_y", "axis_z"};
  double values[6] = {0, 0, 0, 0, 0, 0};
  for (int i = 0; i < 6; ++i) {
    try {
      if (!node[keys[i]].IsDefined()) throw YAML::Exception(YAML::Mark::null_mark(), "missing");
      values[i] = node[keys[i]].as<double>();
    } catch (const YAML::Exception&) {
      ThrowInputError(path, std::string("key 'turntable.") + keys[i] + "' is missing or not a number",
                      "Write it with stria calibrate-turntable");
    }
    if (!std::isfinite(values[i])) {
      ThrowInputError(path, std::string("key 'turntable.") + keys[i] + "' is not finite",
                      "Write it with stria calibrate-turntable");
    }
  }
  axis.point_mm = Eigen::Vector3d(values[0], values[1], values[2]);
  axis.direction = Eigen::Vector3d(values[3], values[4], values[5]);
  if (axis.direction.norm() == 0) {
    ThrowInputError(path, "the turntable axis direction is zero", "Write it with stria calibrate-turntable");
  }
  axis.direction.normalize();
  return axis;
}

void ApplyTurntableAxis(const std::string& folder, const TurntableAxis& axis) {
  const Session session = Session::Open(folder);  // validates the session and its frames
  SessionManifest manifest = session.manifest();
  const Eigen::Vector3d direction = axis.direction.normalized();
  manifest.turntable.known = true;
  for (int i = 0; i < 3; ++i) {
    manifest.turntable.point_mm[i] = axis.point_mm[i];
    manifest.turntable.axis[i] = direction[i];
  }
  WriteFileAtomic(folder + "/" + kManifestName, ManifestToYaml(manifest));
  STRIA_LOG(Info) << folder << ": turntable axis written into " << kManifestName;
}

}  // namespace stria
