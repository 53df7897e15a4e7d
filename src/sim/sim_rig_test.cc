#include "sim/sim_rig.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <set>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "capture/session.h"
#include "geometry/rigid3.h"
#include "pattern/gray_code.h"
#include "sim/bvh.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/test_util.h"

namespace stria {
namespace {

using ::testing::Each;
using ::testing::HasSubstr;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;
constexpr double kPointTolMm = 1e-9;      // double-precision geometry at 500 mm
constexpr double kPixelTolPx = 1e-6;      // double-precision reprojection
constexpr double kFloatRelTol = 1.2e-7;   // a float map holds the double value rounded to 24 bits
constexpr double kTestScale = 0.25;       // 320x256 camera, 256x192 projector
constexpr const char* kBunnyPath = "/usr/share/glmark2/models/bunny.obj";

// --- Independent reference geometry (not the code under test) ---

// Möller–Trumbore: t of the ray's hit on the triangle, or nothing.
std::optional<double> MollerTrumbore(const Ray& ray, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                     const Eigen::Vector3d& c) {
  const Eigen::Vector3d e1 = b - a;
  const Eigen::Vector3d e2 = c - a;
  const Eigen::Vector3d p = ray.direction.cross(e2);
  const double det = e1.dot(p);
  if (std::abs(det) < 1e-300) return std::nullopt;
  const Eigen::Vector3d s = ray.origin - a;
  const double u = s.dot(p) / det;
  if (u < 0 || u > 1) return std::nullopt;
  const Eigen::Vector3d q = s.cross(e1);
  const double v = ray.direction.dot(q) / det;
  if (v < 0 || u + v > 1) return std::nullopt;
  const double t = e2.dot(q) / det;
  if (t <= 0) return std::nullopt;
  return t;
}

struct BruteHit {
  double t = std::numeric_limits<double>::infinity();
  int triangle = -1;
};

BruteHit BruteForce(const TriangleMesh& mesh, const Ray& ray) {
  BruteHit best;
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    const std::optional<double> t =
        MollerTrumbore(ray, mesh.vertices[face[0]], mesh.vertices[face[1]], mesh.vertices[face[2]]);
    if (t && *t < best.t) {
      best.t = *t;
      best.triangle = static_cast<int>(f);
    }
  }
  return best;
}

// The smallest t > 0 where o + t d meets the sphere, or nothing.
std::optional<double> RaySphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& c,
                                double r) {
  const double a = d.squaredNorm();
  const double b = d.dot(o - c);
  const double k = (o - c).squaredNorm() - r * r;
  const double disc = b * b - a * k;
  if (disc < 0) return std::nullopt;
  const double t0 = (-b - std::sqrt(disc)) / a;
  const double t1 = (-b + std::sqrt(disc)) / a;
  if (t0 > 0) return t0;
  if (t1 > 0) return t1;
  return std::nullopt;
}

Eigen::Vector3d ProjectorCenter(const RigCalibration& rig) {
  return -(rig.projector_from_camera.rotation.transpose() * rig.projector_from_camera.translation);
}

SimRigOptions SmallOptions(const std::string& scene, int supersampling = 1) {
  SimRigOptions options;
  options.rig = ScaledSimCalibration(kTestScale);
  options.scene.name = scene;
  options.photometry.supersampling = supersampling;
  options.photometry.noise_sigma = 0;
  return options;
}

const ScenePrimitive& PrimitiveOf(const GroundTruth& truth, int surface_id) {
  for (const ScenePrimitive& primitive : truth.primitives) {
    if (primitive.surface_id == surface_id) return primitive;
  }
  ADD_FAILURE() << "no primitive for surface " << surface_id;
  static const ScenePrimitive kNone;
  return kNone;
}

// Float-map entries must be the double truth rounded to float.
void ExpectFloatOf(float stored, double exact, const char* what, int row, int col) {
  ASSERT_LE(std::abs(static_cast<double>(stored) - exact), kFloatRelTol * std::abs(exact) + 1e-30)
      << what << " at (" << col << ", " << row << "): " << stored << " vs " << exact;
}

void ExpectSameMat(const cv::Mat& a, const cv::Mat& b, const char* what) {
  ASSERT_EQ(a.type(), b.type()) << what;
  ASSERT_EQ(a.size(), b.size()) << what;
  for (int row = 0; row < a.rows; ++row) {
    ASSERT_EQ(std::memcmp(a.ptr(row), b.ptr(row), a.cols * a.elemSize()), 0) << what << " row " << row;
  }
}

// --- BVH ---

TriangleMesh RandomSoup(int num_triangles, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> center(-50, 50);
  std::uniform_real_distribution<double> offset(-8, 8);
  TriangleMesh mesh;
  for (int i = 0; i < num_triangles; ++i) {
    const Eigen::Vector3d c(center(rng), center(rng), center(rng));
    for (int k = 0; k < 3; ++k) mesh.vertices.push_back(c + Eigen::Vector3d(offset(rng), offset(rng), offset(rng)));
    mesh.faces.emplace_back(3 * i, 3 * i + 1, 3 * i + 2);
  }
  return mesh;
}

TEST(Bvh, ClosestHitMatchesBruteForce) {
  std::mt19937_64& rng = TestRng();
  const TriangleMesh mesh = RandomSoup(500, rng);
  const Bvh bvh(mesh);
  EXPECT_EQ(bvh.num_triangles(), 500);
  EXPECT_GT(bvh.num_nodes(), 50);
  std::uniform_real_distribution<double> far(-150, 150);
  std::uniform_real_distribution<double> near(-60, 60);
  int hits = 0;
  constexpr int kRays = 3000;
  for (int i = 0; i < kRays; ++i) {
    Ray ray;
    ray.origin = Eigen::Vector3d(far(rng), far(rng), far(rng));
    ray.direction = Eigen::Vector3d(near(rng), near(rng), near(rng)) - ray.origin;
    if (i % 3 == 0) ray.direction *= 0.01;  // t is in units of the direction, whatever its length
    const BruteHit truth = BruteForce(mesh, ray);
    const std::optional<TriangleHit> hit = bvh.Intersect(ray, 0, std::numeric_limits<double>::infinity());
    ASSERT_EQ(hit.has_value(), truth.triangle >= 0) << "ray " << i;
    EXPECT_EQ(bvh.Occluded(ray, 0, std::numeric_limits<double>::infinity()), hit.has_value());
    if (!hit) continue;
    ++hits;
    ASSERT_EQ(hit->triangle, truth.triangle) << "ray " << i;
    EXPECT_NEAR(hit->t, truth.t, 1e-10 * truth.t);
    const Eigen::Vector3i& face = mesh.faces[hit->triangle];
    const Eigen::Vector3d from_weights = (1 - hit->b1 - hit->b2) * mesh.vertices[face[0]] +
                                         hit->b1 * mesh.vertices[face[1]] + hit->b2 * mesh.vertices[face[2]];
    EXPECT_LT((from_weights - (ray.origin + hit->t * ray.direction)).norm(), kPointTolMm);
    // A range that ends before the first hit holds nothing; one that starts after it finds the next hit only.
    EXPECT_FALSE(bvh.Occluded(ray, 0, 0.999 * truth.t));
    EXPECT_FALSE(bvh.Intersect(ray, 0, 0.999 * truth.t).has_value());
    const std::optional<TriangleHit> beyond = bvh.Intersect(ray, 1.001 * truth.t, 1e300);
    if (beyond) {
      EXPECT_GT(beyond->t, truth.t);
    }
  }
  EXPECT_GT(hits, kRays / 4);  // the comparison covered many hits
}

