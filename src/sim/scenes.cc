#include "sim/scenes.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>

#include "geometry/rigid3.h"
#include "geometry/turntable.h"
#include "util/error.h"

namespace stria {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr const char* kDebianBunnyPath = "/usr/share/glmark2/models/bunny.obj";

constexpr double kBackdropSizePerDepth = 2.0;   // backdrop side = 2 x its depth
constexpr double kGrooveSizePerDistance = 1.2;  // vgroove: |x|, |y| <= 0.6 D
constexpr double kDefaultSphereRadiusMm = 60;
constexpr double kDefaultBoxSideMm = 100;
constexpr double kBoxYawDeg = 35;    // about y: shows the +x face
constexpr double kBoxPitchDeg = 25;  // about x: shows the top (-y) face
constexpr double kStepHeightPerWidth = 0.25;
constexpr double kDefaultMeshSizeMm = 150;
constexpr double kDefaultBarWidthMm = 25;
// Faces are grown by this much across their edges so that no ray slips between two faces that share an edge.
constexpr double kEdgeToleranceMm = 1e-7;
constexpr double kSphereChordErrorMm = 0.01;  // of the tessellated sphere written for output

// A rectangle centre ± u ± v whose normal is turned toward `facing`.
SceneFace Rectangle(const Eigen::Vector3d& center, const Eigen::Vector3d& u, Eigen::Vector3d v,
                    const Eigen::Vector3d& facing, int surface_id, double albedo) {
  if (u.cross(v).dot(facing) < 0) v = -v;
  return MakeFace({center - u - v, center + u - v, center + u + v, center - u + v}, surface_id, albedo);
}

// The rotation of the tilted plates (plane and step): first about y, then about x.
Eigen::Matrix3d PlateRotation(const SimSceneOptions& options) {
  return AxisAngle(Eigen::Vector3d::UnitX(), options.tilt_x_deg * kDegToRad) *
         AxisAngle(Eigen::Vector3d::UnitY(), options.tilt_y_deg * kDegToRad);
}

// A face given in a local frame, mapped into the camera frame by camera_from_local.
SceneFace TransformFace(const SceneFace& face, const Rigid3d& camera_from_local) {
  std::vector<Eigen::Vector3d> corners;
  for (const Eigen::Vector3d& corner : face.corners) corners.push_back(camera_from_local * corner);
  return MakeFace(corners, face.surface_id, face.albedo);
}

void AddPlane(const SimSceneOptions& options, Scene* scene) {
  const double size = options.size_mm > 0 ? options.size_mm : kPlateSizePerDistance * options.distance_mm;
  const Rigid3d camera_from_plate(PlateRotation(options), Eigen::Vector3d(0, 0, options.distance_mm));
  const SceneFace local = Rectangle(Eigen::Vector3d::Zero(), Eigen::Vector3d(size / 2, 0, 0),
                                    Eigen::Vector3d(0, size / 2, 0), -Eigen::Vector3d::UnitZ(), 1, options.albedo);
  scene->faces.push_back(TransformFace(local, camera_from_plate));
}

// The staircase on the plate, built in the plate's frame (z away from the camera, steps rising toward -z).
void AddStep(const SimSceneOptions& options, Scene* scene) {
  const double plate = kPlateSizePerDistance * options.distance_mm;
  const double width = options.size_mm > 0 ? options.size_mm : kDefaultStepWidthMm;
  const double height = kStepHeightPerWidth * width;
  const double half = plate / 2;
  const double x0 = -kNumSteps * width / 2;
  const double x_end = x0 + kNumSteps * width;
  STRIA_CHECK_LT(x_end, half) << "steps wider than the plate";
  const Eigen::Vector3d toward_camera = -Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d along_y(0, half, 0);
  std::vector<SceneFace> local;
  int id = 1;
  const double albedo = options.albedo;
  local.push_back(Rectangle(Eigen::Vector3d((-half + x0) / 2, 0, 0), Eigen::Vector3d((x0 + half) / 2, 0, 0),
                            along_y, toward_camera, id++, albedo));
  for (int k = 0; k < kNumSteps; ++k) {
    const double z = -(k + 1) * height;
    local.push_back(Rectangle(Eigen::Vector3d(x0 + (k + 0.5) * width, 0, z), Eigen::Vector3d(width / 2, 0, 0),
                              along_y, toward_camera, id++, albedo));
  }
  local.push_back(Rectangle(Eigen::Vector3d((x_end + half) / 2, 0, 0), Eigen::Vector3d((half - x_end) / 2, 0, 0),
                            along_y, toward_camera, id++, albedo));
  // Risers: k = 0..3 rise toward +x (facing -x), the last drops back to the plate (facing +x).
  for (int k = 0; k <= kNumSteps; ++k) {
    const double x = x0 + k * width;
    const double z_low = k < kNumSteps ? -k * height : 0.0;
    const double z_high = k < kNumSteps ? -(k + 1) * height : -kNumSteps * height;
    const Eigen::Vector3d facing(k < kNumSteps ? -1.0 : 1.0, 0, 0);
    local.push_back(Rectangle(Eigen::Vector3d(x, 0, (z_low + z_high) / 2),
                              Eigen::Vector3d(0, 0, (z_low - z_high) / 2), along_y, facing, id++, albedo));
  }
  const Rigid3d camera_from_plate(PlateRotation(options), Eigen::Vector3d(0, 0, options.distance_mm));
  for (const SceneFace& face : local) scene->faces.push_back(TransformFace(face, camera_from_plate));
}

// The chessboard: one face (the squares and a one-square margin) whose albedo at a hit is looked up from the
// square the hit falls in, in the board frame: square edges are exact and a ray tests one face, not one per
// black square.
struct ChessboardAlbedo {
  int cols = 0, rows = 0;  // inner corners
  double square_mm = 0;
  double white = 1, black = 0;
  Rigid3d board_from_camera;

