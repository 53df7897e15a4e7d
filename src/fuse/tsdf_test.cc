// FuseTsdf on a hand-made view whose truth is known exactly: a plane facing a pinhole camera.
#include "fuse/tsdf.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <gtest/gtest.h>

#include "fuse/mesh_export.h"
#include "geometry/mesh.h"

namespace stria {
namespace {

// A 64x48 pinhole camera (fx = fy = 100 px) 100 mm in front of the plane z = 100 (1 mm pixels there). The pixels
// with |x| > 15.5 mm have the plane's depth but no weight, as FilterView leaves eroded edge pixels: they prove the
// line of sight empty up to the plane, nothing more. The box spans |x| <= 20 mm, so its sides lie on such pixels.
struct PlaneView {
  LensModel camera;
  TsdfView view;
};

PlaneView MakePlaneView() {
  PlaneView p;
  p.camera.width = 64;
  p.camera.height = 48;
  p.camera.fx = p.camera.fy = 100;
  p.camera.cx = 31.5;
  p.camera.cy = 23.5;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  p.view.depth = cv::Mat(48, 64, CV_32FC1, cv::Scalar(100));
  p.view.weight = cv::Mat(48, 64, CV_32FC1, cv::Scalar(0));
  p.view.points = cv::Mat(48, 64, CV_32FC3, cv::Scalar(nan, nan, nan));
  p.view.normals = cv::Mat(48, 64, CV_32FC3, cv::Scalar(nan, nan, nan));
  for (int v = 0; v < 48; ++v) {
    for (int u = 0; u < 64; ++u) {
      const float x = static_cast<float>(u - 31.5), y = static_cast<float>(v - 23.5);
      if (std::abs(x) > 15.5f) continue;
      p.view.weight.at<float>(v, u) = 1;
      p.view.points.at<cv::Vec3f>(v, u) = cv::Vec3f(x, y, 100);
      p.view.normals.at<cv::Vec3f>(v, u) = cv::Vec3f(0, 0, -1);
    }
  }
  p.view.camera_from_turntable = Rigid3d();  // the turntable frame is the camera's
  return p;
}

// Zero-weight pixels carve up to their depth: the hole filling behind them meets the empty space at the plane,
// not a truncation in front of it (the lip that stood 2 mm out of the surface along every edge of a measured
// patch, docs/fusion.md "Measured surface and hole filling").
TEST(FuseTsdf, ZeroWeightPixelsCarveUpToTheirDepth) {
  const PlaneView p = MakePlaneView();
  TsdfOptions options;
  options.voxel_mm = 0.5;
  options.truncation_mm = 2;
  // Without the fill's diffusion (not what this test is about): here the unseen solid behind the zero-weight
  // pixels is a strip 4.5 mm wide and 5 mm deep between the measured band and the box's empty padding, and the
  // diffusion takes such thin unseen parts beside measured voxels outside (docs/fusion.md).
  options.diffusion_iterations = 0;
  const Eigen::Vector3d box_min(-20, -15, 95), box_max(20, 15, 105);
  // Nearest vertex to the camera (least z) among those seen through zero-weight pixels, away from the transition.
  auto front_of_edge_band = [&](const TsdfOptions& o) {
    TsdfStats stats;
    const TriangleMesh mesh = FuseTsdf({p.view}, p.camera, box_min, box_max, o, {}, &stats);
    EXPECT_TRUE(CheckMeshTopology(mesh).watertight_manifold());
    double least_z = std::numeric_limits<double>::infinity();
    double worst_measured = 0;
    for (const Eigen::Vector3d& vertex : mesh.vertices) {
      if (std::abs(vertex.x()) > 17 && std::abs(vertex.x()) < 19.5 && std::abs(vertex.y()) < 13) {
        least_z = std::min(least_z, vertex.z());
      }
      if (std::abs(vertex.x()) < 13 && std::abs(vertex.y()) < 13 && vertex.z() < 102) {
        worst_measured = std::max(worst_measured, std::abs(vertex.z() - 100));
      }
    }
    EXPECT_LT(worst_measured, 0.01);  // the measured plane, from the point-to-plane distance
    return least_z;
  };
  // Within a voxel of the plane (the surface lies between the last empty and the first unseen voxel centre).
  const double carved = front_of_edge_band(options);
  EXPECT_GT(carved, 100 - options.voxel_mm - 1e-6);
  EXPECT_LE(carved, 100 + 1e-6);
  // The former rule (empty only beyond the truncation): a lip of the truncation's height.
  options.free_space_margin_mm = -1;
  const double lip = front_of_edge_band(options);
  EXPECT_LT(lip, 100 - options.truncation_mm + options.voxel_mm);
}

// A 6 mm square hole in the measured plane (its pixels have no depth: they prove nothing, as undecoded pixels).
// Without a carve the unseen column in front of the hole is solid, so the fill stands out of the plane to the
// box's front; the diffusion continues the plane's signed distance across the hole.
TEST(FuseTsdf, DiffusionContinuesTheMeasuredSurfaceAcrossAHole) {
  PlaneView p = MakePlaneView();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int v = 0; v < 48; ++v) {
    for (int u = 0; u < 64; ++u) {
      if (std::abs(u - 31.5) > 3 || std::abs(v - 23.5) > 3) continue;
      p.view.depth.at<float>(v, u) = nan;
      p.view.weight.at<float>(v, u) = 0;
    }
  }
  TsdfOptions options;
  options.voxel_mm = 0.5;
  options.truncation_mm = 2;
  // The unseen solid behind the plane is 15 mm deep, beyond the diffusion's band: its far side stays inside.
  const Eigen::Vector3d box_min(-20, -15, 95), box_max(20, 15, 115);
  // The least z (nearest the camera) of the vertices over the hole's middle, and the worst on the measured plane.
  auto front_over_hole = [&](const TsdfOptions& o, TsdfStats* stats) {
    const TriangleMesh mesh = FuseTsdf({p.view}, p.camera, box_min, box_max, o, {}, stats);
    const MeshTopology topology = CheckMeshTopology(mesh);
    EXPECT_TRUE(topology.watertight_manifold());
    EXPECT_EQ(topology.euler_characteristic, 2);
    double least_z = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& vertex : mesh.vertices) {
      if (std::abs(vertex.x()) < 2 && std::abs(vertex.y()) < 2) least_z = std::min(least_z, vertex.z());
    }
    return least_z;
  };
  options.diffusion_iterations = 0;
  TsdfStats stats;
  const double without = front_over_hole(options, &stats);
  EXPECT_EQ(stats.diffused, 0);
  EXPECT_LT(without, box_min.z());  // the fill reaches the padding in front of the box
  options.diffusion_iterations = 100;
  const double with = front_over_hole(options, &stats);
  EXPECT_GT(stats.diffused, 0);
  EXPECT_GT(stats.diffused_to_empty, 0);
  EXPECT_LT(stats.diffusion_last_change, 1e-3);
  std::printf("front over the hole: %.3f mm without the diffusion, %.3f mm with it (the plane: 100)\n", without, with);
  EXPECT_NEAR(with, 100, 0.1);  // the plane, within a fifth of a voxel
}

