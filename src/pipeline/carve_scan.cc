#include "pipeline/carve_scan.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "capture/session.h"
#include "geometry/calibration.h"
#include "geometry/turntable.h"
#include "pipeline/turntable_scan.h"
#include "sim/ground_truth.h"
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

void WriteCarveReport(const std::string& path, const CarveScanSummary& s) {
  JsonWriter json;
  json.BeginObject();
  json.Add("session", s.session).Add("reconstruction", s.reconstruction);
  json.BeginArray("views");
  for (const int v : s.views) json.AddElement(v);
  json.EndArray();
  json.BeginArray("views_without_points");
  for (const int v : s.views_without_points) json.AddElement(v);
  json.EndArray();
  json.BeginObject("box_min_mm").Add("x", s.carve.box_min_mm.x()).Add("y", s.carve.box_min_mm.y());
  json.Add("z", s.carve.box_min_mm.z()).EndObject();
  json.BeginObject("box_max_mm").Add("x", s.carve.box_max_mm.x()).Add("y", s.carve.box_max_mm.y());
  json.Add("z", s.carve.box_max_mm.z()).EndObject();
  json.Add("voxel_mm", s.carve.voxel_mm).Add("margin_mm", s.carve.margin_mm).Add("dilate_px", s.carve.dilate_px);
  json.Add("use_projector", s.carve.use_projector);
  json.Add("shadow_carving", s.carve.shadow_carving);
  if (s.carve.shadow_carving) {
    json.Add("shadow_passes", s.carve.shadow_passes).Add("shadow_pixels", s.stats.shadow_pixels);
    json.Add("shadow_carving_pixels", s.stats.shadow_carving_pixels);
  }
  json.Add("decoded_pixels", s.stats.decoded_pixels);
  json.Add("empty_scene_patterns", s.empty_scene_patterns).Add("background_pixels", s.stats.background_pixels);
  json.Add("octree_nodes", s.stats.nodes).Add("octree_leaves", s.stats.leaves);
  json.Add("carve_voxels", s.stats.unknown_voxels).Add("carve_volume_mm3", s.stats.unknown_volume_mm3);
  json.Add("memory_bytes", s.stats.memory_bytes);
  json.Add("surface_triangles", s.surface_triangles);
  if (s.has_truth) {
    json.BeginObject("truth");
    json.Add("surface_samples", s.metrics.truth_samples).Add("samples_outside", s.metrics.samples_outside);
    json.Add("containment", s.metrics.containment).Add("iou", s.metrics.iou);
    json.Add("solid_volume_mm3", s.metrics.solid_volume_mm3);
    json.EndObject();
  }
  json.BeginObject("seconds");
  json.Add("evidence", s.stats.seconds_evidence).Add("carve", s.stats.seconds_carve);
  json.Add("shadow", s.stats.seconds_shadow).Add("total", s.seconds_total);
  json.EndObject();
  json.EndObject();
  WriteFileAtomic(path, json.str());
}

}  // namespace

std::string CarveScanOptions::Check() const {
  if (!auto_box) {
    const std::string violation = carve.Check();
    if (!violation.empty()) return violation;
  }
  STRIA_CHECK_OPTION_GT(box_radius_mm, 0.0);
  STRIA_CHECK_OPTION_GT(box_height_mm, 0.0);
  STRIA_CHECK_OPTION_GT(sample_spacing_mm, 0.0);
  if (use_empty_scene) {
    const std::string violation = empty_scene.Check();
    if (!violation.empty()) return "empty_scene: " + violation;
  }
  if (carve.shadow_carving) {
    const std::string violation = shadow.Check();
    if (!violation.empty()) return "shadow: " + violation;
  }
  return "";
}

std::string CarveScanSummary::BriefReport() const {
  std::ostringstream out;
  char line[256];
  std::snprintf(line, sizeof(line), "carve of %zu views at %.2f mm voxels: %lld voxels (%.1f cm3), %lld octree nodes",
                views.size(), carve.voxel_mm, static_cast<long long>(stats.unknown_voxels),
                stats.unknown_volume_mm3 / 1000, static_cast<long long>(stats.nodes));
  out << line;
  if (!views_without_points.empty()) out << "\n  " << views_without_points.size() << " views had no points";
  if (empty_scene_patterns > 0) {
    std::snprintf(line, sizeof(line),
                  "\n  empty scene (%d frames): %lld background pixels carve their ray through the box",
                  empty_scene_patterns, static_cast<long long>(stats.background_pixels));
    out << line;
  }
  if (carve.shadow_carving) {
    std::snprintf(line, sizeof(line), "\n  shadow carving (%d passes): %lld shadow pixels, %lld carve further",
                  carve.shadow_passes, static_cast<long long>(stats.shadow_pixels),
                  static_cast<long long>(stats.shadow_carving_pixels));
    out << line;
  }
  if (has_truth) {
    std::snprintf(line, sizeof(line),
                  "\n  against truth: containment %.4f %% (%lld of %lld surface samples outside), IoU %.4f",
                  100 * metrics.containment, static_cast<long long>(metrics.samples_outside),
                  static_cast<long long>(metrics.truth_samples), metrics.iou);
    out << line;
  }
  std::snprintf(line, sizeof(line),
                "\n  %.2f s (evidence %.2f s, octree %.2f s); written to %s: carve.ply, report.json",
                seconds_total, stats.seconds_evidence, stats.seconds_carve, out_folder.c_str());
  out << line;
  return out.str();
}