  double At(const Eigen::Vector3d& point_in_camera) const {
    const Eigen::Vector3d p = board_from_camera * point_in_camera;
    // Square (a, b) spans [a s, (a + 1) s] x [b s, (b + 1) s]; the squares are a, b = -1 .. cols - 1 (rows - 1),
    // the top-left one (-1, -1) black, as OpenCV's boards.
    const int a = static_cast<int>(std::floor(p.x() / square_mm));
    const int b = static_cast<int>(std::floor(p.y() / square_mm));
    if (a < -1 || b < -1 || a >= cols || b >= rows) return white;  // the margin
    return (a + b) % 2 == 0 ? black : white;
  }
};

void AddBoard(const SimSceneOptions& options, Scene* scene) {
  const double s = options.board_square_mm;
  auto albedo = std::make_shared<ChessboardAlbedo>();
  albedo->cols = options.board_cols;
  albedo->rows = options.board_rows;
  albedo->square_mm = s;
  albedo->white = options.albedo;
  albedo->black = options.board_black_albedo;
  albedo->board_from_camera = Inverse(options.camera_from_board);
  // The squares span [-s, cols s] x [-s, rows s]; the margin adds one square on every side.
  const double x0 = -2 * s, x1 = (options.board_cols + 1) * s, y0 = -2 * s, y1 = (options.board_rows + 1) * s;
  const SceneFace local = Rectangle(Eigen::Vector3d((x0 + x1) / 2, (y0 + y1) / 2, 0),
                                    Eigen::Vector3d((x1 - x0) / 2, 0, 0), Eigen::Vector3d(0, (y1 - y0) / 2, 0),
                                    -Eigen::Vector3d::UnitZ(), 1, options.albedo);
  SceneFace face = TransformFace(local, options.camera_from_board);
  face.albedo_at = [albedo](const Eigen::Vector3d& point) { return albedo->At(point); };
  scene->faces.push_back(face);
}

void AddGroove(const SimSceneOptions& options, Scene* scene) {
  const double half = (options.size_mm > 0 ? options.size_mm : kGrooveSizePerDistance * options.distance_mm) / 2;
  const double d = options.distance_mm;
  const Eigen::Vector3d along_y(0, half, 0);
  // Left wall (x <= 0, depth D + x) faces +x, right wall (x >= 0, depth D - x) faces -x; both face the camera.
  scene->faces.push_back(Rectangle(Eigen::Vector3d(-half / 2, 0, d - half / 2),
                                   Eigen::Vector3d(half / 2, 0, half / 2), along_y, Eigen::Vector3d(1, 0, -1), 1,
                                   options.albedo));
  scene->faces.push_back(Rectangle(Eigen::Vector3d(half / 2, 0, d - half / 2),
                                   Eigen::Vector3d(half / 2, 0, -half / 2), along_y, Eigen::Vector3d(-1, 0, -1), 2,
                                   options.albedo));
}

void AddBox(const SimSceneOptions& options, Scene* scene) {
  const double half = (options.size_mm > 0 ? options.size_mm : kDefaultBoxSideMm) / 2;
  const Rigid3d camera_from_box(AxisAngle(Eigen::Vector3d::UnitX(), kBoxPitchDeg * kDegToRad) *
                                    AxisAngle(Eigen::Vector3d::UnitY(), kBoxYawDeg * kDegToRad),
                                Eigen::Vector3d(0, 0, options.distance_mm));
  int id = 1;
  for (int axis = 0; axis < 3; ++axis) {
    for (const double sign : {-1.0, 1.0}) {
      const Eigen::Vector3d normal = sign * Eigen::Vector3d::Unit(axis);
      const SceneFace local =
          Rectangle(half * normal, half * Eigen::Vector3d::Unit((axis + 1) % 3),
                    half * Eigen::Vector3d::Unit((axis + 2) % 3), normal, id++, options.albedo);
      scene->faces.push_back(TransformFace(local, camera_from_box));
    }
  }
}

void AddMesh(const SimSceneOptions& options, Scene* scene) {
  const bool bunny = options.name == "bunny";
  const std::string path = !options.mesh_path.empty() ? options.mesh_path : std::string(kDebianBunnyPath);
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) {
    if (bunny) {
      ThrowInputError(path, "the bunny mesh is missing",
                      "Install Debian's glmark2-data (apt-get install glmark2-data) or give the bunny's path as "
                      "mesh_path");
    }
    ThrowInputError(path, "mesh file is missing", "Check mesh_path");
  }
  TriangleMesh mesh = ReadMesh(path);
  if (mesh.faces.empty()) ThrowInputError(path, "mesh has no triangles", "Give a mesh with faces");
  // The OBJ is y-up with its front toward +z: half a turn about x puts it upright facing the camera.
  if (bunny) mesh.Transform(Rigid3d(AxisAngle(Eigen::Vector3d::UnitX(), kPi), Eigen::Vector3d::Zero()));
  Eigen::Vector3d lower, upper;
  mesh.Bounds(&lower, &upper);
  const double extent = (upper - lower).maxCoeff();
  if (!(extent > 0)) ThrowInputError(path, "mesh is degenerate (zero extent)", "Give a mesh with volume");
  const double size = options.size_mm > 0 ? options.size_mm : kDefaultMeshSizeMm;
  const double scale = options.mesh_scale > 0 ? options.mesh_scale : size / extent;
  const Eigen::Vector3d center = (lower + upper) / 2;
  mesh.Transform(Rigid3d(Eigen::Matrix3d::Identity(), -center));
  mesh.Scale(scale);
  mesh.Transform(Rigid3d(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, options.distance_mm)));
  scene->mesh = std::move(mesh);  // its hierarchy is built in BuildScene, once the scene is complete
  scene->mesh_surface_id = 1;
  scene->mesh_albedo = options.albedo;
}

