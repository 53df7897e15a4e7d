#include "fuse/fuse.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <limits>
#include <sstream>

#include "util/error.h"
#include "util/file_util.h"
#include "util/json_writer.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::string Fixed(double value, int digits) {
  char text[64];
  std::snprintf(text, sizeof(text), "%.*f", digits, value);
  return text;
}

void AddPose(JsonWriter* json, const Rigid3d& pose) {
  json->BeginArray("rotation");
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) json->AddElement(pose.rotation(r, c));
  }
  json->EndArray();
  json->BeginArray("translation_mm");
  for (int k = 0; k < 3; ++k) json->AddElement(pose.translation(k));
  json->EndArray();
}

}  // namespace

std::string FuseOptions::Check() const {
  std::string violation = filter.Check();
  if (violation.empty() && !skip_registration) violation = registration.Check();
  if (violation.empty()) violation = tsdf.Check();
  if (!violation.empty()) return violation;
  STRIA_CHECK_OPTION_GE(box_margin_mm, 0.0);
  STRIA_CHECK_OPTION_GT(cloud_leaf_mm, 0.0);
  const bool box_given = !(box_min.isZero() && box_max.isZero());
  STRIA_CHECK_OPTION(!box_given || (box_max.array() > box_min.array()).all(),
                     "box_max must exceed box_min on every axis");
  return {};
}

FuseResult Fuse(const LensModel& camera, const std::vector<FuseView>& views, const FuseOptions& options,
                const CarveContains& carve, const CarveFromPoses& carve_from_poses) {
  ThrowIfInvalid(options, "FuseOptions");
  if (views.empty()) ThrowInputError("fusion", "no views were given", "Give at least one reconstructed view");
  for (const FuseView& view : views) {
    if (!view.has_pose) {
      ThrowInputError(view.name, "has no pose (camera_from_turntable)",
                      "Record the view's turntable angle in the session, or drop the view");
    }
    if (view.points.type() != CV_32FC3 || view.points.cols != camera.width || view.points.rows != camera.height) {
      ThrowInputError(view.name,
                      "its points are not a " + std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                          " 3-channel float map like the camera's image",
                      "Reconstruct the view with the same calibration");
    }
  }
  FuseResult result;
  const bool box_given = !(options.box_min.isZero() && options.box_max.isZero());
  result.box_min = options.box_min;
  result.box_max = options.box_max;

  // 1. Filter each view (with the given box as the crop; without one, no crop and the box comes from the points).
  LogHeading("Fuse: filter " + std::to_string(views.size()) + " views");
  auto start = std::chrono::steady_clock::now();
  std::vector<FilteredView> filtered;
  filtered.reserve(views.size());
  const Eigen::Vector3d no_box_min = Eigen::Vector3d::Constant(1), no_box_max = Eigen::Vector3d::Constant(-1);
  {
    Progress progress("filter", static_cast<int64_t>(views.size()));
    for (const FuseView& view : views) {
      filtered.push_back(FilterView(view.points, view.confidence, view.camera_from_turntable,
                                    box_given ? options.box_min : no_box_min,
                                    box_given ? options.box_max : no_box_max, options.filter));
      const ViewFilterStats& stats = filtered.back().stats;
      result.view_stats.push_back(stats);
      if (stats.kept == 0) {
        ThrowInputError(view.name,
                        "no point survives filtering (" + std::to_string(stats.input_points) + " decoded, " +
                            std::to_string(stats.outside_box) + " outside the box, " + std::to_string(stats.edges) +
                            " at edges, " + std::to_string(stats.outliers) + " outliers)",
                        "Check that the view decoded (stria reconstruct) and that the object lies in the box, or "
                        "drop the view");
      }
      progress.Update(static_cast<int64_t>(filtered.size()));
    }
  }
  result.stages.push_back({"filter", SecondsSince(start)});

  // 2. Register.
  result.camera_from_turntable.clear();
  for (const FuseView& view : views) result.camera_from_turntable.push_back(view.camera_from_turntable);
  if (!options.skip_registration && views.size() > 1) {
    LogHeading("Fuse: register (point-to-plane ICP from the turntable poses)");
    start = std::chrono::steady_clock::now();
    std::vector<OrientedCloud> clouds;
    for (const FilteredView& view : filtered) clouds.push_back(view.cloud);
    result.registration = RegisterViews(clouds, result.camera_from_turntable, options.registration);
    result.camera_from_turntable = result.registration.camera_from_turntable;
    result.stages.push_back({"register", SecondsSince(start)});
  }

  // 3. The fused cloud and the box.
  start = std::chrono::steady_clock::now();
  OrientedCloud all;
  for (size_t i = 0; i < views.size(); ++i) {
    all.Append(TransformCloud(filtered[i].cloud, Inverse(result.camera_from_turntable[i])));
  }
  {
    // The volume: the filtered points' bounds plus the margin, inside the given box.
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity()), hi = -lo;
    for (const Eigen::Vector3f& p : all.points) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    result.box_min = lo.cast<double>() - Eigen::Vector3d::Constant(options.box_margin_mm);
    result.box_max = hi.cast<double>() + Eigen::Vector3d::Constant(options.box_margin_mm);
    if (box_given) {
      result.box_min = result.box_min.cwiseMax(options.box_min);
      result.box_max = result.box_max.cwiseMin(options.box_max);
    }
  }
  result.cloud = VoxelDownsample(all, options.cloud_leaf_mm);
  result.stages.push_back({"cloud", SecondsSince(start)});

  // 4. TSDF and surface, inside the carve (made here from the registered poses when the caller asks).
  const CarveContains contains = carve_from_poses ? carve_from_poses(result.camera_from_turntable) : carve;
  LogHeading("Fuse: TSDF at " + Fixed(options.tsdf.voxel_mm, 2) + " mm and surface");
  start = std::chrono::steady_clock::now();
  TsdfOptions tsdf = options.tsdf;
  // The support band is measured from the given box's bottom (the plate); the volume may start above it.
  if (box_given) tsdf.support_band_mm = std::max(0.0, tsdf.support_band_mm - (result.box_min.z() - options.box_min.z()));
  std::vector<TsdfView> tsdf_views;
  for (size_t i = 0; i < views.size(); ++i) {
    tsdf_views.push_back({filtered[i].depth, filtered[i].weight, views[i].points, filtered[i].normals,
                          result.camera_from_turntable[i]});
  }
  filtered.clear();
  result.mesh = FuseTsdf(tsdf_views, camera, result.box_min, result.box_max, tsdf, contains, &result.tsdf,
                         &result.vertex_observed);
  result.stages.push_back({"tsdf", SecondsSince(start)});
  result.topology = CheckMeshTopology(result.mesh);
  return result;
}

