#include "fuse/fuse_test_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "geometry/rigid3.h"
#include "sim/sim_rig.h"
#include "util/error.h"
#include "util/file_util.h"

namespace stria {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr const char* kBunnyPath = "/usr/share/glmark2/models/bunny.obj";

void WriteMeshObjPlain(const std::string& path, const TriangleMesh& mesh) {
  std::string text;
  char line[128];
  for (const Eigen::Vector3d& v : mesh.vertices) {
    std::snprintf(line, sizeof(line), "v %.9g %.9g %.9g\n", v.x(), v.y(), v.z());
    text += line;
  }
  for (const Eigen::Vector3i& f : mesh.faces) {
    std::snprintf(line, sizeof(line), "f %d %d %d\n", f(0) + 1, f(1) + 1, f(2) + 1);
    text += line;
  }
  WriteFileAtomic(path, text);
}

}  // namespace

TurntableScene MakeTurntableScene(const TurntableSceneOptions& options) {
  STRIA_CHECK(!options.work_folder.empty());
  MakeDirectories(options.work_folder);
  TurntableScene scene;
  scene.rig = options.rig_scale == 1.0 ? DefaultSimCalibration() : ScaledSimCalibration(options.rig_scale);
  if (!options.lens_distortion) scene.rig.camera.dist = {0, 0, 0, 0, 0};
  // The bunny upright (its file is y-up, the camera y-down), centred, largest extent object_size_mm.
  TriangleMesh bunny = ReadMesh(kBunnyPath);
  bunny.Transform(Rigid3d(AxisAngle(Eigen::Vector3d::UnitX(), kPi), Eigen::Vector3d::Zero()));
  Eigen::Vector3d lo, hi;
  bunny.Bounds(&lo, &hi);
  bunny.Transform(Rigid3d(Eigen::Matrix3d::Identity(), -(lo + hi) / 2));
  bunny.Scale(options.object_size_mm / (hi - lo).maxCoeff());
  scene.object = bunny;

  const LensModel& camera = scene.rig.camera;
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Eigen::Matrix3d tilt = AxisAngle(Eigen::Vector3d::UnitX(), options.elevation_deg * kPi / 180);
  for (int i = 0; i < options.views; ++i) {
    const double angle = 2 * kPi * i / options.views;
    // The turntable turns about its y axis (up in the image is -y).
    const Eigen::Matrix3d rotation = tilt * AxisAngle(Eigen::Vector3d::UnitY(), angle);
    TriangleMesh in_camera_axes = bunny;
    in_camera_axes.Transform(Rigid3d(rotation, Eigen::Vector3d::Zero()));
    Eigen::Vector3d mlo, mhi;
    in_camera_axes.Bounds(&mlo, &mhi);
    const std::string path = options.work_folder + "/view" + std::to_string(i) + ".obj";
    WriteMeshObjPlain(path, in_camera_axes);
    SimRigOptions rig_options;
    rig_options.rig = scene.rig;
    rig_options.scene.name = "mesh";
    rig_options.scene.mesh_path = path;
    rig_options.scene.mesh_scale = 1.0;
    rig_options.scene.distance_mm = options.distance_mm;
    rig_options.photometry.supersampling = 1;
    const SimRig rig(rig_options);
    // The scene recentres the mesh on its bounding box and puts that centre at (0, 0, D).
    FuseView view;
    view.name = "view " + std::to_string(i);
    view.has_pose = true;
    view.camera_from_turntable =
        Rigid3d(rotation, Eigen::Vector3d(0, 0, options.distance_mm) - (mlo + mhi) / 2);
    const GroundTruth& truth = rig.truth();
    view.points = cv::Mat(camera.height, camera.width, CV_32FC3, cv::Scalar(nan, nan, nan));
    view.confidence = cv::Mat(camera.height, camera.width, CV_32FC1, cv::Scalar(0));
    cv::Mat exact(camera.height, camera.width, CV_32FC3, cv::Scalar(nan, nan, nan));
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) {
        if (truth.label.at<uint8_t>(v, u) != static_cast<uint8_t>(TruthLabel::kLit)) continue;
        const double z = truth.depth.at<float>(v, u);
        Eigen::Vector3d ray;
        if (!std::isfinite(z) || !camera.Unproject(Eigen::Vector2d(u, v), &ray)) continue;
        const Eigen::Vector3d point = z * ray;
        const Eigen::Vector3d noisy = point + options.depth_noise_mm * noise(rng) * point.normalized();
        exact.at<cv::Vec3f>(v, u) = cv::Vec3f(point.x(), point.y(), point.z());
        view.points.at<cv::Vec3f>(v, u) = cv::Vec3f(noisy.x(), noisy.y(), noisy.z());
        view.confidence.at<float>(v, u) = 1.0f;
      }
    }
    scene.views.push_back(view);
    scene.truth_points.push_back(exact);
  }
  return scene;
}