int NextSurfaceId(const Scene& scene) {
  int id = scene.mesh_surface_id;
  for (const SceneFace& face : scene.faces) id = std::max(id, face.surface_id);
  for (const SceneSphere& sphere : scene.spheres) id = std::max(id, sphere.surface_id);
  return id + 1;
}

// Turns the object about the turntable axis and puts it on the turntable's disc. Returns the turn (camera frame).
Rigid3d AddTurntable(const SimSceneOptions& options, Scene* scene) {
  const Eigen::Vector3d& point = options.turntable_point_mm;
  const Eigen::Vector3d axis = options.turntable_axis.normalized();
  const Eigen::Matrix3d rotation = AxisAngle(axis, options.turntable_deg * kDegToRad);
  const Rigid3d turned(rotation, point - rotation * point);
  for (SceneFace& face : scene->faces) face = TransformFace(face, turned);
  for (SceneSphere& sphere : scene->spheres) sphere.center = turned * sphere.center;
  if (!scene->mesh.faces.empty()) scene->mesh.Transform(turned);
  // The disc: at the object's lowest point along the axis, wide enough to stand on.
  double lowest = std::numeric_limits<double>::infinity();
  double radius = 0;
  const auto extend = [&](const Eigen::Vector3d& x, double r) {
    const Eigen::Vector3d offset = x - point;
    const double height = offset.dot(axis);
    lowest = std::min(lowest, height - r);
    radius = std::max(radius, (offset - height * axis).norm() + r);
  };
  for (const SceneFace& face : scene->faces) {
    for (const Eigen::Vector3d& corner : face.corners) extend(corner, 0);
  }
  for (const SceneSphere& sphere : scene->spheres) extend(sphere.center, sphere.radius);
  for (const Eigen::Vector3d& vertex : scene->mesh.vertices) extend(vertex, 0);
  const Rigid3d camera_from_turntable = CameraFromTurntable(TurntableAxis{point, axis}, 0);
  constexpr int kDiscSides = 64;
  std::vector<Eigen::Vector3d> corners;
  for (int i = 0; i < kDiscSides; ++i) {
    const double angle = 2 * kPi * i / kDiscSides;
    corners.push_back(camera_from_turntable *
                      Eigen::Vector3d(1.3 * radius * std::cos(angle), 1.3 * radius * std::sin(angle), lowest));
  }
  scene->faces.push_back(MakeFace(corners, NextSurfaceId(*scene), options.turntable_albedo));
  return turned;
}

