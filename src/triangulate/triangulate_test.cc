#include "triangulate/triangulate.h"

#include <cmath>
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <ostream>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/file_util.h"
#include "util/test_util.h"

namespace stria {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using Method = TriangulateOptions::Method;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;
// Double-precision kernel against exact (u, v): well below the 1e-6 mm asked for (measured: < 1e-12 mm).
constexpr double kKernelToleranceMm = 1e-9;
// Organised maps: (u, v) and the ray table are float32 (half an ulp of u ~ 600 is 3e-5 px, ~1e-4 mm of depth at
// 800 mm) and the output is float32 (half an ulp at 800 mm is 3e-5 mm), so the bound is float resolution.
constexpr double kMapToleranceMm = 3e-4;
constexpr double kMapRmsToleranceMm = 6e-5;
constexpr double kBaselineMm = 200;
constexpr double kToeInTargetMm = 500;

// ---- Truth, written from the lens formula of geometry/lens_model.h, independent of its implementation. ----

Vector2d DistortTruth(const LensModel& lens, const Vector2d& n) {
  const double k1 = lens.dist[0], k2 = lens.dist[1], p1 = lens.dist[2], p2 = lens.dist[3], k3 = lens.dist[4];
  const double x = n.x(), y = n.y(), r2 = x * x + y * y;
  const double radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
  return Vector2d(x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
                  y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y);
}

Vector2d ProjectTruth(const LensModel& lens, const Vector3d& point) {
  const Vector2d d = DistortTruth(lens, Vector2d(point.x() / point.z(), point.y() / point.z()));
  return Vector2d(lens.fx * d.x() + lens.cx, lens.fy * d.y() + lens.cy);
}

// Newton with a forward-difference Jacobian, to a residual of 1e-15 in normalised coordinates.
Vector3d UnprojectTruth(const LensModel& lens, const Vector2d& pixel) {
  const Vector2d target((pixel.x() - lens.cx) / lens.fx, (pixel.y() - lens.cy) / lens.fy);
  Vector2d n = target;
  constexpr double kStep = 1e-7;
  for (int iteration = 0; iteration < 100; ++iteration) {
    const Vector2d residual = DistortTruth(lens, n) - target;
    if (residual.norm() < 1e-15) return Vector3d(n.x(), n.y(), 1);
    Eigen::Matrix2d jacobian;
    jacobian.col(0) = (DistortTruth(lens, n + Vector2d(kStep, 0)) - DistortTruth(lens, n)) / kStep;
    jacobian.col(1) = (DistortTruth(lens, n + Vector2d(0, kStep)) - DistortTruth(lens, n)) / kStep;
    n -= jacobian.inverse() * residual;
  }
  ADD_FAILURE() << "test undistortion did not converge at " << pixel.transpose();
  return Vector3d::Constant(kNaN);
}

// Camera 1280x1024 with distortion (or that lens with its image `camera_downscale` times smaller); projector
// 1024x768 with distortion, at `projector_centre` (camera frame), toed in toward (0, 0, 500) and rolled by 1.5
// degrees so that no axis is special.
RigCalibration MakeRig(const Vector3d& projector_centre, int camera_downscale = 1) {
  RigCalibration rig;
  rig.camera.width = 1280 / camera_downscale;
  rig.camera.height = 1024 / camera_downscale;
  rig.camera.fx = 1800.0 / camera_downscale;
  rig.camera.fy = 1803.0 / camera_downscale;
  rig.camera.cx = 643.2 / camera_downscale;
  rig.camera.cy = 508.7 / camera_downscale;
  rig.camera.dist = {-0.08, 0.12, 6e-4, -4e-4, -0.02};
  rig.projector.width = 1024;
  rig.projector.height = 768;
  rig.projector.fx = 1500;
  rig.projector.fy = 1497;
  rig.projector.cx = 517.4;
  rig.projector.cy = 420.3;
  rig.projector.dist = {-0.06, 0.09, -5e-4, 7e-4, 0.01};
  const Vector3d z_axis = (Vector3d(0, 0, kToeInTargetMm) - projector_centre).normalized();
  const Vector3d x_axis = Vector3d(0, 1, 0).cross(z_axis).normalized();
  const Vector3d y_axis = z_axis.cross(x_axis);
  Eigen::Matrix3d camera_from_projector;
  camera_from_projector << x_axis, y_axis, z_axis;
  camera_from_projector = camera_from_projector * Eigen::AngleAxisd(1.5 * kPi / 180, Vector3d::UnitZ()).matrix();
  const Eigen::Matrix3d rotation = camera_from_projector.transpose();
  rig.projector_from_camera = Rigid3d(rotation, -(rotation * projector_centre));
  rig.source = "triangulate_test";
  return rig;
}

const RigCalibration& HorizontalRig() {
  static const RigCalibration rig = MakeRig(Vector3d(kBaselineMm, 0, 0));
  return rig;
}

// Projector below the camera: the rig for row codes.
const RigCalibration& VerticalRig() {
  static const RigCalibration rig = MakeRig(Vector3d(0, kBaselineMm, 0));
  return rig;
}

// Both rigs share the camera.
const cv::Mat& Rays() {
  static const cv::Mat rays = CameraRayTable(HorizontalRig().camera);
  return rays;
}

Vector3d ProjectorCentre(const RigCalibration& rig) {
  return -(rig.projector_from_camera.rotation.transpose() * rig.projector_from_camera.translation);
}

// ---- Scenes: for each camera pixel the true surface point and its exact projector coordinates. ----

// Distance along the camera ray (x, y, 1) to the surface, NaN where the ray misses it.
using Surface = std::function<double(const Vector3d& ray)>;

// A coded camera pixel and its truth.
struct Sample {
  cv::Point pixel;
  Vector3d ray;    // undistorted (x, y, 1)
  Vector3d point;  // the surface point, camera frame
  Vector2d uv;     // its exact projector coordinates
};

struct Scene {
  CodeMap codes;
  std::vector<Sample> samples;  // the coded pixels, row-major
};

// Fills every `stride`-th pixel of `region` (all of the image when empty).
Scene MakeScene(const RigCalibration& rig, int stride, const Surface& surface, cv::Rect region = {}) {
  const cv::Size size(rig.camera.width, rig.camera.height);
  if (region.empty()) region = cv::Rect(cv::Point(0, 0), size);
  Scene scene;
  scene.codes.u = cv::Mat(size, CV_32FC1, cv::Scalar::all(kNaN));
  scene.codes.v = cv::Mat(size, CV_32FC1, cv::Scalar::all(kNaN));
  scene.codes.confidence = cv::Mat::zeros(size, CV_32FC1);
  scene.codes.label = cv::Mat(size, CV_8UC1, cv::Scalar(static_cast<int>(CodeLabel::kLowContrast)));
  scene.codes.projector_width = rig.projector.width;
  scene.codes.projector_height = rig.projector.height;
  for (int row = region.y; row < region.br().y; row += stride) {
    for (int col = region.x; col < region.br().x; col += stride) {
      const Vector3d ray = UnprojectTruth(rig.camera, Vector2d(col, row));
      const double lambda = surface(ray);
      if (!(lambda > 0)) continue;
      const Vector3d point = lambda * ray;
      const Vector3d in_projector = rig.projector_from_camera * point;
      if (in_projector.z() <= 0) continue;
      const Vector2d uv = ProjectTruth(rig.projector, in_projector);
      if (uv.x() < -0.5 || uv.y() < -0.5 || uv.x() > rig.projector.width - 0.5 ||
          uv.y() > rig.projector.height - 0.5) {
        continue;
      }
      scene.codes.u.at<float>(row, col) = static_cast<float>(uv.x());
      scene.codes.v.at<float>(row, col) = static_cast<float>(uv.y());
      scene.codes.confidence.at<float>(row, col) = 1.0f;
      scene.codes.label.at<uint8_t>(row, col) = static_cast<uint8_t>(CodeLabel::kValid);
      scene.samples.push_back({cv::Point(col, row), ray, point, uv});
    }
  }
  return scene;
}

// A plane through (0, 0, 520) tilted about both axes.
Surface TiltedPlane() {
  return [](const Vector3d& ray) {
    const Vector3d normal = Vector3d(0.25, -0.15, -1).normalized();
    return normal.dot(Vector3d(0, 0, 520)) / normal.dot(ray);
  };
}

Surface FrontoParallelPlane(double z) {
  return [z](const Vector3d& /*ray*/) { return z; };
}

// The near side of a sphere of radius 160 mm centred at (15, -10, 560).
Surface Sphere() {
  return [](const Vector3d& ray) {
    const Vector3d centre(15, -10, 560);
    constexpr double kRadius = 160;
    const double a = ray.squaredNorm(), b = ray.dot(centre), c = centre.squaredNorm() - kRadius * kRadius;
    const double discriminant = b * b - a * c;
    return discriminant < 0 ? kNaN : (b - std::sqrt(discriminant)) / a;
  };
}

// Independent random depths in [300, 800] mm at a third of the pixels.
Surface RandomDepths() {
  return [](const Vector3d& /*ray*/) {
    std::uniform_real_distribution<double> coin(0, 1), depth(300, 800);
    const bool coded = coin(TestRng()) < 1.0 / 3;
    const double z = depth(TestRng());
    return coded ? z : kNaN;
  };
}

Scene ColumnsOnly(Scene scene) {
  scene.codes.v = cv::Mat();
  return scene;
}

Scene RowsOnly(Scene scene) {
  scene.codes.u = cv::Mat();
  return scene;
}

Vector3d At(const cv::Mat& points, const cv::Point& pixel) {
  const cv::Vec3f p = points.at<cv::Vec3f>(pixel);
  return Vector3d(static_cast<double>(p[0]), static_cast<double>(p[1]), static_cast<double>(p[2]));
}

bool HasPoint(const DepthResult& result, const cv::Point& pixel) {
  return std::isfinite(result.depth.at<float>(pixel));
}

struct Errors {
  int compared = 0;
  int missing = 0;  // a true point without a result
  int extra = 0;    // a result without a true point
  double max_mm = 0;
  double rms_mm = 0;
  double max_gap_mm = 0;
};

// `result.num_points` must count its points (ExpectConsistentMaps checks it).
Errors CompareWithTruth(const DepthResult& result, const Scene& scene) {
  Errors errors;
  double sum_squares = 0;
  for (const Sample& sample : scene.samples) {
    if (!HasPoint(result, sample.pixel)) {
      ++errors.missing;
      continue;
    }
    const double error = (At(result.points, sample.pixel) - sample.point).norm();
    errors.max_mm = std::max(errors.max_mm, error);
    errors.max_gap_mm = std::max(errors.max_gap_mm, static_cast<double>(result.gap.at<float>(sample.pixel)));
    sum_squares += error * error;
    ++errors.compared;
  }
  errors.extra = result.num_points - errors.compared;
  errors.rms_mm = errors.compared > 0 ? std::sqrt(sum_squares / errors.compared) : kNaN;
  return errors;
}

// The organised outputs agree with each other: depth = Z, confidence copied, NaN and 0 together.
void ExpectConsistentMaps(const DepthResult& result, const CodeMap& codes) {
  int valid = 0;
  for (int row = 0; row < result.depth.rows; ++row) {
    for (int col = 0; col < result.depth.cols; ++col) {
      const float depth = result.depth.at<float>(row, col);
      const cv::Vec3f point = result.points.at<cv::Vec3f>(row, col);
      if (std::isfinite(depth)) {
        ++valid;
        ASSERT_EQ(point[2], depth);
        ASSERT_TRUE(std::isfinite(point[0]) && std::isfinite(point[1]));
        ASSERT_TRUE(std::isfinite(result.gap.at<float>(row, col)));
        ASSERT_EQ(result.confidence.at<float>(row, col), codes.confidence.at<float>(row, col));
      } else {
        ASSERT_TRUE(std::isnan(point[0]) && std::isnan(point[1]) && std::isnan(point[2]));
        ASSERT_TRUE(std::isnan(result.gap.at<float>(row, col)));
        ASSERT_EQ(result.confidence.at<float>(row, col), 0.0f);
      }
    }
  }
  EXPECT_EQ(valid, result.num_points);
}

TriangulateOptions WithMethod(Method method) {
  TriangulateOptions options;
  options.method = method;
  return options;
}

// ---- Tests ----

TEST(CameraRayTableTest, MatchesTheLensFormulaAtEveryPixel) {
  const cv::Mat& rays = Rays();
  ASSERT_EQ(rays.type(), CV_32FC2);
  ASSERT_EQ(rays.size(), cv::Size(1280, 1024));
  double max_error = 0;
  for (int row = 0; row < rays.rows; row += 7) {
    for (int col = 0; col < rays.cols; col += 7) {
      const Vector3d truth = UnprojectTruth(HorizontalRig().camera, Vector2d(col, row));
      const cv::Vec2f ray = rays.at<cv::Vec2f>(row, col);
      max_error = std::max(max_error, (Vector2d(static_cast<double>(ray[0]), static_cast<double>(ray[1])) -
                                       truth.head<2>()).norm());
    }
  }
  EXPECT_LT(max_error, 1e-7);  // float32 resolution of |x| < 0.4 is 3e-8
}

struct SceneCase {
  const char* name;
  std::function<const Scene&()> make;  // built once per scene
};

void PrintTo(const SceneCase& scene_case, std::ostream* stream) { *stream << scene_case.name; }

class CleanSceneTest : public testing::TestWithParam<SceneCase> {};

TEST_P(CleanSceneTest, RayRayRecoversTheSurfaceWithZeroGap) {
  const Scene& scene = GetParam().make();
  ASSERT_GT(scene.samples.size(), 10000u);
  const DepthResult result = Triangulate(HorizontalRig(), Rays(), scene.codes, WithMethod(Method::kRayRay));
  const Errors errors = CompareWithTruth(result, scene);
  EXPECT_EQ(errors.missing, 0);
  EXPECT_EQ(errors.extra, 0);
  EXPECT_LT(errors.max_mm, kMapToleranceMm);
  EXPECT_LT(errors.rms_mm, kMapRmsToleranceMm);
  EXPECT_LT(errors.max_gap_mm, kMapToleranceMm);
  ExpectConsistentMaps(result, scene.codes);
}

TEST_P(CleanSceneTest, MidpointRecoversTheSurface) {
  const Scene& scene = GetParam().make();
  TriangulateOptions options = WithMethod(Method::kRayRay);
  options.refine_ray_ray = false;
  const Errors errors = CompareWithTruth(Triangulate(HorizontalRig(), Rays(), scene.codes, options), scene);
  EXPECT_EQ(errors.missing, 0);
  EXPECT_EQ(errors.extra, 0);
  EXPECT_LT(errors.max_mm, kMapToleranceMm);
}

TEST_P(CleanSceneTest, ColumnPlaneRecoversTheSurfaceFromColumnsOnly) {
  const Scene scene = ColumnsOnly(GetParam().make());
  // kAuto picks the column plane when only u is present.
  const DepthResult result = Triangulate(HorizontalRig(), Rays(), scene.codes, {});
  const Errors errors = CompareWithTruth(result, scene);
  EXPECT_EQ(errors.missing, 0);
  EXPECT_EQ(errors.extra, 0);
  EXPECT_LT(errors.max_mm, kMapToleranceMm);
  EXPECT_LT(errors.rms_mm, kMapRmsToleranceMm);
  EXPECT_EQ(errors.max_gap_mm, 0.0);
  ExpectConsistentMaps(result, scene.codes);
}

TEST_P(CleanSceneTest, KernelIsExactInDoublePrecision) {
  const Scene& scene = GetParam().make();
  const PointTriangulator triangulator(HorizontalRig(), TriangulateOptions());
  TriangulateOptions midpoint_options;
  midpoint_options.refine_ray_ray = false;
  const PointTriangulator midpoint(HorizontalRig(), midpoint_options);
  std::uniform_int_distribution<size_t> pick(0, scene.samples.size() - 1);
  for (int draw = 0; draw < 2000; ++draw) {
    const Sample& sample = scene.samples[pick(TestRng())];
    const TriangulatedPoint ray_ray = triangulator.RayRay(sample.ray, sample.uv);
    ASSERT_TRUE(ray_ray.valid()) << static_cast<int>(ray_ray.status);
    ASSERT_LT((ray_ray.point - sample.point).norm(), kKernelToleranceMm) << sample.pixel;
    ASSERT_LT(ray_ray.gap_mm, kKernelToleranceMm) << sample.pixel;
    const TriangulatedPoint mid = midpoint.RayRay(sample.ray, sample.uv);
    ASSERT_TRUE(mid.valid());
    ASSERT_LT((mid.point - sample.point).norm(), kKernelToleranceMm) << sample.pixel;
    const TriangulatedPoint column = triangulator.ColumnPlane(sample.ray, sample.uv.x());
    ASSERT_TRUE(column.valid()) << static_cast<int>(column.status);
    ASSERT_LT((column.point - sample.point).norm(), kKernelToleranceMm) << sample.pixel;
    ASSERT_EQ(column.gap_mm, 0.0);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Scenes, CleanSceneTest,
    testing::Values(SceneCase{"TiltedPlane",
                              []() -> const Scene& {
                                static const Scene scene = MakeScene(HorizontalRig(), 3, TiltedPlane());
                                return scene;
                              }},
                    SceneCase{"Sphere",
                              []() -> const Scene& {
                                static const Scene scene = MakeScene(HorizontalRig(), 3, Sphere());
                                return scene;
                              }},
                    SceneCase{"RandomDepths",
                              []() -> const Scene& {
                                static const Scene scene = MakeScene(HorizontalRig(), 2, RandomDepths());
                                return scene;
                              }}),
    [](const testing::TestParamInfo<SceneCase>& param_info) { return std::string(param_info.param.name); });

TEST(RowPlaneTest, RecoversTheSurfaceWithAVerticalBaseline) {
  for (const Surface& surface : {TiltedPlane(), Sphere(), RandomDepths()}) {
    const Scene scene = RowsOnly(MakeScene(VerticalRig(), 5, surface));
    ASSERT_GT(scene.samples.size(), 10000u);
    const DepthResult result = Triangulate(VerticalRig(), Rays(), scene.codes, WithMethod(Method::kRowPlane));
    const Errors errors = CompareWithTruth(result, scene);
    EXPECT_EQ(errors.missing, 0);
    EXPECT_EQ(errors.extra, 0);
    EXPECT_LT(errors.max_mm, kMapToleranceMm);
    EXPECT_LT(errors.rms_mm, kMapRmsToleranceMm);
    EXPECT_EQ(errors.max_gap_mm, 0.0);

    const PointTriangulator triangulator(VerticalRig(), TriangulateOptions());
    for (size_t i = 0; i < scene.samples.size(); i += 37) {
      const Sample& sample = scene.samples[i];
      const TriangulatedPoint point = triangulator.RowPlane(sample.ray, sample.uv.y());
      ASSERT_TRUE(point.valid());
      ASSERT_LT((point.point - sample.point).norm(), kKernelToleranceMm) << sample.pixel;
    }
  }
}

// The angle between the camera ray and the projector's row surface through the true point, from the truth.
double TrueRowSurfaceAngle(const RigCalibration& rig, const Vector3d& ray, const Vector3d& point) {
  constexpr double kStep = 1e-4;  // mm
  Vector3d gradient;
  for (int axis = 0; axis < 3; ++axis) {
    const Vector3d offset = kStep * Vector3d::Unit(axis);
    gradient[axis] = (ProjectTruth(rig.projector, rig.projector_from_camera * (point + offset)).y() -
                      ProjectTruth(rig.projector, rig.projector_from_camera * (point - offset)).y()) /
                     (2 * kStep);
  }
  return std::asin(std::abs(gradient.dot(ray)) / (gradient.norm() * ray.norm()));
}

TEST(RowPlaneTest, DropsRaysAlongTheRowSurfacesOfAHorizontalBaseline) {
  // With the projector beside the camera, rows are nearly epipolar lines: rows near the centre are useless.
  const Scene scene = RowsOnly(MakeScene(HorizontalRig(), 6, TiltedPlane()));
  TriangulateOptions options = WithMethod(Method::kRowPlane);
  options.min_ray_angle_deg = 2;
  const DepthResult result = Triangulate(HorizontalRig(), Rays(), scene.codes, options);
  int kept = 0, dropped = 0;
  for (const Sample& sample : scene.samples) {
    const double angle_deg = TrueRowSurfaceAngle(HorizontalRig(), sample.ray, sample.point) * 180 / kPi;
    if (std::abs(angle_deg - options.min_ray_angle_deg) < 0.01) continue;
    const bool expected = angle_deg > options.min_ray_angle_deg;
    ASSERT_EQ(HasPoint(result, sample.pixel), expected) << sample.pixel << " angle " << angle_deg;
    (expected ? kept : dropped)++;
  }
  EXPECT_GT(kept, 100);
  EXPECT_GT(dropped, 1000);
}

TEST(TriangulateTest, IgnoringProjectorDistortionGivesLargeErrors) {
  const Scene scene = MakeScene(HorizontalRig(), 6, TiltedPlane());
  RigCalibration wrong = HorizontalRig();
  wrong.projector.dist = {0, 0, 0, 0, 0};
  TriangulateOptions options = WithMethod(Method::kRayRay);
  options.max_gap_mm = 100;
  const Errors ray_ray = CompareWithTruth(Triangulate(wrong, Rays(), scene.codes, options), scene);
  EXPECT_GT(ray_ray.max_mm, 2.0);
  EXPECT_GT(ray_ray.rms_mm, 0.5);
  EXPECT_GT(ray_ray.max_gap_mm, 0.5);
  const Errors column =
      CompareWithTruth(Triangulate(wrong, Rays(), ColumnsOnly(scene).codes, {}), scene);
  EXPECT_GT(column.max_mm, 2.0);
  EXPECT_GT(column.rms_mm, 0.5);
}

TEST(TriangulateTest, IgnoringCameraDistortionGivesLargeErrors) {
  const Scene scene = MakeScene(HorizontalRig(), 6, TiltedPlane());
  // The ray table of the camera without distortion: (x, y) = ((col - cx) / fx, (row - cy) / fy).
  const LensModel& camera = HorizontalRig().camera;
  cv::Mat pinhole_rays(camera.height, camera.width, CV_32FC2);
  for (int row = 0; row < camera.height; ++row) {
    for (int col = 0; col < camera.width; ++col) {
      pinhole_rays.at<cv::Vec2f>(row, col) = cv::Vec2f(static_cast<float>((col - camera.cx) / camera.fx),
                                                       static_cast<float>((row - camera.cy) / camera.fy));
    }
  }
  TriangulateOptions options;
  options.max_gap_mm = 100;
  const Errors errors =
      CompareWithTruth(Triangulate(HorizontalRig(), pinhole_rays, scene.codes, options), scene);
  EXPECT_GT(errors.max_mm, 2.0);
  EXPECT_GT(errors.rms_mm, 0.5);
}

// Noise of sigma px on (u, v). The first-order depth error of the estimator that minimises the projector residual
// along the camera ray is sigma / |dq/dz|; for a rectified rig |dq/dz| is f_p b / z², for this toed-in rig it is
// f_p b / (z² + b²) on the axis (so z² / (f_p b) sigma is 14 % low at 500 mm, inside the 20 % allowed for it).
struct NoiseStatistics {
  double normalised_rms = 0;     // RMS of (depth error / first-order prediction sigma / |dq/dz|)
  double simple_ratio_rms = 0;   // RMS of (depth error / (z² / (f_p b) sigma))
  double normalised_mean = 0;
  double rms_3d_mm = 0;
  int count = 0;
};

NoiseStatistics MeasureNoise(const Scene& clean, const TriangulateOptions& options, double sigma_px,
                             bool noise_on_v) {
  const RigCalibration& rig = HorizontalRig();
  Scene noisy = clean;
  noisy.codes.u = clean.codes.u.clone();
  if (noisy.codes.HasV()) noisy.codes.v = clean.codes.v.clone();
  std::normal_distribution<double> noise(0, sigma_px);
  for (const Sample& sample : clean.samples) {
    const cv::Point& pixel = sample.pixel;
    noisy.codes.u.at<float>(pixel) += static_cast<float>(noise(TestRng()));
    if (noise_on_v) noisy.codes.v.at<float>(pixel) += static_cast<float>(noise(TestRng()));
  }
  const DepthResult result = Triangulate(rig, Rays(), noisy.codes, options);
  NoiseStatistics statistics;
  double sum_normalised = 0, sum_normalised_squares = 0, sum_simple_squares = 0, sum_3d_squares = 0;
  for (const Sample& sample : clean.samples) {
    const cv::Point& pixel = sample.pixel;
    if (!HasPoint(result, pixel)) continue;
    const Vector3d& truth = sample.point;
    const Vector3d& ray = sample.ray;
    constexpr double kStep = 1e-3;  // mm
    const Vector2d dq_dz = (ProjectTruth(rig.projector, rig.projector_from_camera * (truth + kStep * ray)) -
                            ProjectTruth(rig.projector, rig.projector_from_camera * (truth - kStep * ray))) /
                           (2 * kStep);
    const double gain = noise_on_v ? dq_dz.norm() : std::abs(dq_dz.x());
    const double error = static_cast<double>(result.depth.at<float>(pixel)) - truth.z();
    const double normalised = error / (sigma_px / gain);
    const double simple = error / (truth.z() * truth.z() / (rig.projector.fx * kBaselineMm) * sigma_px);
    sum_normalised += normalised;
    sum_normalised_squares += normalised * normalised;
    sum_simple_squares += simple * simple;
    sum_3d_squares += (At(result.points, pixel) - truth).squaredNorm();
    ++statistics.count;
  }
  statistics.normalised_mean = sum_normalised / statistics.count;
  statistics.normalised_rms = std::sqrt(sum_normalised_squares / statistics.count);
  statistics.simple_ratio_rms = std::sqrt(sum_simple_squares / statistics.count);
  statistics.rms_3d_mm = std::sqrt(sum_3d_squares / statistics.count);
  return statistics;
}

// The central 192x192 pixels, where the plane at 500 mm is near the toe-in point.
Scene CentralPlane() {
  return MakeScene(HorizontalRig(), 1, FrontoParallelPlane(kToeInTargetMm), cv::Rect(544, 416, 192, 192));
}

TEST(NoiseTest, RayRayDepthErrorsFollowTheFirstOrderPrediction) {
  const Scene scene = CentralPlane();
  ASSERT_GT(scene.samples.size(), 30000u);
  constexpr double kSigmaPx = 0.2;
  const NoiseStatistics refined = MeasureNoise(scene, WithMethod(Method::kRayRay), kSigmaPx, true);
  EXPECT_GT(refined.count, static_cast<int>(scene.samples.size()) - 10);
  // Statistical error of an RMS over N samples is 1/sqrt(2N) = 0.3 %; the rest is float rounding and curvature.
  EXPECT_NEAR(refined.normalised_rms, 1.0, 0.03);
  EXPECT_NEAR(refined.normalised_mean, 0.0, 0.03);
  EXPECT_NEAR(refined.simple_ratio_rms, 1.0, 0.2);

  TriangulateOptions midpoint_options = WithMethod(Method::kRayRay);
  midpoint_options.refine_ray_ray = false;
  const NoiseStatistics midpoint = MeasureNoise(scene, midpoint_options, kSigmaPx, true);
  EXPECT_LT(refined.rms_3d_mm, midpoint.rms_3d_mm);
  std::printf("sigma %.2f px: refined depth RMS %.4f x prediction (%.4f x z^2/(f b)), 3-D RMS %.4f mm; "
              "midpoint depth RMS %.4f x prediction, 3-D RMS %.4f mm\n",
              kSigmaPx, refined.normalised_rms, refined.simple_ratio_rms, refined.rms_3d_mm,
              midpoint.normalised_rms, midpoint.rms_3d_mm);
}

TEST(NoiseTest, ColumnPlaneDepthErrorsFollowTheFirstOrderPrediction) {
  const Scene scene = ColumnsOnly(CentralPlane());
  constexpr double kSigmaPx = 0.2;
  const NoiseStatistics statistics = MeasureNoise(scene, {}, kSigmaPx, false);
  EXPECT_GT(statistics.count, static_cast<int>(scene.samples.size()) - 10);
  EXPECT_NEAR(statistics.normalised_rms, 1.0, 0.03);
  EXPECT_NEAR(statistics.normalised_mean, 0.0, 0.03);
  EXPECT_NEAR(statistics.simple_ratio_rms, 1.0, 0.2);
}

// ---- Filters ----

TEST(FilterTest, ConfidenceAndLabelsDropWhatTheyShould) {
  Scene scene = MakeScene(HorizontalRig(), 6, TiltedPlane());
  std::uniform_real_distribution<float> confidence(0.0f, 1.0f);
  std::uniform_int_distribution<int> label_choice(0, 9);
  for (const Sample& sample : scene.samples) {
    const cv::Point& pixel = sample.pixel;
    scene.codes.confidence.at<float>(pixel) = confidence(TestRng());
    // One in ten pixels keeps its coordinates but is labelled uncertain.
    if (label_choice(TestRng()) == 0) {
      scene.codes.label.at<uint8_t>(pixel) = static_cast<uint8_t>(CodeLabel::kUncertainBit);
    }
  }
  TriangulateOptions options;
  options.min_confidence = 0.6;
  const DepthResult result = Triangulate(HorizontalRig(), Rays(), scene.codes, options);
  int kept = 0;
  for (const Sample& sample : scene.samples) {
    const cv::Point& pixel = sample.pixel;
    const bool expected = scene.codes.label.at<uint8_t>(pixel) == static_cast<uint8_t>(CodeLabel::kValid) &&
                          static_cast<double>(scene.codes.confidence.at<float>(pixel)) >= 0.6;
    ASSERT_EQ(HasPoint(result, pixel), expected) << pixel;
    if (!expected) continue;
    ++kept;
    EXPECT_EQ(result.confidence.at<float>(pixel), scene.codes.confidence.at<float>(pixel));
    EXPECT_LT((At(result.points, pixel) - sample.point).norm(), kMapToleranceMm);
  }
  EXPECT_EQ(result.num_points, kept);
  EXPECT_NEAR(kept, 0.4 * 0.9 * scene.samples.size(), 0.05 * scene.samples.size());
  ExpectConsistentMaps(result, scene.codes);
}

TEST(FilterTest, MissingCoordinatesDropThePixel) {
  Scene scene = MakeScene(HorizontalRig(), 8, TiltedPlane());
  const cv::Point no_u = scene.samples[10].pixel, no_v = scene.samples[20].pixel;
  scene.codes.u.at<float>(no_u) = std::numeric_limits<float>::quiet_NaN();
  scene.codes.v.at<float>(no_v) = std::numeric_limits<float>::quiet_NaN();
  const DepthResult ray_ray = Triangulate(HorizontalRig(), Rays(), scene.codes, {});
  EXPECT_FALSE(HasPoint(ray_ray, no_u));
  EXPECT_FALSE(HasPoint(ray_ray, no_v));
  EXPECT_EQ(ray_ray.num_points, static_cast<int>(scene.samples.size()) - 2);
  const DepthResult column = Triangulate(HorizontalRig(), Rays(), scene.codes, WithMethod(Method::kColumnPlane));
  EXPECT_FALSE(HasPoint(column, no_u));
  EXPECT_TRUE(HasPoint(column, no_v));
}

TEST(FilterTest, DepthRangeDropsWhatItShould) {
  const Scene scene = MakeScene(HorizontalRig(), 4, RandomDepths());
  for (const Method method : {Method::kRayRay, Method::kColumnPlane}) {
    TriangulateOptions options = WithMethod(method);
    options.min_depth_mm = 400;
    options.max_depth_mm = 700;
    const DepthResult result = Triangulate(HorizontalRig(), Rays(), scene.codes, options);
    int kept = 0;
    for (const Sample& sample : scene.samples) {
      const cv::Point& pixel = sample.pixel;
      const double z = sample.point.z();
      if (std::abs(z - 400) < 1e-3 || std::abs(z - 700) < 1e-3) continue;
      const bool expected = z > 400 && z < 700;
      ASSERT_EQ(HasPoint(result, pixel), expected) << pixel << " z " << z;
      kept += expected ? 1 : 0;
    }
    EXPECT_GT(kept, 1000);
    EXPECT_LT(kept, static_cast<int>(scene.samples.size()) - 1000);
  }
}

// The truth gap of a projector ray through (u, v): the distance between it and the camera ray.
double TrueGap(const RigCalibration& rig, const Vector3d& camera_ray, const Vector2d& uv) {
  const Vector3d projector_ray = rig.projector_from_camera.rotation.transpose() * UnprojectTruth(rig.projector, uv);
  const Vector3d normal = camera_ray.cross(projector_ray).normalized();
  return std::abs(normal.dot(ProjectorCentre(rig)));
}

TEST(FilterTest, MaxGapDropsRaysThatMissEachOther) {
  Scene scene = MakeScene(HorizontalRig(), 6, TiltedPlane());
  std::uniform_real_distribution<double> offset(-5, 5);
  std::vector<double> true_gaps;
  for (const Sample& sample : scene.samples) {
    const cv::Point& pixel = sample.pixel;
    const double v = static_cast<double>(scene.codes.v.at<float>(pixel)) + offset(TestRng());
    scene.codes.v.at<float>(pixel) = static_cast<float>(v);
    true_gaps.push_back(TrueGap(HorizontalRig(), sample.ray,
                                Vector2d(static_cast<double>(scene.codes.u.at<float>(pixel)),
                                         static_cast<double>(scene.codes.v.at<float>(pixel)))));
  }
  TriangulateOptions options;
  options.max_gap_mm = 0.5;
  const DepthResult result = Triangulate(HorizontalRig(), Rays(), scene.codes, options);
  int kept = 0, dropped = 0;
  double max_gap_error = 0;
  for (size_t i = 0; i < scene.samples.size(); ++i) {
    const cv::Point pixel = scene.samples[i].pixel;
    if (std::abs(true_gaps[i] - options.max_gap_mm) < 1e-3) continue;
    const bool expected = true_gaps[i] < options.max_gap_mm;
    ASSERT_EQ(HasPoint(result, pixel), expected) << pixel << " true gap " << true_gaps[i];
    if (!expected) {
      ++dropped;
      continue;
    }
    ++kept;
    max_gap_error = std::max(max_gap_error, std::abs(static_cast<double>(result.gap.at<float>(pixel)) - true_gaps[i]));
  }
  EXPECT_LT(max_gap_error, 1e-4);
  EXPECT_GT(kept, 1000);
  EXPECT_GT(dropped, 1000);
}

TEST(FilterTest, RayAngleDropsNearlyParallelRays) {
  const Scene scene = MakeScene(HorizontalRig(), 4, RandomDepths());
  TriangulateOptions options;
  options.min_ray_angle_deg = 20;
  const DepthResult result = Triangulate(HorizontalRig(), Rays(), scene.codes, options);
  const Vector3d centre = ProjectorCentre(HorizontalRig());
  int kept = 0, dropped = 0;
  for (const Sample& sample : scene.samples) {
    const cv::Point& pixel = sample.pixel;
    const Vector3d point = sample.point;
    const Vector3d to_projector = point - centre;
    const double angle_deg = std::atan2(point.cross(to_projector).norm(), point.dot(to_projector)) * 180 / kPi;
    if (std::abs(angle_deg - options.min_ray_angle_deg) < 1e-3) continue;
    const bool expected = angle_deg > options.min_ray_angle_deg;
    ASSERT_EQ(HasPoint(result, pixel), expected) << pixel << " angle " << angle_deg;
    (expected ? kept : dropped)++;
  }
  EXPECT_GT(kept, 1000);
  EXPECT_GT(dropped, 1000);
}

TEST(FilterTest, KernelReportsWhyAPointIsDropped) {
  const RigCalibration& rig = HorizontalRig();
  TriangulateOptions options;
  options.min_depth_mm = 450;
  const PointTriangulator triangulator(rig, options);
  const Vector3d ray(0.01, -0.02, 1);
  const auto uv_at = [&](double z) { return ProjectTruth(rig.projector, rig.projector_from_camera * (z * ray)); };
  EXPECT_EQ(triangulator.RayRay(ray, uv_at(500)).status, PointStatus::kValid);
  const TriangulatedPoint near = triangulator.RayRay(ray, uv_at(400));
  EXPECT_EQ(near.status, PointStatus::kOutOfDepthRange);
  EXPECT_NEAR(near.point.z(), 400, 1e-6);
  EXPECT_EQ(triangulator.ColumnPlane(ray, uv_at(400).x()).status, PointStatus::kOutOfDepthRange);
  const TriangulatedPoint missed = triangulator.RayRay(ray, uv_at(500) + Vector2d(0, 30));
  EXPECT_EQ(missed.status, PointStatus::kLargeGap);
  EXPECT_GT(missed.gap_mm, options.max_gap_mm);
  EXPECT_NEAR(missed.ray_angle_rad, std::atan2(200, 500), 0.05);
}

// ---- Arguments ----

TEST(TriangulateTest, AllOverloadsAndThreadCountsAgree) {
  const RigCalibration rig = MakeRig(Vector3d(kBaselineMm, 0, 0), 4);
  const Scene scene = MakeScene(rig, 2, Sphere());
  const DepthResult reference = Triangulate(rig, scene.codes);
  TriangulateOptions one_thread;
  one_thread.threads = 1;
  const DepthResult single = Triangulate(rig, CameraRayTable(rig.camera), scene.codes, one_thread);
  EXPECT_LT(CompareWithTruth(reference, scene).max_mm, kMapToleranceMm);
  EXPECT_EQ(reference.num_points, static_cast<int>(scene.samples.size()));
  EXPECT_EQ(single.num_points, reference.num_points);
  for (const Sample& sample : scene.samples) {
    const cv::Point& pixel = sample.pixel;
    ASSERT_EQ(std::memcmp(reference.points.ptr<cv::Vec3f>(pixel.y) + pixel.x,
                          single.points.ptr<cv::Vec3f>(pixel.y) + pixel.x, sizeof(cv::Vec3f)),
              0);
  }
}

TEST(TriangulateTest, EmptyConfidenceAndLabelMeanValid) {
  Scene scene = MakeScene(HorizontalRig(), 8, TiltedPlane());
  scene.codes.confidence = cv::Mat();
  scene.codes.label = cv::Mat();
  const DepthResult result = Triangulate(HorizontalRig(), Rays(), scene.codes, {});
  EXPECT_EQ(result.num_points, static_cast<int>(scene.samples.size()));
  EXPECT_EQ(result.confidence.at<float>(scene.samples[0].pixel), 1.0f);
}

TEST(TriangulateTest, RejectsMismatchedInputs) {
  const Scene scene = MakeScene(HorizontalRig(), 16, TiltedPlane());
  TriangulateOptions ray_ray = WithMethod(Method::kRayRay);
  EXPECT_THROW(Triangulate(HorizontalRig(), Rays(), ColumnsOnly(scene).codes, ray_ray), InputError);
  EXPECT_THROW(Triangulate(HorizontalRig(), Rays(), RowsOnly(scene).codes, WithMethod(Method::kColumnPlane)),
               InputError);
  CodeMap none = scene.codes;
  none.u = cv::Mat();
  none.v = cv::Mat();
  EXPECT_THROW(Triangulate(HorizontalRig(), Rays(), none, {}), InputError);
  RigCalibration small = HorizontalRig();
  small.camera.width = 640;
  small.camera.height = 512;
  try {
    Triangulate(small, scene.codes);
    ADD_FAILURE() << "no exception";
  } catch (const InputError& error) {
    EXPECT_THAT(error.what(), testing::HasSubstr("640x512"));
    EXPECT_THAT(error.what(), testing::HasSubstr("1280x1024"));
  }
  EXPECT_THROW(Triangulate(HorizontalRig(), cv::Mat(10, 10, CV_32FC2), scene.codes, {}), InternalError);
}

TEST(TriangulateOptionsTest, CheckNamesTheViolatedField) {
  EXPECT_EQ(TriangulateOptions().Check(), "");
  TriangulateOptions options;
  options.max_depth_mm = 0.5;
  EXPECT_THAT(options.Check(), testing::HasSubstr("max_depth_mm"));
  options = {};
  options.min_depth_mm = 0;
  EXPECT_THAT(options.Check(), testing::HasSubstr("min_depth_mm"));
  options = {};
  options.max_gap_mm = -1;
  EXPECT_THAT(options.Check(), testing::HasSubstr("max_gap_mm"));
  options = {};
  options.min_confidence = 1.5;
  EXPECT_THAT(options.Check(), testing::HasSubstr("min_confidence"));
  options = {};
  options.min_ray_angle_deg = 90;
  EXPECT_THAT(options.Check(), testing::HasSubstr("min_ray_angle_deg"));
  options = {};
  options.threads = -2;
  EXPECT_THAT(options.Check(), testing::HasSubstr("threads"));
  const Scene scene = MakeScene(HorizontalRig(), 16, TiltedPlane());
  EXPECT_THROW(Triangulate(HorizontalRig(), Rays(), scene.codes, options), InputError);
}

// ---- PLY ----

constexpr char kExpectedHeader[] =
    "ply\n"
    "format binary_little_endian 1.0\n"
    "comment frame camera, units mm\n"
    "element vertex 3\n"
    "property float x\n"
    "property float y\n"
    "property float z\n"
    "property uchar red\n"
    "property uchar green\n"
    "property uchar blue\n"
    "property float confidence\n"
    "end_header\n";

struct PlyVertex {
  float x, y, z;
  uint8_t red, green, blue;
  float confidence;
};

float ReadLittleEndianFloat(const char* bytes) {
  uint32_t bits = 0;
  for (int i = 0; i < 4; ++i) bits |= static_cast<uint32_t>(static_cast<uint8_t>(bytes[i])) << (8 * i);
  float value;
  std::memcpy(&value, &bits, sizeof(value));
  return value;
}

// Parses a file whose header must be exactly kExpectedHeader.
std::vector<PlyVertex> ReadTestPly(const std::string& path) {
  const std::string bytes = ReadFile(path);
  const std::string header(kExpectedHeader);
  EXPECT_EQ(bytes.substr(0, header.size()), header);
  constexpr size_t kVertexBytes = 19;
  EXPECT_EQ(bytes.size(), header.size() + 3 * kVertexBytes);
  std::vector<PlyVertex> vertices;
  for (size_t offset = header.size(); offset + kVertexBytes <= bytes.size(); offset += kVertexBytes) {
    const char* v = bytes.data() + offset;
    vertices.push_back({ReadLittleEndianFloat(v), ReadLittleEndianFloat(v + 4), ReadLittleEndianFloat(v + 8),
                        static_cast<uint8_t>(v[12]), static_cast<uint8_t>(v[13]), static_cast<uint8_t>(v[14]),
                        ReadLittleEndianFloat(v + 15)});
  }
  return vertices;
}

// A 3x2 result with points at (0, 0), (2, 0) and (1, 1), in row-major order.
DepthResult SmallResult() {
  DepthResult result;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  result.points = cv::Mat(2, 3, CV_32FC3, cv::Scalar::all(nan));
  result.depth = cv::Mat(2, 3, CV_32FC1, cv::Scalar::all(nan));
  result.gap = cv::Mat(2, 3, CV_32FC1, cv::Scalar::all(nan));
  result.confidence = cv::Mat::zeros(2, 3, CV_32FC1);
  const std::vector<std::pair<cv::Point, cv::Vec3f>> points = {
      {{0, 0}, {-12.5f, 3.25f, 401.125f}}, {{2, 0}, {1e-3f, -7.0f, 650.5f}}, {{1, 1}, {0.0f, 0.5f, 300.0f}}};
  float confidence = 0.25f;
  for (const auto& [pixel, xyz] : points) {
    result.points.at<cv::Vec3f>(pixel) = xyz;
    result.depth.at<float>(pixel) = xyz[2];
    result.gap.at<float>(pixel) = 0.0f;
    result.confidence.at<float>(pixel) = confidence;
    confidence += 0.25f;
  }
  result.num_points = 3;
  return result;
}

TEST(WriteCloudPlyTest, WritesExactlyTheValidPointsWithTheirColours) {
  const std::string path = MakeTestFolder() + "/cloud.ply";
  const DepthResult result = SmallResult();
  cv::Mat bgr(2, 3, CV_8UC3);
  for (int row = 0; row < 2; ++row) {
    for (int col = 0; col < 3; ++col) bgr.at<cv::Vec3b>(row, col) = cv::Vec3b(10 * col, 100 + row, 200 + col);
  }
  WriteCloudPly(path, result, bgr);
  const std::vector<PlyVertex> vertices = ReadTestPly(path);
  ASSERT_EQ(vertices.size(), 3u);
  const cv::Point pixels[] = {{0, 0}, {2, 0}, {1, 1}};
  for (int i = 0; i < 3; ++i) {
    const cv::Vec3f xyz = result.points.at<cv::Vec3f>(pixels[i]);
    EXPECT_EQ(vertices[i].x, xyz[0]);
    EXPECT_EQ(vertices[i].y, xyz[1]);
    EXPECT_EQ(vertices[i].z, xyz[2]);
    EXPECT_EQ(vertices[i].confidence, 0.25f * static_cast<float>(i + 1));
    const cv::Vec3b colour = bgr.at<cv::Vec3b>(pixels[i]);
    EXPECT_EQ(vertices[i].red, colour[2]);
    EXPECT_EQ(vertices[i].green, colour[1]);
    EXPECT_EQ(vertices[i].blue, colour[0]);
  }
}

TEST(WriteCloudPlyTest, ConvertsGreySixteenBitAndMissingColour) {
  const std::string path = MakeTestFolder() + "/cloud.ply";
  const DepthResult result = SmallResult();
  cv::Mat grey8(2, 3, CV_8UC1, cv::Scalar(0));
  grey8.at<uint8_t>(1, 1) = 77;
  WriteCloudPly(path, result, grey8);
  std::vector<PlyVertex> vertices = ReadTestPly(path);
  ASSERT_EQ(vertices.size(), 3u);
  EXPECT_EQ(vertices[2].red, 77);
  EXPECT_EQ(vertices[2].green, 77);
  EXPECT_EQ(vertices[2].blue, 77);

  cv::Mat grey16(2, 3, CV_16UC1, cv::Scalar(0));
  grey16.at<uint16_t>(0, 2) = 0xABCD;
  WriteCloudPly(path, result, grey16);
  vertices = ReadTestPly(path);
  ASSERT_EQ(vertices.size(), 3u);
  EXPECT_EQ(vertices[1].red, 0xAB);
  EXPECT_EQ(vertices[1].green, 0xAB);
  EXPECT_EQ(vertices[1].blue, 0xAB);

  cv::Mat bgr16(2, 3, CV_16UC3, cv::Scalar::all(0));
  bgr16.at<cv::Vec3w>(0, 0) = cv::Vec3w(0x1200, 0x34FF, 0xFE01);
  WriteCloudPly(path, result, bgr16);
  vertices = ReadTestPly(path);
  ASSERT_EQ(vertices.size(), 3u);
  EXPECT_EQ(vertices[0].red, 0xFE);
  EXPECT_EQ(vertices[0].green, 0x34);
  EXPECT_EQ(vertices[0].blue, 0x12);

  WriteCloudPly(path, result, cv::Mat());
  vertices = ReadTestPly(path);
  ASSERT_EQ(vertices.size(), 3u);
  for (const PlyVertex& vertex : vertices) {
    EXPECT_EQ(vertex.red, 255);
    EXPECT_EQ(vertex.green, 255);
    EXPECT_EQ(vertex.blue, 255);
  }
}

TEST(WriteCloudPlyTest, RejectsAColourImageOfAnotherSize) {
  const std::string path = MakeTestFolder() + "/cloud.ply";
  EXPECT_THROW(WriteCloudPly(path, SmallResult(), cv::Mat(4, 4, CV_8UC3)), InternalError);
}

TEST(WriteCloudPlyTest, ReportsAnUnwritableFolder) {
  EXPECT_THROW(WriteCloudPly(MakeTestFolder() + "/no/such/folder/cloud.ply", SmallResult(), cv::Mat()), InputError);
}

}  // namespace
}  // namespace stria
