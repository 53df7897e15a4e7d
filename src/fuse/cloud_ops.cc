// The only translation unit of Stria that includes PCL (its headers are heavy; keep it that way).
#include "fuse/cloud_ops.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include <pcl/features/normal_3d_omp.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include "util/error.h"
#include "util/file_util.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr double kPi = 3.14159265358979323846;

int NumThreads(int requested) { return requested > 0 ? requested : omp_get_max_threads(); }

pcl::PointCloud<pcl::PointXYZ>::Ptr ToPclXyz(const std::vector<Eigen::Vector3d>& points) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(points.size());
  for (size_t n = 0; n < points.size(); ++n) {
    (*cloud)[n].getVector3fMap() = points[n].cast<float>();
  }
  return cloud;
}

pcl::PointCloud<pcl::PointNormal>::Ptr ToPclNormal(const OrientedCloud& cloud) {
  pcl::PointCloud<pcl::PointNormal>::Ptr out(new pcl::PointCloud<pcl::PointNormal>);
  out->resize(cloud.size());
  for (size_t n = 0; n < cloud.size(); ++n) {
    pcl::PointNormal& p = (*out)[n];
    p.getVector3fMap() = cloud.points[n];
    p.getNormalVector3fMap() = cloud.normals[n];
    p.curvature = cloud.weights.empty() ? 1.0f : cloud.weights[n];
  }
  return out;
}

OrientedCloud FromPclNormal(const pcl::PointCloud<pcl::PointNormal>& cloud) {
  OrientedCloud out;
  out.points.reserve(cloud.size());
  out.normals.reserve(cloud.size());
  out.weights.reserve(cloud.size());
  for (const pcl::PointNormal& p : cloud) {
    out.points.push_back(p.getVector3fMap());
    Eigen::Vector3f normal = p.getNormalVector3fMap();
    const float length = normal.norm();
    out.normals.push_back(length > 0 ? Eigen::Vector3f(normal / length) : Eigen::Vector3f::Zero());
    out.weights.push_back(p.curvature);
  }
  return out;
}

// The closest point of triangle abc to p (Voronoi regions of the vertices, edges and face).
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const double denominator = va + vb + vc;
  if (!(std::abs(denominator) > 0)) return a;  // degenerate triangle
  return a + ab * (vb / denominator) + ac * (vc / denominator);
}

// Thins `indices` of `cloud` into `out` with pcl::VoxelGrid, splitting the set in two along its longest axis
// (at a voxel boundary) while the voxel count over its bounds would overflow PCL's 32-bit index.
void DownsampleFitting(const pcl::PointCloud<pcl::PointNormal>::Ptr& cloud, const std::vector<int>& indices,
                       double leaf, pcl::PointCloud<pcl::PointNormal>* out) {
  if (indices.empty()) return;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (int index : indices) {
    const Eigen::Vector3d p = (*cloud)[index].getVector3fMap().cast<double>();
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Eigen::Vector3d cells = ((hi / leaf).array().floor() - (lo / leaf).array().floor() + 1).matrix();
  // PCL computes the same product in int64 and refuses above INT32_MAX; stay well below it.
  if (cells.prod() < 1.0e9 || indices.size() == 1) {
    pcl::VoxelGrid<pcl::PointNormal> grid;
    grid.setInputCloud(cloud);
    pcl::IndicesPtr subset(new pcl::Indices(indices.begin(), indices.end()));
    grid.setIndices(subset);
    const float leaf_f = static_cast<float>(leaf);
    grid.setLeafSize(leaf_f, leaf_f, leaf_f);
    grid.setDownsampleAllData(true);
    grid.setMinimumPointsNumberPerVoxel(1);
    pcl::PointCloud<pcl::PointNormal> part;
    grid.filter(part);
    *out += part;
    return;
  }
  int axis = 0;
  cells.maxCoeff(&axis);
  const double split = (std::floor(lo(axis) / leaf) + std::floor(cells(axis) / 2)) * leaf;
  std::vector<int> below, above;
  for (int index : indices) {
    const double coordinate = (*cloud)[index].getVector3fMap().cast<double>()(axis);
    (std::floor(coordinate / leaf) * leaf < split ? below : above).push_back(index);
  }
  DownsampleFitting(cloud, below, leaf, out);
  DownsampleFitting(cloud, above, leaf, out);
}

Rigid3d FromMatrix(const Eigen::Matrix4f& m) {
  // Re-orthonormalise the float rotation.
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>().cast<double>();
  const Eigen::Quaterniond q(r);
  return Rigid3d(q.normalized().toRotationMatrix(), m.topRightCorner<3, 1>().cast<double>());
}

void AppendRaw(const void* data, size_t size, std::string* bytes) {
  bytes->append(static_cast<const char*>(data), size);
}

}  // namespace

void OrientedCloud::Append(const OrientedCloud& other) {
  points.insert(points.end(), other.points.begin(), other.points.end());
  normals.insert(normals.end(), other.normals.begin(), other.normals.end());
  weights.insert(weights.end(), other.weights.begin(), other.weights.end());
}