// The hierarchy over `mesh`, shared with the previous call when its mesh was the same (exactly equal vertices and
// faces): a turntable scan builds one SimRig per view from the same object mesh (under the sanitizers the builds
// were 14 % of pipeline/fuse_scan_test's CPU time; docs/fusion.md). The last mesh and hierarchy stay in memory
// until the process ends (about 10 MB for the bunny).
std::shared_ptr<const Bvh> SharedBvh(const TriangleMesh& mesh) {
  static std::mutex mutex;
  static TriangleMesh last_mesh;
  static std::shared_ptr<const Bvh> last_bvh;
  const std::lock_guard<std::mutex> lock(mutex);
  if (!last_bvh || last_mesh.vertices != mesh.vertices || last_mesh.faces != mesh.faces) {
    last_bvh = std::make_shared<const Bvh>(mesh);
    last_mesh = mesh;
  }
  return last_bvh;
}

void AddBackdrop(const SimSceneOptions& options, Scene* scene) {
  const double depth = options.distance_mm + options.backdrop_distance_mm;
  const double half = kBackdropSizePerDepth * depth / 2;
  scene->faces.push_back(Rectangle(Eigen::Vector3d(0, 0, depth), Eigen::Vector3d(half, 0, 0),
                                   Eigen::Vector3d(0, half, 0), -Eigen::Vector3d::UnitZ(), NextSurfaceId(*scene),
                                   options.backdrop_albedo));
  scene->backdrop_surface_id = scene->faces.back().surface_id;
}

// The thin bar: a vertical prism of square section (side s), its front face at z = D, height D.
void AddBar(const SimSceneOptions& options, Scene* scene) {
  const double half = (options.size_mm > 0 ? options.size_mm : kDefaultBarWidthMm) / 2;
  const double d = options.distance_mm;
  const Eigen::Vector3d along_y(0, d / 2, 0);
  const Eigen::Vector3d center(0, 0, d + half);
  int id = 1;
  for (const Eigen::Vector3d& normal : {Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(1, 0, 0),
                                        Eigen::Vector3d(-1, 0, 0), Eigen::Vector3d(0, 0, 1)}) {
    const Eigen::Vector3d across = normal.z() != 0 ? Eigen::Vector3d(half, 0, 0) : Eigen::Vector3d(0, 0, half);
    scene->faces.push_back(Rectangle(center + half * normal, across, along_y, normal, id++, options.albedo));
  }
}

