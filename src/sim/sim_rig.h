// The simulated rig: a camera and a projector with exact, known lenses and pose, looking at a scene of known
// geometry. Every camera pixel's ray (supersampled over the pixel's area) hits the scene; a hit point is lit by
// the projector's pattern when the projector sees it (shadows and occlusion are real), with albedo, ambient
// light, projector and camera defocus, camera gamma, Gaussian sensor noise and 8/16-bit quantisation.
// It is the test bed of every later stage: each writes its result against SimRig::truth().
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geometry/calibration.h"
#include "geometry/mesh.h"
#include "pattern/pattern_sequence.h"
#include "sim/ground_truth.h"

namespace stria {

class Scene;  // sim/scenes.h

// The scenes, all centred on the camera's optical axis at distance_mm (D), in the camera frame:
//  plane    a square plate of side size_mm (default 2 D), facing the camera, tilted by tilt_y_deg about y and
//           then tilt_x_deg about x; it fills the view.
//  sphere   a sphere of radius size_mm (default 60) centred at (0, 0, D).
//  box      a cube of side size_mm (default 100) turned 35 deg about y and 25 deg about x, so that its front,
//           right (+x, toward the projector) and top faces are seen.
//  step     the plate of "plane" with a staircase on it: 4 steps of width size_mm (default 40) and height
//           size_mm / 4 toward the camera, their edges along the plate's y axis, then a drop back to the plate.
//  vgroove  two walls meeting at 90 deg along the vertical line through (0, 0, D), opening toward the camera:
//           depth D - |x| for |x|, |y| <= size_mm / 2 (default size 1.2 D); it fills the view.
//  bunny    Debian glmark2-data's bunny.obj (mesh_path overrides the path), turned upright (the file is y-up,
//           the camera y-down) facing the camera, largest extent size_mm (default 150) or mesh_scale mm/unit.
//  mesh     the mesh at mesh_path in its own axes (taken as camera axes), scaled like the bunny.
//  bar      a thin vertical bar (square section of side size_mm, default 25, height D) with its front face
//           fronto-parallel at distance D and faces toward the camera and +x: an occluder whose stripes reach the
//           camera out of order (it stands before the backdrop, which it needs; backdrop is forced on).
//  board    a planar chessboard of (board_cols + 1) x (board_rows + 1) squares of board_square_mm with a white
//           margin one square wide, at camera_from_board (distance_mm and the tilts are not used). Board frame:
//           origin at the top-left inner corner, x along a row of inner corners, y down the board, z into it
//           (the printed side faces -z); inner corner (i, j) is at (i s, j s, 0). White squares and the margin
//           have `albedo`, black squares board_black_albedo (one face; the albedo at a hit comes from the square
//           it falls in, so square edges are exact); the whole board is surface 1. With board_marker_mm > 0 it is
//           a ChArUco board (same squares and frame; an ArUco marker in every white square, its cells drawn
//           exactly the same way).
// Objects (sphere, box, bunny, mesh) stand before a fronto-parallel backdrop when `backdrop` is set. Surface ids
// number the faces (every planar face its own id), spheres and the mesh from 1 in the order above; the backdrop
// comes last.
struct SimSceneOptions {
  // "plane", "sphere", "box", "step", "vgroove", "bunny" (Debian glmark2-data's bunny.obj), "mesh" or "board".
  std::string name = "plane";
  std::string mesh_path;     // for "mesh" (PLY, OBJ or STL); for "bunny", overrides the Debian path
  double mesh_scale = 0;     // mm per mesh unit; 0 = scale the mesh so its largest extent is size_mm
  double distance_mm = 500;  // depth of the scene's centre on the camera's optical axis
  double size_mm = 0;        // the object's characteristic size; 0 = the scene's default
  double tilt_x_deg = 5;     // plane and step: tilt of the plate about the camera's x axis (applied second)
  double tilt_y_deg = 15;    // plane and step: tilt of the plate about the camera's y axis (applied first)
  double albedo = 0.8;       // Lambertian reflectance of the object, in (0, 1]
  bool backdrop = true;      // a flat wall behind objects (sphere, box, bunny, mesh), so shadows are visible
  double backdrop_distance_mm = 150;  // behind the object's centre
  double backdrop_albedo = 0.6;
  // Colour (RGB renders only; grey renders use albedo and backdrop_albedo as they are): per-channel (red, green,
  // blue) factors in [0, 1] multiplying the reflectance of the object's surfaces and of the backdrop;
  // surface_albedo_rgb[i], when given, replaces them for surface id i + 1.
  Eigen::Vector3d albedo_rgb = Eigen::Vector3d::Ones();
  Eigen::Vector3d backdrop_albedo_rgb = Eigen::Vector3d::Ones();
  std::vector<Eigen::Vector3d> surface_albedo_rgb;
  // Texture (grey and RGB renders): every surface's reflectance is multiplied by a factor in
  // [1 - texture_contrast, 1] that varies over the hit point's camera-frame (x, y): "checker" (squares of
  // texture_period_mm, dark where floor(x / p) + floor(y / p) is odd), "noise" (value noise: random levels on a
  // grid of texture_period_mm, bilinearly interpolated, drawn from texture_seed) or "none".
  std::string texture = "none";
  double texture_period_mm = 10;
  double texture_contrast = 0.5;
  uint64_t texture_seed = 7;
  // board: inner corners per row and per column, square side, pose and the albedo of its black squares.
  int board_cols = 9;
  int board_rows = 7;
  double board_square_mm = 20;
  double board_black_albedo = 0.05;
  // > 0: a ChArUco board (pattern/charuco_layout.h: OpenCV 4.6's layout, markers of board_dictionary of this side
  // in mm centred in the white squares, black cells board_black_albedo); 0: a plain chessboard.
  double board_marker_mm = 0;
  std::string board_dictionary = "DICT_5X5_100";
  Rigid3d camera_from_board = Rigid3d(Eigen::Matrix3d::Identity(), Eigen::Vector3d(-80, -60, 500));
  // Turntable (multi-view sessions, sim/turntable.h): objects only (sphere, box, bunny, mesh). The object (not the
  // backdrop) is turned by turntable_deg, right-handed about the axis through turntable_point_mm along
  // turntable_axis (camera frame), and stands on a flat disc (its surface id after the object's, before the
  // backdrop's) perpendicular to the axis at the object's lowest point along it, of radius 1.3 times the
  // object's largest distance from the axis.
  bool turntable = false;
  double turntable_deg = 0;
  Eigen::Vector3d turntable_point_mm = Eigen::Vector3d(0, 0, 500);  // (0, 0, distance_mm) turns it in place
  Eigen::Vector3d turntable_axis = Eigen::Vector3d(0, -1, 0);        // non-zero; default: up in the image
  double turntable_albedo = 0.5;                                     // the disc's reflectance, [0, 1]
  // Turntable scenes only: leave the object out, keeping the disc (sized and placed for the object) and the
  // backdrop: the empty-scene capture of a turntable session (docs/carving.md).
  bool object_hidden = false;

