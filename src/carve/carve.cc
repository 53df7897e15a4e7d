#include "carve/carve.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <unordered_map>

#include <opencv2/imgproc.hpp>

#include "util/error.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

using Clock = std::chrono::steady_clock;

// The free depth of a pixel whose whole ray is empty (beyond any working box), mm.
constexpr float kWholeRay = 1e30f;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Min and max of a free-depth image over power-of-two blocks: level 0 is the image, a cell of level L covers
// 2^L x 2^L pixels. A rectangle query reads at most 2 x 2 cells of the coarsest level that needs no more, so its
// min is at most (and its max at least) the rectangle's own: conservative for both uses.
class MinMaxPyramid {
 public:
  MinMaxPyramid() = default;
  explicit MinMaxPyramid(const cv::Mat& image) {
    min_.push_back(image);
    max_.push_back(image);
    while (min_.back().cols > 1 || min_.back().rows > 1) {
      const cv::Mat& lo = min_.back();
      const cv::Mat& hi = max_.back();
      const int cols = (lo.cols + 1) / 2, rows = (lo.rows + 1) / 2;
      cv::Mat next_lo(rows, cols, CV_32FC1), next_hi(rows, cols, CV_32FC1);
      for (int y = 0; y < rows; ++y) {
        for (int x = 0; x < cols; ++x) {
          float a = std::numeric_limits<float>::infinity(), b = -a;
          for (int dy = 0; dy < 2; ++dy) {
            for (int dx = 0; dx < 2; ++dx) {
              const int yy = 2 * y + dy, xx = 2 * x + dx;
              if (yy >= lo.rows || xx >= lo.cols) continue;
              a = std::min(a, lo.at<float>(yy, xx));
              b = std::max(b, hi.at<float>(yy, xx));
            }
          }
          next_lo.at<float>(y, x) = a;
          next_hi.at<float>(y, x) = b;
        }
      }
      min_.push_back(next_lo);
      max_.push_back(next_hi);
    }
  }

  // Inclusive pixel rectangle inside the image.
  void Query(int x0, int y0, int x1, int y1, float* lo, float* hi) const {
    int level = 0;
    while (((x1 >> level) - (x0 >> level) > 1 || (y1 >> level) - (y0 >> level) > 1) &&
           level + 1 < static_cast<int>(min_.size())) {
      ++level;
    }
    float a = std::numeric_limits<float>::infinity(), b = -a;
    for (int y = y0 >> level; y <= (y1 >> level); ++y) {
      for (int x = x0 >> level; x <= (x1 >> level); ++x) {
        a = std::min(a, min_[level].at<float>(y, x));
        b = std::max(b, max_[level].at<float>(y, x));
      }
    }
    *lo = a;
    *hi = b;
  }

  int64_t Bytes() const {
    int64_t bytes = 0;
    for (size_t i = 1; i < min_.size(); ++i) bytes += 2 * int64_t{4} * min_[i].cols * min_[i].rows;
    return bytes + int64_t{4} * min_[0].cols * min_[0].rows;
  }

 private:
  std::vector<cv::Mat> min_, max_;
};

// A camera or a projector of one view, with its free-depth image: along the device's ray through each pixel,
// space is proven empty for device depth z < free(pixel); 0 where nothing is proven.
struct Device {
  LensModel lens;
  Rigid3d device_from_turntable;
  double max_radius2 = 0;  // squared normalised radius past which Project is not trusted (beyond the image)
  MinMaxPyramid free;
};

enum class Verdict { kEmpty, kNothing, kUndecided };

// The verdict of one device on the cube with the given corners (turntable frame).
Verdict Judge(const Device& device, const std::array<Eigen::Vector3d, 8>& corners) {
  double z_min = std::numeric_limits<double>::infinity(), z_max = -z_min;
  double u_min = z_min, u_max = -z_min, v_min = z_min, v_max = -z_min;
  for (const Eigen::Vector3d& corner : corners) {
    const Eigen::Vector3d p = device.device_from_turntable * corner;
    if (!(p.z() > 1e-3)) return Verdict::kUndecided;
    const double x = p.x() / p.z(), y = p.y() / p.z();
    if (x * x + y * y > device.max_radius2) return Verdict::kUndecided;
    Eigen::Vector2d pixel;
    device.lens.Project(p, &pixel);
    z_min = std::min(z_min, p.z());
    z_max = std::max(z_max, p.z());
    u_min = std::min(u_min, pixel.x());
    u_max = std::max(u_max, pixel.x());
    v_min = std::min(v_min, pixel.y());
    v_max = std::max(v_max, pixel.y());
  }
  // Pixel i covers [i - 0.5, i + 0.5).
  const int x0 = static_cast<int>(std::floor(u_min + 0.5)), x1 = static_cast<int>(std::floor(u_max + 0.5));
  const int y0 = static_cast<int>(std::floor(v_min + 0.5)), y1 = static_cast<int>(std::floor(v_max + 0.5));
  const int w = device.lens.width, h = device.lens.height;
  const bool inside = x0 >= 0 && y0 >= 0 && x1 < w && y1 < h;
  const int cx0 = std::max(x0, 0), cy0 = std::max(y0, 0), cx1 = std::min(x1, w - 1), cy1 = std::min(y1, h - 1);
  if (cx0 > cx1 || cy0 > cy1) return Verdict::kNothing;
  float lo = 0, hi = 0;
  device.free.Query(cx0, cy0, cx1, cy1, &lo, &hi);
  if (inside && z_max < static_cast<double>(lo)) return Verdict::kEmpty;
  if (static_cast<double>(hi) <= z_min) return Verdict::kNothing;
  return Verdict::kUndecided;
}