std::optional<double> IntersectFace(const SceneFace& face, const Ray& ray, double t_min, double t_max) {
  const double denominator = face.normal.dot(ray.direction);
  if (denominator == 0) return std::nullopt;
  const double t = (face.offset - face.normal.dot(ray.origin)) / denominator;
  if (!(t > t_min && t < t_max)) return std::nullopt;
  const Eigen::Vector3d point = ray.origin + t * ray.direction;
  const double from_centroid_sq = (point - face.centroid).squaredNorm();
  const double outer = face.outer_radius_mm + kEdgeToleranceMm;
  if (from_centroid_sq > outer * outer) return std::nullopt;
  if (from_centroid_sq <= face.inner_radius_mm * face.inner_radius_mm) return t;
  for (size_t i = 0; i < face.edge_normals.size(); ++i) {
    if (face.edge_normals[i].dot(point) < face.edge_offsets[i] - kEdgeToleranceMm) return std::nullopt;
  }
  return t;
}

// The nearer root of |o + t d - c|² = r² within (t_min, t_max), by the stable quadratic formula.
std::optional<double> IntersectSphere(const SceneSphere& sphere, const Ray& ray, double t_min, double t_max) {
  const double length = ray.direction.norm();
  if (!(length > 0)) return std::nullopt;
  const Eigen::Vector3d e = ray.direction / length;
  const Eigen::Vector3d f = ray.origin - sphere.center;
  const double b = f.dot(e);
  const Eigen::Vector3d perpendicular = f - b * e;
  const double discriminant = sphere.radius * sphere.radius - perpendicular.squaredNorm();
  if (discriminant < 0) return std::nullopt;
  const double q = -b - std::copysign(std::sqrt(discriminant), b);
  const double c = (f.norm() - sphere.radius) * (f.norm() + sphere.radius);
  double t0 = q != 0 ? c / q : 0.0;
  double t1 = q;
  if (t0 > t1) std::swap(t0, t1);
  for (const double t_unit : {t0, t1}) {
    const double t = t_unit / length;
    if (t > t_min && t < t_max) return t;
  }
  return std::nullopt;
}

TriangleMesh TessellateSphere(const SceneSphere& sphere) {
  // Triangles of a latitude-longitude grid with angular step a deviate from the sphere by about r a² / 4.
  const double step = 2.0 * std::sqrt(kSphereChordErrorMm / sphere.radius);
  const int stacks = std::max(8, static_cast<int>(std::ceil(kPi / step)));
  const int slices = 2 * stacks;
  TriangleMesh mesh;
  mesh.vertices.push_back(sphere.center - sphere.radius * Eigen::Vector3d::UnitY());
  for (int i = 1; i < stacks; ++i) {
    const double polar = kPi * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double azimuth = 2 * kPi * j / slices;
      mesh.vertices.push_back(sphere.center + sphere.radius * Eigen::Vector3d(std::sin(polar) * std::cos(azimuth),
                                                                               -std::cos(polar),
                                                                               std::sin(polar) * std::sin(azimuth)));
    }
  }
  mesh.vertices.push_back(sphere.center + sphere.radius * Eigen::Vector3d::UnitY());
  const int south = static_cast<int>(mesh.vertices.size()) - 1;
  const auto ring = [slices](int i, int j) { return 1 + (i - 1) * slices + (j % slices); };
  // Winding: counter-clockwise seen from outside (checked by the outward normal below).
  for (int j = 0; j < slices; ++j) {
    mesh.faces.emplace_back(0, ring(1, j + 1), ring(1, j));
    mesh.faces.emplace_back(south, ring(stacks - 1, j), ring(stacks - 1, j + 1));
  }
  for (int i = 1; i + 1 < stacks; ++i) {
    for (int j = 0; j < slices; ++j) {
      mesh.faces.emplace_back(ring(i, j), ring(i, j + 1), ring(i + 1, j + 1));
      mesh.faces.emplace_back(ring(i, j), ring(i + 1, j + 1), ring(i + 1, j));
    }
  }
  // Orient every face outward (the grid's handedness is easy to get wrong; this makes it certain).
  for (Eigen::Vector3i& face : mesh.faces) {
    const Eigen::Vector3d& a = mesh.vertices[face[0]];
    const Eigen::Vector3d normal = (mesh.vertices[face[1]] - a).cross(mesh.vertices[face[2]] - a);
    if (normal.dot(a - sphere.center) < 0) std::swap(face[1], face[2]);
  }
  return mesh;
}

}  // namespace