TEST(Bvh, WatertightAtSharedEdgesAndVertices) {
  // A bumpy 30 x 30 grid, two triangles a cell; rays aimed exactly at its vertices and near its edge midpoints.
  std::mt19937_64& rng = TestRng();
  std::uniform_real_distribution<double> bump(-3, 3);
  constexpr int kCells = 30;
  constexpr double kCellMm = 7.3;
  TriangleMesh mesh;
  for (int j = 0; j <= kCells; ++j) {
    for (int i = 0; i <= kCells; ++i) mesh.vertices.emplace_back(i * kCellMm, j * kCellMm, 200 + bump(rng));
  }
  const auto index = [](int i, int j) { return j * (kCells + 1) + i; };
  for (int j = 0; j < kCells; ++j) {
    for (int i = 0; i < kCells; ++i) {
      mesh.faces.emplace_back(index(i, j), index(i + 1, j), index(i + 1, j + 1));
      mesh.faces.emplace_back(index(i, j), index(i + 1, j + 1), index(i, j + 1));
    }
  }
  const Bvh bvh(mesh);
  std::uniform_real_distribution<double> origin(-100, 300);
  std::uniform_int_distribution<int> cell(1, kCells - 1);
  int misses = 0;
  constexpr int kRays = 4000;
  for (int r = 0; r < kRays; ++r) {
    const int i = cell(rng), j = cell(rng);
    const Eigen::Vector3d& a = mesh.vertices[index(i, j)];
    Eigen::Vector3d target = a;
    if (r % 3 == 1) target = 0.5 * (a + mesh.vertices[index(i + 1, j)]);
    if (r % 3 == 2) target = 0.5 * (a + mesh.vertices[index(i + 1, j + 1)]);
    Ray ray;
    ray.origin = Eigen::Vector3d(origin(rng), origin(rng), -50);
    ray.direction = target - ray.origin;
    if (!bvh.Intersect(ray, 0, 2.0).has_value()) ++misses;
  }
  EXPECT_EQ(misses, 0);
}

TEST(Bvh, DegenerateCases) {
  const Bvh empty{TriangleMesh()};
  const Ray ray{Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ()};
  EXPECT_FALSE(empty.Intersect(ray, 0, 1e9).has_value());
  EXPECT_FALSE(empty.Occluded(ray, 0, 1e9));
  // Collinear corners, and a ray in the triangle's plane.
  EXPECT_FALSE(IntersectTriangle(ray, Eigen::Vector3d(-1, 0, 5), Eigen::Vector3d(0, 0, 5), Eigen::Vector3d(1, 0, 5), 0,
                                 1e9));
  EXPECT_FALSE(IntersectTriangle(ray, Eigen::Vector3d(0, -1, 1), Eigen::Vector3d(0, 1, 1), Eigen::Vector3d(0, 0, 9), 0,
                                 1e9));
  // Either winding hits, with the weights of the vertices.
  const Eigen::Vector3d a(-1, -1, 5), b(2, -1, 5), c(-1, 2, 5);
  const std::optional<TriangleHit> front = IntersectTriangle(ray, a, b, c, 0, 1e9);
  const std::optional<TriangleHit> back = IntersectTriangle(ray, a, c, b, 0, 1e9);
  ASSERT_TRUE(front && back);
  EXPECT_NEAR(front->t, 5, 1e-15);
  EXPECT_NEAR(front->b1, 1.0 / 3, 1e-15);
  EXPECT_NEAR(front->b2, 1.0 / 3, 1e-15);
  EXPECT_NEAR(back->t, 5, 1e-15);
}

// --- Calibration ---