OrientedCloud TransformCloud(const OrientedCloud& cloud_in_a, const Rigid3d& b_from_a) {
  const Eigen::Matrix3f rotation = b_from_a.rotation.cast<float>();
  const Eigen::Vector3f translation = b_from_a.translation.cast<float>();
  OrientedCloud out;
  out.points.resize(cloud_in_a.size());
  out.normals.resize(cloud_in_a.normals.size());
  for (size_t n = 0; n < cloud_in_a.size(); ++n) out.points[n] = rotation * cloud_in_a.points[n] + translation;
  for (size_t n = 0; n < cloud_in_a.normals.size(); ++n) out.normals[n] = rotation * cloud_in_a.normals[n];
  out.weights = cloud_in_a.weights;
  return out;
}

std::string ViewFilterOptions::Check() const {
  STRIA_CHECK_OPTION_GE(max_depth_jump_mm, 0.0);
  STRIA_CHECK_OPTION_GE(max_depth_jump_ratio, 0.0);
  STRIA_CHECK_OPTION_GE(edge_erosion_px, 0);
  STRIA_CHECK_OPTION_GE(min_confidence, 0.0);
  STRIA_CHECK_OPTION_LE(min_confidence, 1.0);
  STRIA_CHECK_OPTION_GE(outlier_neighbours, 0);
  STRIA_CHECK_OPTION_GT(outlier_stddev, 0.0);
  STRIA_CHECK_OPTION_GE(normal_neighbours, 3);
  STRIA_CHECK_OPTION_GT(max_view_angle_deg, 0.0);
  STRIA_CHECK_OPTION_LE(max_view_angle_deg, 90.0);
  STRIA_CHECK_OPTION_GE(threads, 0);
  return {};
}

