#include "calib/calibrate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <sstream>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <opencv2/calib3d.hpp>

#include "util/error.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr int kIntrinsics = LensModel::kNumParams;  // fx fy cx cy k1 k2 p1 p2 k3
constexpr int kPose = 6;                            // angle-axis (3), translation mm (3)
constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
// Plausibility of a solved focal length, in image widths (real lenses: about 0.3 for a fisheye-like wide angle,
// about 10 for a long telephoto), and the largest focal sigma, as a fraction of it, that still counts as determined.
constexpr double kMinFocalPerWidth = 0.1;
constexpr double kMaxFocalPerWidth = 20.0;
constexpr double kMaxFocalSigmaFraction = 0.05;
// The median of a 2-D Gaussian residual's length is sigma sqrt(2 ln 2).
const double kMedianLengthPerSigma = std::sqrt(2 * std::log(2.0));
constexpr int kUnprojectIterations = 12;  // fixed-point steps of UnprojectWithLens

// LensModel::Project in Ceres' templated form (the formula of geometry/lens_model.h).
template <typename T>
void ProjectWithLens(const T* lens, const T* point, T* pixel) {
  const T x = point[0] / point[2];
  const T y = point[1] / point[2];
  const T r2 = x * x + y * y;
  const T radial = T(1) + r2 * (lens[4] + r2 * (lens[5] + r2 * lens[8]));
  const T xd = x * radial + T(2) * lens[6] * x * y + lens[7] * (r2 + T(2) * x * x);
  const T yd = y * radial + lens[6] * (r2 + T(2) * y * y) + T(2) * lens[7] * x * y;
  pixel[0] = lens[0] * xd + lens[2];
  pixel[1] = lens[1] * yd + lens[3];
}

template <typename T>
void TransformPoint(const T* pose, const T* point, T* out) {
  ceres::AngleAxisRotatePoint(pose, point, out);
  out[0] += pose[3];
  out[1] += pose[4];
  out[2] += pose[5];
}

struct CameraCost {
  Eigen::Vector3d board_point;
  Eigen::Vector2d observed;
  double weight;  // 1 / the device's sigma
  template <typename T>
  bool operator()(const T* lens, const T* camera_from_board, T* residual) const {
    const T point[3] = {T(board_point.x()), T(board_point.y()), T(board_point.z())};
    T in_camera[3], pixel[2];
    TransformPoint(camera_from_board, point, in_camera);
    ProjectWithLens(lens, in_camera, pixel);
    residual[0] = (pixel[0] - observed.x()) * weight;
    residual[1] = (pixel[1] - observed.y()) * weight;
    return true;
  }
};

struct ProjectorCost {
  Eigen::Vector3d board_point;
  Eigen::Vector2d observed;
  double weight;
  template <typename T>
  bool operator()(const T* lens, const T* projector_from_camera, const T* camera_from_board, T* residual) const {
    const T point[3] = {T(board_point.x()), T(board_point.y()), T(board_point.z())};
    T in_camera[3], in_projector[3], pixel[2];
    TransformPoint(camera_from_board, point, in_camera);
    TransformPoint(projector_from_camera, in_camera, in_projector);
    ProjectWithLens(lens, in_projector, pixel);
    residual[0] = (pixel[0] - observed.x()) * weight;
    residual[1] = (pixel[1] - observed.y()) * weight;
    return true;
  }
};

// The inverse of ProjectWithLens's distortion for one pixel: the normalised ray (x, y, 1) by fixed-point
// iteration (converges for the distortions of real lenses; differentiable with Ceres' jets).
template <typename T>
void UnprojectWithLens(const T* lens, const Eigen::Vector2d& pixel, T* ray) {
  const T xd = (T(pixel.x()) - lens[2]) / lens[0];
  const T yd = (T(pixel.y()) - lens[3]) / lens[1];
  T x = xd, y = yd;
  for (int i = 0; i < kUnprojectIterations; ++i) {
    const T r2 = x * x + y * y;
    const T radial = T(1) + r2 * (lens[4] + r2 * (lens[5] + r2 * lens[8]));
    const T dx = T(2) * lens[6] * x * y + lens[7] * (r2 + T(2) * x * x);
    const T dy = lens[6] * (r2 + T(2) * y * y) + T(2) * lens[7] * x * y;
    x = (xd - dx) / radial;
    y = (yd - dy) / radial;
  }
  ray[0] = x;
  ray[1] = y;
  ray[2] = T(1);
}

// A dense plane-constrained observation: the camera pixel's ray meets the board plane (z = 0 of the board frame)
// of its pose; that point is projected into the projector and compared with the decoded projector position.
struct DenseCost {
  Eigen::Vector2d camera_pixel;
  Eigen::Vector2d observed;  // decoded projector position
  double weight;
  template <typename T>
  bool operator()(const T* camera_lens, const T* projector_lens, const T* projector_from_camera,
                  const T* camera_from_board, T* residual) const {
    T ray[3];
    UnprojectWithLens(camera_lens, camera_pixel, ray);
    const T z_axis[3] = {T(0), T(0), T(1)};
    T normal[3];
    ceres::AngleAxisRotatePoint(camera_from_board, z_axis, normal);
    // The plane holds the pose's translation: n . p = n . t.
    const T along = normal[0] * ray[0] + normal[1] * ray[1] + normal[2] * ray[2];
    const T offset = normal[0] * camera_from_board[3] + normal[1] * camera_from_board[4] +
                     normal[2] * camera_from_board[5];
    const T scale = offset / along;
    const T in_camera[3] = {ray[0] * scale, ray[1] * scale, scale};
    T in_projector[3], pixel[2];
    TransformPoint(projector_from_camera, in_camera, in_projector);
    ProjectWithLens(projector_lens, in_projector, pixel);
    residual[0] = (pixel[0] - observed.x()) * weight;
    residual[1] = (pixel[1] - observed.y()) * weight;
    return true;
  }
};