TEST(SimCalibration, DefaultRigGeometry) {
  const RigCalibration rig = DefaultSimCalibration();
  EXPECT_EQ(rig.Check(), "");
  EXPECT_EQ(rig.camera.width, 1280);
  EXPECT_EQ(rig.camera.height, 1024);
  EXPECT_EQ(rig.camera.fx, 1800);
  EXPECT_DOUBLE_EQ(rig.camera.cx, 642.7);
  EXPECT_DOUBLE_EQ(rig.camera.cy, 508.8);
  EXPECT_EQ(rig.projector.width, 1024);
  EXPECT_EQ(rig.projector.height, 768);
  EXPECT_EQ(rig.projector.fy, 1500);
  EXPECT_DOUBLE_EQ(rig.projector.cx, 515.5);
  EXPECT_DOUBLE_EQ(rig.projector.cy, 380.5);
  EXPECT_EQ(rig.camera.dist[0], -0.08);
  EXPECT_EQ(rig.projector.dist[3], 0.0002);
  const Eigen::Matrix3d& r = rig.projector_from_camera.rotation;
  EXPECT_LT((r * r.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(r.determinant(), 1, 1e-12);
  const Eigen::Vector3d center = ProjectorCenter(rig);
  EXPECT_LT((center - Eigen::Vector3d(200, 0, 0)).norm(), 1e-9);
  // The projector's optical axis meets the camera's at z = 500; its image x runs along the camera's.
  const Eigen::Vector3d axis = r.transpose() * Eigen::Vector3d::UnitZ();
  const double s = -center.x() / axis.x();
  EXPECT_LT((center + s * axis - Eigen::Vector3d(0, 0, 500)).norm(), 1e-9);
  EXPECT_GT((r.transpose() * Eigen::Vector3d::UnitX()).x(), 0.9);
  EXPECT_GT((r.transpose() * Eigen::Vector3d::UnitY()).y(), 0.99);
}

TEST(SimCalibration, ScaledRigKeepsRays) {
  const RigCalibration full = DefaultSimCalibration();
  const RigCalibration small = ScaledSimCalibration(kTestScale);
  EXPECT_EQ(small.camera.width, 320);
  EXPECT_EQ(small.camera.height, 256);
  EXPECT_EQ(small.projector.width, 256);
  EXPECT_EQ(small.projector.height, 192);
  for (const Eigen::Vector3d& point : {Eigen::Vector3d(30, -20, 480), Eigen::Vector3d(-90, 60, 610)}) {
    Eigen::Vector2d p_full, p_small;
    ASSERT_TRUE(full.camera.Project(point, &p_full));
    ASSERT_TRUE(small.camera.Project(point, &p_small));
    EXPECT_LT(((p_full.array() + 0.5) * kTestScale - 0.5 - p_small.array()).matrix().norm(), 1e-9);
    ASSERT_TRUE(full.projector.Project(full.projector_from_camera * point, &p_full));
    ASSERT_TRUE(small.projector.Project(small.projector_from_camera * point, &p_small));
    EXPECT_LT(((p_full.array() + 0.5) * kTestScale - 0.5 - p_small.array()).matrix().norm(), 1e-9);
  }
}

// --- Truth of the scenes ---

TEST(SimRig, PlaneTruthIsExact) {
  const SimRigOptions options = SmallOptions("plane");
  const SimRig sim(options);
  const GroundTruth& truth = sim.truth();
  const RigCalibration& rig = options.rig;
  // The plate, built here from the documented tilts: normal R (0, 0, -1) through (0, 0, 500).
  const Eigen::Matrix3d tilt =
      AxisAngle(Eigen::Vector3d::UnitX(), 5 * kDeg) * AxisAngle(Eigen::Vector3d::UnitY(), 15 * kDeg);
  const Eigen::Vector3d normal = tilt * -Eigen::Vector3d::UnitZ();
  const double offset = normal.dot(Eigen::Vector3d(0, 0, 500));
  ASSERT_EQ(truth.primitives.size(), 1u);
  EXPECT_EQ(truth.primitives[0].kind, "plane");
  EXPECT_LT((truth.primitives[0].normal - normal).norm(), 1e-12);
  EXPECT_NEAR(truth.primitives[0].offset, offset, 1e-9);
  ASSERT_EQ(truth.u.size(), cv::Size(320, 256));

  int lit = 0;
  for (int row = 0; row < truth.u.rows; ++row) {
    for (int col = 0; col < truth.u.cols; ++col) {
      const Eigen::Vector2d pixel(col, row);
      Eigen::Vector3d ray;
      ASSERT_TRUE(rig.camera.Unproject(pixel, &ray));
      const double depth = offset / normal.dot(ray);  // the ray-plane depth (the ray has z = 1)
      const SimRayTrace trace = sim.TracePixel(pixel);
      ASSERT_NE(trace.label, TruthLabel::kBackground) << "the plane fills the view";
      ASSERT_EQ(trace.surface_id, 1);
      ASSERT_NEAR(trace.point.z(), depth, 1e-6);
      ASSERT_NEAR(normal.dot(trace.point), offset, kPointTolMm);
      Eigen::Vector2d reprojected, in_projector;
      ASSERT_TRUE(rig.camera.Project(trace.point, &reprojected));
      ASSERT_LT((reprojected - pixel).norm(), kPixelTolPx);
      ASSERT_TRUE(rig.projector.Project(rig.projector_from_camera * trace.point, &in_projector));
      ASSERT_TRUE(trace.in_front_of_projector);
      ASSERT_LT((in_projector - trace.projector_pixel).norm(), kPixelTolPx);
      ASSERT_LT((trace.normal - normal).norm(), 1e-12);

      ExpectFloatOf(truth.depth.at<float>(row, col), depth, "depth", row, col);
      ExpectFloatOf(truth.u.at<float>(row, col), in_projector.x(), "u", row, col);
      ExpectFloatOf(truth.v.at<float>(row, col), in_projector.y(), "v", row, col);
      const cv::Vec3f n = truth.normal.at<cv::Vec3f>(row, col);
      for (int k = 0; k < 3; ++k) ExpectFloatOf(n[k], normal[k], "normal", row, col);
      ASSERT_EQ(truth.surface_id.at<uint16_t>(row, col), 1);
      // A plane facing the projector has no occluder: lit exactly where the projector's image reaches.
      const bool expected_lit = rig.projector.InImage(in_projector);
      ASSERT_EQ(truth.label.at<uint8_t>(row, col),
                static_cast<uint8_t>(expected_lit ? TruthLabel::kLit : TruthLabel::kShadow));
      lit += expected_lit;
    }
  }
  const double lit_fraction = static_cast<double>(lit) / truth.u.total();
  RecordProperty("lit_fraction", std::to_string(lit_fraction));
  EXPECT_GT(lit_fraction, 0.8) << "the projector lights most of the camera's view at 500 mm";
}

TEST(SimRig, SphereTruthIsExact) {
  const SimRigOptions options = SmallOptions("sphere");
  const SimRig sim(options);
  const GroundTruth& truth = sim.truth();
  const Eigen::Vector3d center(0, 0, 500);
  constexpr double kRadius = 60;
  ASSERT_EQ(truth.primitives.size(), 2u);
  EXPECT_EQ(PrimitiveOf(truth, 1).kind, "sphere");
  EXPECT_LT((PrimitiveOf(truth, 1).center - center).norm(), 1e-12);
  EXPECT_EQ(PrimitiveOf(truth, 1).radius, kRadius);
  EXPECT_EQ(PrimitiveOf(truth, 2).kind, "plane");
  int sphere_pixels = 0;
  for (int row = 0; row < truth.u.rows; ++row) {
    for (int col = 0; col < truth.u.cols; ++col) {
      const SimRayTrace trace = sim.TracePixel(Eigen::Vector2d(col, row));
      Eigen::Vector3d ray;
      ASSERT_TRUE(options.rig.camera.Unproject(Eigen::Vector2d(col, row), &ray));
      const std::optional<double> t = RaySphere(Eigen::Vector3d::Zero(), ray, center, kRadius);
      ASSERT_EQ(trace.surface_id, t ? 1 : 2) << "pixel " << col << ", " << row;
      ASSERT_EQ(truth.surface_id.at<uint16_t>(row, col), trace.surface_id);
      if (t) {
        ++sphere_pixels;
        ASSERT_NEAR((trace.point - center).norm(), kRadius, kPointTolMm);
        ASSERT_NEAR(trace.point.z(), *t, 1e-6);
        ASSERT_LT((trace.normal - (trace.point - center) / kRadius).norm(), 1e-9);
      } else {
        ASSERT_NEAR(trace.point.z(), 650, kPointTolMm);
        ASSERT_LT((trace.normal + Eigen::Vector3d::UnitZ()).norm(), 1e-12);
      }
      ExpectFloatOf(truth.depth.at<float>(row, col), trace.point.z(), "depth", row, col);
    }
  }
  // The sphere's image is a disc of about f r / sqrt(D² - r²) pixels radius.
  const double radius_px = options.rig.camera.fx * kRadius / std::sqrt(500.0 * 500.0 - kRadius * kRadius);
  EXPECT_NEAR(sphere_pixels, kPi * radius_px * radius_px, 0.05 * kPi * radius_px * radius_px);
}

// A pixel is mixed when the rays over its area see different surfaces or lit and unlit parts; on the sphere that
// is its silhouette and the edges of its shadow. Its 2x2 subsamples (SubsampleOffset) disagreeing make it mixed;
// the rays traced again at edges (8 x 8 a pixel, EdgeRayOffset) find the rest.
TEST(SimRig, MixedPixelsAreThoseWhoseAreaSeesTwoThings) {
  const SimRigOptions options = SmallOptions("sphere", 2);
  const SimRig sim(options);
  const GroundTruth& truth = sim.truth();
  ASSERT_EQ(truth.mixed.type(), CV_8UC1);
  const int width = truth.u.cols, height = truth.u.rows;
  // Whether `rays` rays of pixel (col, row), at offset(k) from its centre, see two things.
  const auto sees_two = [&](int col, int row, int rays, const auto& offset) {
    SimRayTrace first;
    double min_z = 1e9, max_z = -1e9;
    bool differs = false;
    for (int k = 0; k < rays; ++k) {
      const SimRayTrace trace = sim.TracePixel(Eigen::Vector2d(col, row) + offset(k));
      if (k == 0) first = trace;
      differs |= trace.surface_id != first.surface_id || trace.label != first.label;
      if (trace.label != TruthLabel::kBackground) {
        min_z = std::min(min_z, trace.point.z());
        max_z = std::max(max_z, trace.point.z());
      }
    }
    // The other cause: depths spread over more than 10 pixel footprints (the sphere's limb).
    return differs || max_z - min_z > 10 * min_z / options.rig.camera.fx;
  };
  constexpr int kFine = 8;  // the rays traced again at edges
  int mixed = 0, found_by_refinement = 0;
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      const bool is_mixed = truth.mixed.at<uint8_t>(row, col) != 0;
      mixed += is_mixed;
      if (sees_two(col, row, 4, [](int k) { return SubsampleOffset(2, k); })) {
        ASSERT_TRUE(is_mixed) << "pixel " << col << ", " << row;
      } else if (is_mixed) {
        ++found_by_refinement;
        // Then the rays traced again over its area saw the two things.
        EXPECT_TRUE(sees_two(col, row, kFine * kFine, [&](int k) { return EdgeRayOffset(kFine, col, row, k); }))
            << "pixel " << col << ", " << row;
      }
    }
  }
  EXPECT_GT(mixed, 0);
  EXPECT_LT(found_by_refinement, mixed);
}