FilteredView FilterView(const cv::Mat& points, const cv::Mat& confidence, const Rigid3d& camera_from_turntable,
                        const Eigen::Vector3d& box_min, const Eigen::Vector3d& box_max,
                        const ViewFilterOptions& options) {
  ThrowIfInvalid(options, "ViewFilterOptions");
  STRIA_CHECK(points.type() == CV_32FC3) << "points must be CV_32FC3";
  STRIA_CHECK(confidence.empty() || (confidence.type() == CV_32FC1 && confidence.size() == points.size()));
  const int width = points.cols, height = points.rows;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  FilteredView view;
  view.depth = cv::Mat(height, width, CV_32FC1, cv::Scalar(nan));
  view.weight = cv::Mat(height, width, CV_32FC1, cv::Scalar(0));
  view.normals = cv::Mat(height, width, CV_32FC3, cv::Scalar(nan, nan, nan));
  const bool crop = (box_max.array() >= box_min.array()).all();
  const Rigid3d turntable_from_camera = Inverse(camera_from_turntable);
  // 1 where a point is kept for the surface, 2 where it only proves free space (outside the box).
  cv::Mat role(height, width, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const cv::Vec3f& p = points.at<cv::Vec3f>(v, u);
      if (!std::isfinite(p[2]) || !(p[2] > 0)) continue;
      ++view.stats.input_points;
      view.depth.at<float>(v, u) = p[2];
      if (!confidence.empty() && static_cast<double>(confidence.at<float>(v, u)) < options.min_confidence) {
        ++view.stats.low_confidence;
        view.depth.at<float>(v, u) = nan;  // an unreliable point proves nothing
        continue;
      }
      if (crop) {
        const Eigen::Vector3d x = turntable_from_camera * Eigen::Vector3d(p[0], p[1], p[2]);
        if ((x.array() < box_min.array()).any() || (x.array() > box_max.array()).any()) {
          ++view.stats.outside_box;
          role.at<uint8_t>(v, u) = 2;
          continue;
        }
      }
      role.at<uint8_t>(v, u) = 1;
    }
  }
  // Depth edges: a pixel with a missing 4-neighbour or a jump to one.
  cv::Mat edge(height, width, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const float d = view.depth.at<float>(v, u);
      if (!std::isfinite(d)) continue;
      const double limit = options.max_depth_jump_mm + options.max_depth_jump_ratio * static_cast<double>(d);
      static constexpr int kDu[4] = {1, -1, 0, 0}, kDv[4] = {0, 0, 1, -1};
      for (int n = 0; n < 4; ++n) {
        const int uu = u + kDu[n], vv = v + kDv[n];
        const float dn = (uu >= 0 && vv >= 0 && uu < width && vv < height) ? view.depth.at<float>(vv, uu) : nan;
        if (!std::isfinite(dn) || static_cast<double>(std::abs(dn - d)) > limit) {
          edge.at<uint8_t>(v, u) = 1;
          break;
        }
      }
    }
  }
  // Erode: drop every point within edge_erosion_px of an edge (the edge pixels included).
  // An eroded pixel still proves the space in front of the nearest surface around it empty: its depth becomes
  // the least depth in its window (weight 0, so it only carves).
  const int r = options.edge_erosion_px;
  const cv::Mat original_depth = view.depth.clone();
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      if (role.at<uint8_t>(v, u) == 0) continue;
      bool near_edge = false;
      for (int dv = -r; dv <= r && !near_edge; ++dv) {
        for (int du = -r; du <= r && !near_edge; ++du) {
          const int uu = u + du, vv = v + dv;
          if (uu >= 0 && vv >= 0 && uu < width && vv < height && edge.at<uint8_t>(vv, uu)) near_edge = true;
        }
      }
      if (!near_edge) continue;
      if (role.at<uint8_t>(v, u) == 1) {
        ++view.stats.edges;
      } else {
        --view.stats.outside_box;  // counted as an edge instead
        ++view.stats.edges;
      }
      role.at<uint8_t>(v, u) = 0;
      float nearest = std::numeric_limits<float>::infinity();
      for (int dv = -r - 1; dv <= r + 1; ++dv) {
        for (int du = -r - 1; du <= r + 1; ++du) {
          const int uu = u + du, vv = v + dv;
          if (uu >= 0 && vv >= 0 && uu < width && vv < height) {
            const float d = original_depth.at<float>(vv, uu);
            if (std::isfinite(d)) nearest = std::min(nearest, d);
          }
        }
      }
      view.depth.at<float>(v, u) = nearest;
    }
  }
  // The surface points, camera frame.
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  std::vector<cv::Point> pixel_of;
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      if (role.at<uint8_t>(v, u) != 1) continue;
      const cv::Vec3f& p = points.at<cv::Vec3f>(v, u);
      cloud->push_back(pcl::PointXYZ(p[0], p[1], p[2]));
      pixel_of.emplace_back(u, v);
    }
  }
  auto drop = [&](size_t n) {
    const cv::Point& px = pixel_of[n];
    view.depth.at<float>(px.y, px.x) = nan;
    role.at<uint8_t>(px.y, px.x) = 0;
  };
  std::vector<char> alive(cloud->size(), 1);
  if (options.outlier_neighbours > 0 && static_cast<int>(cloud->size()) > options.outlier_neighbours) {
    pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor(true);  // extract the removed indices
    sor.setInputCloud(cloud);
    sor.setMeanK(options.outlier_neighbours);
    sor.setStddevMulThresh(options.outlier_stddev);
    pcl::Indices kept;
    sor.filter(kept);
    std::fill(alive.begin(), alive.end(), 0);
    for (int index : kept) alive[index] = 1;
    for (size_t n = 0; n < alive.size(); ++n) {
      if (!alive[n]) {
        ++view.stats.outliers;
        drop(n);
      }
    }
  }
  pcl::PointCloud<pcl::PointXYZ>::Ptr survivors(new pcl::PointCloud<pcl::PointXYZ>);
  std::vector<size_t> survivor_of;
  for (size_t n = 0; n < cloud->size(); ++n) {
    if (!alive[n]) continue;
    survivors->push_back((*cloud)[n]);
    survivor_of.push_back(n);
  }
  if (static_cast<int>(survivors->size()) <= options.normal_neighbours) {
    for (size_t s = 0; s < survivors->size(); ++s) drop(survivor_of[s]);
    view.stats.edges += static_cast<int>(survivors->size());  // too few to make a surface
    return view;
  }
  pcl::NormalEstimationOMP<pcl::PointXYZ, pcl::Normal> estimation(NumThreads(options.threads));
  estimation.setInputCloud(survivors);
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  estimation.setSearchMethod(tree);
  estimation.setKSearch(options.normal_neighbours);
  estimation.setViewPoint(0.0f, 0.0f, 0.0f);  // the camera's centre: normals face the sensor
  pcl::PointCloud<pcl::Normal> normals;
  estimation.compute(normals);
  const double min_cos = std::cos(options.max_view_angle_deg * kPi / 180.0);
  for (size_t s = 0; s < survivors->size(); ++s) {
    const Eigen::Vector3f p = (*survivors)[s].getVector3fMap();
    const Eigen::Vector3f normal = normals[s].getNormalVector3fMap();
    const float cos_view = std::isfinite(normal.x()) ? -normal.dot(p.normalized()) : 0.0f;
    if (!(static_cast<double>(cos_view) >= min_cos)) {
      ++view.stats.grazing;
      drop(survivor_of[s]);
      continue;
    }
    const cv::Point& px = pixel_of[survivor_of[s]];
    const float conf = confidence.empty() ? 1.0f : confidence.at<float>(px.y, px.x);
    const float w = std::max(conf, 1e-3f) * cos_view;
    view.weight.at<float>(px.y, px.x) = w;
    view.normals.at<cv::Vec3f>(px.y, px.x) = cv::Vec3f(normal.x(), normal.y(), normal.z());
    view.cloud.points.push_back(p);
    view.cloud.normals.push_back(normal);
    view.cloud.weights.push_back(w);
  }
  view.stats.kept = static_cast<int>(view.cloud.size());
  return view;
}

OrientedCloud VoxelDownsample(const OrientedCloud& cloud, double leaf_mm) {
  STRIA_CHECK(leaf_mm > 0) << "leaf_mm = " << leaf_mm;
  const pcl::PointCloud<pcl::PointNormal>::Ptr pcl_cloud = ToPclNormal(cloud);
  std::vector<int> all(cloud.size());
  for (size_t n = 0; n < all.size(); ++n) all[n] = static_cast<int>(n);
  pcl::PointCloud<pcl::PointNormal> out;
  DownsampleFitting(pcl_cloud, all, leaf_mm, &out);
  return FromPclNormal(out);
}