// Largest squared normalised radius of the image's border (undistorted), with a margin.
double MaxRadius2(const LensModel& lens) {
  double r2 = 0;
  const int steps = 16;
  for (int i = 0; i <= steps; ++i) {
    const double s = static_cast<double>(i) / steps;
    for (const Eigen::Vector2d& pixel :
         {Eigen::Vector2d(s * (lens.width - 1), 0), Eigen::Vector2d(s * (lens.width - 1), lens.height - 1),
          Eigen::Vector2d(0, s * (lens.height - 1)), Eigen::Vector2d(lens.width - 1, s * (lens.height - 1))}) {
      Eigen::Vector3d ray;
      if (lens.Unproject(pixel, &ray)) r2 = std::max(r2, ray.x() * ray.x() + ray.y() * ray.y());
    }
  }
  return 1.5 * 1.5 * r2;
}

cv::Mat Erode(const cv::Mat& free, int radius) {
  if (radius <= 0) return free;
  cv::Mat eroded;
  cv::erode(free, eroded, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * radius + 1, 2 * radius + 1)));
  return eroded;
}

// The devices of every view with decoded pixels.
// Undistorted camera rays (x, y, 1) per pixel (CV_64FC2, NaN where the lens does not unproject), for every view.
cv::Mat CameraRays(const LensModel& camera) {
  cv::Mat rays(camera.height, camera.width, CV_64FC2, cv::Scalar::all(std::numeric_limits<double>::quiet_NaN()));
#pragma omp parallel for schedule(static)
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      Eigen::Vector3d ray;
      if (camera.Unproject(Eigen::Vector2d(x, y), &ray)) rays.at<cv::Vec2d>(y, x) = cv::Vec2d(ray.x(), ray.y());
    }
  }
  return rays;
}