TEST(SimRig, SphereShadowsAreReal) {
  const SimRigOptions options = SmallOptions("sphere");
  const SimRig sim(options);
  const Eigen::Vector3d center(0, 0, 500);
  constexpr double kRadius = 60;
  const Eigen::Vector3d projector = ProjectorCenter(options.rig);
  int cast_shadows = 0, lit_backdrop = 0, self_shadowed = 0;
  double shadow_x_sum = 0;
  for (int row = 0; row < options.rig.camera.height; ++row) {
    for (int col = 0; col < options.rig.camera.width; ++col) {
      const SimRayTrace trace = sim.TracePixel(Eigen::Vector2d(col, row));
      ASSERT_EQ(sim.truth().label.at<uint8_t>(row, col), static_cast<uint8_t>(trace.label));
      const bool in_view = trace.in_front_of_projector && options.rig.projector.InImage(trace.projector_pixel);
      if (!in_view) {
        ASSERT_EQ(trace.label, TruthLabel::kShadow);
        continue;
      }
      // The shadow ray toward the projector's centre, from the surface.
      const std::optional<double> t = RaySphere(trace.point, projector - trace.point, center, kRadius);
      const bool blocked = t && *t < 1 && *t > 1e-7;
      if (trace.surface_id == 1) {
        const bool faces = (trace.point - center).dot(projector - trace.point) > 0;
        ASSERT_EQ(trace.label, faces ? TruthLabel::kLit : TruthLabel::kShadow);
        self_shadowed += !faces;
        continue;
      }
      ASSERT_EQ(trace.label, blocked ? TruthLabel::kShadow : TruthLabel::kLit) << "pixel " << col << ", " << row;
      if (blocked) {
        ++cast_shadows;
        shadow_x_sum += trace.point.x();
      } else {
        ++lit_backdrop;
      }
    }
  }
  EXPECT_GT(cast_shadows, 500);
  EXPECT_GT(lit_backdrop, 10000);
  EXPECT_GT(self_shadowed, 100);
  // The projector is to the right (+x): the shadow falls on the left of the sphere.
  EXPECT_LT(shadow_x_sum / cast_shadows, -30);
}

TEST(SimRig, BoxShowsThreeFacesOnTheirPlanes) {
  SimRigOptions options = SmallOptions("box");
  const SimRig sim(options);
  const GroundTruth& truth = sim.truth();
  const Eigen::Matrix3d box_from_camera =
      (AxisAngle(Eigen::Vector3d::UnitX(), 25 * kDeg) * AxisAngle(Eigen::Vector3d::UnitY(), 35 * kDeg)).transpose();
  ASSERT_EQ(truth.primitives.size(), 7u);  // 6 faces and the backdrop
  std::map<int, int> pixels_of;
  for (int row = 0; row < truth.u.rows; ++row) {
    for (int col = 0; col < truth.u.cols; ++col) {
      const SimRayTrace trace = sim.TracePixel(Eigen::Vector2d(col, row));
      ASSERT_NE(trace.label, TruthLabel::kBackground);
      ++pixels_of[trace.surface_id];
      const ScenePrimitive& plane = PrimitiveOf(truth, trace.surface_id);
      ASSERT_NEAR(plane.normal.dot(trace.point), plane.offset, kPointTolMm);
      if (trace.surface_id == 7) continue;
      const Eigen::Vector3d local = box_from_camera * (trace.point - Eigen::Vector3d(0, 0, 500));
      ASSERT_LE(local.cwiseAbs().maxCoeff(), 50 + 1e-6);
      ASSERT_NEAR(local.cwiseAbs().maxCoeff(), 50, 1e-6) << "on the cube's surface";
      ASSERT_EQ(trace.label, TruthLabel::kLit) << "the three seen faces all face the projector";
    }
  }
  std::set<int> faces_seen;
  for (const auto& [id, count] : pixels_of) {
    if (id != 7 && count > 100) faces_seen.insert(id);
  }
  EXPECT_EQ(faces_seen.size(), 3u);
}

TEST(SimRig, StepAndGrooveLieOnTheirPlanes) {
  {
    const SimRig sim(SmallOptions("step"));
    const GroundTruth& truth = sim.truth();
    ASSERT_EQ(truth.primitives.size(), 11u);  // 2 base parts, 4 treads, 5 risers
    const ScenePrimitive& base = PrimitiveOf(truth, 1);
    std::set<int> seen;
    for (int row = 0; row < truth.u.rows; ++row) {
      for (int col = 0; col < truth.u.cols; ++col) {
        const SimRayTrace trace = sim.TracePixel(Eigen::Vector2d(col, row));
        ASSERT_NE(trace.label, TruthLabel::kBackground);
        seen.insert(trace.surface_id);
        const ScenePrimitive& plane = PrimitiveOf(truth, trace.surface_id);
        ASSERT_NEAR(plane.normal.dot(trace.point), plane.offset, kPointTolMm);
        // Treads 2..5 stand 10, 20, 30, 40 mm before the base, toward the camera.
        const double height = base.offset - base.normal.dot(trace.point);
        if (trace.surface_id >= 2 && trace.surface_id <= 5) {
          ASSERT_NEAR(height, -10.0 * (trace.surface_id - 1), 1e-9);
        } else if (trace.surface_id <= 6) {
          ASSERT_NEAR(height, 0, 1e-9);
        }
      }
    }
    EXPECT_GE(seen.size(), 7u);
  }
  {
    const SimRig sim(SmallOptions("vgroove"));
    const GroundTruth& truth = sim.truth();
    ASSERT_EQ(truth.primitives.size(), 2u);
    for (int row = 0; row < truth.u.rows; ++row) {
      for (int col = 0; col < truth.u.cols; ++col) {
        const SimRayTrace trace = sim.TracePixel(Eigen::Vector2d(col, row));
        ASSERT_NE(trace.label, TruthLabel::kBackground);
        ASSERT_NEAR(trace.point.z(), 500 - std::abs(trace.point.x()), kPointTolMm);
        ASSERT_EQ(trace.surface_id, trace.point.x() < 0 ? 1 : 2);
        const double expected_nx = trace.point.x() < 0 ? 1 : -1;
        ASSERT_LT((trace.normal - Eigen::Vector3d(expected_nx, 0, -1) / std::sqrt(2.0)).norm(), 1e-12);
      }
    }
  }
}