  std::string Check() const;
};

struct SimPhotometryOptions {
  double projector_intensity = 0.8;  // a white projector pixel on an albedo-1 surface facing it, fraction of full scale
  double ambient = 0.10;             // ambient light on an albedo-1 surface, fraction of full scale
  double noise_sigma = 0.01;         // Gaussian sensor noise, fraction of full scale
  double camera_gamma = 1.0;         // output = linear^(1/gamma)
  double projector_defocus_px = 0.6; // Gaussian blur sigma of the projected image, projector pixels
  double camera_defocus_px = 0.0;    // Gaussian blur sigma of the camera image, camera pixels
  int bit_depth = 8;                 // 8 or 16
  int supersampling = 2;             // rays per pixel per axis (2 = 4 rays a pixel)
  // RGB renders: camera channel c's response to projector primary p (rows camera red, green, blue; columns
  // projector red, green, blue), entries >= 0; off-diagonal entries are colour cross-talk. Identity = none.
  Eigen::Matrix3d camera_response = Eigen::Matrix3d::Identity();

  std::string Check() const;
};

struct SimRigOptions {
  RigCalibration rig;  // default: DefaultSimCalibration()
  SimSceneOptions scene;
  SimPhotometryOptions photometry;
  uint64_t seed = 1;   // the noise of frame k is drawn from seed and k
  int threads = 0;     // 0 = all cores