// `shadow_free` (may be null): per view, free depths proven by shadow carving (ShadowFreeDepths), merged into the
// camera's.
std::vector<Device> BuildDevices(const RigCalibration& rig, const std::vector<CarveView>& views,
                                 const CarveOptions& options, CarveStats* stats,
                                 const std::vector<cv::Mat>* shadow_free = nullptr) {
  ThrowIfInvalid(options, "CarveOptions");
  if (views.empty()) {
    ThrowInputError("carve", "there are no views to carve from", "Give the reconstructed views of a session");
  }
  const LensModel& camera = rig.camera;
  const LensModel& projector = rig.projector;
  const cv::Mat rays = CameraRays(camera);
  const double camera_radius2 = MaxRadius2(camera);
  const double projector_radius2 = MaxRadius2(projector);
  const float margin = static_cast<float>(options.margin_mm);
  std::vector<Device> devices;
  int64_t decoded_total = 0, background_total = 0, shadow_total = 0, shadow_carving_total = 0;
  for (size_t k = 0; k < views.size(); ++k) {
    const CarveView& view = views[k];
    const std::string name = "view " + std::to_string(view.view);
    if (view.depth.type() != CV_32FC1 || view.depth.cols != camera.width || view.depth.rows != camera.height) {
      ThrowInputError(name, "its depth map is not a " + std::to_string(camera.width) + "x" +
                                std::to_string(camera.height) + " float image (the calibration's camera)",
                      "Reconstruct the view with the session's calibration");
    }
    cv::Mat camera_free(camera.height, camera.width, CV_32FC1, cv::Scalar(0));
    cv::Mat projector_free(projector.height, projector.width, CV_32FC1,
                           cv::Scalar(std::numeric_limits<float>::infinity()));
    const bool has_background = !view.background.empty();
    if (has_background && (view.background.type() != CV_8UC1 || view.background.cols != camera.width ||
                           view.background.rows != camera.height)) {
      ThrowInputError(name, "its background mask is not a " + std::to_string(camera.width) + "x" +
                                std::to_string(camera.height) + " 8-bit image (the calibration's camera)",
                      "Compare the view with an empty-scene capture of the same camera");
    }
    const Rigid3d turntable_from_camera = Inverse(view.camera_from_turntable);
    const auto inside_box = [&](const Eigen::Vector3d& point) {
      const Eigen::Vector3d p = turntable_from_camera * point;
      return (p.array() >= options.box_min_mm.array()).all() && (p.array() <= options.box_max_mm.array()).all();
    };
    // A background pixel's ray is empty up to where it comes within margin_mm of the box's floor (the plate, on
    // which the object stands: a surface that close to the plate may match the empty scene), else all through.
    const double floor_z = options.box_min_mm.z() + options.margin_mm;
    const Eigen::Vector3d camera_centre = turntable_from_camera.translation;
    const auto background_free = [&](const cv::Vec2d& ray) {
      const double dz = (turntable_from_camera.rotation * Eigen::Vector3d(ray[0], ray[1], 1)).z();
      if (camera_centre.z() <= floor_z) return 0.0f;
      if (dz >= 0) return kWholeRay;
      return static_cast<float>((floor_z - camera_centre.z()) / dz);  // camera depth of the floor crossing
    };
    int64_t decoded = 0, background = 0;
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        const float z = view.depth.at<float>(y, x);
        const bool has_point = std::isfinite(z) && z > 0;
        bool whole_ray = false;
        if (has_background && view.background.at<uint8_t>(y, x) != 0) {
          const cv::Vec2d ray = rays.at<cv::Vec2d>(y, x);
          whole_ray = !(has_point && std::isfinite(ray[0]) &&
                        inside_box(static_cast<double>(z) * Eigen::Vector3d(ray[0], ray[1], 1)));
          if (whole_ray && std::isfinite(ray[0])) {
            camera_free.at<float>(y, x) = background_free(ray);
            ++background;
          }
        }
        if (!has_point) continue;
        ++decoded;
        float& free = camera_free.at<float>(y, x);
        free = std::max(free, std::max(0.0f, z - margin));
        if (!options.use_projector) continue;
        const cv::Vec2d ray = rays.at<cv::Vec2d>(y, x);
        if (!std::isfinite(ray[0])) continue;
        const Eigen::Vector3d point = static_cast<double>(z) * Eigen::Vector3d(ray[0], ray[1], 1);
        const Eigen::Vector3d in_projector = rig.projector_from_camera * point;
        Eigen::Vector2d q;
        if (!projector.Project(in_projector, &q)) continue;
        const int qx = static_cast<int>(std::floor(q.x() + 0.5)), qy = static_cast<int>(std::floor(q.y() + 0.5));
        if (qx < 0 || qy < 0 || qx >= projector.width || qy >= projector.height) continue;
        float& cell = projector_free.at<float>(qy, qx);
        cell = std::min(cell, std::max(0.0f, static_cast<float>(in_projector.z()) - margin));
      }
    }
    if (!view.shadow.empty()) {
      if (view.shadow.type() != CV_8UC1 || view.shadow.cols != camera.width || view.shadow.rows != camera.height) {
        ThrowInputError(name, "its shadow mask is not a " + std::to_string(camera.width) + "x" +
                                  std::to_string(camera.height) + " 8-bit image (the calibration's camera)",
                        "Build it from the view's own white and black frames");
      }
      shadow_total += cv::countNonZero(view.shadow);
    }
    int64_t shadow_carving = 0;
    if (shadow_free && !(*shadow_free)[k].empty()) {
      const cv::Mat& extra = (*shadow_free)[k];
      STRIA_CHECK(extra.type() == CV_32FC1 && extra.size() == camera_free.size());
      for (int y = 0; y < camera.height; ++y) {
        for (int x = 0; x < camera.width; ++x) {
          float& free = camera_free.at<float>(y, x);
          if (extra.at<float>(y, x) > free) {
            free = extra.at<float>(y, x);
            ++shadow_carving;
          }
        }
      }
      shadow_carving_total += shadow_carving;
    }
    if (decoded == 0 && background == 0 && shadow_carving == 0) {
      STRIA_LOG(Warning) << name << ": no decoded pixels; it proves nothing and is left out of the carve";
      continue;
    }
    decoded_total += decoded;
    background_total += background;
    projector_free.setTo(0, projector_free == std::numeric_limits<float>::infinity());
    Device cam;
    cam.lens = camera;
    cam.device_from_turntable = view.camera_from_turntable;
    cam.max_radius2 = camera_radius2;
    cam.free = MinMaxPyramid(Erode(camera_free, options.dilate_px));
    devices.push_back(std::move(cam));
    if (options.use_projector) {
      Device proj;
      proj.lens = projector;
      proj.device_from_turntable = rig.projector_from_camera * view.camera_from_turntable;
      proj.max_radius2 = projector_radius2;
      proj.free = MinMaxPyramid(Erode(projector_free, options.dilate_px));
      devices.push_back(std::move(proj));
    }
  }
  if (devices.empty()) {
    ThrowInputError("carve", "none of the " + std::to_string(views.size()) + " views has a decoded pixel",
                    "Check the exposure and the decode thresholds of the reconstructions");
  }
  if (stats) {
    stats->views = static_cast<int>(views.size());
    stats->decoded_pixels = decoded_total;
    stats->background_pixels = background_total;
    stats->shadow_pixels = shadow_total;
    stats->shadow_carving_pixels = shadow_carving_total;
    stats->memory_bytes = 0;
    for (const Device& device : devices) stats->memory_bytes += device.free.Bytes();
  }
  return devices;
}

std::array<Eigen::Vector3d, 8> Corners(const VoxelGrid& grid, const Eigen::Vector3i& first, int size) {
  std::array<Eigen::Vector3d, 8> corners;
  for (int c = 0; c < 8; ++c) {
    corners[static_cast<size_t>(c)] =
        grid.Corner(first.x() + ((c & 1) ? size : 0), first.y() + ((c >> 1 & 1) ? size : 0),
                    first.z() + ((c >> 2 & 1) ? size : 0));
  }
  return corners;
}

// The verdict of the devices `active` (indices into `devices`): kEmpty when one proves the cube empty, kNothing
// when none can carve any of it. `undecided` (may be null) receives the devices that might carve part of it: a
// device with nothing to carve in a cube has nothing in its sub-cubes either, so the octree drops it there.
Verdict JudgeAll(const std::vector<Device>& devices, const std::vector<int>& active,
                 const std::array<Eigen::Vector3d, 8>& corners, std::vector<int>* undecided) {
  if (undecided) undecided->clear();
  bool nothing = true;
  for (const int d : active) {
    const Verdict verdict = Judge(devices[static_cast<size_t>(d)], corners);
    if (verdict == Verdict::kEmpty) return Verdict::kEmpty;
    if (verdict != Verdict::kNothing) {
      nothing = false;
      if (undecided) undecided->push_back(d);
    }
  }
  return nothing ? Verdict::kNothing : Verdict::kUndecided;
}

