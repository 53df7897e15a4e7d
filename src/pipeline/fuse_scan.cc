#include "pipeline/fuse_scan.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>

#include "capture/session.h"
#include "geometry/calibration.h"
#include "geometry/turntable.h"
#include "pipeline/turntable_scan.h"
#include "sim/ground_truth.h"
#include "triangulate/triangulate.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/json_writer.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

namespace fs = std::filesystem;

bool IsFile(const fs::path& path) {
  std::error_code error;
  return fs::is_regular_file(path, error);
}

void AddDistance(JsonWriter* json, const std::string& key, const DistanceSummary& d) {
  json->BeginObject(key).Add("count", d.count).Add("mean_mm", d.mean_mm).Add("within_tau", d.within_tau);
  json->EndObject();
}

// Mean distance of area-uniform samples of `part` (a subset of the model's faces) to the truth, capped like
// EvaluateModel's.
DistanceSummary ModelToTruth(const TriangleMesh& part, const TriangleIndex& truth,
                             const ModelEvaluationOptions& options) {
  const std::vector<Eigen::Vector3d> samples = SampleSurface(part, options.sample_spacing_mm, options.seed);
  DistanceSummary summary;
  summary.count = static_cast<int64_t>(samples.size());
  if (samples.empty()) {
    summary.mean_mm = summary.within_tau = std::numeric_limits<double>::quiet_NaN();
    return summary;
  }
  double sum = 0;
  int64_t within = 0;
  for (const Eigen::Vector3d& sample : samples) {
    const double d = truth.Distance(sample, options.max_distance_mm);
    const double capped = d >= 0 ? d : options.max_distance_mm;
    sum += capped;
    within += capped <= options.tau_mm;
  }
  summary.mean_mm = sum / static_cast<double>(summary.count);
  summary.within_tau = static_cast<double>(within) / static_cast<double>(summary.count);
  return summary;
}

void WriteReport(const std::string& path, const FuseScanSummary& s, const FuseScanOptions& options) {
  JsonWriter json;
  json.BeginObject();
  json.Add("session", s.session).Add("reconstruction", s.reconstruction);
  json.BeginArray("views");
  for (const int v : s.views) json.AddElement(v);
  json.EndArray();
  json.Add("carved", s.carved);
  json.Add("voxel_mm", options.fuse.tsdf.voxel_mm);
  json.Add("mesh_faces", static_cast<int64_t>(s.fuse.mesh.faces.size()));
  json.Add("watertight_manifold", s.fuse.topology.watertight_manifold());
  if (s.has_truth) {
    json.BeginObject("truth");
    json.Add("tau_mm", options.evaluation.tau_mm);
    AddDistance(&json, "accuracy", s.metrics.accuracy);
    AddDistance(&json, "accuracy_observed", s.metrics.accuracy_observed);
    AddDistance(&json, "accuracy_measured", s.accuracy_measured);
    AddDistance(&json, "accuracy_fill", s.accuracy_fill);
    AddDistance(&json, "completeness", s.metrics.completeness);
    AddDistance(&json, "completeness_observed", s.metrics.completeness_observed);
    AddDistance(&json, "completeness_unobserved", s.metrics.completeness_unobserved);
    json.Add("chamfer_mm", s.metrics.chamfer_mm).Add("fscore", s.metrics.fscore);
    json.Add("fscore_observed", s.metrics.fscore_observed);
    json.BeginObject("error_pictures");  // files in the output folder, by their stem
    for (const std::string& picture : s.error_pictures) {
      json.Add(fs::path(picture).stem().string(), fs::path(picture).filename().string());
    }
    json.EndObject();
    json.EndObject();
  }
  json.Add("seconds_total", s.seconds_total);
  json.EndObject();
  WriteFileAtomic(path, json.str());
}

}  // namespace

std::string FuseScanOptions::Check() const {
  std::string violation = fuse.Check();
  if (!violation.empty()) return violation;
  STRIA_CHECK_OPTION_GT(box_radius_mm, 0.0);
  STRIA_CHECK_OPTION_GT(box_height_mm, 0.0);
  STRIA_CHECK_OPTION_GE(plate_clearance_mm, 0.0);
  STRIA_CHECK_OPTION_GE(support_band_mm, 0.0);
  STRIA_CHECK_OPTION_GE(perturb_deg, 0.0);
  STRIA_CHECK_OPTION_GE(perturb_mm, 0.0);
  violation = error_map.Check();
  if (!violation.empty()) return violation;
  return evaluation.Check();
}