  SimRigOptions();
  std::string Check() const;
};

// Camera 1280x1024 (f 1800 px, mild distortion), projector 1024x768 (f 1500 px, mild distortion), the projector
// 200 mm to the camera's right, toed in to meet the camera's axis at 500 mm.
RigCalibration DefaultSimCalibration();

// DefaultSimCalibration with both images scaled by `scale` (> 0; sizes rounded, focal lengths scaled, principal
// points scaled about the image corner (-0.5, -0.5)) and the same pose and distortion: small rigs for fast tests.
RigCalibration ScaledSimCalibration(double scale);

// The exact trace of one camera ray, in double precision: the source of SimRig::truth().
struct SimRayTrace {
  TruthLabel label = TruthLabel::kBackground;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // hit point, camera frame, mm (zero for background)
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit surface normal facing the camera
  int surface_id = 0;                                // 0 for background
  double albedo = 0;
  // Projector pixel of the hit point (lens distortion included), valid when `in_front_of_projector`.
  Eigen::Vector2d projector_pixel = Eigen::Vector2d::Zero();
  bool in_front_of_projector = false;
  double projector_cosine = 0;  // n . l, l the unit vector from the point toward the projector's centre
};

// The offset from a camera pixel's centre, in pixels, of its subsample k (0 <= k < s², s = `supersampling` >= 1):
// a regular s x s grid, ((k % s + 0.5) / s - 0.5, (k / s + 0.5) / s - 0.5), whose mean is the centre.
Eigen::Vector2d SubsampleOffset(int supersampling, int k);

// The offset from camera pixel (col, row)'s centre, in pixels, of its ray k (0 <= k < n², n = `rays_per_axis` in
// [2, 16], row-major over an n x n grid of strata) where the pixel is traced again at an edge: multi-jittered
// sampling (Chiu, Shirley & Wang, Graphics Gems IV, 1994): ray k = j n + i lies in stratum (i, j) of the n x n grid
// and, along each axis, alone in one of n² finer strata, at a jittered position within it; the permutations and
// the jitter are a fixed hash of (n, col, row). An edge along the pixel grid is so integrated in n² steps per
// pixel, at positions that differ between pixels, where a regular grid images it the same way over 1/n pixel of
// positions in every pixel. Each coordinate lies in (-0.5, 0.5).
Eigen::Vector2d EdgeRayOffset(int rays_per_axis, int col, int row, int k);

// The rendering model. Each camera pixel casts supersampling² rays through its area at the offsets of
// SubsampleOffset (a box filter over the pixel). At supersampling >= 2, a pixel at an edge (two of its rays, or
// its first ray and a 4-neighbour's, see different surfaces, lit and unlit parts, or albedos more than 20 % apart:
// silhouettes, shadow edges, board squares) is traced again with n = supersampling x ceil(8 / supersampling) >= 8
// rays per axis at the offsets of EdgeRayOffset; each of its supersampling² subsamples then holds the mean gains of
// the rays in its part of the pixel, looked up at their lit-gain-weighted mean projector pixel, and an RGB render
// colours it with the albedo_rgb of the surface most of those rays hit (docs/calibration.md, "The renderer's edge
// pixels"). A ray's first hit (point p, unit normal n facing the camera, albedo a) is lit when its projector pixel
// (u, v) (projector lens, distortion included) lies in the projector's image, n . l > 0 (l the unit vector from p
// toward the projector's centre) and the shadow ray from p (offset 1e-5 mm along n) to the projector's centre
// meets nothing. Its radiance is
//   a (ambient + projector_intensity P(u, v) n . l)   when lit,   a ambient   otherwise,
// with P the projector image in linear light (value / 255) blurred by a Gaussian of projector_defocus_px (black
// beyond its border) and sampled bilinearly (projector pixel (i, j) centred at (i, j)); no distance falloff. The
// camera pixel is the mean of its rays, blurred by camera_defocus_px, raised to 1 / camera_gamma, plus Gaussian
// noise of noise_sigma (a function of seed, frame index and pixel only), clamped to [0, 1] and rounded to 8 or 16
// bits. The rays are cast once, in the constructor; Render only looks up P and adds noise.
// The truth is that of each pixel's centre ray (not averaged), traced in double precision and stored as float.
class SimRig {
 public:
  // Builds the scene and casts every ray once. Throws InputError for a bad mesh path or options.
  explicit SimRig(const SimRigOptions& options);