SceneFace MakeFace(const std::vector<Eigen::Vector3d>& corners, int surface_id, double albedo) {
  STRIA_CHECK_GE(corners.size(), 3u);
  SceneFace face;
  face.corners = corners;
  face.surface_id = surface_id;
  face.albedo = albedo;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  const size_t n = corners.size();
  for (size_t i = 0; i < n; ++i) normal += corners[i].cross(corners[(i + 1) % n]);  // Newell's method
  STRIA_CHECK_GT(normal.norm(), 0.0) << "degenerate face";
  face.normal = normal.normalized();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& corner : corners) centroid += corner;
  centroid /= static_cast<double>(n);
  face.offset = face.normal.dot(centroid);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d inward = face.normal.cross(corners[(i + 1) % n] - corners[i]).normalized();
    face.edge_normals.push_back(inward);
    face.edge_offsets.push_back(inward.dot(corners[i]));
  }
  face.centroid = centroid;
  face.inner_radius_mm = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < n; ++i) {
    face.inner_radius_mm = std::min(face.inner_radius_mm, face.edge_normals[i].dot(centroid) - face.edge_offsets[i]);
    face.outer_radius_mm = std::max(face.outer_radius_mm, (corners[i] - centroid).norm());
  }
  face.inner_radius_mm = std::max(face.inner_radius_mm, 0.0);
  return face;
}

std::optional<SceneHit> Scene::Intersect(const Ray& ray, double t_min, double t_max) const {
  std::optional<SceneHit> best;
  double closest = t_max;
  for (const SceneFace& face : faces) {
    const std::optional<double> t = IntersectFace(face, ray, t_min, closest);
    if (!t) continue;
    closest = *t;
    const Eigen::Vector3d point = ray.origin + *t * ray.direction;
    best = SceneHit{*t, point, face.normal, face.surface_id, face.albedo_at ? face.albedo_at(point) : face.albedo};
  }
  for (const SceneSphere& sphere : spheres) {
    const std::optional<double> t = IntersectSphere(sphere, ray, t_min, closest);
    if (!t) continue;
    closest = *t;
    const Eigen::Vector3d point = ray.origin + *t * ray.direction;
    best = SceneHit{*t, point, (point - sphere.center).normalized(), sphere.surface_id, sphere.albedo};
  }
  if (mesh_bvh) {
    // A rigid map keeps the ray's parameter t, so the hit's t and point are the same in both frames.
    const Ray local =
        mesh_bvh_moved ? Ray{mesh_bvh_from_scene * ray.origin, mesh_bvh_from_scene.rotation * ray.direction} : ray;
    if (const std::optional<TriangleHit> hit = mesh_bvh->Intersect(local, t_min, closest)) {
      const Eigen::Vector3d normal = mesh_bvh_moved
                                         ? Eigen::Vector3d(mesh_bvh_from_scene.rotation.transpose() *
                                                           mesh_bvh->FaceNormal(hit->triangle))
                                         : mesh_bvh->FaceNormal(hit->triangle);
      best = SceneHit{hit->t, ray.origin + hit->t * ray.direction, normal, mesh_surface_id, mesh_albedo};
    }
  }
  if (best && best->normal.dot(ray.direction) > 0) best->normal = -best->normal;
  return best;
}

bool Scene::Occluded(const Ray& ray, double t_min, double t_max) const {
  for (const SceneFace& face : faces) {
    if (IntersectFace(face, ray, t_min, t_max)) return true;
  }
  for (const SceneSphere& sphere : spheres) {
    if (IntersectSphere(sphere, ray, t_min, t_max)) return true;
  }
  if (!mesh_bvh) return false;
  if (!mesh_bvh_moved) return mesh_bvh->Occluded(ray, t_min, t_max);
  return mesh_bvh->Occluded(Ray{mesh_bvh_from_scene * ray.origin, mesh_bvh_from_scene.rotation * ray.direction},
                            t_min, t_max);
}