std::vector<int> AllDevices(const std::vector<Device>& devices) {
  std::vector<int> all(devices.size());
  for (size_t d = 0; d < devices.size(); ++d) all[d] = static_cast<int>(d);
  return all;
}

int OctreeDepth(const VoxelGrid& grid) {
  int depth = 0;
  while ((1 << depth) < grid.cells.maxCoeff()) ++depth;
  return depth;
}

// Builds the subtree of the cube at `first` (finest voxels) with 2^level voxels a side into `nodes`, its root at
// nodes[index] (already allocated).
void BuildNode(const VoxelGrid& grid, const std::vector<Device>& devices, const std::vector<int>& active,
               const Eigen::Vector3i& first, int level, size_t index, std::vector<CarveOctree::Node>* nodes) {
  if ((first.array() >= grid.cells.array()).any()) {
    (*nodes)[index].state = VoxelState::kEmpty;  // outside the working box
    return;
  }
  const int size = 1 << level;
  std::vector<int> undecided;
  const Verdict verdict = JudgeAll(devices, active, Corners(grid, first, size), &undecided);
  if (verdict == Verdict::kEmpty || verdict == Verdict::kNothing || level == 0) {
    (*nodes)[index].state = verdict == Verdict::kEmpty ? VoxelState::kEmpty : VoxelState::kUnknown;
    return;
  }
  const size_t children = nodes->size();
  nodes->resize(children + 8);
  const int half = size / 2;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3i child = first + half * Eigen::Vector3i(c & 1, c >> 1 & 1, c >> 2 & 1);
    BuildNode(grid, devices, undecided, child, level - 1, children + static_cast<size_t>(c), nodes);
  }
  // Eight leaves of one state merge into one leaf.
  bool same = true;
  for (int c = 0; c < 8; ++c) {
    const CarveOctree::Node& node = (*nodes)[children + static_cast<size_t>(c)];
    same = same && node.first_child == 0 && node.state == (*nodes)[children].state;
  }
  if (same && nodes->size() == children + 8) {
    (*nodes)[index].state = (*nodes)[children].state;
    nodes->resize(children);
    return;
  }
  (*nodes)[index].first_child = static_cast<uint32_t>(children);
}

// The carve as flags for the shadow walks: `carve` per finest voxel (1: kUnknown), `dilated` 1 where a carve voxel
// lies within the voxel's 26-neighbourhood (or is the voxel).
struct CarveFlags {
  VoxelGrid grid;
  std::vector<uint8_t> carve, dilated;

  bool Inside(const Eigen::Vector3i& v) const {
    return (v.array() >= 0).all() && (v.array() < grid.cells.array()).all();
  }
  bool Carve(const Eigen::Vector3i& v) const {
    return Inside(v) && carve[static_cast<size_t>(grid.Index(v.x(), v.y(), v.z()))] != 0;
  }
  bool Dilated(const Eigen::Vector3i& v) const {
    return Inside(v) && dilated[static_cast<size_t>(grid.Index(v.x(), v.y(), v.z()))] != 0;
  }
};

CarveFlags MakeCarveFlags(const VoxelGrid& grid, const std::vector<VoxelState>& states) {
  CarveFlags flags;
  flags.grid = grid;
  flags.carve.resize(states.size());
  for (size_t i = 0; i < states.size(); ++i) flags.carve[i] = states[i] == VoxelState::kUnknown ? 1 : 0;
  flags.dilated.assign(states.size(), 0);
  const Eigen::Vector3i& n = grid.cells;
#pragma omp parallel for schedule(static)
  for (int k = 0; k < n.z(); ++k) {
    for (int j = 0; j < n.y(); ++j) {
      for (int i = 0; i < n.x(); ++i) {
        bool any = false;
        for (int dz = -1; dz <= 1 && !any; ++dz) {
          for (int dy = -1; dy <= 1 && !any; ++dy) {
            for (int dx = -1; dx <= 1 && !any; ++dx) any = flags.Carve(Eigen::Vector3i(i + dx, j + dy, k + dz));
          }
        }
        flags.dilated[static_cast<size_t>(grid.Index(i, j, k))] = any ? 1 : 0;
      }
    }
  }
  return flags;
}

int Chebyshev(const Eigen::Vector3i& a, const Eigen::Vector3i& b) { return (a - b).cwiseAbs().maxCoeff(); }