std::string RegisterOptions::Check() const {
  STRIA_CHECK_OPTION_GT(leaf_mm, 0.0);
  STRIA_CHECK_OPTION_GT(final_correspondence_mm, 0.0);
  STRIA_CHECK_OPTION_GE(max_correspondence_mm, final_correspondence_mm);
  STRIA_CHECK_OPTION_GE(rounds, 1);
  STRIA_CHECK_OPTION_GE(max_iterations, 1);
  STRIA_CHECK_OPTION_GT(transformation_epsilon, 0.0);
  STRIA_CHECK_OPTION_GE(reference_view, 0);
  STRIA_CHECK_OPTION_GE(convergence_mm, 0.0);
  STRIA_CHECK_OPTION_GE(turntable_iterations, 1);
  return {};
}

namespace {

// One ICP run: returns the view's camera_from_turntable refined so that its thinned cloud fits `target_pcl`
// (turntable frame); the given pose when ICP does not converge.
//
// Frames: the source is the view's cloud carried into the turntable frame by its current estimate,
// source = turntable_from_camera * p_camera. ICP returns target_from_source, a correction in the turntable
// frame (target and source are both turntable frames, the source's being wrong by that correction), so
//   turntable_from_camera (refined) = target_from_source * turntable_from_camera (current),
//   camera_from_turntable (refined) = Inverse(that).
Rigid3d IcpOnce(const OrientedCloud& thinned_in_camera, const Rigid3d& camera_from_turntable,
                const pcl::PointCloud<pcl::PointNormal>::Ptr& target_pcl, double distance_mm, int max_iterations,
                double transformation_epsilon) {
  const Rigid3d turntable_from_camera = Inverse(camera_from_turntable);
  pcl::PointCloud<pcl::PointNormal>::Ptr source =
      ToPclNormal(TransformCloud(thinned_in_camera, turntable_from_camera));
  pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal> icp;
  icp.setInputSource(source);
  icp.setInputTarget(target_pcl);
  icp.setMaxCorrespondenceDistance(distance_mm);
  icp.setMaximumIterations(max_iterations);
  icp.setTransformationEpsilon(transformation_epsilon);
  icp.setEuclideanFitnessEpsilon(0);  // stop on the transform's change or the iteration count only
  pcl::PointCloud<pcl::PointNormal> out;
  icp.align(out);
  if (!icp.hasConverged()) return camera_from_turntable;  // keep the pose; the residual says how good it is
  const Rigid3d target_from_source = FromMatrix(icp.getFinalTransformation());
  return Inverse(target_from_source * turntable_from_camera);
}

// The largest displacement a change of pose causes over a cloud (camera frame): how far the view moved.
double PoseChangeMm(const Rigid3d& before, const Rigid3d& after, const OrientedCloud& cloud_in_camera) {
  const Rigid3d change = Inverse(after) * before;  // turntable_from_turntable
  const Rigid3d turntable_from_camera = Inverse(before);
  double worst = 0;
  for (size_t n = 0; n < cloud_in_camera.size(); n += 7) {
    const Eigen::Vector3d p = turntable_from_camera * cloud_in_camera.points[n].cast<double>();
    worst = std::max(worst, (change * p - p).norm());
  }
  return worst;
}

// The turntable model of RegisterViews (RegistrationModel::kTurntable). Unknowns: theta = (alpha, beta) turning
// the axis direction (u = u0 + alpha e1 + beta e2, normalised), (gamma, delta) moving its point across it
// (p = p0 + gamma e1 + delta e2), then the angle (degrees) of every view but the reference.
class TurntableModel {
 public:
  TurntableModel(const std::vector<Rigid3d>& initial, int reference) : reference_(reference) {
    const int n = static_cast<int>(initial.size());
    Eigen::Vector3d u = Eigen::Vector3d::Zero(), p = Eigen::Vector3d::Zero();
    for (const Rigid3d& pose : initial) {
      u += pose.rotation.col(2);
      p += pose.translation;
    }
    u0_ = u.normalized();
    p0_ = p / n;
    e1_ = u0_.unitOrthogonal();
    e2_ = u0_.cross(e1_);
    const Eigen::Matrix3d r0 = CameraFromTurntable(TurntableAxis{p0_, u0_}, 0).rotation;
    theta_ = Eigen::VectorXd::Zero(4 + n - 1);
    angle0_.resize(static_cast<size_t>(n));
    for (int k = 0; k < n; ++k) {
      const Eigen::Matrix3d turn = r0.transpose() * initial[static_cast<size_t>(k)].rotation;
      angle0_[static_cast<size_t>(k)] = std::atan2(turn(1, 0), turn(0, 0)) * 180 / kPi;
    }
  }

  int Unknowns() const { return static_cast<int>(theta_.size()); }
  // The unknown of view k's angle (-1 for the reference).
  int AngleIndex(int k) const { return k == reference_ ? -1 : 4 + (k < reference_ ? k : k - 1); }
  Eigen::VectorXd& theta() { return theta_; }

  TurntableAxis Axis(const Eigen::VectorXd& theta) const {
    return TurntableAxis{p0_ + theta[2] * e1_ + theta[3] * e2_, (u0_ + theta[0] * e1_ + theta[1] * e2_).normalized()};
  }
  double AngleDeg(const Eigen::VectorXd& theta, int k) const {
    const int index = AngleIndex(k);
    return angle0_[static_cast<size_t>(k)] + (index >= 0 ? theta[index] : 0.0);
  }
  Rigid3d CameraFromTurntableOf(const Eigen::VectorXd& theta, int k) const {
    return CameraFromTurntable(Axis(theta), AngleDeg(theta, k));
  }