CarveScanSummary CarveScan(const std::string& path, const std::string& out_folder, const CarveScanOptions& options) {
  ThrowIfInvalid(options, "CarveScanOptions");
  const auto start = std::chrono::steady_clock::now();
  CarveScanSummary summary;
  summary.out_folder = out_folder;
  LogHeading("carve");
  const TurntableScan scan = OpenTurntableScan(path, options.reconstruction, options.reconstruct);
  const fs::path session_folder = scan.session_folder;
  const SessionManifest& manifest = scan.manifest;
  const RigCalibration& rig = scan.rig;
  summary.session = scan.session_folder;
  summary.reconstruction = scan.reconstruction;

  CarveOptions carve = options.carve;
  if (options.auto_box) {
    const double bottom = manifest.turntable.has_plate ? manifest.turntable.plate_z_mm : -options.box_height_mm / 2;
    carve.box_min_mm = Eigen::Vector3d(-options.box_radius_mm, -options.box_radius_mm, bottom);
    carve.box_max_mm = Eigen::Vector3d(options.box_radius_mm, options.box_radius_mm, bottom + options.box_height_mm);
  }
  summary.carve = carve;
  ThrowIfInvalid(carve, "CarveOptions");

  std::vector<CarveView> views;
  for (const TurntableView& view : scan.views) {
    (view.decoded_pixels > 0 ? summary.views : summary.views_without_points).push_back(view.view);
    views.push_back({view.view, view.camera_from_turntable, view.depth, cv::Mat(), cv::Mat()});
  }

  int white = -1, black = -1;
  const int num_patterns = NumPatterns(manifest.patterns);
  for (int i = 0; i < num_patterns; ++i) {
    const std::string name = PatternName(manifest.patterns, i);
    if (name == "white") white = i;
    if (name == "black") black = i;
  }
  if (options.use_empty_scene && !manifest.empty_scene.empty()) {
    LogHeading("empty scene");
    const Session session = Session::Open(session_folder.string());
    const std::vector<cv::Mat> empty = session.ReadEmptyScene();
    for (const cv::Mat& frame : empty) summary.empty_scene_patterns += frame.empty() ? 0 : 1;
    Progress progress("Comparing views with the empty scene", static_cast<int64_t>(views.size()));
    for (size_t k = 0; k < views.size(); ++k) {
      const std::string where = session_folder.string() + " view " + std::to_string(views[k].view);
      views[k].background =
          EmptySceneBackground(session.ReadView(views[k].view), empty, white, black, options.empty_scene, where);
      progress.Update(static_cast<int64_t>(k + 1));
    }
    progress.Finish();
  }
  if (carve.shadow_carving) {
    if (white < 0) {
      ThrowInputError(session_folder.string() + "/session.yaml",
                      "its pattern sequence has no all-white frame, which shadow carving needs",
                      "Record with a sequence that has a white frame, or carve without --shadow-carving");
    }
    const Session session = Session::Open(session_folder.string());
    Progress progress("Finding the projector's shadows", static_cast<int64_t>(views.size()));
    for (size_t k = 0; k < views.size(); ++k) {
      const std::string where = session_folder.string() + " view " + std::to_string(views[k].view);
      const std::vector<cv::Mat> frames = session.ReadView(views[k].view);
      if (static_cast<int>(frames.size()) <= std::max(white, black)) {
        ThrowInputError(where, "has fewer frames than its pattern sequence", "Record the view's whole sequence");
      }
      const cv::Mat& white_frame = frames.at(static_cast<size_t>(white));
      const cv::Mat black_frame = black >= 0 ? frames.at(static_cast<size_t>(black)) : cv::Mat();
      views[k].shadow = ProjectorShadowMask(white_frame, black_frame, views[k].depth, options.shadow, where);
      progress.Update(static_cast<int64_t>(k + 1));
    }
    progress.Finish();
  }
  const CarveOctree octree = CarveWithOctree(rig, views, carve, &summary.stats);
  const std::vector<VoxelState> states = octree.ToDense();
  MakeDirectories(out_folder);
  const TriangleMesh surface = CarveSurface(octree.grid(), states);
  summary.surface_triangles = static_cast<int64_t>(surface.faces.size());
  if (!surface.faces.empty()) WriteMeshPly((fs::path(out_folder) / "carve.ply").string(), surface);

  const fs::path object = session_folder / manifest.ground_truth / "object.ply";
  if (options.evaluate && !manifest.ground_truth.empty() && IsFile(object)) {
    LogHeading("evaluate carve");
    const TriangleMesh truth = ReadMesh(object.string());
    summary.metrics = EvaluateCarve(octree.grid(), states, SampleSurface(truth, options.sample_spacing_mm),
                                    SolidVoxels(octree.grid(), truth));
    summary.has_truth = true;
    if (summary.metrics.samples_outside > 0 && !surface.faces.empty()) {
      STRIA_LOG(Warning) << "the carve lost " << summary.metrics.samples_outside << " of "
                         << summary.metrics.truth_samples
                         << " true surface samples: raise margin_mm or dilate_px, or check the poses";
    }
  }
  summary.seconds_total = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  WriteCarveReport((fs::path(out_folder) / "report.json").string(), summary);
  if (surface.faces.empty()) {
    ThrowInputError(out_folder, "the carve is empty: every voxel of the working box was proven empty",
                    "Check that the box (--box-radius, --box-height) holds the object and that the turntable axis "
                    "is right; report.json has the figures");
  }
  return summary;
}

}  // namespace stria