using Pose = std::array<double, kPose>;
using Intrinsics = std::array<double, kIntrinsics>;

Pose ToPose(const Rigid3d& b_from_a) {
  const Eigen::AngleAxisd angle_axis(b_from_a.rotation);
  const Eigen::Vector3d r = angle_axis.angle() * angle_axis.axis();
  return {r.x(), r.y(), r.z(), b_from_a.translation.x(), b_from_a.translation.y(), b_from_a.translation.z()};
}

Rigid3d FromPose(const Pose& pose) {
  const Eigen::Vector3d r(pose[0], pose[1], pose[2]);
  const double angle = r.norm();
  const Eigen::Matrix3d rotation =
      angle > 0 ? Eigen::AngleAxisd(angle, r / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
  return Rigid3d(rotation, Eigen::Vector3d(pose[3], pose[4], pose[5]));
}

Rigid3d FromOpenCv(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  Rigid3d out;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out.rotation(i, j) = r.at<double>(i, j);
    out.translation(i) = tvec.at<double>(i);
  }
  return out;
}

Intrinsics FromOpenCvLens(const cv::Mat& k, const cv::Mat& dist) {
  Intrinsics p{};
  p[0] = k.at<double>(0, 0);
  p[1] = k.at<double>(1, 1);
  p[2] = k.at<double>(0, 2);
  p[3] = k.at<double>(1, 2);
  for (int i = 0; i < 5 && i < static_cast<int>(dist.total()); ++i) p[4 + i] = dist.at<double>(i);
  return p;
}

LensModel ToLens(const Intrinsics& p, int width, int height) {
  LensModel lens;
  lens.width = width;
  lens.height = height;
  lens.SetParams(p);
  return lens;
}

struct Observation {
  int view;    // index into the input views
  int corner;
  bool projector;
  Eigen::Vector2d pixel;  // observed pixel (a dense sample's decoded projector position)
  bool inlier = true;
  bool dense = false;           // a dense plane-constrained sample (DenseCost): projector is false
  Eigen::Vector2d camera_pixel = Eigen::Vector2d::Zero();  // a dense sample's camera pixel
};

struct State {
  Intrinsics camera{}, projector{};
  Pose extrinsics{};
  std::vector<Pose> poses;
};

std::vector<int> FixedIndices(const CalibrateOptions& options) {
  std::vector<int> fixed;
  if (options.fix_principal_point) fixed.insert(fixed.end(), {2, 3});
  if (options.fix_tangential) fixed.insert(fixed.end(), {6, 7});
  if (options.fix_k3) fixed.push_back(8);
  return fixed;
}

ceres::LossFunction* MakeLoss(const CalibrateOptions& options, double scale) {
  switch (options.loss) {
    case RobustLoss::kNone: return nullptr;
    case RobustLoss::kHuber: return new ceres::HuberLoss(scale);
    case RobustLoss::kCauchy: return new ceres::CauchyLoss(scale);
  }
  return nullptr;
}

// The residual (pixels) of one observation at `state`.
Eigen::Vector2d Residual(const Observation& obs, const std::vector<Eigen::Vector3d>& corners, const State& state) {
  double r[2];
  if (obs.dense) {
    DenseCost{obs.camera_pixel, obs.pixel, 1.0}(state.camera.data(), state.projector.data(), state.extrinsics.data(),
                                               state.poses[obs.view].data(), r);
  } else if (obs.projector) {
    ProjectorCost{corners[obs.corner], obs.pixel, 1.0}(state.projector.data(), state.extrinsics.data(),
                                                       state.poses[obs.view].data(), r);
  } else {
    CameraCost{corners[obs.corner], obs.pixel, 1.0}(state.camera.data(), state.poses[obs.view].data(), r);
  }
  return Eigen::Vector2d(r[0], r[1]);
}

struct SolveSetup {
  const std::vector<Eigen::Vector3d>* corners;
  const std::vector<Observation>* observations;
  std::vector<bool> view_used;
  double weight_camera = 1, weight_projector = 1, weight_dense = 1;
  bool use_dense = true;                       // include the dense samples (when there are any)
  bool fix_intrinsics_and_extrinsics = false;  // only the poses move (held-out view fit)
};