  const SimRigOptions& options() const { return options_; }
  const GroundTruth& truth() const { return truth_; }
  // The scene in the camera frame, in mm (analytic spheres tessellated finely for output).
  const TriangleMesh& scene_mesh() const { return scene_mesh_; }

  // The camera image of the scene under `projector_image` (CV_8UC1 of the projector's size, or empty for
  // projector off; another size or type is a caller bug): CV_8UC1 or CV_16UC1. `frame_index` selects the noise
  // draw: the same index gives the same image. Thread-safe.
  // A CV_8UC3 (BGR) projector image gives an RGB camera image, CV_8UC3 or CV_16UC3 (BGR): camera channel c sees
  // rgb_c (ambient + projector_intensity n . l sum_p camera_response(c, p) P_p(u, v)), with rgb_c the albedo
  // times the surface's albedo_rgb factor and P_p the projector's primary p (linear, blurred, bilinear as above);
  // each channel gets its own noise draw.
  cv::Mat Render(const cv::Mat& projector_image, int frame_index) const;

  // Traces the camera ray through `camera_pixel` (any sub-pixel position) as the constructor does: the same
  // scene, the camera lens inverted to rounding level (the constructor warm-starts that inversion from the
  // previous ray, so the two agree to ~1e-12 px, not bit for bit). Thread-safe.
  SimRayTrace TracePixel(const Eigen::Vector2d& camera_pixel) const;

 private:
  SimRigOptions options_;
  GroundTruth truth_;
  TriangleMesh scene_mesh_;
  std::shared_ptr<const Scene> scene_;
  double projector_max_radius_ = 0;  // normalised radius the projector's image reaches, with a margin
  struct Sample {  // one ray: where it meets the projector's image and its radiance gains
    float u, v;          // projector pixel
    float lit_gain;      // radiance per unit projector level (0 when not lit)
    float ambient_gain;  // radiance from ambient light
    Sample() {}          // uninitialised: the constructor writes every sample (on the thread that uses it)
  };
  std::vector<Sample> samples_;  // per camera pixel (row-major), per subsample
  std::vector<uint16_t> sample_surface_;  // surface id per sample (0 background), for RGB renders
  std::vector<Eigen::Vector3f> surface_rgb_;  // albedo_rgb factor per surface id
  cv::Mat RenderColour(const cv::Mat& projector_image, int frame_index) const;
};

// Renders every pattern of `patterns` (pattern i with noise draw i) and writes a session to `folder`
// (capture/session.h; camera and projector id "sim") with ground_truth/: u.tiff, v.tiff, depth.tiff, normal.tiff,
// label.png, surface_id.png, scene.yaml, calibration.yaml (WriteGroundTruth) and scene.ply (scene_mesh()); the
// manifest's ground_truth is "ground_truth" and its calibration "ground_truth/calibration.yaml". Shows a progress
// line. Throws InputError for bad options, a pattern sequence whose images are not the projector's size, or a
// folder that holds a session already (unless `overwrite`).
void SimulateSession(const SimRigOptions& options, const PatternSequenceSpec& patterns, const std::string& folder,
                     bool overwrite = false);

}  // namespace stria
