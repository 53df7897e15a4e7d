// The carve of a recorded or simulated multi-view session (docs/carving.md): each view's depth map (reconstructed
// on demand), its pose from the session's turntable axis and angle, the octree carve, carve.ply, and, where the
// session has ground truth, the carve's containment of the true surface and its IoU with the true solid.
#pragma once

#include <string>
#include <vector>

#include "carve/carve.h"
#include "carve/empty_scene.h"
#include "carve/evaluate_model.h"
#include "carve/projector_shadow.h"
#include "pipeline/reconstruct.h"

namespace stria {

struct CarveScanOptions {
  CarveOptions carve;          // the box is replaced when auto_box is set
  bool auto_box = true;        // box: |x|, |y| <= box_radius_mm about the axis; z from the plate (the manifest's
                               // plate_z_mm, else -box_height_mm / 2) up by box_height_mm (turntable frame)
  double box_radius_mm = 100;
  double box_height_mm = 200;
  std::string reconstruction;  // folder of view_<k>/depth.tiff; empty: <session>/reconstruction. Views missing
                               // there are reconstructed into it first.
  ReconstructOptions reconstruct;  // for views reconstructed here (its `view` is set per view)
  bool evaluate = true;            // against ground_truth/object.ply when the session has it
  // When the session holds an empty-scene capture (docs/session-format.md `empty_scene`): every view's frames are
  // compared with it and the pixels proven background carve their whole ray (carve/empty_scene.h).
  bool use_empty_scene = true;
  EmptySceneOptions empty_scene;
  // With carve.shadow_carving: each view's projector-shadow pixels, from its own white and black frames
  // (ProjectorShadowMask), walk their rays through the carve (docs/carving.md, *Shadow carving*).
  ProjectorShadowOptions shadow;
  double sample_spacing_mm = 0.5;  // spacing of the true surface samples for containment

  std::string Check() const;
};

struct CarveScanSummary {
  std::string session;
  std::string reconstruction;
  std::string out_folder;
  std::vector<int> views;           // carved
  std::vector<int> views_without_points;
  CarveOptions carve;               // as used (box resolved)
  CarveStats stats;
  int empty_scene_patterns = 0;     // frames of the empty-scene capture used (0: none)
  int64_t surface_triangles = 0;
  bool has_truth = false;
  CarveMetrics metrics;             // when has_truth
  double seconds_total = 0;

  std::string BriefReport() const;
};

// Carves the session at `path` (a session folder, or a reconstruction folder inside one: then its parent is the
// session and `path` the reconstruction) into `out_folder`: carve.ply (the carve's boundary, turntable frame, mm)
// and report.json. Throws InputError for a session without a turntable axis (the views' poses are unknown), a
// bad reconstruction, no decoded pixels in any view, or an empty carve (report.json is written first, naming the
// cause; a carve that loses part of the true surface is reported, not thrown).
CarveScanSummary CarveScan(const std::string& path, const std::string& out_folder,
                           const CarveScanOptions& options = {});

}  // namespace stria
