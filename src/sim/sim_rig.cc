#include "sim/sim_rig.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <optional>

#include <omp.h>
#if defined(__linux__)
#include <sys/mman.h>
#endif
#include <opencv2/imgproc.hpp>

#include "capture/session.h"
#include "geometry/rigid3.h"
#include "pattern/charuco_layout.h"
#include "sim/scenes.h"
#include "util/error.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr int kMaxSupersampling = 8;
// Pixels at an edge (their subsamples, or theirs and a 4-neighbour's, see different surfaces, lit and unlit parts
// or albedos) are traced again with at least this many rays per axis (docs/calibration.md, "The renderer's edge
// pixels").
constexpr int kEdgeSupersampling = 8;
constexpr int kMaxRefinedSupersampling = 2 * kEdgeSupersampling;
// Subsamples whose albedos differ by more than this fraction of the larger are on either side of an albedo edge
// (a board square's, 94 %; a checker texture's, its contrast). A smooth texture changes less from one pixel to the
// next (value noise of contrast 0.6 and period 8 mm: up to about 10 % at 0.56 mm a pixel); at 2 % the edge pass
// traced much of it again (decode/colour_stripe_decode_test's two textured spheres: 4.9 s at 2 %, 2.2 s at 20 %).
constexpr double kAlbedoEdgeRatio = 0.2;
constexpr int kMaxNewtonIterations = 8;
constexpr double kNewtonTolerance = 1e-15;  // residual of Distort relative to 1 + |target| (~2e-12 px)
constexpr double kPi = 3.14159265358979323846;
constexpr double kMaxTiltDeg = 80;
// Shadow rays start this far off the surface (along its normal), so that they never hit their own surface.
constexpr double kShadowOffsetMm = 1e-5;
// A point lights only when it lies within the projector's field of view widened by this factor (in normalised
// radius), which keeps points far outside the image from folding back into it through the distortion polynomial.
constexpr double kFieldOfViewMargin = 1.05;
constexpr const char* kSource = "stria simulate";
constexpr const char* kDeviceId = "sim";
constexpr const char* kTruthFolder = "ground_truth";

bool IsKnownScene(const std::string& name) {
  for (const char* known : {"plane", "sphere", "box", "step", "vgroove", "bunny", "mesh", "board", "bar"}) {
    if (name == known) return true;
  }
  return false;
}

// The largest normalised (undistorted) radius the image's border reaches: its corners and edge midpoints.
double MaxNormalisedRadius(const LensModel& lens) {
  const double right = lens.width - 0.5;
  const double bottom = lens.height - 0.5;
  const double mid_x = (lens.width - 1) / 2.0;
  const double mid_y = (lens.height - 1) / 2.0;
  double radius = 0;
  for (const Eigen::Vector2d& pixel :
       {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(right, -0.5), Eigen::Vector2d(-0.5, bottom),
        Eigen::Vector2d(right, bottom), Eigen::Vector2d(mid_x, -0.5), Eigen::Vector2d(mid_x, bottom),
        Eigen::Vector2d(-0.5, mid_y), Eigen::Vector2d(right, mid_y)}) {
    Eigen::Vector3d direction;
    if (!lens.Unproject(pixel, &direction)) {
      ThrowInputError("rig calibration", "the projector's lens distortion cannot be inverted at its image border",
                      "Check the projector's distortion coefficients");
    }
    radius = std::max(radius, direction.head<2>().norm());
  }
  return radius;
}

double RadialFactor(const LensModel& lens, const Eigen::Vector2d& normalised) {
  const double r2 = normalised.squaredNorm();
  return 1 + r2 * (lens.dist[0] + r2 * (lens.dist[1] + r2 * lens.dist[4]));
}

// The undistorted normalised point of a camera pixel by Newton's method on LensModel::Distort, started at
// `start` (a nearby pixel's solution) when given, else at LensModel::Unproject's result; it stops at rounding
// level. Warm starts make the 1.3 M rays of a frame cheap. False when the lens cannot be inverted there.
bool UndistortPixel(const LensModel& lens, const Eigen::Vector2d& pixel, const Eigen::Vector2d* start,
                    Eigen::Vector2d* normalised) {
  const Eigen::Vector2d target((pixel.x() - lens.cx) / lens.fx, (pixel.y() - lens.cy) / lens.fy);
  const double tolerance = kNewtonTolerance * (1 + target.lpNorm<Eigen::Infinity>());
  const auto polish = [&](Eigen::Vector2d estimate) -> std::optional<Eigen::Vector2d> {
    for (int iteration = 0; iteration < kMaxNewtonIterations; ++iteration) {
      Eigen::Matrix2d jacobian;
      const Eigen::Vector2d residual = lens.Distort(estimate, &jacobian) - target;
      const double determinant = jacobian.determinant();
      if (!(determinant > 0)) return std::nullopt;  // beyond the fold: not LensModel::IsPhysicalPreimage
      if (residual.lpNorm<Eigen::Infinity>() <= tolerance) return estimate;
      estimate -= Eigen::Vector2d(jacobian(1, 1) * residual.x() - jacobian(0, 1) * residual.y(),
                                  jacobian(0, 0) * residual.y() - jacobian(1, 0) * residual.x()) /
                  determinant;
    }
    return std::nullopt;
  };
  if (start != nullptr) {
    const std::optional<Eigen::Vector2d> warm = polish(*start);
    if (warm && RadialFactor(lens, *warm) > 0) {
      *normalised = *warm;
      return true;
    }
  }
  Eigen::Vector3d direction;
  if (!lens.Unproject(pixel, &direction)) return false;
  const std::optional<Eigen::Vector2d> polished = polish(direction.head<2>());
  *normalised = polished && RadialFactor(lens, *polished) > 0 ? *polished : Eigen::Vector2d(direction.head<2>());
  return true;
}

// A pixel whose subsamples' depths spread over more than this many pixel footprints (depth / fx) straddles an
// occlusion edge: a surface steeper than about 84 degrees to the ray, or two layers of one mesh.
constexpr double kOcclusionDepthRatio = 10.0;

// The pieces of the rig every ray needs.
struct TraceContext {
  const Scene* scene = nullptr;
  const RigCalibration* rig = nullptr;
  Eigen::Vector3d projector_center = Eigen::Vector3d::Zero();  // camera frame
  double projector_max_radius = 0;                             // normalised, with margin
};