TEST(SimRig, BunnyIsUprightScaledAndTraced) {
  if (!std::filesystem::exists(kBunnyPath)) GTEST_SKIP() << kBunnyPath << " is missing (apt-get install glmark2-data)";
  const SimRigOptions options = SmallOptions("bunny");
  const SimRig sim(options);
  const TriangleMesh obj = ReadMesh(kBunnyPath);
  const TriangleMesh& scene = sim.scene_mesh();
  ASSERT_GE(scene.vertices.size(), obj.vertices.size());
  // The bunny's vertices come first, in the file's order.
  Eigen::Vector3d lower = Eigen::Vector3d::Constant(1e300), upper = -lower;
  for (size_t i = 0; i < obj.vertices.size(); ++i) {
    lower = lower.cwiseMin(scene.vertices[i]);
    upper = upper.cwiseMax(scene.vertices[i]);
  }
  EXPECT_NEAR((upper - lower).maxCoeff(), 150, 1e-9);
  EXPECT_LT(((upper + lower) / 2 - Eigen::Vector3d(0, 0, 500)).norm(), 1e-9);
  // Upright: the file's highest vertex (y up) is the camera's highest (smallest y); its front (+z) faces us.
  int top = 0, front = 0;
  for (size_t i = 0; i < obj.vertices.size(); ++i) {
    if (obj.vertices[i].y() > obj.vertices[top].y()) top = static_cast<int>(i);
    if (obj.vertices[i].z() > obj.vertices[front].z()) front = static_cast<int>(i);
  }
  EXPECT_NEAR(scene.vertices[top].y(), lower.y(), 1e-9);
  EXPECT_NEAR(scene.vertices[front].z(), lower.z(), 1e-9);

  // Bunny pixels: the BVH's first hit equals a brute-force search over every triangle.
  TriangleMesh bunny;
  bunny.vertices.assign(scene.vertices.begin(), scene.vertices.begin() + obj.vertices.size());
  bunny.faces.assign(scene.faces.begin(), scene.faces.begin() + obj.faces.size());
  std::vector<Eigen::Vector2i> bunny_pixels;
  for (int row = 0; row < options.rig.camera.height; ++row) {
    for (int col = 0; col < options.rig.camera.width; ++col) {
      if (sim.truth().surface_id.at<uint16_t>(row, col) == 1) bunny_pixels.emplace_back(col, row);
    }
  }
  ASSERT_GT(bunny_pixels.size(), 3000u);
  std::uniform_int_distribution<size_t> pick(0, bunny_pixels.size() - 1);
  for (int k = 0; k < 30; ++k) {
    const Eigen::Vector2i pixel = bunny_pixels[pick(TestRng())];
    const SimRayTrace trace = sim.TracePixel(pixel.cast<double>());
    Eigen::Vector3d ray;
    ASSERT_TRUE(options.rig.camera.Unproject(pixel.cast<double>(), &ray));
    const BruteHit truth = BruteForce(bunny, Ray{Eigen::Vector3d::Zero(), ray});
    ASSERT_GE(truth.triangle, 0);
    EXPECT_NEAR(trace.point.z(), truth.t, 1e-9);
    EXPECT_GT(trace.normal.dot(-ray), 0) << "normals face the camera";
  }
  int lit = 0, shadow = 0;
  for (const Eigen::Vector2i& pixel : bunny_pixels) {
    const uint8_t label = sim.truth().label.at<uint8_t>(pixel.y(), pixel.x());
    lit += label == static_cast<uint8_t>(TruthLabel::kLit);
    shadow += label == static_cast<uint8_t>(TruthLabel::kShadow);
  }
  EXPECT_GT(lit, 2000);
  EXPECT_GT(shadow, 20);
}

// --- Photometry ---

// The expected linear radiance of a fronto-parallel plane at z = 500 under a constant projector level.
double PlaneRadiance(const SimRigOptions& options, const Eigen::Vector2d& pixel, double level, bool* lit) {
  Eigen::Vector3d ray;
  EXPECT_TRUE(options.rig.camera.Unproject(pixel, &ray));
  const Eigen::Vector3d point = ray * 500.0;
  Eigen::Vector2d in_projector;
  *lit = options.rig.projector.Project(options.rig.projector_from_camera * point, &in_projector) &&
         options.rig.projector.InImage(in_projector);
  const double cosine = -Eigen::Vector3d::UnitZ().dot((ProjectorCenter(options.rig) - point).normalized());
  const SimPhotometryOptions& p = options.photometry;
  return options.scene.albedo * (p.ambient + (*lit ? p.projector_intensity * level * cosine : 0.0));
}

// The subsamples: a regular grid about the pixel's centre. The rays traced again at edges: multi-jittered, one in
// each cell of the n x n grid, one in each of the n² strata along either axis, and different in neighbouring
// pixels (a regular grid images an edge along the pixel grid the same way over 1/n pixel of positions).
TEST(SimRig, SubsamplesAreAGridAndEdgeRaysMultiJittered) {
  EXPECT_EQ(SubsampleOffset(1, 0), Eigen::Vector2d::Zero());
  EXPECT_EQ(SubsampleOffset(2, 0), Eigen::Vector2d(-0.25, -0.25));
  EXPECT_EQ(SubsampleOffset(2, 1), Eigen::Vector2d(0.25, -0.25));
  EXPECT_EQ(SubsampleOffset(2, 2), Eigen::Vector2d(-0.25, 0.25));
  EXPECT_EQ(SubsampleOffset(3, 4), Eigen::Vector2d::Zero());
  for (const int n : {2, 3, 4, 8, 16}) {
    for (const auto& [col, row] : {std::pair{0, 0}, std::pair{1, 0}, std::pair{517, 1023}}) {
      std::vector<int> x_strata(static_cast<size_t>(n) * n, 0), y_strata(x_strata.size(), 0);
      for (int k = 0; k < n * n; ++k) {
        const Eigen::Vector2d offset = EdgeRayOffset(n, col, row, k);
        ASSERT_GT(offset.minCoeff(), -0.5);
        ASSERT_LT(offset.maxCoeff(), 0.5);
        const Eigen::Vector2d unit = offset + Eigen::Vector2d(0.5, 0.5);  // in [0, 1)²
        EXPECT_EQ(static_cast<int>(unit.x() * n), k % n) << "n " << n << ", ray " << k;
        EXPECT_EQ(static_cast<int>(unit.y() * n), k / n) << "n " << n << ", ray " << k;
        x_strata[static_cast<size_t>(unit.x() * n * n)] += 1;
        y_strata[static_cast<size_t>(unit.y() * n * n)] += 1;
      }
      EXPECT_THAT(x_strata, Each(1)) << "n " << n;
      EXPECT_THAT(y_strata, Each(1)) << "n " << n;
    }
    // The pattern is a function of the pixel, and differs between neighbours.
    EXPECT_EQ(EdgeRayOffset(n, 5, 6, 1), EdgeRayOffset(n, 5, 6, 1));
    EXPECT_NE(EdgeRayOffset(n, 5, 6, 1), EdgeRayOffset(n, 6, 6, 1));
  }
  // Over many pixels, the share of 2 x 2 edge rays left of a vertical line at offset x tracks x continuously (a
  // regular 2 x 2 grid gives only 0, 1/2 or 1).
  for (const double x : {-0.4, -0.13, 0.05, 0.31}) {
    double inside = 0;
    constexpr int kPixels = 4000;
    for (int pixel = 0; pixel < kPixels; ++pixel) {
      for (int k = 0; k < 4; ++k) inside += EdgeRayOffset(2, pixel % 80, pixel / 80, k).x() < x;
    }
    EXPECT_NEAR(inside / (4 * kPixels), x + 0.5, 0.01) << "x " << x;
  }
}

