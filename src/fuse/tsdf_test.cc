// FuseTsdf on a hand-made view whose truth is known exactly: a plane facing a pinhole camera.
#include "fuse/tsdf.h"

#include <algorithm>
#include <cmath>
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

}  // namespace
}  // namespace stria