// Whether the projector would light any surface inside the carve voxel `v` with respect to the carve (anchors
// §5): every corner of v projects inside the projector's image (by `margin_px`), and no carve voxel other than v
// meets the light's way from any point of v to the projector's centre `projector_centre` (turntable frame).
// Near v (its 26-neighbourhood) the light from v's points can only enter the neighbours whose offset per axis is 0
// or the sign of (projector centre - a corner) on that axis; those must all be empty. Farther, the segment from
// v's centre is sampled every half voxel, and each sample's 3x3x3 block (leaving out v's own neighbourhood) must be
// empty: the light from any point of v stays within half a voxel per axis of the centre's segment, so it passes
// only through blocks that the samples cover.
bool LitVoxel(const CarveFlags& flags, const Eigen::Vector3i& v, const Device& projector,
              const Eigen::Vector3d& projector_centre, double margin_px) {
  const VoxelGrid& grid = flags.grid;
  const std::array<Eigen::Vector3d, 8> corners = Corners(grid, v, 1);
  std::array<bool, 3> negative{false, false, false}, positive{false, false, false};
  for (const Eigen::Vector3d& corner : corners) {
    const Eigen::Vector3d p = projector.device_from_turntable * corner;
    if (!(p.z() > 1e-3)) return false;
    const double x = p.x() / p.z(), y = p.y() / p.z();
    if (x * x + y * y > projector.max_radius2) return false;
    Eigen::Vector2d pixel;
    if (!projector.lens.Project(p, &pixel)) return false;
    if (!(pixel.x() >= margin_px && pixel.y() >= margin_px && pixel.x() <= projector.lens.width - 1 - margin_px &&
          pixel.y() <= projector.lens.height - 1 - margin_px)) {
      return false;
    }
    const Eigen::Vector3d towards = projector_centre - corner;
    for (int a = 0; a < 3; ++a) {
      negative[static_cast<size_t>(a)] = negative[static_cast<size_t>(a)] || towards[a] < 0;
      positive[static_cast<size_t>(a)] = positive[static_cast<size_t>(a)] || towards[a] > 0;
    }
  }
  for (int dz = -1; dz <= 1; ++dz) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const Eigen::Vector3i offset(dx, dy, dz);
        if (offset == Eigen::Vector3i::Zero()) continue;
        bool reachable = true;
        for (int a = 0; a < 3; ++a) {
          if (offset[a] < 0) reachable = reachable && negative[static_cast<size_t>(a)];
          if (offset[a] > 0) reachable = reachable && positive[static_cast<size_t>(a)];
        }
        if (reachable && flags.Carve(v + offset)) return false;
      }
    }
  }
  const Eigen::Vector3d centre = grid.Corner(v.x(), v.y(), v.z()) + Eigen::Vector3d::Constant(0.5 * grid.voxel_mm);
  const Eigen::Vector3d way = projector_centre - centre;
  const double length = way.norm();
  const Eigen::Vector3d direction = way / length;
  const double step = 0.5 * grid.voxel_mm;
  for (double t = step; t < length; t += step) {
    const Eigen::Vector3d cell = (centre + t * direction - grid.origin_mm) / grid.voxel_mm;
    const Eigen::Vector3i w(static_cast<int>(std::floor(cell.x())), static_cast<int>(std::floor(cell.y())),
                            static_cast<int>(std::floor(cell.z())));
    // Beyond the box (convex) nothing is in the carve; a sample's block may still reach back into it.
    if (Chebyshev(w, Eigen::Vector3i::Zero().cwiseMax(w.cwiseMin(grid.cells - Eigen::Vector3i::Ones()))) > 1) break;
    if (Chebyshev(w, v) >= 3) {
      if (flags.Dilated(w)) return false;
      continue;
    }
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const Eigen::Vector3i u = w + Eigen::Vector3i(dx, dy, dz);
          if (Chebyshev(u, v) > 1 && flags.Carve(u)) return false;
        }
      }
    }
  }
  return true;
}

// The free depths that a view's projector-shadow pixels prove (anchors §5), per camera pixel (CV_32FC1, 0 where
// nothing): the pixel's ray is walked voxel by voxel (Amanatides & Woo) from where it enters the box; a carve voxel
// lit with respect to the carve is empty (the first true surface on the ray is dark, and a surface in that voxel
// would be lit); the walk stops at the first carve voxel in shadow, and the ray is free up to where it entered that
// voxel, less margin_mm. A ray that leaves the box is free all through.
cv::Mat ShadowFreeDepth(const RigCalibration& rig, const CarveView& view, const CarveFlags& flags,
                        const cv::Mat& rays, const CarveOptions& options, double projector_radius2) {
  const LensModel& camera = rig.camera;
  cv::Mat free(camera.height, camera.width, CV_32FC1, cv::Scalar(0));
  if (view.shadow.empty()) return free;
  const VoxelGrid& grid = flags.grid;
  Device projector;
  projector.lens = rig.projector;
  projector.device_from_turntable = rig.projector_from_camera * view.camera_from_turntable;
  projector.max_radius2 = projector_radius2;
  const Eigen::Vector3d projector_centre = Inverse(projector.device_from_turntable).translation;
  const Rigid3d turntable_from_camera = Inverse(view.camera_from_turntable);
  const Eigen::Vector3d origin = (turntable_from_camera.translation - grid.origin_mm) / grid.voxel_mm;
  const Eigen::Vector3d cells = grid.cells.cast<double>();
  // Lit verdicts of this view: 0 not asked, 1 lit, 2 in shadow.
  std::vector<uint8_t> lit(flags.carve.size(), 0);
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      if (view.shadow.at<uint8_t>(y, x) == 0) continue;
      const cv::Vec2d ray = rays.at<cv::Vec2d>(y, x);
      if (!std::isfinite(ray[0])) continue;
      // Grid coordinates along the ray: origin + t d, t the camera depth (mm).
      const Eigen::Vector3d d = turntable_from_camera.rotation * Eigen::Vector3d(ray[0], ray[1], 1) / grid.voxel_mm;
      double t_enter = 0, t_exit = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 3; ++a) {
        if (d[a] == 0) {
          if (origin[a] < 0 || origin[a] > cells[a]) t_exit = -1;
          continue;
        }
        const double t0 = (0 - origin[a]) / d[a], t1 = (cells[a] - origin[a]) / d[a];
        t_enter = std::max(t_enter, std::min(t0, t1));
        t_exit = std::min(t_exit, std::max(t0, t1));
      }
      if (!(t_enter < t_exit)) continue;  // the ray misses the box
      const Eigen::Vector3d start = origin + (t_enter + 1e-9 * (t_exit - t_enter)) * d;
      Eigen::Vector3i v;
      Eigen::Vector3i step;
      Eigen::Vector3d t_max, t_delta;
      for (int a = 0; a < 3; ++a) {
        v[a] = std::clamp(static_cast<int>(std::floor(start[a])), 0, grid.cells[a] - 1);
        step[a] = d[a] > 0 ? 1 : (d[a] < 0 ? -1 : 0);
        t_delta[a] = d[a] != 0 ? 1 / std::abs(d[a]) : std::numeric_limits<double>::infinity();
        t_max[a] = d[a] != 0 ? ((d[a] > 0 ? v[a] + 1 : v[a]) - origin[a]) / d[a]
                             : std::numeric_limits<double>::infinity();
      }
      double t = t_enter;
      float depth = kWholeRay;
      while (true) {
        if (flags.Carve(v)) {
          uint8_t& verdict = lit[static_cast<size_t>(grid.Index(v.x(), v.y(), v.z()))];
          if (verdict == 0) {
            verdict = LitVoxel(flags, v, projector, projector_centre, options.shadow_image_margin_px) ? 1 : 2;
          }
          if (verdict == 2) {
            depth = static_cast<float>(std::max(0.0, t - options.margin_mm));
            break;
          }
        }
        int axis = 0;
        if (t_max[1] < t_max[axis]) axis = 1;
        if (t_max[2] < t_max[axis]) axis = 2;
        t = t_max[axis];
        if (t >= t_exit) break;
        v[axis] += step[axis];
        t_max[axis] += t_delta[axis];
        if (v[axis] < 0 || v[axis] >= grid.cells[axis]) break;
      }
      free.at<float>(y, x) = depth;
    }
  }
  return free;
}

