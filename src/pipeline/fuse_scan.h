// The fused model of a recorded or simulated multi-view session (docs/fusion.md): each view's reconstruction
// (made on demand), its pose from the session's turntable axis and angle, the carve (src/carve) as the hole
// filling's bound, fusion (src/fuse) into a watertight mesh, and, where the session has ground truth, the
// model's accuracy, completeness and F-score against ground_truth/object.ply.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "carve/carve.h"
#include "carve/error_map.h"
#include "carve/evaluate_model.h"
#include "fuse/fuse.h"
#include "pipeline/reconstruct.h"

namespace stria {

struct FuseScanOptions {
  // Its box is replaced by the working box below. Registration is the turntable's by default (one axis and an
  // angle per view, RegistrationModel::kTurntable): a session's views are a turntable's, and on the check
  // it recovers the axis as well (docs/fusion.md, *Registration*); kIcp frees every view.
  FuseOptions fuse = [] {
    FuseOptions options;
    options.registration.model = RegistrationModel::kTurntable;
    return options;
  }();
  // The working box (turntable frame): |x|, |y| <= box_radius_mm about the axis; z from plate_clearance_mm above
  // the plate (the manifest's plate_z_mm, else from -box_height_mm / 2) up to the box's top.
  double box_radius_mm = 100;
  double box_height_mm = 200;
  double plate_clearance_mm = 0.5;  // the plate's own points stay out of the model
  // With a plate (manifest plate_z_mm): the band above the box's bottom where the hole filling extrudes the
  // object's cross-section down to the plate instead of filling the unseen space around it
  // (TsdfOptions::support_band_mm; docs/fusion.md "Hole filling").
  double support_band_mm = 5;
  bool use_carve = true;            // bound the hole filling by the carve
  bool skip_carve = false;          // same as !use_carve (the pipeline's skip_<stage> spelling)
  CarveOptions carve;               // its box is set to the working box
  std::string reconstruction;       // folder of view_<k>/depth.tiff; empty: <session>/reconstruction
  ReconstructOptions reconstruct;   // for views reconstructed here
  // The registration's check on a session whose poses are right (a simulated one): fusion starts from a
  // turntable axis turned by perturb_deg (degrees) about a random direction across it and moved perturb_mm (mm)
  // across it, every view's angle but the first off by +-perturb_deg (random signs, from perturb_seed), as from a
  // poorly calibrated turntable; the evaluation's observed split keeps the session's poses. 0 and 0 = off.
  double perturb_deg = 0;
  double perturb_mm = 0;
  uint64_t perturb_seed = 1;
  bool evaluate = true;             // against ground_truth/object.ply when the session has it
  ModelEvaluationOptions evaluation;
  // With truth: error.ply (the mesh coloured by each vertex's distance to the truth) and error_view<k>.png,
  // error_top.png (carve/error_map.h).
  bool error_pictures = true;
  ErrorMapOptions error_map;
  std::string Check() const;
};

struct FuseScanSummary {
  std::string session, reconstruction, out_folder;
  std::vector<int> views;
  bool carved = false;
  CarveStats carve_stats;
  FuseResult fuse;
  bool has_truth = false;
  ModelMetrics metrics;
  // Model -> truth for the measured surface (faces whose three vertices are measured, FuseResult::vertex_observed)
  // and for the hole filling (the other faces) apart; `metrics` mixes them.
  DistanceSummary accuracy_measured, accuracy_fill;
  std::vector<std::string> error_pictures;  // paths written (empty without truth)
  double seconds_total = 0;
  std::string BriefReport() const;
};

// Fuses the session at `path` (a session folder, or a reconstruction folder inside one) into `out_folder`:
// mesh.ply, mesh.stl, mesh.obj, cloud.ply, cloud.pcd, fuse.json and report.json (with the metrics against truth),
// and with truth the error pictures (error.ply, error_view0..3.png, error_top.png).
// Throws InputError for a session without a turntable axis, a view without points (naming it), an empty carve.
FuseScanSummary FuseScan(const std::string& path, const std::string& out_folder, const FuseScanOptions& options = {});

}  // namespace stria