// Builds and solves the problem over the inlier observations of the used views. Fills `problem_out` when given
// (for the covariance).
ceres::Solver::Summary SolveState(const SolveSetup& setup, const CalibrateOptions& options, State* state,
                                  std::unique_ptr<ceres::Problem>* problem_out = nullptr) {
  ceres::Problem::Options problem_options;
  auto problem = std::make_unique<ceres::Problem>(problem_options);
  bool projector_used = false;
  for (const Observation& obs : *setup.observations) {
    if (!obs.inlier || !setup.view_used[obs.view]) continue;
    if (obs.dense) {
      if (!setup.use_dense) continue;
      problem->AddResidualBlock(new ceres::AutoDiffCostFunction<DenseCost, 2, kIntrinsics, kIntrinsics, kPose, kPose>(
                                    new DenseCost{obs.camera_pixel, obs.pixel, setup.weight_dense}),
                                MakeLoss(options, options.loss_scale_px * setup.weight_dense), state->camera.data(),
                                state->projector.data(), state->extrinsics.data(), state->poses[obs.view].data());
      projector_used = true;
      continue;
    }
    const Eigen::Vector3d& point = (*setup.corners)[obs.corner];
    if (obs.projector) {
      problem->AddResidualBlock(new ceres::AutoDiffCostFunction<ProjectorCost, 2, kIntrinsics, kPose, kPose>(
                                    new ProjectorCost{point, obs.pixel, setup.weight_projector}),
                                MakeLoss(options, options.loss_scale_px * setup.weight_projector),
                                state->projector.data(), state->extrinsics.data(), state->poses[obs.view].data());
      projector_used = true;
    } else {
      problem->AddResidualBlock(new ceres::AutoDiffCostFunction<CameraCost, 2, kIntrinsics, kPose>(
                                    new CameraCost{point, obs.pixel, setup.weight_camera}),
                                MakeLoss(options, options.loss_scale_px * setup.weight_camera),
                                state->camera.data(), state->poses[obs.view].data());
    }
  }
  const std::vector<int> fixed = FixedIndices(options);
  if (setup.fix_intrinsics_and_extrinsics) {
    problem->SetParameterBlockConstant(state->camera.data());
    if (projector_used) {
      problem->SetParameterBlockConstant(state->projector.data());
      problem->SetParameterBlockConstant(state->extrinsics.data());
    }
  } else if (!fixed.empty()) {
    problem->SetManifold(state->camera.data(), new ceres::SubsetManifold(kIntrinsics, fixed));
    if (projector_used) problem->SetManifold(state->projector.data(), new ceres::SubsetManifold(kIntrinsics, fixed));
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = 1e-12;
  solver_options.parameter_tolerance = 1e-12;
  solver_options.gradient_tolerance = 1e-12;
  solver_options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, problem.get(), &summary);
  if (problem_out) *problem_out = std::move(problem);
  return summary;
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid), values.end());
  return values[mid];
}

// The parameters the projection uncertainty depends on, as pointers into `state`: camera, projector, extrinsics,
// then the poses of `views`.
std::vector<double*> ParameterPointers(State* state, const std::vector<int>& views) {
  std::vector<double*> pointers;
  for (double& x : state->camera) pointers.push_back(&x);
  for (double& x : state->projector) pointers.push_back(&x);
  for (double& x : state->extrinsics) pointers.push_back(&x);
  for (const int v : views) {
    for (double& x : state->poses[v]) pointers.push_back(&x);
  }
  return pointers;
}

// mrcal's anchoring of a point to the boards: the point, fixed in every view's board frame, is mapped into the
// device frame through each view's pose and averaged, then projected.
Eigen::Vector2d ProjectAnchored(const State& state, bool projector, const std::vector<int>& views,
                                const std::vector<Eigen::Vector3d>& board_points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  const Rigid3d projector_from_camera = FromPose(state.extrinsics);
  for (size_t i = 0; i < views.size(); ++i) {
    const Eigen::Vector3d in_camera = FromPose(state.poses[views[i]]) * board_points[i];
    mean += projector ? projector_from_camera * in_camera : in_camera;
  }
  mean /= static_cast<double>(views.size());
  const Intrinsics& lens = projector ? state.projector : state.camera;
  double pixel[2];
  ProjectWithLens(lens.data(), mean.data(), pixel);
  return Eigen::Vector2d(pixel[0], pixel[1]);
}