 private:
  int reference_;
  Eigen::Vector3d u0_, p0_, e1_, e2_;
  std::vector<double> angle0_;
  Eigen::VectorXd theta_;
};

// turntable_from_camera of one view as x -> a x + b, and its derivatives by the view's five unknowns (the four
// of the axis, then its angle; central differences).
struct ViewMap {
  Eigen::Matrix3d a;
  Eigen::Vector3d b;
  std::array<Eigen::Matrix3d, 5> da;
  std::array<Eigen::Vector3d, 5> db;
};

ViewMap MapOf(const TurntableModel& model, const Eigen::VectorXd& theta, int k) {
  ViewMap map;
  const Rigid3d base = Inverse(model.CameraFromTurntableOf(theta, k));
  map.a = base.rotation;
  map.b = base.translation;
  const std::array<double, 5> steps{1e-6, 1e-6, 1e-4, 1e-4, 1e-4};  // rad-like, rad-like, mm, mm, degrees
  for (int i = 0; i < 5; ++i) {
    const int index = i < 4 ? i : model.AngleIndex(k);
    if (index < 0) {
      map.da[static_cast<size_t>(i)].setZero();
      map.db[static_cast<size_t>(i)].setZero();
      continue;
    }
    Eigen::VectorXd plus = theta, minus = theta;
    plus[index] += steps[static_cast<size_t>(i)];
    minus[index] -= steps[static_cast<size_t>(i)];
    const Rigid3d p = Inverse(model.CameraFromTurntableOf(plus, k));
    const Rigid3d m = Inverse(model.CameraFromTurntableOf(minus, k));
    map.da[static_cast<size_t>(i)] = (p.rotation - m.rotation) / (2 * steps[static_cast<size_t>(i)]);
    map.db[static_cast<size_t>(i)] = (p.translation - m.translation) / (2 * steps[static_cast<size_t>(i)]);
  }
  return map;
}

// A point of view `k` (camera frame) matched to a point of view `j` with its normal (camera frame of j).
struct TurntableMatch {
  int k, j;
  Eigen::Vector3d x, y, n;
};

// Sum of squared point-to-plane distances of the matches at theta.
double MatchCost(const TurntableModel& model, const Eigen::VectorXd& theta, int num_views,
                 const std::vector<TurntableMatch>& matches) {
  std::vector<Rigid3d> maps;
  for (int k = 0; k < num_views; ++k) maps.push_back(Inverse(model.CameraFromTurntableOf(theta, k)));
  double cost = 0;
  for (const TurntableMatch& m : matches) {
    const Rigid3d& tk = maps[static_cast<size_t>(m.k)];
    const Rigid3d& tj = maps[static_cast<size_t>(m.j)];
    const double r = (tj.rotation * m.n).dot(tk * m.x - tj * m.y);
    cost += r * r;
  }
  return cost;
}

// Refines the poses of `thinned` (camera frame) as a turntable's (RegistrationModel::kTurntable).
void RefineTurntable(const std::vector<OrientedCloud>& thinned, const RegisterOptions& options,
                     RegisterResult* result) {
  const int num_views = static_cast<int>(thinned.size());
  TurntableModel model(result->camera_from_turntable, options.reference_view);
  Eigen::VectorXd& theta = model.theta();
  double lambda = 1e-4;
  for (int round = 0; round < options.rounds; ++round) {
    const double t = options.rounds == 1 ? 1.0 : static_cast<double>(round) / (options.rounds - 1);
    const double distance = options.max_correspondence_mm *
                            std::pow(options.final_correspondence_mm / options.max_correspondence_mm, t);
    // Correspondences at the current poses: every view's points to the nearest point of the others.
    std::vector<TurntableMatch> matches;
    std::vector<Rigid3d> turntable_from_camera(static_cast<size_t>(num_views));
    for (int k = 0; k < num_views; ++k) {
      turntable_from_camera[static_cast<size_t>(k)] = Inverse(model.CameraFromTurntableOf(theta, k));
    }
    for (int k = 0; k < num_views; ++k) {
      OrientedCloud target;
      std::vector<std::pair<int, int>> origin;  // (view, point) of each target point
      for (int j = 0; j < num_views; ++j) {
        if (j == k) continue;
        target.Append(TransformCloud(thinned[static_cast<size_t>(j)], turntable_from_camera[static_cast<size_t>(j)]));
        for (size_t n = 0; n < thinned[static_cast<size_t>(j)].size(); ++n) origin.emplace_back(j, static_cast<int>(n));
      }
      if (target.size() == 0) continue;
      pcl::KdTreeFLANN<pcl::PointNormal> tree;
      tree.setInputCloud(ToPclNormal(target));
      std::vector<int> index(1);
      std::vector<float> dist2(1);
      const OrientedCloud& source = thinned[static_cast<size_t>(k)];
      for (size_t n = 0; n < source.size(); ++n) {
        pcl::PointNormal q;
        const Eigen::Vector3d x = source.points[n].cast<double>();
        q.getVector3fMap() = (turntable_from_camera[static_cast<size_t>(k)] * x).cast<float>();
        if (tree.nearestKSearch(q, 1, index, dist2) != 1 || static_cast<double>(dist2[0]) > distance * distance) {
          continue;
        }
        const auto [j, m] = origin[static_cast<size_t>(index[0])];
        const OrientedCloud& other = thinned[static_cast<size_t>(j)];
        matches.push_back({k, j, source.points[n].cast<double>(), other.points[static_cast<size_t>(m)].cast<double>(),
                           other.normals[static_cast<size_t>(m)].cast<double>()});
      }
    }
    if (matches.empty()) {
      ThrowInputError("registration", "the views share no points within " + std::to_string(distance) + " mm",
                      "Check the turntable axis and the views' angles, or register with ICP");
    }
    std::vector<Rigid3d> before(static_cast<size_t>(num_views));
    for (int k = 0; k < num_views; ++k) before[static_cast<size_t>(k)] = model.CameraFromTurntableOf(theta, k);
    // Damped Gauss-Newton on these correspondences.
    const int unknowns = model.Unknowns();
    for (int iteration = 0; iteration < options.turntable_iterations; ++iteration) {
      std::vector<ViewMap> maps;
      for (int k = 0; k < num_views; ++k) maps.push_back(MapOf(model, theta, k));
      Eigen::MatrixXd h = Eigen::MatrixXd::Zero(unknowns, unknowns);
      Eigen::VectorXd g = Eigen::VectorXd::Zero(unknowns);
      double cost = 0;
      for (const TurntableMatch& m : matches) {
        const ViewMap& mk = maps[static_cast<size_t>(m.k)];
        const ViewMap& mj = maps[static_cast<size_t>(m.j)];
        const Eigen::Vector3d normal = mj.a * m.n;  // its derivative is left out (Gauss-Newton on fixed planes)
        const Eigen::Vector3d diff = (mk.a * m.x + mk.b) - (mj.a * m.y + mj.b);
        const double r = normal.dot(diff);
        cost += r * r;
        // The residual's gradient: the axis's four unknowns act on both views, each angle on its own view.
        std::array<int, 6> index{0, 1, 2, 3, model.AngleIndex(m.k), model.AngleIndex(m.j)};
        std::array<double, 6> jacobian{};
        for (int i = 0; i < 4; ++i) {
          jacobian[static_cast<size_t>(i)] =
              normal.dot(mk.da[static_cast<size_t>(i)] * m.x + mk.db[static_cast<size_t>(i)] -
                         mj.da[static_cast<size_t>(i)] * m.y - mj.db[static_cast<size_t>(i)]);
        }
        jacobian[4] = normal.dot(mk.da[4] * m.x + mk.db[4]);
        jacobian[5] = -normal.dot(mj.da[4] * m.y + mj.db[4]);
        for (size_t a = 0; a < 6; ++a) {
          if (index[a] < 0) continue;
          g[index[a]] += jacobian[a] * r;
          for (size_t b = 0; b < 6; ++b) {
            if (index[b] >= 0) h(index[a], index[b]) += jacobian[a] * jacobian[b];
          }
        }
      }
      // Levenberg-Marquardt: accept a step that lowers the cost, else damp more.
      bool accepted = false;
      for (int attempt = 0; attempt < 10 && !accepted; ++attempt) {
        Eigen::MatrixXd damped = h;
        for (int i = 0; i < unknowns; ++i) damped(i, i) += lambda * h(i, i) + 1e-12;
        const Eigen::VectorXd step = damped.ldlt().solve(-g);
        const Eigen::VectorXd next = theta + step;
        if (step.allFinite() && MatchCost(model, next, num_views, matches) < cost) {
          theta = next;
          lambda = std::max(lambda / 10, 1e-9);
          accepted = true;
        } else {
          lambda *= 10;
        }
      }
      if (!accepted) break;
    }
    double largest_change = 0;
    for (int k = 0; k < num_views; ++k) {
      result->camera_from_turntable[static_cast<size_t>(k)] = model.CameraFromTurntableOf(theta, k);
      largest_change = std::max(largest_change, PoseChangeMm(before[static_cast<size_t>(k)],
                                                             result->camera_from_turntable[static_cast<size_t>(k)],
                                                             thinned[static_cast<size_t>(k)]));
    }
    result->rounds_run = round + 1;
    if (round > 0 && largest_change < options.convergence_mm) break;
  }
  result->axis = model.Axis(theta);
  result->turntable_deg.clear();
  for (int k = 0; k < num_views; ++k) result->turntable_deg.push_back(model.AngleDeg(theta, k));
}

}  // namespace