ModelScore ScoreModel(const TriangleMesh& model, const TurntableScene& scene, double tau_mm, double observed_mm,
                      int truth_samples, const std::vector<uint8_t>* vertex_observed) {
  ModelScore score;
  const std::vector<Eigen::Vector3d> truth = SampleMeshSurface(scene.object, truth_samples, 11);
  // The noiseless input points in the turntable frame, and which truth samples they observe.
  std::vector<Eigen::Vector3d> seen;
  for (size_t i = 0; i < scene.views.size(); ++i) {
    const Rigid3d turntable_from_camera = Inverse(scene.views[i].camera_from_turntable);
    const cv::Mat& points = scene.truth_points[i];
    for (int v = 0; v < points.rows; ++v) {
      for (int u = 0; u < points.cols; ++u) {
        const cv::Vec3f& p = points.at<cv::Vec3f>(v, u);
        if (std::isfinite(p[2])) seen.push_back(turntable_from_camera * Eigen::Vector3d(p[0], p[1], p[2]));
      }
    }
  }
  const std::vector<double> to_seen = NearestPointDistances(truth, seen);
  std::vector<Eigen::Vector3d> observed;
  for (size_t n = 0; n < truth.size(); ++n) {
    if (to_seen[n] <= observed_mm) observed.push_back(truth[n]);
  }
  score.observed_fraction = static_cast<double>(observed.size()) / truth.size();
  // Completeness and recall: observed truth -> model.
  const std::vector<double> truth_to_model = PointToMeshDistances(observed, model);
  double sum = 0;
  int within = 0;
  for (double d : truth_to_model) {
    sum += d;
    within += d <= tau_mm;
  }
  score.completeness_mm = observed.empty() ? 0 : sum / observed.size();
  score.recall = observed.empty() ? 0 : static_cast<double>(within) / observed.size();
  // Accuracy and precision: model vertices whose nearest truth sample is observed -> truth mesh.
  // At most 30 000 vertices, evenly strided (the extraction's order is spatial, so this thins evenly; the mean
  // distance over 30 000 is steady to well below the tolerances, and the exact point-to-mesh search is costly).
  std::vector<Eigen::Vector3d> vertices, fill;
  std::vector<Eigen::Vector3d> on_observed;
#if defined(STRIA_SANITIZED_BUILD)
  constexpr size_t kMaxScoredVertices = 12000;  // the sanitizer pass's time budget (docs/fusion.md)
#else
  constexpr size_t kMaxScoredVertices = 30000;
#endif
  const size_t stride = std::max<size_t>(1, model.vertices.size() / kMaxScoredVertices);
  int64_t measured_count = 0;
  for (size_t n = 0; n < model.vertices.size(); n += stride) {
    if (!vertex_observed) {
      vertices.push_back(model.vertices[n]);
    } else if ((*vertex_observed)[n]) {
      on_observed.push_back(model.vertices[n]);
      ++measured_count;
    } else {
      fill.push_back(model.vertices[n]);
    }
  }
  if (vertex_observed) {
    score.measured_vertex_fraction = static_cast<double>(measured_count) / (on_observed.size() + fill.size());
    if (!fill.empty()) {
      const std::vector<double> d = PointToMeshDistances(fill, scene.object);
      double total = 0;
      for (double x : d) total += x;
      score.fill_accuracy_mm = total / d.size();
    }
  } else {
    const std::vector<double> model_to_observed = NearestPointDistances(vertices, observed);
    const std::vector<double> model_to_truth = NearestPointDistances(vertices, truth);
    for (size_t n = 0; n < vertices.size(); ++n) {
      if (model_to_observed[n] <= model_to_truth[n] + 1e-9) on_observed.push_back(vertices[n]);
    }
  }
  const std::vector<double> accuracy = PointToMeshDistances(on_observed, scene.object);
  sum = 0;
  within = 0;
  for (double d : accuracy) {
    sum += d;
    within += d <= tau_mm;
  }
  score.accuracy_mm = on_observed.empty() ? 0 : sum / on_observed.size();
  if (!accuracy.empty()) {
    std::vector<double> sorted = accuracy;
    std::sort(sorted.begin(), sorted.end());
    score.accuracy_median_mm = sorted[sorted.size() / 2];
    score.accuracy_p90_mm = sorted[sorted.size() * 9 / 10];
  }
  score.precision = on_observed.empty() ? 0 : static_cast<double>(within) / on_observed.size();
  score.fscore = score.precision + score.recall > 0
                     ? 2 * score.precision * score.recall / (score.precision + score.recall)
                     : 0;
  return score;
}

}  // namespace stria