TEST(SimRig, PhotometryMatchesTheModel) {
  SimRigOptions options = SmallOptions("plane", 2);
  options.rig = ScaledSimCalibration(kTestScale / 2);  // 160 x 128
  options.scene.tilt_x_deg = 0;
  options.scene.tilt_y_deg = 0;
  options.photometry.bit_depth = 16;
  options.photometry.camera_gamma = 2.2;
  options.photometry.ambient = 0.07;
  options.photometry.projector_intensity = 0.75;
  const int width = options.rig.camera.width, height = options.rig.camera.height;
  constexpr uint8_t kLevel = 200;
  // The expected radiance: the mean over the pixel's 2 x 2 subsamples, and how many are lit; at the projector's
  // image border (a subsample of the pixel or a 4-neighbour's first lit and another not) the mean over the 8 x 8
  // rays traced again there, and the share of those lit (0 or 1 unless the pixel is across the border).
  std::vector<double> radiance(static_cast<size_t>(width) * height, 0.0);
  std::vector<double> lit_share(radiance.size(), 0.0);
  std::vector<uint8_t> first_lit(radiance.size(), 0);
  const auto mean_over = [&](int col, int row, int s) {  // s 2: the subsamples; 8: the edge rays
    const size_t pixel = static_cast<size_t>(row) * width + col;
    radiance[pixel] = lit_share[pixel] = 0;
    for (int k = 0; k < s * s; ++k) {
      bool lit = false;
      const Eigen::Vector2d offset = s == 2 ? SubsampleOffset(2, k) : EdgeRayOffset(s, col, row, k);
      radiance[pixel] += PlaneRadiance(options, Eigen::Vector2d(col, row) + offset, kLevel / 255.0, &lit) / (s * s);
      lit_share[pixel] += lit ? 1.0 / (s * s) : 0.0;
      if (k == 0) first_lit[pixel] = lit;
    }
  };
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) mean_over(col, row, 2);
  }
  const auto uniform = [&](int col, int row) {
    const double share = lit_share[static_cast<size_t>(row) * width + col];
    return share == 0 || share == 1;
  };
  std::vector<std::pair<int, int>> edge_pixels;
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      bool edge = !uniform(col, row);
      for (const auto& [c, r] : {std::pair{col - 1, row}, std::pair{col + 1, row}, std::pair{col, row - 1},
                                 std::pair{col, row + 1}}) {
        if (c < 0 || r < 0 || c >= width || r >= height) continue;
        edge |= !uniform(c, r) || first_lit[static_cast<size_t>(r) * width + c] != first_lit[row * width + col];
      }
      if (edge) edge_pixels.emplace_back(col, row);
    }
  }
  EXPECT_GT(edge_pixels.size(), 100u);
  for (const auto& [col, row] : edge_pixels) mean_over(col, row, 8);
  const cv::Mat constant(options.rig.projector.height, options.rig.projector.width, CV_8UC1, cv::Scalar(kLevel));
  for (const double defocus : {0.0, 1.5}) {
    options.photometry.projector_defocus_px = defocus;
    const SimRig sim(options);
    const cv::Mat image = sim.Render(constant, 0);
    ASSERT_EQ(image.type(), CV_16UC1);
    int checked_lit = 0, checked_dark = 0;
    for (int row = 0; row < height; ++row) {
      for (int col = 0; col < width; ++col) {
        const double share = lit_share[row * width + col];
        if (share != 0 && share != 1) continue;  // a pixel across the projector's image border
        // Blur darkens the projected image within a few sigma of its border.
        const double u = sim.truth().u.at<float>(row, col), v = sim.truth().v.at<float>(row, col);
        const double margin = 4 * defocus + 1;
        if (share == 1 && defocus > 0 &&
            (u < margin || v < margin || u > options.rig.projector.width - 1 - margin ||
             v > options.rig.projector.height - 1 - margin)) {
          continue;
        }
        const double expected = std::round(65535 * std::pow(radiance[row * width + col], 1 / 2.2));
        ASSERT_NEAR(image.at<uint16_t>(row, col), expected, 1.0) << "pixel " << col << ", " << row;
        (share == 1 ? checked_lit : checked_dark) += 1;
      }
    }
    EXPECT_GT(checked_lit, 12000);
    EXPECT_GT(checked_dark, 300);
    if (defocus > 0) {
      // Projector off: ambient only.
      const cv::Mat dark = sim.Render(cv::Mat(), 0);
      bool lit = false;
      const double ambient = PlaneRadiance(options, Eigen::Vector2d(50, 50), 0.0, &lit);
      EXPECT_NEAR(dark.at<uint16_t>(50, 50), std::round(65535 * std::pow(ambient, 1 / 2.2)), 1.0);
    }
  }
}