RegisterResult RegisterViews(const std::vector<OrientedCloud>& clouds_in_camera,
                             const std::vector<Rigid3d>& initial_camera_from_turntable,
                             const RegisterOptions& options) {
  ThrowIfInvalid(options, "RegisterOptions");
  const int num_views = static_cast<int>(clouds_in_camera.size());
  STRIA_CHECK_EQ(initial_camera_from_turntable.size(), clouds_in_camera.size());
  if (options.reference_view >= num_views) {
    ThrowInputError("RegisterOptions", "reference_view = " + std::to_string(options.reference_view) + " but there are " +
                                           std::to_string(num_views) + " views",
                    "Choose an existing view");
  }
  std::vector<OrientedCloud> thinned(num_views);
  for (int i = 0; i < num_views; ++i) {
    if (clouds_in_camera[i].size() == 0) {
      ThrowInputError("view " + std::to_string(i), "has no points to register", "Drop the view or rescan it");
    }
    thinned[i] = VoxelDownsample(clouds_in_camera[i], options.leaf_mm);
  }
  RegisterResult result;
  std::vector<Rigid3d>& poses = result.camera_from_turntable;
  poses = initial_camera_from_turntable;
  result.rms_mm.assign(num_views, 0.0);
  result.correspondences.assign(num_views, 0);
  auto union_of = [&](const std::vector<char>& members, int except) {
    OrientedCloud target;
    for (int j = 0; j < num_views; ++j) {
      if (members[j] && j != except) target.Append(TransformCloud(thinned[j], Inverse(poses[j])));
    }
    return ToPclNormal(target);
  };

  const std::vector<char> all(num_views, 1);
  if (options.model == RegistrationModel::kTurntable) {
    RefineTurntable(thinned, options, &result);
  } else {
    // 1. Grow from the reference: the unregistered view whose camera is nearest (turntable frame) to a registered
    //    one is registered to the union of the registered views, at the widest correspondence distance, then at the
    //    final one.
    //    Registering every view to all the others at once lets each settle on a compromise of still-wrong poses,
    //    and the reference's correction travels around the turntable one neighbour per round (far too slowly).
    std::vector<char> registered(num_views, 0);
    registered[options.reference_view] = 1;
    for (int step = 1; step < num_views && options.grow_from_reference; ++step) {
      int next = -1;
      double best = std::numeric_limits<double>::infinity();
      for (int i = 0; i < num_views; ++i) {
        if (registered[i]) continue;
        const Eigen::Vector3d centre_i = Inverse(poses[i]).translation;
        for (int j = 0; j < num_views; ++j) {
          if (!registered[j]) continue;
          const double d = (Inverse(poses[j]).translation - centre_i).norm();
          if (d < best) {
            best = d;
            next = i;
          }
        }
      }
      const pcl::PointCloud<pcl::PointNormal>::Ptr grown = union_of(registered, next);
      poses[next] = IcpOnce(thinned[next], poses[next], grown, options.max_correspondence_mm,
                            options.max_iterations, options.transformation_epsilon);
      // Again at the final distance: at the wide one, the points beyond the edge of the part already registered
      // (the views overlap only partly) pull toward that edge.
      poses[next] = IcpOnce(thinned[next], poses[next], grown, options.final_correspondence_mm,
                            options.max_iterations, options.transformation_epsilon);
      registered[next] = 1;
    }

    // 2. Refine: every view but the reference to the union of all the others, with a correspondence distance that
    //    shrinks geometrically to final_correspondence_mm; stop once no view moves by more than convergence_mm.
    for (int round = 0; round < options.rounds; ++round) {
      const double t = options.rounds == 1 ? 1.0 : static_cast<double>(round) / (options.rounds - 1);
      const double distance = options.max_correspondence_mm *
                              std::pow(options.final_correspondence_mm / options.max_correspondence_mm, t);
      double largest_change = 0;
      for (int i = 0; i < num_views; ++i) {
        if (i == options.reference_view) continue;
        const Rigid3d before = poses[i];
        poses[i] = IcpOnce(thinned[i], poses[i], union_of(all, i), distance, options.max_iterations,
                           options.transformation_epsilon);
        largest_change = std::max(largest_change, PoseChangeMm(before, poses[i], thinned[i]));
      }
      result.rounds_run = round + 1;
      if (round > 0 && largest_change < options.convergence_mm) break;
    }
  }

  // 3. Residuals at the final distance, against the union of the others at the final poses.
  const double limit2 = options.final_correspondence_mm * options.final_correspondence_mm;
  for (int i = 0; i < num_views; ++i) {
    if (i == options.reference_view) continue;
    const pcl::PointCloud<pcl::PointNormal>::Ptr target_pcl = union_of(all, i);
    pcl::KdTreeFLANN<pcl::PointNormal> tree;
    tree.setInputCloud(target_pcl);
    const OrientedCloud source = TransformCloud(thinned[i], Inverse(poses[i]));
    double sum2 = 0;
    int count = 0;
    std::vector<int> index(1);
    std::vector<float> dist2(1);
    for (const Eigen::Vector3f& x : source.points) {
      pcl::PointNormal p;
      p.getVector3fMap() = x;
      if (tree.nearestKSearch(p, 1, index, dist2) == 1 && static_cast<double>(dist2[0]) <= limit2) {
        sum2 += static_cast<double>(dist2[0]);
        ++count;
      }
    }
    result.correspondences[i] = count;
    result.rms_mm[i] = count > 0 ? std::sqrt(sum2 / count) : 0.0;
  }
  return result;
}