std::vector<ScenePrimitive> Scene::Primitives() const {
  std::vector<ScenePrimitive> primitives;
  for (const SceneFace& face : faces) {
    ScenePrimitive primitive;
    primitive.kind = "plane";
    primitive.normal = face.normal;
    primitive.offset = face.offset;
    primitive.surface_id = face.surface_id;
    primitives.push_back(primitive);
  }
  for (const SceneSphere& sphere : spheres) {
    ScenePrimitive primitive;
    primitive.kind = "sphere";
    primitive.center = sphere.center;
    primitive.radius = sphere.radius;
    primitive.surface_id = sphere.surface_id;
    primitives.push_back(primitive);
  }
  std::sort(primitives.begin(), primitives.end(),
            [](const ScenePrimitive& a, const ScenePrimitive& b) { return a.surface_id < b.surface_id; });
  return primitives;
}

TriangleMesh Scene::Tessellate() const {
  TriangleMesh out = mesh;
  for (const SceneSphere& sphere : spheres) out.Append(TessellateSphere(sphere));
  for (const SceneFace& face : faces) {
    TriangleMesh polygon;
    polygon.vertices = face.corners;
    for (int i = 1; i + 1 < static_cast<int>(face.corners.size()); ++i) polygon.faces.emplace_back(0, i, i + 1);
    out.Append(polygon);
  }
  return out;
}

Scene BuildScene(const SimSceneOptions& options) {
  Scene scene;
  scene.name = options.name;
  const std::string& name = options.name;
  if (name == "plane") {
    AddPlane(options, &scene);
  } else if (name == "step") {
    AddStep(options, &scene);
  } else if (name == "vgroove") {
    AddGroove(options, &scene);
  } else if (name == "sphere") {
    SceneSphere sphere;
    sphere.center = Eigen::Vector3d(0, 0, options.distance_mm);
    sphere.radius = options.size_mm > 0 ? options.size_mm : kDefaultSphereRadiusMm;
    sphere.surface_id = 1;
    sphere.albedo = options.albedo;
    scene.spheres.push_back(sphere);
  } else if (name == "bar") {
    AddBar(options, &scene);
  } else if (name == "box") {
    AddBox(options, &scene);
  } else if (name == "board") {
    if (options.board_marker_mm > 0) {
      AddCharucoBoard(options, &scene);
    } else {
      AddBoard(options, &scene);
    }
  } else if (name == "bunny" || name == "mesh") {
    AddMesh(options, &scene);
  } else {
    STRIA_CHECK(false) << "unknown scene " << name << " (options not checked)";
  }
  const bool object = name == "sphere" || name == "box" || name == "bunny" || name == "mesh";
  if (name == "bar") AddBackdrop(options, &scene);  // an occluder needs something to occlude
  // The hierarchy is built over the mesh before the turntable turns it (the same in every view) and the rays are
  // carried into that frame: the hits differ from a hierarchy over the turned mesh only in the last bits of
  // t and the normal (the triangles' coordinates are rounded in another frame).
  TriangleMesh unturned_mesh;
  if (object && options.turntable && !options.object_hidden) unturned_mesh = scene.mesh;
  Rigid3d turned;
  if (object && options.turntable) turned = AddTurntable(options, &scene);
  if (object && options.turntable && options.object_hidden) {  // keep only the disc (the last face)
    const SceneFace disc = scene.faces.back();
    scene.faces.assign(1, disc);
    scene.spheres.clear();
    scene.mesh = TriangleMesh();
  }
  if (object && options.backdrop) AddBackdrop(options, &scene);
  if (!scene.mesh.faces.empty()) {
    if (object && options.turntable) {
      scene.mesh_bvh = SharedBvh(unturned_mesh);
      scene.mesh_bvh_from_scene = Inverse(turned);
      scene.mesh_bvh_moved = true;
    } else {
      scene.mesh_bvh = SharedBvh(scene.mesh);
    }
  }
  return scene;
}

}  // namespace stria