std::string FuseScanSummary::BriefReport() const {
  std::ostringstream out;
  out << "fused " << views.size() << " views" << (carved ? " inside the carve" : " (no carve)") << "\n"
      << fuse.BriefReport();
  if (has_truth) {
    char line[320];
    std::snprintf(line, sizeof(line),
                  "against truth (observed parts): accuracy %.4f mm, completeness %.4f mm, F %.4f; all: accuracy "
                  "%.4f mm, completeness %.4f mm, F %.4f, chamfer %.4f mm\n",
                  metrics.accuracy_observed.mean_mm, metrics.completeness_observed.mean_mm, metrics.fscore_observed,
                  metrics.accuracy.mean_mm, metrics.completeness.mean_mm, metrics.fscore, metrics.chamfer_mm);
    out << line;
    std::snprintf(line, sizeof(line), "measured surface: accuracy %.4f mm (%.0f %% of the model's area); hole "
                  "filling: accuracy %.3f mm\n", accuracy_measured.mean_mm,
                  100.0 * static_cast<double>(accuracy_measured.count) /
                      static_cast<double>(std::max<int64_t>(1, accuracy_measured.count + accuracy_fill.count)),
                  accuracy_fill.mean_mm);
    out << line;
  }
  char line[256];
  std::snprintf(line, sizeof(line), "%.1f s; written to %s: mesh.ply mesh.stl mesh.obj cloud.ply cloud.pcd fuse.json "
                "report.json", seconds_total, out_folder.c_str());
  out << line;
  if (!error_pictures.empty()) out << " error.ply error_view0..3.png error_top.png";
  return out.str();
}