std::string FuseResult::BriefReport() const {
  std::ostringstream out;
  int64_t input = 0, kept = 0;
  for (const ViewFilterStats& stats : view_stats) {
    input += stats.input_points;
    kept += stats.kept;
  }
  out << "views: " << view_stats.size() << ", points decoded " << input << ", kept after filtering " << kept
      << ", fused cloud " << cloud.size() << "\n";
  if (!registration.rms_mm.empty()) {
    double worst = 0;
    for (double rms : registration.rms_mm) worst = std::max(worst, rms);
    out << "registration: worst view RMS " << Fixed(worst, 3) << " mm\n";
  }
  out << "volume: " << tsdf.voxels << " voxels (" << Fixed(tsdf.memory_mb, 0) << " MB), observed " << tsdf.observed
      << ", empty " << tsdf.empty << ", unseen " << tsdf.unseen << " (filled " << tsdf.filled << "), closed " << tsdf.closed
      << " (+" << tsdf.closed_observed << " measured), unsupported " << tsdf.unsupported << "\n";
  if (tsdf.diffused > 0) {
    out << "fill diffusion: " << tsdf.diffused << " voxels, " << tsdf.diffused_to_empty << " unseen ones outside ("
        << tsdf.diffusion_kept_inside << " kept inside for the topology), " << tsdf.diffusion_sweeps
        << " sweeps, last change " << tsdf.diffusion_last_change
        << ", " << Fixed(tsdf.diffusion_seconds, 2) << " s\n";
  }
  out << "genus 0: " << tsdf.genus_zero_dropped << " voxels of other solid parts dropped, "
      << tsdf.genus_zero_kept_inside << " outside voxels kept inside (caps of handles, cavities), "
      << Fixed(tsdf.genus_zero_seconds, 2) << " s\n";
  if (tsdf.genus_zero_kept_inside > 0) {
    out << "  (an object that really has a handle or a hole through it: fuse again with --genus-zero=false "
           "--fill-closing 2)\n";
  }
  out << "mesh: " << mesh.vertices.size() << " vertices, " << mesh.faces.size() << " faces, "
      << topology.components << " component(s), "
      << (topology.watertight_manifold() ? "watertight and manifold" : "NOT watertight/manifold") << " ("
      << topology.boundary_edges << " boundary, " << topology.non_manifold_edges << " non-manifold, "
      << topology.misoriented_edges << " misoriented edges)\n";
  out << "times:";
  for (const FuseStageTime& stage : stages) out << " " << stage.name << " " << Fixed(stage.seconds, 2) << " s";
  out << "\n";
  return out.str();
}