TraceContext MakeContext(const Scene& scene, const RigCalibration& rig, double projector_max_radius) {
  TraceContext context;
  context.scene = &scene;
  context.rig = &rig;
  context.projector_center = Inverse(rig.projector_from_camera).translation;
  context.projector_max_radius = projector_max_radius;
  return context;
}

// The trace of the camera ray through `pixel`; false when the camera's distortion cannot be inverted there.
// `start` (may be null) is a nearby pixel's undistorted point; `undistorted` (may be null) receives this one's.
bool Trace(const TraceContext& context, const Eigen::Vector2d& pixel, const Eigen::Vector2d* start,
           Eigen::Vector2d* undistorted, SimRayTrace* trace) {
  *trace = SimRayTrace();
  Eigen::Vector2d normalised;
  if (!UndistortPixel(context.rig->camera, pixel, start, &normalised)) return false;
  if (undistorted != nullptr) *undistorted = normalised;
  const Eigen::Vector3d direction(normalised.x(), normalised.y(), 1.0);
  const std::optional<SceneHit> hit =
      context.scene->Intersect(Ray{Eigen::Vector3d::Zero(), direction}, 0.0, std::numeric_limits<double>::infinity());
  if (!hit) return true;
  trace->point = hit->point;
  trace->normal = hit->normal;
  trace->surface_id = hit->surface_id;
  trace->albedo = hit->albedo;
  const Eigen::Vector3d in_projector = context.rig->projector_from_camera * hit->point;
  trace->in_front_of_projector = context.rig->projector.Project(in_projector, &trace->projector_pixel);
  const Eigen::Vector3d to_projector = context.projector_center - hit->point;
  trace->projector_cosine = hit->normal.dot(to_projector.normalized());
  trace->label = TruthLabel::kShadow;
  const bool in_view = trace->in_front_of_projector && context.rig->projector.InImage(trace->projector_pixel) &&
                       in_projector.head<2>().norm() <= context.projector_max_radius * in_projector.z();
  if (!in_view || !(trace->projector_cosine > 0)) return true;
  const Eigen::Vector3d origin = hit->point + kShadowOffsetMm * hit->normal;
  if (!context.scene->Occluded(Ray{origin, context.projector_center - origin}, 0.0, 1.0)) {
    trace->label = TruthLabel::kLit;
  }
  return true;
}

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// A uniform double in [0, 1) from a hash.
double UnitInterval(uint64_t hash) { return static_cast<double>(hash >> 11) * 0x1.0p-53; }

// Whether the rays traced over one pixel's area see more than one thing (GroundTruth::mixed): different surfaces,
// lit and unlit parts, or depths spread over an occlusion edge.
class MixedPixel {
 public:
  void Add(const SimRayTrace& trace) {
    if (rays_++ == 0) {
      first_surface_ = trace.surface_id;
      first_label_ = trace.label;
    } else {
      differ_ |= trace.surface_id != first_surface_ || trace.label != first_label_;
    }
    if (trace.label != TruthLabel::kBackground) {
      min_z_ = std::min(min_z_, trace.point.z());
      max_z_ = std::max(max_z_, trace.point.z());
    }
  }
  // `fx`: the camera's focal length, pixels (a pixel's footprint is depth / fx).
  bool Mixed(double fx) const { return differ_ || max_z_ - min_z_ > kOcclusionDepthRatio * min_z_ / fx; }

 private:
  int rays_ = 0;
  int first_surface_ = 0;
  TruthLabel first_label_ = TruthLabel::kBackground;
  bool differ_ = false;
  double min_z_ = std::numeric_limits<double>::infinity();
  double max_z_ = -std::numeric_limits<double>::infinity();
};

// What a ray sees, for finding edges: two rays on either side of an edge differ in one of these.
struct EdgeKey {
  float albedo = 0;
  uint16_t surface_id = 0;
  uint8_t label = 0;
  bool uniform = true;  // for a pixel: all its subsamples have the same key as its first
};

bool SameSide(const EdgeKey& a, const EdgeKey& b) {
  return a.surface_id == b.surface_id && a.label == b.label &&
         std::abs(a.albedo - b.albedo) <= static_cast<float>(kAlbedoEdgeRatio) * std::max(a.albedo, b.albedo);
}

// EdgeRayOffset for all s² rays of pixel (col, row): `offsets` gets s² entries.
void EdgeRayOffsets(int s, int col, int row, std::vector<Eigen::Vector2d>* offsets) {
  offsets->resize(static_cast<size_t>(s) * s);
  uint64_t state = SplitMix64(SplitMix64(static_cast<uint64_t>(s)) ^
                              ((static_cast<uint64_t>(static_cast<uint32_t>(row)) << 32) | static_cast<uint32_t>(col)));
  const auto next = [&state]() { return state = SplitMix64(state); };
  // Fisher-Yates shuffles: perm_x[sy] is the fine x stratum (within its coarse column) of the subsamples of row
  // sy, perm_y[sx] the fine y stratum of those of column sx.
  int perm_x[kMaxRefinedSupersampling], perm_y[kMaxRefinedSupersampling];
  for (int* perm : {perm_x, perm_y}) {
    for (int i = 0; i < s; ++i) perm[i] = i;
    for (int i = s - 1; i > 0; --i) std::swap(perm[i], perm[next() % static_cast<uint64_t>(i + 1)]);
  }
  for (int sy = 0; sy < s; ++sy) {
    for (int sx = 0; sx < s; ++sx) {
      const double jx = UnitInterval(next()), jy = UnitInterval(next());
      (*offsets)[static_cast<size_t>(sy * s + sx)] =
          Eigen::Vector2d((sx + (perm_x[sy] + jx) / s) / s - 0.5, (sy + (perm_y[sx] + jy) / s) / s - 0.5);
    }
  }
}

// Bilinear interpolation at projector pixel (u, v) in [-0.5, w - 0.5] x [-0.5, h - 0.5] of a w x h image padded
// by one replicated pixel on every side (pixel centres at integers of the unpadded image).
struct PaddedImage {
  const float* data = nullptr;  // the padded image's first pixel
  size_t stride = 0;            // floats per row
  int max_x0 = 0, max_y0 = 0;   // last valid top-left corner of the 2x2 neighbourhood (padded indices)

  explicit PaddedImage(const cv::Mat& padded)
      : data(padded.ptr<float>()), stride(padded.step1()), max_x0(padded.cols - 2), max_y0(padded.rows - 2) {}