// Shadow carving's passes (CarveOptions::shadow_carving): from the carve `states`, each view's shadow walks, then
// the devices rebuilt with their free depths and `carve` (devices -> dense states) run again, shadow_passes times.
template <typename CarveFn>
std::vector<Device> ShadowPasses(const RigCalibration& rig, const std::vector<CarveView>& views,
                                 const CarveOptions& options, const VoxelGrid& grid, std::vector<VoxelState> states,
                                 const CarveFn& carve, CarveStats* stats) {
  const Clock::time_point start = Clock::now();
  const cv::Mat rays = CameraRays(rig.camera);
  const double projector_radius2 = MaxRadius2(rig.projector);
  std::vector<Device> devices;
  double seconds_carve = 0;
  for (int pass = 0; pass < options.shadow_passes; ++pass) {
    const CarveFlags flags = MakeCarveFlags(grid, states);
    std::vector<cv::Mat> shadow_free(views.size());
#pragma omp parallel for schedule(dynamic, 1)
    for (int k = 0; k < static_cast<int>(views.size()); ++k) {
      shadow_free[static_cast<size_t>(k)] =
          ShadowFreeDepth(rig, views[static_cast<size_t>(k)], flags, rays, options, projector_radius2);
    }
    CarveStats pass_stats;
    devices = BuildDevices(rig, views, options, &pass_stats, &shadow_free);
    stats->shadow_carving_pixels = pass_stats.shadow_carving_pixels;
    stats->memory_bytes = pass_stats.memory_bytes;
    const Clock::time_point carve_start = Clock::now();
    states = carve(devices);
    seconds_carve += SecondsSince(carve_start);
  }
  stats->seconds_shadow = SecondsSince(start) - seconds_carve;
  stats->seconds_carve += seconds_carve;
  return devices;
}

// The octree of the devices' carve over `grid` (2^depth finest voxels a side at the root).
CarveOctree BuildOctree(const std::vector<Device>& devices, const VoxelGrid& grid, int depth) {
  // The root's eight subtrees are built in parallel, each into its own array, then joined.
  std::vector<CarveOctree::Node> nodes(1);
  std::vector<int> undecided;
  const Verdict root = JudgeAll(devices, AllDevices(devices), Corners(grid, Eigen::Vector3i::Zero(), 1 << depth),
                                &undecided);
  if (root != Verdict::kUndecided || depth == 0) {
    nodes[0].state = root == Verdict::kEmpty ? VoxelState::kEmpty : VoxelState::kUnknown;
  } else {
    std::array<std::vector<CarveOctree::Node>, 8> subtrees;
    const int half = 1 << (depth - 1);
#pragma omp parallel for schedule(dynamic, 1)
    for (int c = 0; c < 8; ++c) {
      std::vector<CarveOctree::Node>& subtree = subtrees[static_cast<size_t>(c)];
      subtree.resize(1);
      BuildNode(grid, devices, undecided, half * Eigen::Vector3i(c & 1, c >> 1 & 1, c >> 2 & 1), depth - 1, 0,
                &subtree);
    }
    bool same = true;
    for (const auto& subtree : subtrees) {
      same = same && subtree.size() == 1 && subtree[0].state == subtrees[0][0].state;
    }
    if (same) {
      nodes[0].state = subtrees[0][0].state;
    } else {
      nodes.resize(9);
      nodes[0].first_child = 1;
      for (size_t c = 0; c < 8; ++c) {
        const std::vector<CarveOctree::Node>& subtree = subtrees[c];
        const size_t base = nodes.size();  // local index m >= 1 goes to base + m - 1
        const auto remap = [base](CarveOctree::Node node) {
          if (node.first_child != 0) node.first_child = static_cast<uint32_t>(base + node.first_child - 1);
          return node;
        };
        nodes[1 + c] = remap(subtree[0]);
        for (size_t m = 1; m < subtree.size(); ++m) nodes.push_back(remap(subtree[m]));
      }
    }
  }
  return CarveOctree(grid, depth, std::move(nodes));
}