std::vector<double> NearestPointDistances(const std::vector<Eigen::Vector3d>& queries,
                                          const std::vector<Eigen::Vector3d>& reference) {
  std::vector<double> distances(queries.size(), std::numeric_limits<double>::infinity());
  if (reference.empty()) return distances;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(ToPclXyz(reference));
  std::vector<int> index(1);
  std::vector<float> dist2(1);
  for (size_t n = 0; n < queries.size(); ++n) {
    const Eigen::Vector3f q = queries[n].cast<float>();
    if (tree.nearestKSearch(pcl::PointXYZ(q.x(), q.y(), q.z()), 1, index, dist2) == 1) {
      distances[n] = (reference[index[0]] - queries[n]).norm();
    }
  }
  return distances;
}

std::vector<double> PointToMeshDistances(const std::vector<Eigen::Vector3d>& points, const TriangleMesh& mesh) {
  STRIA_CHECK(!mesh.faces.empty()) << "the mesh has no faces";
  std::vector<Eigen::Vector3d> centroids(mesh.faces.size());
  double max_edge = 0;
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    const Eigen::Vector3d &a = mesh.vertices[face(0)], &b = mesh.vertices[face(1)], &c = mesh.vertices[face(2)];
    centroids[f] = (a + b + c) / 3;
    max_edge = std::max({max_edge, (b - a).norm(), (c - b).norm(), (a - c).norm()});
  }
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(ToPclXyz(centroids));
  std::vector<double> distances(points.size());
  constexpr int kCandidates = 24;