  float Bilinear(float u, float v) const {
    const float x_floor = std::floor(u);
    const float y_floor = std::floor(v);
    const float fx = u - x_floor;
    const float fy = v - y_floor;
    const int x0 = std::clamp(static_cast<int>(x_floor) + 1, 0, max_x0);
    const int y0 = std::clamp(static_cast<int>(y_floor) + 1, 0, max_y0);
    const float* row0 = data + static_cast<size_t>(y0) * stride + x0;
    const float* row1 = row0 + stride;
    return (1 - fy) * ((1 - fx) * row0[0] + fx * row0[1]) + fy * ((1 - fx) * row1[0] + fx * row1[1]);
  }
};

// Sets the outermost rows and columns of `image` (CV_32FC1) to their inner neighbours.
void ReplicateBorder(cv::Mat* image) {
  const int last_row = image->rows - 1;
  const int last_col = image->cols - 1;
  image->row(1).copyTo(image->row(0));
  image->row(last_row - 1).copyTo(image->row(last_row));
  for (int row = 0; row <= last_row; ++row) {
    float* pixels = image->ptr<float>(row);
    pixels[0] = pixels[1];
    pixels[last_col] = pixels[last_col - 1];
  }
}

// Two independent standard normal draws that depend only on `key` (Box-Muller on two hashed uniforms).
void GaussianPair(uint64_t key, float normals[2]) {
  constexpr double kToUnit = 1.0 / 9007199254740992.0;  // 2^-53
  const double u1 = (static_cast<double>(SplitMix64(2 * key) >> 11) + 0.5) * kToUnit;  // (0, 1)
  const float radius = static_cast<float>(std::sqrt(-2.0 * std::log(u1)));
  const float angle = static_cast<float>(2.0 * kPi * static_cast<double>(SplitMix64(2 * key + 1) >> 11) * kToUnit);
  normals[0] = radius * std::cos(angle);
  normals[1] = radius * std::sin(angle);
}

// Asks the kernel to back a large, still untouched buffer with transparent huge pages: first touches of the
// ~60 MB a full-size rig writes cost far less as 2 MB faults than as 4 kB ones (a tenth of the constructor's time
// on a virtual machine). A hint only; nothing changes where the kernel declines.
void AdviseHugePages(void* data, size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr uintptr_t kPage = 4096;
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + kPage - 1) & ~(kPage - 1);
  const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(kPage - 1);
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
  (void)data;
  (void)bytes;
#endif
}

int NumThreads(int requested) { return requested > 0 ? requested : omp_get_max_threads(); }

LensModel ScaleLens(LensModel lens, double scale) {
  lens.width = static_cast<int>(std::lround(lens.width * scale));
  lens.height = static_cast<int>(std::lround(lens.height * scale));
  lens.fx *= scale;
  lens.fy *= scale;
  lens.cx = (lens.cx + 0.5) * scale - 0.5;
  lens.cy = (lens.cy + 0.5) * scale - 0.5;
  return lens;
}

bool IsUnitColour(const Eigen::Vector3d& rgb) {
  return rgb.allFinite() && rgb.minCoeff() >= 0 && rgb.maxCoeff() <= 1;
}

// The texture's reflectance factor at camera-frame point (x, y), in [1 - contrast, 1].
double TextureFactor(const SimSceneOptions& scene, const Eigen::Vector3d& point) {
  if (scene.texture == "none") return 1.0;
  const double x = point.x() / scene.texture_period_mm;
  const double y = point.y() / scene.texture_period_mm;
  const double fx = std::floor(x), fy = std::floor(y);
  if (scene.texture == "checker") {
    return (static_cast<int64_t>(fx) + static_cast<int64_t>(fy)) % 2 != 0 ? 1.0 - scene.texture_contrast : 1.0;
  }
  const auto level = [&](double i, double j) {  // uniform in [0, 1) per grid node
    const uint64_t key = SplitMix64(SplitMix64(scene.texture_seed ^ static_cast<uint64_t>(static_cast<int64_t>(i))) ^
                                    (static_cast<uint64_t>(static_cast<int64_t>(j)) * 0x9E3779B97F4A7C15ull));
    return static_cast<double>(key >> 11) / 9007199254740992.0;
  };
  const double ax = x - fx, ay = y - fy;
  const double value = (1 - ay) * ((1 - ax) * level(fx, fy) + ax * level(fx + 1, fy)) +
                       ay * ((1 - ax) * level(fx, fy + 1) + ax * level(fx + 1, fy + 1));
  return 1.0 - scene.texture_contrast * value;
}

}  // namespace