// Every finest voxel's state by the devices' test.
std::vector<VoxelState> DenseStates(const std::vector<Device>& devices, const VoxelGrid& grid) {
  std::vector<VoxelState> states(static_cast<size_t>(grid.NumVoxels()), VoxelState::kUnknown);
  const std::vector<int> all = AllDevices(devices);
#pragma omp parallel for schedule(dynamic, 1)
  for (int k = 0; k < grid.cells.z(); ++k) {
    for (int j = 0; j < grid.cells.y(); ++j) {
      for (int i = 0; i < grid.cells.x(); ++i) {
        if (JudgeAll(devices, all, Corners(grid, Eigen::Vector3i(i, j, k), 1), nullptr) == Verdict::kEmpty) {
          states[static_cast<size_t>(grid.Index(i, j, k))] = VoxelState::kEmpty;
        }
      }
    }
  }
  return states;
}

}  // namespace

std::string CarveOptions::Check() const {
  STRIA_CHECK_OPTION(box_min_mm.allFinite() && box_max_mm.allFinite(), "the working box is not finite");
  STRIA_CHECK_OPTION((box_max_mm.array() > box_min_mm.array()).all(),
                     "box_max_mm must exceed box_min_mm on every axis");
  STRIA_CHECK_OPTION_GT(voxel_mm, 0.0);
  STRIA_CHECK_OPTION_GE(max_depth, 1);
  STRIA_CHECK_OPTION_LE(max_depth, 16);
  STRIA_CHECK_OPTION_GE(margin_mm, 0.0);
  STRIA_CHECK_OPTION_GE(dilate_px, 0);
  STRIA_CHECK_OPTION_GE(shadow_passes, 1);
  STRIA_CHECK_OPTION_GE(shadow_image_margin_px, 0.0);
  const double cells = ((box_max_mm - box_min_mm) / voxel_mm).maxCoeff();
  STRIA_CHECK_OPTION(cells <= std::ldexp(1.0, max_depth),
                     "the box spans " + std::to_string(static_cast<int64_t>(std::ceil(cells))) +
                         " voxels on an axis, more than 2^max_depth = " + std::to_string(1 << max_depth) +
                         "; use larger voxels, a smaller box or a larger max_depth");
  return "";
}

bool VoxelGrid::Locate(const Eigen::Vector3d& point, Eigen::Vector3i* voxel) const {
  const Eigen::Vector3d cell = (point - origin_mm) / voxel_mm;
  for (int a = 0; a < 3; ++a) {
    if (!(cell[a] >= 0 && cell[a] < cells[a])) return false;
    (*voxel)[a] = std::min(static_cast<int>(cell[a]), cells[a] - 1);
  }
  return true;
}

VoxelGrid MakeVoxelGrid(const CarveOptions& options) {
  VoxelGrid grid;
  grid.origin_mm = options.box_min_mm;
  grid.voxel_mm = options.voxel_mm;
  for (int a = 0; a < 3; ++a) {
    grid.cells[a] = std::max(1, static_cast<int>(std::ceil(
                                    (options.box_max_mm[a] - options.box_min_mm[a]) / options.voxel_mm - 1e-9)));
  }
  return grid;
}

VoxelState CarveOctree::StateAt(int i, int j, int k) const {
  if (i < 0 || j < 0 || k < 0 || i >= grid_.cells.x() || j >= grid_.cells.y() || k >= grid_.cells.z()) {
    return VoxelState::kEmpty;
  }
  size_t index = 0;
  for (int level = depth_ - 1; nodes_[index].first_child != 0; --level) {
    const int c = (i >> level & 1) | (j >> level & 1) << 1 | (k >> level & 1) << 2;
    index = nodes_[index].first_child + static_cast<size_t>(c);
  }
  return nodes_[index].state;
}

VoxelState CarveOctree::StateAt(const Eigen::Vector3d& point) const {
  Eigen::Vector3i voxel;
  if (!grid_.Locate(point, &voxel)) return VoxelState::kEmpty;
  return StateAt(voxel.x(), voxel.y(), voxel.z());
}

std::vector<VoxelState> CarveOctree::ToDense() const {
  std::vector<VoxelState> states(static_cast<size_t>(grid_.NumVoxels()), VoxelState::kEmpty);
  // Fill leaf by leaf (a leaf's cube clipped to the grid).
  struct Item {
    size_t index;
    Eigen::Vector3i first;
    int level;
  };
  std::vector<Item> stack{{0, Eigen::Vector3i::Zero(), depth_}};
  while (!stack.empty()) {
    const Item item = stack.back();
    stack.pop_back();
    const Node& node = nodes_[item.index];
    if (node.first_child != 0) {
      const int half = 1 << (item.level - 1);
      for (int c = 0; c < 8; ++c) {
        stack.push_back({node.first_child + static_cast<size_t>(c),
                         item.first + half * Eigen::Vector3i(c & 1, c >> 1 & 1, c >> 2 & 1), item.level - 1});
      }
      continue;
    }
    if (node.state == VoxelState::kEmpty) continue;
    const int size = 1 << item.level;
    for (int k = item.first.z(); k < std::min(item.first.z() + size, grid_.cells.z()); ++k) {
      for (int j = item.first.y(); j < std::min(item.first.y() + size, grid_.cells.y()); ++j) {
        for (int i = item.first.x(); i < std::min(item.first.x() + size, grid_.cells.x()); ++i) {
          states[static_cast<size_t>(grid_.Index(i, j, k))] = node.state;
        }
      }
    }
  }
  return states;
}