#pragma omp parallel
  {
    std::vector<int> index;  // per thread, reused by its queries (an allocation per query cost most under ASan)
    std::vector<float> dist2;
#pragma omp for schedule(dynamic, 256)
    for (int64_t n = 0; n < static_cast<int64_t>(points.size()); ++n) {
      const Eigen::Vector3f q = points[n].cast<float>();
      const pcl::PointXYZ query(q.x(), q.y(), q.z());
      tree.nearestKSearch(query, kCandidates, index, dist2);
      // Any triangle holding a point nearer than d has its centroid within d + max_edge: search that far.
      double best = std::numeric_limits<double>::infinity();
      auto test = [&](const std::vector<int>& candidates) {
        for (int f : candidates) {
          const Eigen::Vector3i& face = mesh.faces[f];
          const Eigen::Vector3d closest = ClosestPointOnTriangle(points[n], mesh.vertices[face(0)],
                                                                 mesh.vertices[face(1)], mesh.vertices[face(2)]);
          best = std::min(best, (closest - points[n]).norm());
        }
      };
      test(index);
      if (!dist2.empty() && std::sqrt(static_cast<double>(dist2.back())) < best + max_edge) {
        tree.radiusSearch(query, best + max_edge, index, dist2);
        test(index);
      }
      distances[n] = best;
    }
  }
  return distances;
}

std::vector<Eigen::Vector3d> SampleMeshSurface(const TriangleMesh& mesh, int count, uint64_t seed) {
  STRIA_CHECK(!mesh.faces.empty()) << "the mesh has no faces";
  std::vector<double> cumulative(mesh.faces.size());
  double total = 0;
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    total += 0.5 * (mesh.vertices[face(1)] - mesh.vertices[face(0)])
                       .cross(mesh.vertices[face(2)] - mesh.vertices[face(0)])
                       .norm();
    cumulative[f] = total;
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<Eigen::Vector3d> samples;
  samples.reserve(count);
  for (int n = 0; n < count; ++n) {
    const double pick = uniform(rng) * total;
    const size_t f = std::min(mesh.faces.size() - 1, static_cast<size_t>(std::lower_bound(cumulative.begin(),
                                                                                             cumulative.end(), pick) -
                                                                            cumulative.begin()));
    double s = uniform(rng), t = uniform(rng);
    if (s + t > 1) {
      s = 1 - s;
      t = 1 - t;
    }
    const Eigen::Vector3i& face = mesh.faces[f];
    const Eigen::Vector3d& a = mesh.vertices[face(0)];
    samples.push_back(a + s * (mesh.vertices[face(1)] - a) + t * (mesh.vertices[face(2)] - a));
  }
  return samples;
}

void WriteCloudPcd(const std::string& path, const OrientedCloud& cloud) {
  const std::string count = std::to_string(cloud.size());
  std::string bytes =
      "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
      "FIELDS x y z normal_x normal_y normal_z curvature\nSIZE 4 4 4 4 4 4 4\nTYPE F F F F F F F\n"
      "COUNT 1 1 1 1 1 1 1\nWIDTH " +
      count + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + count + "\nDATA binary\n";
  bytes.reserve(bytes.size() + cloud.size() * 28);
  for (size_t n = 0; n < cloud.size(); ++n) {
    AppendRaw(cloud.points[n].data(), 12, &bytes);
    AppendRaw(cloud.normals[n].data(), 12, &bytes);
    const float w = cloud.weights.empty() ? 1.0f : cloud.weights[n];
    AppendRaw(&w, 4, &bytes);
  }
  WriteFileAtomic(path, bytes);
}

void WriteOrientedCloudPly(const std::string& path, const OrientedCloud& cloud, const std::string& frame) {
  std::string bytes = "ply\nformat binary_little_endian 1.0\ncomment written by stria\ncomment frame " + frame +
                      ", units mm\nelement vertex " + std::to_string(cloud.size()) +
                      "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float "
                      "ny\nproperty float nz\nproperty float weight\nend_header\n";
  bytes.reserve(bytes.size() + cloud.size() * 28);
  for (size_t n = 0; n < cloud.size(); ++n) {
    AppendRaw(cloud.points[n].data(), 12, &bytes);
    AppendRaw(cloud.normals[n].data(), 12, &bytes);
    const float w = cloud.weights.empty() ? 1.0f : cloud.weights[n];
    AppendRaw(&w, 4, &bytes);
  }
  WriteFileAtomic(path, bytes);
}

}  // namespace stria