std::string SimSceneOptions::Check() const {
  STRIA_CHECK_OPTION(IsKnownScene(name),
                     "name = " + name + "; must be plane, sphere, box, step, vgroove, bunny, mesh, board or bar");
  STRIA_CHECK_OPTION(name != "mesh" || !mesh_path.empty(), "mesh_path is empty; the mesh scene needs a mesh file");
  STRIA_CHECK_OPTION_GE(mesh_scale, 0.0);
  STRIA_CHECK_OPTION_GT(distance_mm, 0.0);
  STRIA_CHECK_OPTION_GE(size_mm, 0.0);
  STRIA_CHECK_OPTION_GT(tilt_x_deg, -kMaxTiltDeg);
  STRIA_CHECK_OPTION_LT(tilt_x_deg, kMaxTiltDeg);
  STRIA_CHECK_OPTION_GT(tilt_y_deg, -kMaxTiltDeg);
  STRIA_CHECK_OPTION_LT(tilt_y_deg, kMaxTiltDeg);
  STRIA_CHECK_OPTION_GT(albedo, 0.0);
  STRIA_CHECK_OPTION_LE(albedo, 1.0);
  STRIA_CHECK_OPTION_GT(backdrop_distance_mm, 0.0);
  STRIA_CHECK_OPTION_GE(backdrop_albedo, 0.0);
  STRIA_CHECK_OPTION_LE(backdrop_albedo, 1.0);
  STRIA_CHECK_OPTION(IsUnitColour(albedo_rgb), "albedo_rgb has an entry outside [0, 1]");
  STRIA_CHECK_OPTION(IsUnitColour(backdrop_albedo_rgb), "backdrop_albedo_rgb has an entry outside [0, 1]");
  for (const Eigen::Vector3d& rgb : surface_albedo_rgb) {
    STRIA_CHECK_OPTION(IsUnitColour(rgb), "surface_albedo_rgb has an entry outside [0, 1]");
  }
  STRIA_CHECK_OPTION(texture == "none" || texture == "checker" || texture == "noise",
                     "texture = " + texture + "; must be none, checker or noise");
  STRIA_CHECK_OPTION_GT(texture_period_mm, 0.0);
  STRIA_CHECK_OPTION_GE(texture_contrast, 0.0);
  STRIA_CHECK_OPTION_LE(texture_contrast, 1.0);
  if (turntable) {
    STRIA_CHECK_OPTION(name == "sphere" || name == "box" || name == "bunny" || name == "mesh",
                       "turntable is set for scene " + name + "; only objects (sphere, box, bunny, mesh) turn");
    STRIA_CHECK_OPTION(std::isfinite(turntable_deg), "turntable_deg is not finite");
    STRIA_CHECK_OPTION(turntable_point_mm.allFinite(), "turntable_point_mm is not finite");
    STRIA_CHECK_OPTION(turntable_axis.allFinite() && turntable_axis.norm() > 0,
                       "turntable_axis is zero or not finite; give the axis direction as a non-zero vector");
    STRIA_CHECK_OPTION_GE(turntable_albedo, 0.0);
    STRIA_CHECK_OPTION_LE(turntable_albedo, 1.0);
  }
  STRIA_CHECK_OPTION(!object_hidden || turntable, "object_hidden is set without turntable; only a turntable "
                                                  "scene has a plate and backdrop to show without the object");
  if (name == "sphere" || name == "box") {
    STRIA_CHECK_OPTION_LT(size_mm, distance_mm);
  }
  if (name == "board") {
    STRIA_CHECK_OPTION_GE(board_cols, 2);
    STRIA_CHECK_OPTION_GE(board_rows, 2);
    STRIA_CHECK_OPTION_GT(board_square_mm, 0.0);
    STRIA_CHECK_OPTION_GE(board_black_albedo, 0.0);
    STRIA_CHECK_OPTION_LT(board_black_albedo, albedo);
    STRIA_CHECK_OPTION_GE(board_marker_mm, 0.0);
    STRIA_CHECK_OPTION_LT(board_marker_mm, board_square_mm);
    STRIA_CHECK_OPTION(board_marker_mm == 0 || ArucoDictionaryId(board_dictionary) >= 0,
                       "board_dictionary = " + board_dictionary + "; must be one of " + ArucoDictionaryNames());
    STRIA_CHECK_OPTION(board_marker_mm == 0 ||
                           CharucoMarkerCount(board_cols + 1, board_rows + 1) <= ArucoDictionarySize(board_dictionary),
                       "board_dictionary = " + board_dictionary + " has too few markers for the board");
    STRIA_CHECK_OPTION_GT(camera_from_board.translation.z(), 0.0);
  }
  if (name == "step") {
    const double step_width_mm = size_mm > 0 ? size_mm : kDefaultStepWidthMm;
    STRIA_CHECK_OPTION(step_width_mm * kNumSteps < distance_mm * kPlateSizePerDistance,
                       "size_mm = " + std::to_string(step_width_mm) + "; the " + std::to_string(kNumSteps) +
                           " steps must fit on the plate (size_mm < distance_mm / 2)");
  }
  return {};
}

std::string SimPhotometryOptions::Check() const {
  STRIA_CHECK_OPTION_GE(projector_intensity, 0.0);
  STRIA_CHECK_OPTION_GE(ambient, 0.0);
  STRIA_CHECK_OPTION_GE(noise_sigma, 0.0);
  STRIA_CHECK_OPTION_GT(camera_gamma, 0.0);
  STRIA_CHECK_OPTION_GE(projector_defocus_px, 0.0);
  STRIA_CHECK_OPTION_GE(camera_defocus_px, 0.0);
  STRIA_CHECK_OPTION(bit_depth == 8 || bit_depth == 16,
                     "bit_depth = " + std::to_string(bit_depth) + "; must be 8 or 16");
  STRIA_CHECK_OPTION_GE(supersampling, 1);
  STRIA_CHECK_OPTION_LE(supersampling, kMaxSupersampling);
  STRIA_CHECK_OPTION(camera_response.allFinite() && camera_response.minCoeff() >= 0,
                     "camera_response has a negative or non-finite entry");
  return {};
}

SimRigOptions::SimRigOptions() : rig(DefaultSimCalibration()) {}

std::string SimRigOptions::Check() const {
  const std::string rig_violation = rig.Check();
  if (!rig_violation.empty()) return "rig: " + rig_violation;
  const std::string scene_violation = scene.Check();
  if (!scene_violation.empty()) return "scene." + scene_violation;
  const std::string photometry_violation = photometry.Check();
  if (!photometry_violation.empty()) return "photometry." + photometry_violation;
  STRIA_CHECK_OPTION_GE(threads, 0);
  return {};
}

RigCalibration DefaultSimCalibration() {
  RigCalibration rig;
  rig.camera.width = 1280;
  rig.camera.height = 1024;
  rig.camera.fx = rig.camera.fy = 1800;
  rig.camera.cx = 639.5 + 3.2;
  rig.camera.cy = 511.5 - 2.7;
  rig.camera.dist = {-0.08, 0.12, 0.0006, -0.0004, 0.0};
  rig.projector.width = 1024;
  rig.projector.height = 768;
  rig.projector.fx = rig.projector.fy = 1500;
  rig.projector.cx = 511.5 + 4;
  rig.projector.cy = 383.5 - 3;
  rig.projector.dist = {-0.04, 0.03, -0.0003, 0.0002, 0.0};
  // The projector 200 mm to the right, looking at the camera's axis 500 mm out.
  rig.projector_from_camera = LookAt(Eigen::Vector3d(200, 0, 0), Eigen::Vector3d(0, 0, 500));
  rig.source = kSource;
  return rig;
}

RigCalibration ScaledSimCalibration(double scale) {
  STRIA_CHECK_GT(scale, 0.0);
  RigCalibration rig = DefaultSimCalibration();
  rig.camera = ScaleLens(rig.camera, scale);
  rig.projector = ScaleLens(rig.projector, scale);
  return rig;
}

Eigen::Vector2d SubsampleOffset(int supersampling, int k) {
  STRIA_CHECK(supersampling >= 1 && k >= 0 && k < supersampling * supersampling)
      << "supersampling " << supersampling << ", subsample " << k;
  return Eigen::Vector2d((k % supersampling + 0.5) / supersampling - 0.5,
                         (k / supersampling + 0.5) / supersampling - 0.5);
}