FuseScanSummary FuseScan(const std::string& path, const std::string& out_folder, const FuseScanOptions& options) {
  ThrowIfInvalid(options, "FuseScanOptions");
  const auto start = std::chrono::steady_clock::now();
  FuseScanSummary summary;
  summary.out_folder = out_folder;
  const TurntableScan scan = OpenTurntableScan(path, options.reconstruction, options.reconstruct);
  const fs::path session_folder = scan.session_folder;
  const SessionManifest& manifest = scan.manifest;
  const RigCalibration& rig = scan.rig;
  summary.session = scan.session_folder;
  summary.reconstruction = scan.reconstruction;
  const cv::Mat rays = CachedCameraRayTable(rig.camera);

  // Each view's depth and confidence, and its organised points.
  LogHeading("fuse: views of " + scan.session_folder);
  std::vector<FuseView> views;
  std::vector<CarveView> carve_views;
  // The poses fusion starts from: the session's, or with perturb_deg / perturb_mm a perturbed turntable's.
  const bool perturbed = options.perturb_deg > 0 || options.perturb_mm > 0;
  const PerturbedTurntable start_turntable =
      PerturbTurntable(scan.axis, static_cast<int>(scan.views.size()), options.perturb_deg, options.perturb_mm,
                       options.perturb_seed);
  for (size_t index = 0; index < scan.views.size(); ++index) {
    const TurntableView& turntable_view = scan.views[index];
    const int k = turntable_view.view;
    const fs::path view_folder = turntable_view.folder;
    const cv::Mat& depth = turntable_view.depth;
    FuseView view;
    view.name = "view " + std::to_string(k) + " (" + view_folder.string() + ")";
    view.has_pose = true;
    view.camera_from_turntable = turntable_view.camera_from_turntable;
    if (perturbed) {
      view.camera_from_turntable =
          CameraFromTurntable(start_turntable.axis,
                              turntable_view.turntable_deg + start_turntable.angle_error_deg[index]);
    }
    const float nan = std::numeric_limits<float>::quiet_NaN();
    view.points = cv::Mat(depth.size(), CV_32FC3, cv::Scalar(nan, nan, nan));
    for (int y = 0; y < depth.rows; ++y) {
      for (int x = 0; x < depth.cols; ++x) {
        const float z = depth.at<float>(y, x);
        const cv::Vec2f& ray = rays.at<cv::Vec2f>(y, x);
        if (std::isfinite(z) && std::isfinite(ray[0])) view.points.at<cv::Vec3f>(y, x) = cv::Vec3f(ray[0] * z, ray[1] * z, z);
      }
    }
    const fs::path confidence_path = view_folder / "confidence.tiff";
    if (IsFile(confidence_path)) {
      view.confidence = ReadImage(confidence_path.string());
      if (view.confidence.type() != CV_32FC1 || view.confidence.size() != depth.size()) {
        ThrowInputError(confidence_path.string(), "is not a float32 map of the camera's size",
                        "Reconstruct the view again");
      }
      view.confidence = view.confidence.clone();
      for (int y = 0; y < depth.rows; ++y) {
        for (int x = 0; x < depth.cols; ++x) {
          float& c = view.confidence.at<float>(y, x);
          if (!std::isfinite(c)) c = 0.0f;
        }
      }
    }
    views.push_back(view);
    carve_views.push_back({k, view.camera_from_turntable, depth, cv::Mat(), cv::Mat()});
    summary.views.push_back(k);
  }

  // The working box, and the carve over it.
  const double bottom = (manifest.turntable.has_plate ? manifest.turntable.plate_z_mm : -options.box_height_mm / 2);
  const Eigen::Vector3d box_min(-options.box_radius_mm, -options.box_radius_mm, bottom + options.plate_clearance_mm);
  const Eigen::Vector3d box_max(options.box_radius_mm, options.box_radius_mm, bottom + options.box_height_mm);
  FuseOptions fuse = options.fuse;
  fuse.box_min = box_min;
  fuse.box_max = box_max;
  if (manifest.turntable.has_plate) fuse.tsdf.support_band_mm = options.support_band_mm;
  // The carve is made from the poses the registration settled on (the same as the TSDF's), after it.
  CarveOctree octree;
  CarveFromPoses carve_from_poses;
  if (options.use_carve && !options.skip_carve) {
    carve_from_poses = [&](const std::vector<Rigid3d>& camera_from_turntable) -> CarveContains {
      LogHeading("fuse: carve");
      for (size_t i = 0; i < carve_views.size(); ++i) carve_views[i].camera_from_turntable = camera_from_turntable[i];
      CarveOptions carve = options.carve;
      carve.box_min_mm = Eigen::Vector3d(box_min.x(), box_min.y(), bottom);
      carve.box_max_mm = box_max;
      octree = CarveWithOctree(rig, carve_views, carve, &summary.carve_stats);
      summary.carved = true;
      return [&octree](const Eigen::Vector3d& point) { return octree.StateAt(point) == VoxelState::kUnknown; };
    };
  }
  summary.fuse = Fuse(rig.camera, views, fuse, {}, carve_from_poses);
  MakeDirectories(out_folder);
  WriteFuseOutputs(out_folder, summary.fuse);

  const fs::path object = session_folder / manifest.ground_truth / "object.ply";
  if (options.evaluate && !manifest.ground_truth.empty() && IsFile(object)) {
    LogHeading("fuse: evaluate against " + object.string());
    const TriangleMesh truth = ReadMesh(object.string());
    std::vector<TruthView> truth_views;
    for (size_t i = 0; i < summary.views.size(); ++i) {
      const fs::path folder = session_folder / manifest.ground_truth / ("view_" + std::to_string(summary.views[i]));
      if (!fs::is_directory(folder)) continue;
      const GroundTruth view_truth = ReadGroundTruth(folder.string());
      // The session's poses (not perturbed ones): what the truth's depth maps were seen from.
      truth_views.push_back({scan.views[i].camera_from_turntable, view_truth.depth, view_truth.label});
    }
    const std::vector<uint8_t> observed =
        ObservedSamples(TruthSamples(truth, options.evaluation), rig.camera, truth_views);
    summary.metrics = EvaluateModel(summary.fuse.mesh, truth, observed, options.evaluation);
    const TriangleMesh& mesh = summary.fuse.mesh;
    if (summary.fuse.vertex_observed.size() == mesh.vertices.size()) {
      TriangleMesh measured, fill;
      for (const Eigen::Vector3i& face : mesh.faces) {
        const bool on_measured = summary.fuse.vertex_observed[static_cast<size_t>(face[0])] &&
                                 summary.fuse.vertex_observed[static_cast<size_t>(face[1])] &&
                                 summary.fuse.vertex_observed[static_cast<size_t>(face[2])];
        (on_measured ? measured : fill).faces.push_back(face);
      }
      measured.vertices = fill.vertices = mesh.vertices;
      const TriangleIndex truth_surface(truth);
      summary.accuracy_measured = ModelToTruth(measured, truth_surface, options.evaluation);
      summary.accuracy_fill = ModelToTruth(fill, truth_surface, options.evaluation);
    }
    summary.has_truth = true;
    if (options.error_pictures) {
      // The turntable frame's z is the axis (the working box above stands on the plate).
      const ErrorMap map = ComputeErrorMap(summary.fuse.mesh, truth, options.error_map);
      summary.error_pictures = WriteErrorPictures((fs::path(out_folder) / "error").string(), summary.fuse.mesh, map,
                                                  Eigen::Vector3d::UnitZ(), options.error_map);
    }
  }
  summary.seconds_total = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  WriteReport((fs::path(out_folder) / "report.json").string(), summary, options);
  return summary;
}

}  // namespace stria