CarveOctree CarveWithOctree(const RigCalibration& rig, const std::vector<CarveView>& views,
                            const CarveOptions& options, CarveStats* stats) {
  const Clock::time_point start = Clock::now();
  CarveStats local;
  const std::vector<Device> devices = BuildDevices(rig, views, options, &local);
  local.seconds_evidence = SecondsSince(start);
  const Clock::time_point carve_start = Clock::now();
  const VoxelGrid grid = MakeVoxelGrid(options);
  const int depth = OctreeDepth(grid);
  CarveOctree octree = BuildOctree(devices, grid, depth);
  local.seconds_carve = SecondsSince(carve_start);
  if (options.shadow_carving) {
    ShadowPasses(rig, views, options, grid, octree.ToDense(),
                 [&](const std::vector<Device>& shadow_devices) {
                   octree = BuildOctree(shadow_devices, grid, depth);
                   return octree.ToDense();
                 },
                 &local);
  }
  local.nodes = static_cast<int64_t>(octree.nodes().size());
  for (const CarveOctree::Node& node : octree.nodes()) local.leaves += node.first_child == 0 ? 1 : 0;
  const std::vector<VoxelState> dense = octree.ToDense();
  local.unknown_voxels = std::count(dense.begin(), dense.end(), VoxelState::kUnknown);
  local.unknown_volume_mm3 = static_cast<double>(local.unknown_voxels) * std::pow(grid.voxel_mm, 3);
  local.memory_bytes += static_cast<int64_t>(octree.nodes().size() * sizeof(CarveOctree::Node));
  if (stats) *stats = local;
  return octree;
}

std::vector<VoxelState> CarveDense(const RigCalibration& rig, const std::vector<CarveView>& views,
                                   const CarveOptions& options, CarveStats* stats) {
  const Clock::time_point start = Clock::now();
  CarveStats local;
  const std::vector<Device> devices = BuildDevices(rig, views, options, &local);
  local.seconds_evidence = SecondsSince(start);
  const Clock::time_point carve_start = Clock::now();
  const VoxelGrid grid = MakeVoxelGrid(options);
  std::vector<VoxelState> states = DenseStates(devices, grid);
  local.seconds_carve = SecondsSince(carve_start);
  if (options.shadow_carving) {
    ShadowPasses(rig, views, options, grid, states,
                 [&](const std::vector<Device>& shadow_devices) {
                   states = DenseStates(shadow_devices, grid);
                   return states;
                 },
                 &local);
  }
  local.nodes = grid.NumVoxels();
  local.unknown_voxels = std::count(states.begin(), states.end(), VoxelState::kUnknown);
  local.unknown_volume_mm3 = static_cast<double>(local.unknown_voxels) * std::pow(grid.voxel_mm, 3);
  local.memory_bytes += static_cast<int64_t>(states.size() * sizeof(VoxelState));
  if (stats) *stats = local;
  return states;
}

TriangleMesh CarveSurface(const VoxelGrid& grid, const std::vector<VoxelState>& states) {
  STRIA_CHECK_EQ(static_cast<int64_t>(states.size()), grid.NumVoxels());
  const auto unknown = [&](int i, int j, int k) {
    if (i < 0 || j < 0 || k < 0 || i >= grid.cells.x() || j >= grid.cells.y() || k >= grid.cells.z()) return false;
    return states[static_cast<size_t>(grid.Index(i, j, k))] == VoxelState::kUnknown;
  };
  TriangleMesh mesh;
  std::unordered_map<int64_t, int> vertex_of_corner;
  const int64_t nx = grid.cells.x() + 1, ny = grid.cells.y() + 1;
  const auto vertex = [&](int i, int j, int k) {
    const int64_t key = (int64_t{k} * ny + j) * nx + i;
    const auto [it, inserted] = vertex_of_corner.emplace(key, static_cast<int>(mesh.vertices.size()));
    if (inserted) mesh.vertices.push_back(grid.Corner(i, j, k));
    return it->second;
  };
  for (int k = 0; k < grid.cells.z(); ++k) {
    for (int j = 0; j < grid.cells.y(); ++j) {
      for (int i = 0; i < grid.cells.x(); ++i) {
        if (!unknown(i, j, k)) continue;
        for (int axis = 0; axis < 3; ++axis) {
          for (const int side : {0, 1}) {
            Eigen::Vector3i neighbour(i, j, k);
            neighbour[axis] += side ? 1 : -1;
            if (unknown(neighbour.x(), neighbour.y(), neighbour.z())) continue;
            // The face's four corners, counter-clockwise seen from outside (along +axis for side 1).
            const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
            std::array<int, 4> quad;
            for (int q = 0; q < 4; ++q) {
              Eigen::Vector3i corner(i, j, k);
              corner[axis] += side;
              const int s1 = (q == 1 || q == 2) ? 1 : 0, s2 = (q >= 2) ? 1 : 0;
              corner[side ? a1 : a2] += s1;
              corner[side ? a2 : a1] += s2;
              quad[static_cast<size_t>(q)] = vertex(corner.x(), corner.y(), corner.z());
            }
            mesh.faces.emplace_back(quad[0], quad[1], quad[2]);
            mesh.faces.emplace_back(quad[0], quad[2], quad[3]);
          }
        }
      }
    }
  }
  return mesh;
}

}  // namespace stria