Eigen::Vector2d EdgeRayOffset(int rays_per_axis, int col, int row, int k) {
  STRIA_CHECK(rays_per_axis >= 2 && rays_per_axis <= kMaxRefinedSupersampling) << "rays per axis " << rays_per_axis;
  STRIA_CHECK(k >= 0 && k < rays_per_axis * rays_per_axis) << "ray " << k;
  std::vector<Eigen::Vector2d> offsets;
  EdgeRayOffsets(rays_per_axis, col, row, &offsets);
  return offsets[static_cast<size_t>(k)];
}

SimRig::SimRig(const SimRigOptions& options) : options_(options) {
  ThrowIfInvalid(options_, "SimRigOptions");
  scene_ = std::make_shared<const Scene>(BuildScene(options_.scene));
  scene_mesh_ = scene_->Tessellate();
  projector_max_radius_ = kFieldOfViewMargin * MaxNormalisedRadius(options_.rig.projector);
  const TraceContext context = MakeContext(*scene_, options_.rig, projector_max_radius_);

  const LensModel& camera = options_.rig.camera;
  const int width = camera.width;
  const int height = camera.height;
  const int s = options_.photometry.supersampling;
  const int per_pixel = s * s;
  const bool centre_is_subsample = s % 2 == 1;
  std::vector<Eigen::Vector2d> offsets(static_cast<size_t>(per_pixel));
  for (int k = 0; k < per_pixel; ++k) offsets[static_cast<size_t>(k)] = SubsampleOffset(s, k);
  const double lit_scale = options_.photometry.projector_intensity;
  const double ambient = options_.photometry.ambient;
  const float nan = std::numeric_limits<float>::quiet_NaN();

  truth_.scene = options_.scene.name;
  truth_.u.create(height, width, CV_32FC1);
  truth_.v.create(height, width, CV_32FC1);
  truth_.depth.create(height, width, CV_32FC1);
  truth_.normal.create(height, width, CV_32FC3);
  truth_.label.create(height, width, CV_8UC1);
  truth_.surface_id.create(height, width, CV_16UC1);
  truth_.mixed.create(height, width, CV_8UC1);
  for (cv::Mat* map : {&truth_.u, &truth_.v, &truth_.depth, &truth_.normal, &truth_.label, &truth_.surface_id,
                       &truth_.mixed}) {
    AdviseHugePages(map->data, map->total() * map->elemSize());
  }
  truth_.primitives = scene_->Primitives();
  truth_.calibration = options_.rig;
  truth_.calibration.source = kSource;
  samples_.reserve(static_cast<size_t>(width) * height * per_pixel);
  AdviseHugePages(samples_.data(), samples_.capacity() * sizeof(Sample));
  samples_.resize(samples_.capacity());
  sample_surface_.assign(samples_.size(), 0);
  const bool textured = options_.scene.texture != "none";
  int max_surface = scene_->backdrop_surface_id;
  for (const ScenePrimitive& primitive : truth_.primitives) max_surface = std::max(max_surface, primitive.surface_id);
  max_surface = std::max(max_surface, scene_->mesh_surface_id);
  surface_rgb_.assign(static_cast<size_t>(max_surface) + 1, options_.scene.albedo_rgb.cast<float>());
  if (scene_->backdrop_surface_id > 0) {
    surface_rgb_[static_cast<size_t>(scene_->backdrop_surface_id)] = options_.scene.backdrop_albedo_rgb.cast<float>();
  }
  for (size_t i = 0; i < options_.scene.surface_albedo_rgb.size() && i + 1 < surface_rgb_.size(); ++i) {
    surface_rgb_[i + 1] = options_.scene.surface_albedo_rgb[i].cast<float>();
  }

  const auto albedo_of = [&](const SimRayTrace& trace) {
    return textured && trace.label != TruthLabel::kBackground
               ? trace.albedo * TextureFactor(options_.scene, trace.point)
               : trace.albedo;
  };
  const auto to_sample = [&](const SimRayTrace& trace, double albedo, Sample* sample) {
    sample->u = static_cast<float>(trace.projector_pixel.x());
    sample->v = static_cast<float>(trace.projector_pixel.y());
    sample->lit_gain =
        trace.label == TruthLabel::kLit ? static_cast<float>(albedo * lit_scale * trace.projector_cosine) : 0.0f;
    sample->ambient_gain = trace.label != TruthLabel::kBackground ? static_cast<float>(albedo * ambient) : 0.0f;
  };
  const auto key_of = [](const SimRayTrace& trace, double albedo) {
    EdgeKey key;
    key.albedo = static_cast<float>(albedo);
    key.surface_id = static_cast<uint16_t>(trace.surface_id);
    key.label = static_cast<uint8_t>(trace.label);
    return key;
  };
  std::vector<EdgeKey> keys(static_cast<size_t>(width) * height);

  std::atomic<int> failed_row{-1};
#pragma omp parallel for schedule(dynamic, 2) num_threads(NumThreads(options_.threads))
  for (int row = 0; row < height; ++row) {
    SimRayTrace trace, centre;
    // Undistorted points of each subsample in the previous two pixels of the row: the Newton start of the next
    // is their linear extrapolation.
    std::vector<Eigen::Vector2d> last(per_pixel), before_last(per_pixel);
    int chain = 0;  // pixels of the row traced so far without a failure
    for (int col = 0; col < width; ++col) {
      Sample* sample = &samples_[(static_cast<size_t>(row) * width + col) * per_pixel];
      MixedPixel mixed;
      EdgeKey& pixel_key = keys[static_cast<size_t>(row) * width + col];
      for (int sy = 0; sy < s; ++sy) {
        for (int sx = 0; sx < s; ++sx, ++sample) {
          const int k = sy * s + sx;
          const Eigen::Vector2d start = chain >= 2 ? Eigen::Vector2d(2 * last[k] - before_last[k]) : last[k];
          before_last[k] = last[k];
          if (!Trace(context, Eigen::Vector2d(col, row) + offsets[static_cast<size_t>(k)],
                     chain >= 1 ? &start : nullptr, &last[k], &trace)) {
            failed_row = row;
            chain = -1;
          }
          if (centre_is_subsample && sx == s / 2 && sy == s / 2) centre = trace;
          mixed.Add(trace);
          const double albedo = albedo_of(trace);
          to_sample(trace, albedo, sample);
          if (k == 0) {
            pixel_key = key_of(trace, albedo);
          } else {
            pixel_key.uniform &= SameSide(pixel_key, key_of(trace, albedo));
          }
          sample_surface_[static_cast<size_t>(sample - samples_.data())] = static_cast<uint16_t>(trace.surface_id);
        }
      }
      if (!centre_is_subsample &&
          !Trace(context, Eigen::Vector2d(col, row), chain >= 0 ? &last[0] : nullptr, nullptr, &centre)) {
        failed_row = row;
      }
      chain = chain < 0 ? 0 : chain + 1;
      const bool background = centre.label == TruthLabel::kBackground;
      const bool projected = !background && centre.in_front_of_projector;
      truth_.u.at<float>(row, col) = projected ? static_cast<float>(centre.projector_pixel.x()) : nan;
      truth_.v.at<float>(row, col) = projected ? static_cast<float>(centre.projector_pixel.y()) : nan;
      truth_.depth.at<float>(row, col) = background ? nan : static_cast<float>(centre.point.z());
      truth_.normal.at<cv::Vec3f>(row, col) =
          background ? cv::Vec3f(nan, nan, nan)
                     : cv::Vec3f(static_cast<float>(centre.normal.x()), static_cast<float>(centre.normal.y()),
                                 static_cast<float>(centre.normal.z()));
      truth_.label.at<uint8_t>(row, col) = static_cast<uint8_t>(centre.label);
      truth_.surface_id.at<uint16_t>(row, col) = static_cast<uint16_t>(centre.surface_id);
      // Also a self-occlusion edge of one surface (the bunny's ear before its body): depths within the pixel that
      // differ by far more than its footprint.
      truth_.mixed.at<uint8_t>(row, col) = mixed.Mixed(camera.fx) ? 1 : 0;
    }
  }
  // Edge pixels again, with refine² rays per subsample (kEdgeSupersampling rays per axis at least, EdgeRayOffset);
  // each subsample keeps the mean gains of its rays, at the lit-gain-weighted mean projector pixel.
  const int refine = s >= 2 ? (kEdgeSupersampling + s - 1) / s : 1;
  if (refine > 1 && failed_row < 0) {
    const int fine = s * refine;
    const double per_ray = 1.0 / (refine * refine);
#pragma omp parallel for schedule(dynamic, 2) num_threads(NumThreads(options_.threads))
    for (int row = 0; row < height; ++row) {
      std::vector<Eigen::Vector2d> rays;
      struct Sum {  // of one subsample's rays
        double lit = 0, ambient = 0, lit_u = 0, lit_v = 0;
      };
      std::vector<Sum> sums(static_cast<size_t>(per_pixel));
      std::vector<std::vector<std::pair<uint16_t, int>>> surface_votes(static_cast<size_t>(per_pixel));
      SimRayTrace trace;
      for (int col = 0; col < width; ++col) {
        const size_t pixel = static_cast<size_t>(row) * width + col;
        bool edge = !keys[pixel].uniform;
        for (const auto& [dc, dr] : {std::pair{-1, 0}, std::pair{1, 0}, std::pair{0, -1}, std::pair{0, 1}}) {
          const int c = col + dc, r = row + dr;
          if (edge || c < 0 || r < 0 || c >= width || r >= height) continue;
          const EdgeKey& neighbour = keys[static_cast<size_t>(r) * width + c];
          edge = !neighbour.uniform || !SameSide(keys[pixel], neighbour);
        }
        if (!edge) continue;
        std::fill(sums.begin(), sums.end(), Sum());
        for (auto& v : surface_votes) v.clear();
        MixedPixel mixed;
        EdgeRayOffsets(fine, col, row, &rays);
        // Each ray's lens inversion starts from the previous ray's (under a pixel away), the first from scratch.
        Eigen::Vector2d undistorted = Eigen::Vector2d::Zero();
        for (int fy = 0; fy < fine; ++fy) {
          for (int fx = 0; fx < fine; ++fx) {
            const Eigen::Vector2d start = undistorted;
            if (!Trace(context, Eigen::Vector2d(col, row) + rays[static_cast<size_t>(fy * fine + fx)],
                       fx == 0 && fy == 0 ? nullptr : &start, &undistorted, &trace)) {
              failed_row = row;
              continue;
            }
            mixed.Add(trace);
            const size_t k = static_cast<size_t>((fy / refine) * s + fx / refine);
            Sample ray;
            to_sample(trace, albedo_of(trace), &ray);
            const double lit = ray.lit_gain;
            Sum& sum = sums[k];
            sum.lit += lit;
            sum.ambient += static_cast<double>(ray.ambient_gain);
            sum.lit_u += lit * static_cast<double>(ray.u);
            sum.lit_v += lit * static_cast<double>(ray.v);
            std::vector<std::pair<uint16_t, int>>& v = surface_votes[k];
            const uint16_t id = static_cast<uint16_t>(trace.surface_id);
            auto it = std::find_if(v.begin(), v.end(), [id](const auto& e) { return e.first == id; });
            if (it == v.end()) {
              v.emplace_back(id, 1);
            } else {
              ++it->second;
            }
          }
        }
        for (int k = 0; k < per_pixel; ++k) {
          const Sum& sum = sums[static_cast<size_t>(k)];
          Sample& sample = samples_[pixel * per_pixel + k];
          sample.lit_gain = static_cast<float>(sum.lit * per_ray);
          sample.ambient_gain = static_cast<float>(sum.ambient * per_ray);
          // Render looks up the projector only for a lit subsample.
          sample.u = static_cast<float>(sum.lit > 0 ? sum.lit_u / sum.lit : 0.0);
          sample.v = static_cast<float>(sum.lit > 0 ? sum.lit_v / sum.lit : 0.0);
          const auto& v = surface_votes[static_cast<size_t>(k)];
          if (!v.empty()) {
            sample_surface_[pixel * per_pixel + k] =
                std::max_element(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.second < b.second; })
                    ->first;
          }
        }
        if (mixed.Mixed(camera.fx)) truth_.mixed.at<uint8_t>(row, col) = 1;
      }
    }
  }
  if (failed_row >= 0) {
    ThrowInputError("rig calibration",
                    "the camera's lens distortion cannot be inverted in image row " + std::to_string(failed_row.load()),
                    "Check the camera's distortion coefficients");
  }
}