// Predicted projection uncertainty over a grid on the device's image: each grid pixel is unprojected to the
// boards' mean depth, anchored to the boards (ProjectAnchored), and its 2x2 covariance J C J^T taken from the
// full parameter covariance C (order of ParameterPointers) with J by central differences.
void ProjectionUncertainty(State state, bool projector, const std::vector<int>& views, const Eigen::MatrixXd& covariance,
                           int grid, int width, int height, double* max_px, double* mean_px) {
  const LensModel lens = ToLens(projector ? state.projector : state.camera, width, height);
  const Rigid3d projector_from_camera = FromPose(state.extrinsics);
  const Rigid3d camera_from_device = projector ? Inverse(projector_from_camera) : Rigid3d();
  double depth = 0;
  for (const int v : views) depth += (Inverse(camera_from_device) * FromPose(state.poses[v]).translation).z();
  depth /= static_cast<double>(views.size());
  std::vector<double*> parameters = ParameterPointers(&state, views);
  const int n = static_cast<int>(parameters.size());
  double max_value = 0, sum = 0;
  int count = 0;
  for (int j = 0; j < grid; ++j) {
    for (int i = 0; i < grid; ++i) {
      const Eigen::Vector2d pixel(-0.5 + (i + 0.5) * width / grid, -0.5 + (j + 0.5) * height / grid);
      Eigen::Vector3d direction;
      if (!lens.Unproject(pixel, &direction)) continue;
      const Eigen::Vector3d in_camera = camera_from_device * (direction * depth);
      std::vector<Eigen::Vector3d> board_points;
      for (const int v : views) board_points.push_back(Inverse(FromPose(state.poses[v])) * in_camera);
      Eigen::MatrixXd jacobian(2, n);
      for (int k = 0; k < n; ++k) {
        double& x = *parameters[k];
        const double saved = x;
        const double step = 1e-6 * std::max(1.0, std::abs(saved));
        x = saved + step;
        const Eigen::Vector2d plus = ProjectAnchored(state, projector, views, board_points);
        x = saved - step;
        const Eigen::Vector2d minus = ProjectAnchored(state, projector, views, board_points);
        x = saved;
        jacobian.col(k) = (plus - minus) / (2 * step);
      }
      const double sigma = std::sqrt(std::max(0.0, (jacobian * covariance * jacobian.transpose()).trace()));
      max_value = std::max(max_value, sigma);
      sum += sigma;
      ++count;
    }
  }
  *max_px = max_value;
  *mean_px = count > 0 ? sum / count : 0;
}

}  // namespace

std::string CalibrateOptions::Check() const {
  STRIA_CHECK_OPTION_GT(loss_scale_px, 0.0);
  STRIA_CHECK_OPTION_GT(outlier_sigmas, 0.0);
  STRIA_CHECK_OPTION_GE(min_bad_view_outlier_px, 0.0);
  STRIA_CHECK_OPTION_GT(bad_view_factor, 1.0);
  STRIA_CHECK_OPTION_GE(min_bad_view_rms_px, 0.0);
  STRIA_CHECK_OPTION_GT(max_outlier_fraction, 0.0);
  STRIA_CHECK_OPTION_LE(max_outlier_fraction, 1.0);
  STRIA_CHECK_OPTION_GE(min_views, 2);
  STRIA_CHECK_OPTION_GE(min_projector_corners, 4);
  STRIA_CHECK_OPTION_GE(max_iterations, 1);
  STRIA_CHECK_OPTION_GE(uncertainty_grid, 2);
  return {};
}

CalibrationData::CalibrationData(const ChessboardSpec& board, int camera_width, int camera_height,
                                 int projector_width, int projector_height)
    : board_(board),
      camera_width_(camera_width),
      camera_height_(camera_height),
      projector_width_(projector_width),
      projector_height_(projector_height) {
  STRIA_CHECK(board.Check().empty()) << board.Check();
  STRIA_CHECK(camera_width > 0 && camera_height > 0 && projector_width > 0 && projector_height > 0);
}

void CalibrationData::AddView(const ViewObservation& view) {
  const size_t n = static_cast<size_t>(board_.NumCorners());
  STRIA_CHECK_EQ(view.camera.size(), n);
  STRIA_CHECK_EQ(view.projector.size(), n);
  STRIA_CHECK_EQ(view.projector_valid.size(), n);
  STRIA_CHECK(view.camera_valid.empty() || view.camera_valid.size() == n) << view.camera_valid.size() << " vs " << n;
  views_.push_back(view);
}

