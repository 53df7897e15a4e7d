// Measuring a reconstruction against the simulated rig's ground truth (docs/conventions.md, "Metrics").
#pragma once

#include <string>
#include <vector>

#include "decode/code_map.h"
#include "geometry/fit.h"
#include "sim/ground_truth.h"
#include "triangulate/triangulate.h"

namespace stria {

struct SurfaceEvaluation {
  int surface_id = 0;
  std::string kind;       // "plane" or "sphere"
  int points = 0;         // reconstructed points whose truth pixel lies on this surface
  double fit_rms_mm = 0;  // RMS about the best-fit plane (or sphere) of those points
  double truth_rms_mm = 0;  // RMS of the points' distances to the TRUE surface
  double radius_error_mm = 0;  // sphere: fitted minus true radius
};

// Per-pixel figures are over pixels whose whole area sees one surface, all of it lit or all of it not
// (GroundTruth::mixed == 0): a mixed pixel at an occlusion edge has no one true coordinate. Mixed pixels are
// counted apart.
struct Evaluation {
  int mixed_pixels = 0;          // pixels the truth marks mixed
  int decoded_mixed_pixels = 0;  // of those, decoded
  int lit_pixels = 0;        // truly lit pixels
  int decoded_pixels = 0;    // decoded pixels (anywhere)
  int decoded_lit_pixels = 0;
  double coverage = 0;       // decoded_lit / lit
  double u_rms_px = NAN;     // over decoded, truly lit pixels (NaN when the axis is absent)
  double v_rms_px = NAN;
  double u_p95_px = NAN;
  double v_p95_px = NAN;
  double gross_error_rate = 0;  // decoded pixels > 1 px off on either axis (or decoded where truth has no hit)
  int depth_points = 0;
  double depth_rms_mm = NAN;    // triangulated Z against truth Z
  double depth_bias_mm = NAN;   // mean(Z − Z_true)
  double depth_p95_mm = NAN;    // 95th percentile of |Z − Z_true|
  std::vector<SurfaceEvaluation> surfaces;  // per analytic primitive with enough points
};

Evaluation EvaluateAgainstTruth(const CodeMap& codes, const DepthResult& depth, const GroundTruth& truth);

}  // namespace stria