cv::Mat SimRig::Render(const cv::Mat& projector_image, int frame_index) const {
  if (!projector_image.empty() && projector_image.type() == CV_8UC3) return RenderColour(projector_image, frame_index);
  const SimPhotometryOptions& photometry = options_.photometry;
  const LensModel& projector = options_.rig.projector;
  // Linear projector light, blurred, with a one-pixel replicated border so that lookups need no clamping.
  cv::Mat light;
  if (!projector_image.empty()) {
    STRIA_CHECK_EQ(projector_image.type(), CV_8UC1);
    STRIA_CHECK(projector_image.cols == projector.width && projector_image.rows == projector.height)
        << "projector image " << projector_image.cols << "x" << projector_image.rows << ", projector "
        << projector.width << "x" << projector.height;
    light.create(projector.height + 2, projector.width + 2, CV_32FC1);
    AdviseHugePages(light.data, light.total() * light.elemSize());
    cv::Mat interior = light(cv::Rect(1, 1, projector.width, projector.height));
    projector_image.convertTo(interior, CV_32F, 1.0 / 255.0);
    if (photometry.projector_defocus_px > 0) {
      cv::GaussianBlur(interior, interior, cv::Size(), photometry.projector_defocus_px,
                       photometry.projector_defocus_px, cv::BORDER_CONSTANT | cv::BORDER_ISOLATED);
    }
    ReplicateBorder(&light);
  }
  const int width = options_.rig.camera.width;
  const int height = options_.rig.camera.height;
  const int per_pixel = photometry.supersampling * photometry.supersampling;
  const float inverse_count = 1.0f / static_cast<float>(per_pixel);

  // Linear radiance of one camera row: the mean over its pixels' subsamples.
  const bool projector_on = !light.empty();
  const PaddedImage lookup(projector_on ? light : cv::Mat(2, 2, CV_32FC1, cv::Scalar(0)));
  const auto shade_row = [&](int row, float* out) {
    const Sample* sample = &samples_[static_cast<size_t>(row) * width * per_pixel];
    for (int col = 0; col < width; ++col) {
      float sum = 0;
      for (int k = 0; k < per_pixel; ++k, ++sample) {
        sum += sample->ambient_gain;
        if (projector_on && sample->lit_gain > 0) sum += sample->lit_gain * lookup.Bilinear(sample->u, sample->v);
      }
      out[col] = sum * inverse_count;
    }
  };
  // Gamma, noise (one Box-Muller pair per two pixels), clamping and quantisation of one row.
  const bool sixteen = photometry.bit_depth == 16;
  const float full_scale = sixteen ? 65535.0f : 255.0f;
  const bool gamma = photometry.camera_gamma != 1.0;
  const float inverse_gamma = static_cast<float>(1.0 / photometry.camera_gamma);
  const float sigma = static_cast<float>(photometry.noise_sigma);
  const uint64_t frame_key = SplitMix64(SplitMix64(options_.seed) ^ static_cast<uint64_t>(frame_index));
  const uint64_t pairs_per_row = static_cast<uint64_t>(width + 1) / 2;
  cv::Mat image(height, width, sixteen ? CV_16UC1 : CV_8UC1);
  const auto finish_row = [&](int row, const float* in) {
    for (int col = 0; col < width; col += 2) {
      float noise[2] = {0, 0};
      if (sigma > 0) GaussianPair(frame_key + static_cast<uint64_t>(row) * pairs_per_row + col / 2, noise);
      for (int k = 0; k < 2 && col + k < width; ++k) {
        float value = std::max(0.0f, in[col + k]);
        if (gamma) value = std::pow(value, inverse_gamma);
        value += sigma * noise[k];
        const int level = static_cast<int>(std::clamp(value, 0.0f, 1.0f) * full_scale + 0.5f);  // rounded
        if (sixteen) {
          image.at<uint16_t>(row, col + k) = static_cast<uint16_t>(level);
        } else {
          image.at<uint8_t>(row, col + k) = static_cast<uint8_t>(level);
        }
      }
    }
  };

  const int threads = NumThreads(options_.threads);
  if (photometry.camera_defocus_px > 0) {
    cv::Mat linear(height, width, CV_32FC1);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int row = 0; row < height; ++row) shade_row(row, linear.ptr<float>(row));
    cv::GaussianBlur(linear, linear, cv::Size(), photometry.camera_defocus_px, photometry.camera_defocus_px,
                     cv::BORDER_REPLICATE);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int row = 0; row < height; ++row) finish_row(row, linear.ptr<float>(row));
  } else {
#pragma omp parallel num_threads(threads)
    {
      std::vector<float> buffer(width);
#pragma omp for schedule(static)
      for (int row = 0; row < height; ++row) {
        shade_row(row, buffer.data());
        finish_row(row, buffer.data());
      }
    }
  }
  return image;
}