CalibrationResult CalibrationData::Solve(const CalibrateOptions& options, const std::string& where) const {
  ThrowIfInvalid(options, "CalibrateOptions");
  const std::vector<Eigen::Vector3d> corners = board_.Corners();
  const int num_views = NumViews();
  CalibrationResult result;
  result.views.resize(num_views);
  result.camera_from_board.assign(num_views, Rigid3d());

  // Which views the projector can use.
  std::vector<bool> projector_view(num_views, false);
  int projector_views = 0;
  for (int v = 0; v < num_views; ++v) {
    result.views[v].view = views_[v].view;
    int valid = 0;
    for (size_t k = 0; k < views_[v].projector_valid.size(); ++k) {
      valid += views_[v].projector_valid[k] && views_[v].CameraValid(k);
    }
    projector_view[v] = valid >= options.min_projector_corners;
    projector_views += projector_view[v];
  }
  if (num_views < options.min_views || projector_views < options.min_views) {
    ThrowInputError(where,
                    "only " + std::to_string(num_views) + " poses with the board found and " +
                        std::to_string(projector_views) + " with at least " +
                        std::to_string(options.min_projector_corners) +
                        " decoded projector corners; a calibration needs at least " +
                        std::to_string(options.min_views),
                    "Capture more board poses (about 10 to 20, tilted in different directions, covering the whole "
                    "image of both devices)");
  }

  // OpenCV initialisation.
  std::vector<std::vector<cv::Point3f>> object_all, object_projector;
  std::vector<std::vector<cv::Point2f>> camera_all, camera_common, projector_common;
  for (int v = 0; v < num_views; ++v) {
    std::vector<cv::Point3f> object, object_p;
    std::vector<cv::Point2f> cam, cam_c, proj_c;
    for (size_t k = 0; k < corners.size(); ++k) {
      if (!views_[v].CameraValid(k)) continue;  // a ChArUco corner out of view
      const cv::Point3f point(static_cast<float>(corners[k].x()), static_cast<float>(corners[k].y()), 0.f);
      object.push_back(point);
      cam.emplace_back(static_cast<float>(views_[v].camera[k].x()), static_cast<float>(views_[v].camera[k].y()));
      if (projector_view[v] && views_[v].projector_valid[k]) {
        object_p.push_back(point);
        cam_c.push_back(cam.back());
        proj_c.emplace_back(static_cast<float>(views_[v].projector[k].x()),
                            static_cast<float>(views_[v].projector[k].y()));
      }
    }
    object_all.push_back(object);
    camera_all.push_back(cam);
    if (projector_view[v]) {
      object_projector.push_back(object_p);
      camera_common.push_back(cam_c);
      projector_common.push_back(proj_c);
    }
  }
  int flags = 0;
  if (options.fix_k3) flags |= cv::CALIB_FIX_K3;
  if (options.fix_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (options.fix_principal_point) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
  cv::Mat camera_k, camera_dist, projector_k, projector_dist;
  std::vector<cv::Mat> rvecs, tvecs, projector_rvecs, projector_tvecs;
  State state;
  double init_camera_rms = 0, init_projector_rms = 0, init_stereo_rms = 0;
  try {
    init_camera_rms = cv::calibrateCamera(object_all, camera_all, cv::Size(camera_width_, camera_height_), camera_k,
                                          camera_dist, rvecs, tvecs, flags);
    init_projector_rms =
        cv::calibrateCamera(object_projector, projector_common, cv::Size(projector_width_, projector_height_),
                            projector_k, projector_dist, projector_rvecs, projector_tvecs, flags);
    cv::Mat r, t, e, f;
    init_stereo_rms = cv::stereoCalibrate(object_projector, camera_common, projector_common, camera_k, camera_dist,
                                          projector_k, projector_dist, cv::Size(camera_width_, camera_height_), r, t,
                                          e, f, cv::CALIB_FIX_INTRINSIC);
    cv::Mat rvec;
    cv::Rodrigues(r, rvec);
    state.extrinsics = ToPose(FromOpenCv(rvec, t));
  } catch (const cv::Exception& e) {
    result.ok = false;
    result.failure = std::string("the OpenCV initialisation failed: ") + e.what();
    return result;
  }
  state.camera = FromOpenCvLens(camera_k, camera_dist);
  state.projector = FromOpenCvLens(projector_k, projector_dist);
  for (int v = 0; v < num_views; ++v) state.poses.push_back(ToPose(FromOpenCv(rvecs[v], tvecs[v])));
  result.opencv_rms_camera_px = init_camera_rms;
  result.opencv_rms_projector_px = init_projector_rms;
  result.opencv_rms_stereo_px = init_stereo_rms;

  std::vector<Observation> observations;
  for (int v = 0; v < num_views; ++v) {
    for (size_t k = 0; k < corners.size(); ++k) {
      if (!views_[v].CameraValid(k)) continue;
      observations.push_back({v, static_cast<int>(k), false, views_[v].camera[k]});
      if (projector_view[v] && views_[v].projector_valid[k]) {
        observations.push_back({v, static_cast<int>(k), true, views_[v].projector[k]});
      }
    }
    if (options.dense && projector_view[v]) {
      for (const ViewObservation::DenseSample& sample : views_[v].dense) {
        Observation obs{v, -1, false, sample.projector};
        obs.dense = true;
        obs.camera_pixel = sample.camera;
        observations.push_back(obs);
      }
    }
  }

  SolveSetup setup;
  setup.corners = &corners;
  setup.observations = &observations;
  setup.view_used.assign(num_views, true);
  setup.use_dense = false;  // the corners alone until the views and outliers are settled

  // Stage 1: robust solve with equal weights.
  ceres::Solver::Summary summary = SolveState(setup, options, &state);
  if (!summary.IsSolutionUsable()) {
    result.failure = "the first joint solve failed: " + summary.message;
    return result;
  }
  // Outliers per device, from the robust sigma of each device's residual lengths.
  const auto device_sigma = [&](bool projector) {
    std::vector<double> lengths;
    for (const Observation& obs : observations) {
      if (obs.projector == projector && !obs.dense && obs.inlier && setup.view_used[obs.view]) {
        lengths.push_back(Residual(obs, corners, state).norm());
      }
    }
    return std::max(Median(lengths) / kMedianLengthPerSigma, 1e-6);
  };
  for (const bool projector : {false, true}) {
    const double sigma = device_sigma(projector);
    for (Observation& obs : observations) {
      if (obs.projector == projector && !obs.dense &&
          Residual(obs, corners, state).norm() > options.outlier_sigmas * sigma) {
        obs.inlier = false;
      }
    }
  }
  // Bad views.
  const auto view_rms = [&](int v) {
    double sum = 0;
    int count = 0;
    for (const Observation& obs : observations) {
      if (obs.view == v && obs.inlier && !obs.dense) {
        sum += Residual(obs, corners, state).squaredNorm();
        ++count;
      }
    }
    return count > 0 ? std::sqrt(sum / count) : 0.0;
  };
  std::vector<double> rms_per_view;
  for (int v = 0; v < num_views; ++v) rms_per_view.push_back(view_rms(v));
  const double median_view_rms = Median(rms_per_view);
  for (int v = 0; v < num_views; ++v) {
    int total = 0, rejected = 0;
    for (const Observation& obs : observations) {
      if (obs.view != v || obs.dense) continue;
      ++total;
      rejected += !obs.inlier && Residual(obs, corners, state).norm() > options.min_bad_view_outlier_px;
    }
    if (total > 0 && rejected > options.max_outlier_fraction * total) {
      setup.view_used[v] = false;
      std::ostringstream reason;
      reason << "rejected: " << rejected << " of its " << total << " observations are outliers of more than "
             << options.min_bad_view_outlier_px << " px (more than " << 100 * options.max_outlier_fraction << " %)";
      result.views[v].used = false;
      result.views[v].reason = reason.str();
      ++result.views_rejected;
      continue;
    }
    if (rms_per_view[v] > options.bad_view_factor * median_view_rms && rms_per_view[v] > options.min_bad_view_rms_px) {
      setup.view_used[v] = false;
      std::ostringstream reason;
      reason << "rejected: RMS " << rms_per_view[v] << " px is more than " << options.bad_view_factor
             << " x the median view's " << median_view_rms << " px";
      result.views[v].used = false;
      result.views[v].reason = reason.str();
      ++result.views_rejected;
    }
  }
  if (num_views - result.views_rejected < options.min_views) {
    result.failure = "too many bad views rejected: " + std::to_string(result.views_rejected) + " of " +
                     std::to_string(num_views);
    return result;
  }
  // Stage 2: per-device weights from the first solve's sigmas, inliers only.
  summary = SolveState(setup, options, &state);
  result.sigma_camera_px = device_sigma(false);
  result.sigma_projector_px = device_sigma(true);
  setup.weight_camera = 1 / result.sigma_camera_px;
  setup.weight_projector = 1 / result.sigma_projector_px;
  // Dense samples: their own robust sigma and outliers, at the corners' solution, and again after a solve with
  // them (the corners' solution's own error inflates the first estimate).
  const auto dense_sigma = [&]() {
    std::vector<double> lengths;
    for (const Observation& obs : observations) {
      if (obs.dense && obs.inlier && setup.view_used[obs.view]) lengths.push_back(Residual(obs, corners, state).norm());
    }
    return std::max(Median(lengths) / kMedianLengthPerSigma, 1e-6);
  };
  const auto reject_dense = [&](double sigma) {
    for (Observation& obs : observations) {
      if (obs.dense && obs.inlier && Residual(obs, corners, state).norm() > options.outlier_sigmas * sigma) {
        obs.inlier = false;
      }
    }
  };
  const bool dense = options.dense &&
                     std::any_of(observations.begin(), observations.end(), [](const Observation& o) { return o.dense; });
  if (dense) {
    result.sigma_dense_px = dense_sigma();
    reject_dense(result.sigma_dense_px);
    setup.use_dense = true;
    setup.weight_dense = 1 / result.sigma_dense_px;
    SolveState(setup, options, &state);
    result.sigma_dense_px = dense_sigma();
    reject_dense(result.sigma_dense_px);
    setup.weight_dense = 1 / result.sigma_dense_px;
  }
  std::unique_ptr<ceres::Problem> problem;
  summary = SolveState(setup, options, &state, &problem);
  if (!summary.IsSolutionUsable() || summary.termination_type == ceres::FAILURE) {
    result.failure = "the joint refinement failed: " + summary.message;
    return result;
  }
  result.solver_report = summary.BriefReport();
  result.num_residuals = summary.num_residuals;
  result.num_parameters = summary.num_effective_parameters;

  // Residual statistics.
  double sum_camera = 0, sum_projector = 0;
  int count_camera = 0, count_projector = 0;
  double sum_dense = 0;
  for (const Observation& obs : observations) {
    ViewReport& report = result.views[obs.view];
    if (!setup.view_used[obs.view]) continue;
    if (obs.dense) {
      if (!dense) continue;
      if (obs.inlier) {
        sum_dense += Residual(obs, corners, state).squaredNorm();
        ++result.dense_points;
      } else {
        ++result.dense_outliers;
      }
      continue;
    }
    if (!obs.inlier) {
      (obs.projector ? report.projector_outliers : report.camera_outliers)++;
      ++result.outliers;
      continue;
    }
    const double squared = Residual(obs, corners, state).squaredNorm();
    if (obs.projector) {
      report.rms_projector_px += squared;
      ++report.projector_points;
      sum_projector += squared;
      ++count_projector;
    } else {
      report.rms_camera_px += squared;
      ++report.camera_points;
      sum_camera += squared;
      ++count_camera;
    }
  }
  for (ViewReport& report : result.views) {
    const int n = report.camera_points + report.projector_points;
    report.rms_px = n > 0 ? std::sqrt((report.rms_camera_px + report.rms_projector_px) / n) : 0;
    report.rms_camera_px = report.camera_points > 0 ? std::sqrt(report.rms_camera_px / report.camera_points) : 0;
    report.rms_projector_px =
        report.projector_points > 0 ? std::sqrt(report.rms_projector_px / report.projector_points) : 0;
  }
  RigCalibration& calibration = result.calibration;
  calibration.camera = ToLens(state.camera, camera_width_, camera_height_);
  calibration.projector = ToLens(state.projector, projector_width_, projector_height_);
  calibration.projector_from_camera = FromPose(state.extrinsics);
  calibration.rms_camera_px = std::sqrt(sum_camera / std::max(1, count_camera));
  calibration.rms_projector_px = std::sqrt(sum_projector / std::max(1, count_projector));
  calibration.rms_stereo_px = std::sqrt((sum_camera + sum_projector) / std::max(1, count_camera + count_projector));
  calibration.source = "stria calibrate";
  result.rms_dense_px = result.dense_points > 0 ? std::sqrt(sum_dense / result.dense_points) : 0;
  result.training_rms_px = calibration.rms_stereo_px;
  for (int v = 0; v < num_views; ++v) {
    if (setup.view_used[v]) result.camera_from_board[v] = FromPose(state.poses[v]);
  }

  if (options.uncertainty) {
    // Residuals are weighted to unit variance; the remaining scale is the weighted cost per degree of freedom.
    const int dof = summary.num_residuals - summary.num_effective_parameters;
    const double scale = dof > 0 ? 2 * summary.final_cost / dof : 1.0;
    ceres::Covariance::Options covariance_options;
    covariance_options.algorithm_type = ceres::DENSE_SVD;
    covariance_options.null_space_rank = -1;
    ceres::Covariance covariance(covariance_options);
    std::vector<int> used_views;
    for (int v = 0; v < num_views; ++v) {
      if (setup.view_used[v]) used_views.push_back(v);
    }
    std::vector<const double*> blocks = {state.camera.data(), state.projector.data(), state.extrinsics.data()};
    for (const int v : used_views) blocks.push_back(state.poses[v].data());
    const int n = 2 * kIntrinsics + kPose * (1 + static_cast<int>(used_views.size()));
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> full(n, n);
    if (covariance.Compute(blocks, problem.get()) && covariance.GetCovarianceMatrix(blocks, full.data())) {
      const Eigen::MatrixXd c = full * scale;
      for (int i = 0; i < kIntrinsics; ++i) {
        result.camera_sigma[i] = std::sqrt(std::max(0.0, c(i, i)));
        result.projector_sigma[i] = std::sqrt(std::max(0.0, c(kIntrinsics + i, kIntrinsics + i)));
      }
      for (int i = 0; i < 3; ++i) {
        const int r = 2 * kIntrinsics + i;
        result.rotation_sigma_deg(i) = std::sqrt(std::max(0.0, c(r, r))) * kRadToDeg;
        result.translation_sigma_mm(i) = std::sqrt(std::max(0.0, c(r + 3, r + 3)));
      }
      ProjectionUncertainty(state, false, used_views, c, options.uncertainty_grid, camera_width_, camera_height_,
                            &result.camera_projection_sigma_max_px, &result.camera_projection_sigma_mean_px);
      ProjectionUncertainty(state, true, used_views, c, options.uncertainty_grid, projector_width_,
                            projector_height_, &result.projector_projection_sigma_max_px,
                            &result.projector_projection_sigma_mean_px);
    } else {
      result.failure = "the covariance could not be computed (rank-deficient problem): the sigmas are unknown";
    }
  }

  if (options.cross_validation) {
    CalibrateOptions fast = options;
    double sum_heldout = 0;
    int count_heldout = 0;
    for (int held = 0; held < num_views; ++held) {
      if (!setup.view_used[held]) continue;
      State trial = state;
      SolveSetup train = setup;
      train.view_used[held] = false;
      const ceres::Solver::Summary train_summary = SolveState(train, fast, &trial);
      if (!train_summary.IsSolutionUsable()) continue;
      // The held-out pose: fitted to its own observations with the trained intrinsics and extrinsics fixed.
      SolveSetup test = setup;
      test.view_used.assign(num_views, false);
      test.view_used[held] = true;
      test.fix_intrinsics_and_extrinsics = true;
      test.use_dense = false;  // the held-out pose is fitted to its corners, its dense samples only train
      SolveState(test, fast, &trial);
      double sum = 0;
      int count = 0;
      for (const Observation& obs : observations) {
        if (obs.view == held && obs.inlier && !obs.dense) {
          sum += Residual(obs, corners, trial).squaredNorm();
          ++count;
        }
      }
      result.views[held].heldout_rms_px = count > 0 ? std::sqrt(sum / count) : -1;
      sum_heldout += sum;
      count_heldout += count;
    }
    result.heldout_rms_px = count_heldout > 0 ? std::sqrt(sum_heldout / count_heldout) : -1;
  }
  // A solve Ceres calls usable may still be degenerate (e.g. poses that are all the same): a focal length far
  // from any real lens, or one that the observations leave undetermined, is a failure, never a calibration.
  if (result.failure.empty()) {
    const struct {
      const char* device;
      const LensModel& lens;
      const std::array<double, kIntrinsics>& sigma;
    } devices[] = {{"camera", calibration.camera, result.camera_sigma},
                   {"projector", calibration.projector, result.projector_sigma}};
    for (const auto& device : devices) {
      const double f = std::min(device.lens.fx, device.lens.fy);
      const double f_max = std::max(device.lens.fx, device.lens.fy);
      const double width = device.lens.width;
      const bool implausible = !(f > kMinFocalPerWidth * width) || !(f_max < kMaxFocalPerWidth * width);
      const bool undetermined = options.uncertainty && (!(device.sigma[0] > 0) || !(device.sigma[1] > 0) ||
                                                        device.sigma[0] > kMaxFocalSigmaFraction * device.lens.fx ||
                                                        device.sigma[1] > kMaxFocalSigmaFraction * device.lens.fy);
      if (implausible || undetermined) {
        std::ostringstream text;
        text << "the " << device.device << " focal length came out " << (implausible ? "implausible" : "undetermined")
             << " (fx " << device.lens.fx << " px, sigma " << device.sigma[0]
             << " px): the board poses do not constrain the calibration. Capture poses that differ: tilt the board"
                " 20-40 degrees each way and move it over the whole image";
        result.failure = text.str();
        break;
      }
    }
  }
  result.ok = result.failure.empty();
  return result;
}

std::string CalibrationReport(const CalibrationResult& result) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(3);
  if (!result.ok && result.calibration.camera.width == 0) {
    out << "Calibration FAILED: " << result.failure << "\n";
    return out.str();
  }
  const RigCalibration& c = result.calibration;
  int used = 0;
  const ViewReport* worst = nullptr;
  for (const ViewReport& view : result.views) {
    if (!view.used) continue;
    ++used;
    if (!worst || view.rms_px > worst->rms_px) worst = &view;
  }
  out << "Stria calibration report\n";
  out << "  views used " << used << " of " << result.views.size() << " (" << result.views_rejected
      << " rejected), outlier observations " << result.outliers << "\n";
  out << "  OpenCV initialisation: RMS camera " << result.opencv_rms_camera_px << ", projector "
      << result.opencv_rms_projector_px << ", stereo " << result.opencv_rms_stereo_px
      << " px (OpenCV's own figures, all observations)\n";
  out << "  RMS camera " << c.rms_camera_px << " px, projector " << c.rms_projector_px << " px, stereo "
      << c.rms_stereo_px << " px (2-D residual lengths)\n";
  if (result.dense_points > 0) {
    out << "  dense plane-constrained samples " << result.dense_points << " (" << result.dense_outliers
        << " rejected), RMS " << result.rms_dense_px << " projector px\n";
  }
  if (worst) out << "  worst view " << worst->view << ": " << worst->rms_px << " px\n";
  for (const ViewReport& view : result.views) {
    if (!view.used) out << "  view " << view.view << " " << view.reason << "\n";
  }
  out << "  camera    fx " << c.camera.fx << " +- " << result.camera_sigma[0] << "  fy " << c.camera.fy << " +- "
      << result.camera_sigma[1] << "  cx " << c.camera.cx << " +- " << result.camera_sigma[2] << "  cy "
      << c.camera.cy << " +- " << result.camera_sigma[3] << "\n";
  out << "  projector fx " << c.projector.fx << " +- " << result.projector_sigma[0] << "  fy " << c.projector.fy
      << " +- " << result.projector_sigma[1] << "  cx " << c.projector.cx << " +- " << result.projector_sigma[2]
      << "  cy " << c.projector.cy << " +- " << result.projector_sigma[3] << "\n";
  const Eigen::Vector3d& t = c.projector_from_camera.translation;
  out << "  projector_from_camera t (" << t.x() << ", " << t.y() << ", " << t.z() << ") mm +- ("
      << result.translation_sigma_mm.x() << ", " << result.translation_sigma_mm.y() << ", "
      << result.translation_sigma_mm.z() << "), rotation sigma (" << result.rotation_sigma_deg.x() << ", "
      << result.rotation_sigma_deg.y() << ", " << result.rotation_sigma_deg.z() << ") deg\n";
  out << "  projection uncertainty: camera max " << result.camera_projection_sigma_max_px << " mean "
      << result.camera_projection_sigma_mean_px << " px; projector max " << result.projector_projection_sigma_max_px
      << " mean " << result.projector_projection_sigma_mean_px << " px\n";
  if (result.heldout_rms_px >= 0) {
    out << "  cross-validation: held-out RMS " << result.heldout_rms_px << " px vs training " << result.training_rms_px
        << " px (ratio " << result.heldout_rms_px / std::max(1e-12, result.training_rms_px) << ")\n";
  }
  out << "  solver: " << result.solver_report << "\n";
  // Verdict.
  std::vector<std::string> advice;
  if (!result.ok) advice.push_back(result.failure);
  if (c.rms_stereo_px > 1.0) advice.push_back("RMS above 1 px: check focus, board flatness and the decoding");
  if (result.heldout_rms_px > 1.3 * result.training_rms_px) {
    advice.push_back("held-out poses reproject much worse than the training ones: add poses, tilted more");
  }
  if (result.projector_projection_sigma_max_px > 0.5 || result.camera_projection_sigma_max_px > 0.5) {
    advice.push_back("projection uncertainty above 0.5 px somewhere in the image: add poses near the image corners");
  }
  if (used < 8) advice.push_back("fewer than 8 poses: add more for reliable distortion and uncertainty");
  if (advice.empty()) {
    out << "  verdict: GOOD\n";
  } else {
    out << "  verdict: NEEDS WORK\n";
    for (const std::string& line : advice) out << "    - " << line << "\n";
  }
  return out.str();
}

}  // namespace stria