// A 6 mm square of pixels that see through the plane to a depth behind the box: a tube of empty voxels through
// the solid behind the plane, too wide for the closing, so the surface is a torus (Euler 0). genus_zero caps the
// tube and leaves a sphere.
TEST(FuseTsdf, GenusZeroCapsAHandle) {
  PlaneView p = MakePlaneView();
  for (int v = 0; v < 48; ++v) {
    for (int u = 0; u < 64; ++u) {
      if (std::abs(u - 31.5) > 3 || std::abs(v - 23.5) > 3) continue;
      p.view.depth.at<float>(v, u) = 200;  // beyond the box: free space through it
      p.view.weight.at<float>(v, u) = 0;
    }
  }
  TsdfOptions options;
  options.voxel_mm = 0.5;
  options.truncation_mm = 2;
  const Eigen::Vector3d box_min(-20, -15, 95), box_max(20, 15, 115);
  options.genus_zero = false;
  TsdfStats stats;
  const MeshTopology torus = CheckMeshTopology(FuseTsdf({p.view}, p.camera, box_min, box_max, options, {}, &stats));
  EXPECT_TRUE(torus.watertight_manifold());
  EXPECT_EQ(torus.euler_characteristic, 0);
  options.genus_zero = true;
  const MeshTopology sphere = CheckMeshTopology(FuseTsdf({p.view}, p.camera, box_min, box_max, options, {}, &stats));
  std::printf("genus 0: %lld voxels kept inside (the tube is 13x13 voxels across)\n",
              static_cast<long long>(stats.genus_zero_kept_inside));
  EXPECT_TRUE(sphere.watertight_manifold());
  EXPECT_EQ(sphere.components, 1);
  EXPECT_EQ(sphere.euler_characteristic, 2);
  EXPECT_GT(stats.genus_zero_kept_inside, 0);
  EXPECT_LT(stats.genus_zero_kept_inside, 13 * 13 * 3);  // a cap (measured: one voxel thick), not the tube
}

// The simple-point test of the diffusion's topology guard, on configurations whose answer is known.
TEST(IsSimpleSample, KnownNeighbourhoods) {
  const uint32_t all = (1u << 14) - 1;
  EXPECT_FALSE(IsSimpleSample(0));    // an isolated inside sample: moving it out removes a component
  EXPECT_FALSE(IsSimpleSample(all));  // inside all round: moving it out makes a cavity
  // Offsets in IsSimpleSample's order; bits 0-6 are the positive ones, 7-13 their negatives.
  EXPECT_FALSE(IsSimpleSample((1u << 0) | (1u << 7)));  // a rod along x through the sample: it would break
  EXPECT_TRUE(IsSimpleSample(1u << 0));                  // the tip of a rod
  // A half space: the neighbours with z < 0 inside (bits 10, 11, 12, 13) is simple; with z <= 0 as well.
  const uint32_t below = (1u << 10) | (1u << 11) | (1u << 12) | (1u << 13);
  EXPECT_TRUE(IsSimpleSample(below));
  EXPECT_TRUE(IsSimpleSample(below | (1u << 0) | (1u << 1) | (1u << 2) | (1u << 7) | (1u << 8) | (1u << 9)));
  // Every neighbourhood: simple for the inside iff simple for the outside (the test is symmetric).
  int simple = 0;
  for (uint32_t mask = 0; mask <= all; ++mask) {
    ASSERT_EQ(IsSimpleSample(mask), IsSimpleSample(all & ~mask)) << mask;
    simple += IsSimpleSample(mask);
  }
  EXPECT_GT(simple, 0);
  EXPECT_LT(simple, 1 << 14);
}

}  // namespace
}  // namespace stria