void WriteFuseOutputs(const std::string& folder, const FuseResult& result) {
  MakeDirectories(folder);
  WriteMeshPly(folder + "/mesh.ply", result.mesh);
  WriteMeshStl(folder + "/mesh.stl", result.mesh);
  WriteMeshObj(folder + "/mesh.obj", result.mesh, "turntable");
  WriteOrientedCloudPly(folder + "/cloud.ply", result.cloud, "turntable");
  WriteCloudPcd(folder + "/cloud.pcd", result.cloud);
  JsonWriter json;
  json.BeginObject();
  json.Add("frame", "turntable");
  json.BeginArray("box_min_mm");
  for (int k = 0; k < 3; ++k) json.AddElement(result.box_min(k));
  json.EndArray();
  json.BeginArray("box_max_mm");
  for (int k = 0; k < 3; ++k) json.AddElement(result.box_max(k));
  json.EndArray();
  json.BeginArray("views");
  for (size_t i = 0; i < result.view_stats.size(); ++i) {
    const ViewFilterStats& stats = result.view_stats[i];
    json.BeginObject();
    json.Add("input_points", stats.input_points);
    json.Add("outside_box", stats.outside_box);
    json.Add("low_confidence", stats.low_confidence);
    json.Add("edges", stats.edges);
    json.Add("outliers", stats.outliers);
    json.Add("grazing", stats.grazing);
    json.Add("kept", stats.kept);
    if (i < result.registration.rms_mm.size()) {
      json.Add("registration_rms_mm", result.registration.rms_mm[i]);
      json.Add("registration_correspondences", result.registration.correspondences[i]);
    }
    json.BeginObject("camera_from_turntable");
    AddPose(&json, result.camera_from_turntable[i]);
    json.EndObject();
    json.EndObject();
  }
  json.EndArray();
  json.BeginObject("volume");
  json.Add("voxels", result.tsdf.voxels);
  json.Add("observed", result.tsdf.observed);
  json.Add("empty", result.tsdf.empty);
  json.Add("unseen", result.tsdf.unseen);
  json.Add("filled", result.tsdf.filled);
  json.Add("closed", result.tsdf.closed);
  json.Add("closed_observed", result.tsdf.closed_observed);
  json.Add("unsupported", result.tsdf.unsupported);
  json.Add("diffused", result.tsdf.diffused);
  json.Add("diffused_to_empty", result.tsdf.diffused_to_empty);
  json.Add("diffusion_kept_inside", result.tsdf.diffusion_kept_inside);
  json.Add("diffusion_last_change", result.tsdf.diffusion_last_change);
  json.Add("diffusion_sweeps", result.tsdf.diffusion_sweeps);
  json.Add("diffusion_seconds", result.tsdf.diffusion_seconds);
  json.Add("genus_zero_dropped", result.tsdf.genus_zero_dropped);
  json.Add("genus_zero_kept_inside", result.tsdf.genus_zero_kept_inside);
  json.Add("genus_zero_seconds", result.tsdf.genus_zero_seconds);
  json.Add("memory_mb", result.tsdf.memory_mb);
  json.Add("components_kept", result.tsdf.components_kept);
  json.Add("components_dropped", result.tsdf.components_dropped);
  json.EndObject();
  json.BeginObject("mesh");
  json.Add("vertices", static_cast<int64_t>(result.mesh.vertices.size()));
  json.Add("faces", static_cast<int64_t>(result.mesh.faces.size()));
  json.Add("components", result.topology.components);
  json.Add("boundary_edges", result.topology.boundary_edges);
  json.Add("non_manifold_edges", result.topology.non_manifold_edges);
  json.Add("misoriented_edges", result.topology.misoriented_edges);
  json.Add("non_manifold_vertices", result.topology.non_manifold_vertices);
  json.Add("euler_characteristic", result.topology.euler_characteristic);
  json.Add("watertight_manifold", result.topology.watertight_manifold());
  json.EndObject();
  json.BeginObject("seconds");
  for (const FuseStageTime& stage : result.stages) json.Add(stage.name, stage.seconds);
  json.EndObject();
  json.EndObject();
  WriteFileAtomic(folder + "/fuse.json", json.str());
}

}  // namespace stria