TEST(SimRig, ProjectorDefocusIsAGaussianSampledAtPixelCentres) {
  SimRigOptions options = SmallOptions("plane");
  options.scene.tilt_x_deg = 0;
  options.scene.tilt_y_deg = 0;
  options.photometry.bit_depth = 16;
  const LensModel& projector = options.rig.projector;
  constexpr int kEdge = 128;  // projector columns >= kEdge are white
  cv::Mat half(projector.height, projector.width, CV_8UC1, cv::Scalar(0));
  half.colRange(kEdge, projector.width).setTo(255);
  for (const double sigma : {0.0, 2.0}) {
    options.photometry.projector_defocus_px = sigma;
    const SimRig sim(options);
    const cv::Mat image = sim.Render(half, 0);
    // The blurred step along a projector row: a normalised sampled Gaussian over ±4 sigma (OpenCV's kernel).
    const int radius = static_cast<int>(std::lround(4 * sigma));
    std::vector<double> weights;
    for (int k = -radius; k <= radius; ++k) weights.push_back(std::exp(-k * k / (2 * sigma * sigma + 1e-300)));
    double total = 0;
    for (const double w : weights) total += w;
    std::vector<double> blurred(projector.width, 0.0);
    for (int i = 0; i < projector.width; ++i) {
      for (int k = -radius; k <= radius; ++k) {
        const int j = i - k;
        if (j >= kEdge && j < projector.width) blurred[i] += weights[k + radius] / total;
      }
    }
    int checked = 0, on_the_ramp = 0;
    for (int row = 0; row < image.rows; ++row) {
      for (int col = 0; col < image.cols; ++col) {
        if (sim.truth().label.at<uint8_t>(row, col) != static_cast<uint8_t>(TruthLabel::kLit)) continue;
        const double u = sim.truth().u.at<float>(row, col), v = sim.truth().v.at<float>(row, col);
        if (v < radius + 1 || v > projector.height - 2 - radius || u < 0 || u > projector.width - 1) continue;
        // Bilinear between projector pixel centres at integers.
        const int i = static_cast<int>(std::floor(u));
        const double f = u - i;
        const double level = (1 - f) * blurred[i] + f * blurred[std::min(i + 1, projector.width - 1)];
        bool lit = false;
        const double radiance = PlaneRadiance(options, Eigen::Vector2d(col, row), level, &lit);
        ASSERT_TRUE(lit);
        ASSERT_NEAR(image.at<uint16_t>(row, col), std::round(65535 * radiance), 1.0)
            << "pixel " << col << ", " << row << " u " << u << " sigma " << sigma;
        ++checked;
        on_the_ramp += level > 0.05 && level < 0.95;
      }
    }
    EXPECT_GT(checked, 50000);
    EXPECT_GT(on_the_ramp, sigma > 0 ? 1000 : 100);
  }
}

TEST(SimRig, BitDepthsAgree) {
  SimRigOptions options = SmallOptions("sphere");
  options.photometry.bit_depth = 8;
  const SimRig sim8(options);
  options.photometry.bit_depth = 16;
  const SimRig sim16(options);
  const cv::Mat pattern = RenderPattern(ToSpec([] {
                                          GrayCodeOptions gray;
                                          gray.projector_width = 256;
                                          gray.projector_height = 192;
                                          return gray;
                                        }()),
                                        5);
  const cv::Mat image8 = sim8.Render(pattern, 3);
  const cv::Mat image16 = sim16.Render(pattern, 3);
  ASSERT_EQ(image8.type(), CV_8UC1);
  ASSERT_EQ(image16.type(), CV_16UC1);
  std::set<int> levels;
  for (int row = 0; row < image8.rows; ++row) {
    for (int col = 0; col < image8.cols; ++col) {
      const double v16 = image16.at<uint16_t>(row, col) / 65535.0;
      ASSERT_NEAR(image8.at<uint8_t>(row, col) / 255.0, v16, 0.5 / 255 + 1e-5);
      levels.insert(image16.at<uint16_t>(row, col));
    }
  }
  EXPECT_GT(levels.size(), 1000u) << "16-bit output resolves more than 256 levels";
}

TEST(SimRig, NoiseHasTheRequestedSigma) {
  SimRigOptions options = SmallOptions("plane");
  constexpr double kSigma = 0.02;
  options.photometry.noise_sigma = kSigma;
  options.photometry.bit_depth = 16;  // quantisation adds nothing measurable
  const SimRig sim(options);
  const cv::Mat grey(options.rig.projector.height, options.rig.projector.width, CV_8UC1, cv::Scalar(128));
  const cv::Mat a = sim.Render(grey, 0);
  const cv::Mat b = sim.Render(grey, 1);
  ExpectSameMat(a, sim.Render(grey, 0), "same frame index, same noise");
  double sum = 0, sum2 = 0;
  int within_one_sigma = 0, n = 0;
  for (int row = 0; row < a.rows; ++row) {
    for (int col = 0; col < a.cols; ++col) {
      const double d = (static_cast<double>(a.at<uint16_t>(row, col)) - b.at<uint16_t>(row, col)) / 65535.0;
      sum += d;
      sum2 += d * d;
      within_one_sigma += std::abs(d) < std::sqrt(2.0) * kSigma;
      ++n;
    }
  }
  const double mean = sum / n;
  const double sigma = std::sqrt(sum2 / n - mean * mean);
  RecordProperty("difference_sigma_over_expected", std::to_string(sigma / (std::sqrt(2.0) * kSigma)));
  EXPECT_NEAR(sigma, std::sqrt(2.0) * kSigma, 0.05 * std::sqrt(2.0) * kSigma);
  EXPECT_NEAR(mean, 0, 0.001);
  EXPECT_NEAR(static_cast<double>(within_one_sigma) / n, 0.6827, 0.02);  // Gaussian, not uniform
  // Another seed draws other noise.
  options.seed = 2;
  const cv::Mat other = SimRig(options).Render(grey, 0);
  EXPECT_GT(cv::norm(a, other, cv::NORM_L1), 0.5 * a.total());
}

TEST(SimRig, ResultsDoNotDependOnThreads) {
  SimRigOptions options = SmallOptions("sphere", 2);
  options.rig = ScaledSimCalibration(kTestScale / 2);  // 160 x 128
  options.photometry.noise_sigma = 0.01;
  options.threads = 1;
  const SimRig one(options);
  options.threads = 3;
  const SimRig three(options);
  const cv::Mat pattern(options.rig.projector.height, options.rig.projector.width, CV_8UC1, cv::Scalar(180));
  ExpectSameMat(one.Render(pattern, 7), three.Render(pattern, 7), "image");
  ExpectSameMat(one.truth().depth, three.truth().depth, "depth");
  ExpectSameMat(one.truth().u, three.truth().u, "u");
  ExpectSameMat(one.truth().label, three.truth().label, "label");
}

TEST(SimRig, CameraDefocusBlursEdges) {
  SimRigOptions options = SmallOptions("plane");
  options.scene.tilt_x_deg = options.scene.tilt_y_deg = 0;
  options.photometry.projector_defocus_px = 0;
  cv::Mat half(options.rig.projector.height, options.rig.projector.width, CV_8UC1, cv::Scalar(0));
  half.colRange(half.cols / 2, half.cols).setTo(255);
  const cv::Mat sharp = SimRig(options).Render(half, 0);
  options.photometry.camera_defocus_px = 2.0;
  const cv::Mat blurred = SimRig(options).Render(half, 0);
  // The blur keeps flat areas and spreads the edge over more columns (the edge lies near the image centre).
  const int row = sharp.rows / 2;
  const int left = sharp.cols / 2 - 60, right = sharp.cols / 2 + 60;
  const auto transition_width = [&](const cv::Mat& image) {
    const int low = image.at<uint8_t>(row, left), high = image.at<uint8_t>(row, right);
    EXPECT_GT(high - low, 50);
    int count = 0;
    for (int col = left; col <= right; ++col) {
      const int value = image.at<uint8_t>(row, col);
      count += value > low + 0.1 * (high - low) && value < high - 0.1 * (high - low);
    }
    return count;
  };
  EXPECT_NEAR(sharp.at<uint8_t>(row, left), blurred.at<uint8_t>(row, left), 1);
  EXPECT_NEAR(sharp.at<uint8_t>(row, right), blurred.at<uint8_t>(row, right), 1);
  EXPECT_LE(transition_width(sharp), 2);
  EXPECT_GE(transition_width(blurred), 4);
}