cv::Mat SimRig::RenderColour(const cv::Mat& projector_image, int frame_index) const {
  const SimPhotometryOptions& photometry = options_.photometry;
  const LensModel& projector = options_.rig.projector;
  STRIA_CHECK_EQ(projector_image.type(), CV_8UC3);
  STRIA_CHECK(projector_image.cols == projector.width && projector_image.rows == projector.height)
      << "projector image " << projector_image.cols << "x" << projector_image.rows << ", projector "
      << projector.width << "x" << projector.height;
  // Linear light of the projector's primaries (red, green, blue), blurred and padded as in Render.
  cv::Mat bgr[3];
  cv::split(projector_image, bgr);
  cv::Mat light[3];
  for (int p = 0; p < 3; ++p) {
    light[p].create(projector.height + 2, projector.width + 2, CV_32FC1);
    cv::Mat interior = light[p](cv::Rect(1, 1, projector.width, projector.height));
    bgr[2 - p].convertTo(interior, CV_32F, 1.0 / 255.0);
    if (photometry.projector_defocus_px > 0) {
      cv::GaussianBlur(interior, interior, cv::Size(), photometry.projector_defocus_px,
                       photometry.projector_defocus_px, cv::BORDER_CONSTANT | cv::BORDER_ISOLATED);
    }
    ReplicateBorder(&light[p]);
  }
  const PaddedImage lookup[3] = {PaddedImage(light[0]), PaddedImage(light[1]), PaddedImage(light[2])};
  const Eigen::Matrix3f response = photometry.camera_response.cast<float>();
  const int width = options_.rig.camera.width;
  const int height = options_.rig.camera.height;
  const int per_pixel = photometry.supersampling * photometry.supersampling;
  const float inverse_count = 1.0f / static_cast<float>(per_pixel);
  const int threads = NumThreads(options_.threads);

  // Linear radiance per camera channel (red, green, blue planes).
  cv::Mat linear[3];
  for (cv::Mat& plane : linear) plane.create(height, width, CV_32FC1);
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int row = 0; row < height; ++row) {
    const size_t first = static_cast<size_t>(row) * width * per_pixel;
    const Sample* sample = &samples_[first];
    const uint16_t* surface = &sample_surface_[first];
    float* out[3] = {linear[0].ptr<float>(row), linear[1].ptr<float>(row), linear[2].ptr<float>(row)};
    for (int col = 0; col < width; ++col) {
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      for (int k = 0; k < per_pixel; ++k, ++sample, ++surface) {
        Eigen::Vector3f radiance = Eigen::Vector3f::Constant(sample->ambient_gain);
        if (sample->lit_gain > 0) {
          const Eigen::Vector3f primaries(lookup[0].Bilinear(sample->u, sample->v),
                                          lookup[1].Bilinear(sample->u, sample->v),
                                          lookup[2].Bilinear(sample->u, sample->v));
          radiance += sample->lit_gain * (response * primaries);
        }
        sum += radiance.cwiseProduct(surface_rgb_[*surface]);
      }
      for (int c = 0; c < 3; ++c) out[c][col] = sum[c] * inverse_count;
    }
  }
  if (photometry.camera_defocus_px > 0) {
    for (cv::Mat& plane : linear) {
      cv::GaussianBlur(plane, plane, cv::Size(), photometry.camera_defocus_px, photometry.camera_defocus_px,
                       cv::BORDER_REPLICATE);
    }
  }
  // Gamma, noise (its own draw per channel), clamping and quantisation, into BGR.
  const bool sixteen = photometry.bit_depth == 16;
  const float full_scale = sixteen ? 65535.0f : 255.0f;
  const float inverse_gamma = static_cast<float>(1.0 / photometry.camera_gamma);
  const float sigma = static_cast<float>(photometry.noise_sigma);
  const uint64_t pairs_per_row = static_cast<uint64_t>(width + 1) / 2;
  cv::Mat image(height, width, sixteen ? CV_16UC3 : CV_8UC3);
  for (int c = 0; c < 3; ++c) {
    const uint64_t channel_key = SplitMix64(SplitMix64(SplitMix64(options_.seed) ^ static_cast<uint64_t>(frame_index)) ^
                                            (0xC0105ull + static_cast<uint64_t>(c)));
    const int bgr_index = 2 - c;
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int row = 0; row < height; ++row) {
      const float* in = linear[c].ptr<float>(row);
      for (int col = 0; col < width; col += 2) {
        float noise[2] = {0, 0};
        if (sigma > 0) GaussianPair(channel_key + static_cast<uint64_t>(row) * pairs_per_row + col / 2, noise);
        for (int k = 0; k < 2 && col + k < width; ++k) {
          float value = std::max(0.0f, in[col + k]);
          if (photometry.camera_gamma != 1.0) value = std::pow(value, inverse_gamma);
          value += sigma * noise[k];
          const int level = static_cast<int>(std::clamp(value, 0.0f, 1.0f) * full_scale + 0.5f);
          if (sixteen) {
            image.ptr<uint16_t>(row)[3 * (col + k) + bgr_index] = static_cast<uint16_t>(level);
          } else {
            image.ptr<uint8_t>(row)[3 * (col + k) + bgr_index] = static_cast<uint8_t>(level);
          }
        }
      }
    }
  }
  return image;
}