// --- Options ---

TEST(SimOptions, CheckNamesTheViolation) {
  EXPECT_EQ(SimRigOptions().Check(), "");
  const auto violation = [](auto mutate) {
    SimRigOptions options;
    mutate(options);
    return options.Check();
  };
  EXPECT_THAT(violation([](SimRigOptions& o) { o.scene.name = "teapot"; }), HasSubstr("name = teapot"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.scene.name = "mesh"; }), HasSubstr("mesh_path"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.scene.distance_mm = 0; }), HasSubstr("scene.distance_mm = 0"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.scene.albedo = 1.5; }), HasSubstr("albedo"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.scene.size_mm = -1; }), HasSubstr("size_mm"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.scene.tilt_y_deg = 90; }), HasSubstr("tilt_y_deg"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.scene.backdrop_albedo = -0.1; }), HasSubstr("backdrop_albedo"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.scene.backdrop_distance_mm = 0; }),
              HasSubstr("backdrop_distance_mm"));
  EXPECT_THAT(violation([](SimRigOptions& o) {
                o.scene.name = "step";
                o.scene.size_mm = 300;
              }),
              HasSubstr("steps must fit"));
  EXPECT_THAT(violation([](SimRigOptions& o) {
                o.scene.name = "sphere";
                o.scene.size_mm = 600;
              }),
              HasSubstr("size_mm"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.photometry.bit_depth = 12; }), HasSubstr("bit_depth = 12"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.photometry.supersampling = 0; }), HasSubstr("supersampling"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.photometry.supersampling = 9; }), HasSubstr("supersampling"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.photometry.noise_sigma = -0.1; }), HasSubstr("noise_sigma"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.photometry.camera_gamma = 0; }), HasSubstr("camera_gamma"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.photometry.ambient = -1; }), HasSubstr("ambient"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.photometry.projector_defocus_px = -1; }),
              HasSubstr("projector_defocus_px"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.threads = -2; }), HasSubstr("threads"));
  EXPECT_THAT(violation([](SimRigOptions& o) { o.rig.camera.fx = 0; }), HasSubstr("rig: "));

  SimRigOptions bad = SmallOptions("plane");
  bad.photometry.bit_depth = 10;
  EXPECT_THROW(SimRig{bad}, InputError);
}

TEST(SimOptions, MissingBunnySaysWhatToInstall) {
  SimRigOptions options = SmallOptions("bunny");
  options.scene.mesh_path = MakeTestFolder() + "/no_bunny.obj";
  try {
    SimRig sim(options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(options.scene.mesh_path));
    EXPECT_THAT(e.what(), HasSubstr("apt-get install glmark2-data"));
  }
}

// --- Files ---

TEST(GroundTruthFiles, RoundTrip) {
  const SimRig sim(SmallOptions("sphere"));
  const GroundTruth& truth = sim.truth();
  const std::string folder = MakeTestFolder() + "/truth";
  WriteGroundTruth(folder, truth);
  const GroundTruth read = ReadGroundTruth(folder);
  EXPECT_EQ(read.scene, "sphere");
  ExpectSameMat(read.u, truth.u, "u");
  ExpectSameMat(read.v, truth.v, "v");
  ExpectSameMat(read.depth, truth.depth, "depth");
  ExpectSameMat(read.normal, truth.normal, "normal");
  ExpectSameMat(read.label, truth.label, "label");
  ExpectSameMat(read.surface_id, truth.surface_id, "surface_id");
  ASSERT_EQ(read.primitives.size(), truth.primitives.size());
  for (size_t i = 0; i < truth.primitives.size(); ++i) {
    EXPECT_EQ(read.primitives[i].kind, truth.primitives[i].kind);
    EXPECT_EQ(read.primitives[i].surface_id, truth.primitives[i].surface_id);
    EXPECT_EQ(read.primitives[i].normal, truth.primitives[i].normal);
    EXPECT_EQ(read.primitives[i].offset, truth.primitives[i].offset);
    EXPECT_EQ(read.primitives[i].center, truth.primitives[i].center);
    EXPECT_EQ(read.primitives[i].radius, truth.primitives[i].radius);
  }
  EXPECT_NEAR(read.calibration.camera.cx, truth.calibration.camera.cx, 1e-9);
  EXPECT_NEAR(read.calibration.projector.dist[2], truth.calibration.projector.dist[2], 1e-12);
  EXPECT_LT((read.calibration.projector_from_camera.translation - truth.calibration.projector_from_camera.translation)
                .norm(),
            1e-9);

  std::filesystem::remove(folder + "/v.tiff");
  EXPECT_THAT([&] { ReadGroundTruth(folder); }, ::testing::ThrowsMessage<InputError>(HasSubstr("v.tiff")));
  WriteGroundTruth(folder, truth);
  WriteFileAtomic(folder + "/scene.yaml", "scene: sphere\nprimitives:\n  - kind: cube\n    surface_id: 1\n");
  EXPECT_THAT([&] { ReadGroundTruth(folder); }, ::testing::ThrowsMessage<InputError>(HasSubstr("scene.yaml")));
}

TEST(SimulateSession, WritesFramesAndTruth) {
  SimRigOptions options = SmallOptions("box", 2);
  options.rig = ScaledSimCalibration(kTestScale / 2);  // 160 x 128
  options.photometry.noise_sigma = 0.01;
  GrayCodeOptions gray;
  gray.projector_width = options.rig.projector.width;
  gray.projector_height = options.rig.projector.height;
  gray.rows = false;
  gray.lowest_bit = 4;  // 2 + 2 x 4 frames keep the test quick
  const PatternSequenceSpec spec = ToSpec(gray);
  const std::string folder = MakeTestFolder() + "/session";
  SimulateSession(options, spec, folder);

  const Session session = Session::Open(folder);
  const SessionManifest& manifest = session.manifest();
  EXPECT_EQ(manifest.status, SessionStatus::kComplete);
  EXPECT_EQ(manifest.camera.id, "sim");
  EXPECT_EQ(manifest.projector.id, "sim");
  EXPECT_EQ(manifest.ground_truth, "ground_truth");
  EXPECT_EQ(manifest.calibration, "ground_truth/calibration.yaml");
  const int num_patterns = NumPatterns(spec);
  ASSERT_EQ(static_cast<int>(manifest.frames.size()), num_patterns);
  const std::vector<cv::Mat> frames = session.ReadView(0);
  const SimRig sim(options);
  for (const int i : {0, 1, num_patterns - 1}) {
    ExpectSameMat(frames[i], sim.Render(RenderPattern(spec, i), i), "frame");
  }
  const GroundTruth truth = ReadGroundTruth(folder + "/ground_truth");
  ExpectSameMat(truth.depth, sim.truth().depth, "depth");
  const TriangleMesh mesh = ReadMesh(folder + "/ground_truth/scene.ply");
  EXPECT_EQ(mesh.faces.size(), sim.scene_mesh().faces.size());

  // Patterns for another projector are the operator's mistake.
  gray.projector_width = 300;
  EXPECT_THROW(SimulateSession(options, ToSpec(gray), MakeTestFolder() + "/other"), InputError);
}

}  // namespace
}  // namespace stria