SimRayTrace SimRig::TracePixel(const Eigen::Vector2d& camera_pixel) const {
  SimRayTrace trace;
  if (!Trace(MakeContext(*scene_, options_.rig, projector_max_radius_), camera_pixel, nullptr, nullptr, &trace)) {
    ThrowInputError("rig calibration", "the camera's lens distortion cannot be inverted at this pixel",
                    "Check the camera's distortion coefficients");
  }
  return trace;
}

cv::Mat RenderFirstPattern(const PatternSequenceSpec& patterns, const LensModel& projector) {
  const cv::Mat first = RenderPattern(patterns, 0);
  if (first.cols != projector.width || first.rows != projector.height) {
    ThrowInputError("pattern sequence '" + patterns.family + "'",
                    "its images are " + std::to_string(first.cols) + "x" + std::to_string(first.rows) +
                        " but the rig's projector is " + std::to_string(projector.width) + "x" +
                        std::to_string(projector.height),
                    "Give the patterns the projector's size");
  }
  return first;
}

SessionManifest SimSessionManifest(const SimRigOptions& options, const PatternSequenceSpec& patterns, int channels) {
  SessionManifest manifest;
  manifest.camera.id = kDeviceId;
  manifest.camera.width = options.rig.camera.width;
  manifest.camera.height = options.rig.camera.height;
  manifest.camera.bit_depth = options.photometry.bit_depth;
  manifest.camera.channels = channels;
  manifest.projector.id = kDeviceId;
  manifest.projector.width = options.rig.projector.width;
  manifest.projector.height = options.rig.projector.height;
  manifest.patterns = patterns;
  manifest.ground_truth = kTruthFolder;
  manifest.calibration = std::string(kTruthFolder) + "/calibration.yaml";
  return manifest;
}

void SimulateSession(const SimRigOptions& options, const PatternSequenceSpec& patterns, const std::string& folder,
                     bool overwrite) {
  const int num_patterns = NumPatterns(patterns);
  const SimRig rig(options);
  const cv::Mat first = RenderFirstPattern(patterns, options.rig.projector);

  // Colour patterns give an RGB camera.
  SessionManifest manifest = SimSessionManifest(options, patterns, first.channels() == 3 ? 3 : 1);
  manifest.notes = "simulated scene '" + options.scene.name + "'";
  SessionWriter writer(folder, manifest, overwrite);

  const std::string truth_folder = folder + "/" + kTruthFolder;
  WriteGroundTruth(truth_folder, rig.truth());
  WriteMeshPly(truth_folder + "/scene.ply", rig.scene_mesh());

  Progress progress("Simulating " + options.scene.name, num_patterns);
  for (int i = 0; i < num_patterns; ++i) {
    writer.AddFrame(i, rig.Render(i == 0 ? first : RenderPattern(patterns, i), i));
    progress.Update(i + 1);
  }
  progress.Finish();
  writer.Finish();
  STRIA_LOG(Info) << "simulated " << num_patterns << " frames of '" << options.scene.name << "' into " << folder;
}

}  // namespace stria
