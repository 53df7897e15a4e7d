// Reconstruction of one view of a recorded session: decode -> triangulate -> cloud, maps, previews and a report.
// The pipeline as data: stage options plus skip flags; each stage is timed and logged under one heading.
#pragma once

#include <string>

#include "decode/code_filter.h"
#include "decode/colour_stripe_decode.h"
#include "decode/gray_decode.h"
#include "pipeline/evaluate.h"
#include "triangulate/triangulate.h"

namespace stria {

struct ReconstructOptions {
  GrayDecodeOptions decode;
  ColourStripeDecodeOptions colour;  // colour-stripe sessions (decode/colour_stripe_decode.h)
  CodeFilterOptions filter;     // removes mixed pixels at edges (decode/code_filter.h)
  bool skip_filter = false;
  TriangulateOptions triangulate;
  std::string calibration_path;  // empty: the calibration recorded with the session (manifest `calibration`)
  int view = 0;                  // which view of the session
  bool write_previews = true;    // false-colour PNGs of u, v, confidence, depth
  bool evaluate = true;          // compare against the session's ground truth when it has one
  bool fit_plane = false;        // also fit one plane to all points and report its RMS (flat targets)
  std::string Check() const;
};

struct StageTime {
  std::string name;
  double seconds = 0;
};

struct ReconstructSummary {
  std::string session;
  int view = 0;
  int camera_width = 0, camera_height = 0;
  int decoded_pixels = 0;   // valid after the filter
  int filtered_pixels = 0;  // removed by the filter as inconsistent with their neighbours
  int points = 0;
  std::vector<StageTime> stages;
  bool has_truth = false;
  Evaluation evaluation;     // against ground truth, when has_truth
  // Colour-stripe sessions: edges detected and labelled; with truth, label_accuracy and wrong_label_rate.
  int detected_edges = 0;
  int labelled_edges = 0;
  bool has_colour_labels = false;
  ColourLabelStats colour_labels;
  bool has_plane_fit = false;
  PlaneFit plane_fit;        // when fit_plane
  std::string out_folder;

  // A few lines for the terminal: points, coverage and errors where known, files written.
  std::string BriefReport() const;
};

// Reads the session at `session_folder`, reconstructs `options.view` and writes into `out_folder`: cloud.ply,
// depth.tiff, gap.tiff (ray-ray triangulation gap, mm), u.tiff / v.tiff / confidence.tiff (where decoded),
// u.png, v.png, confidence.png, depth.png
// (with write_previews) and report.json. Throws InputError for a bad session, calibration or output folder.
ReconstructSummary Reconstruct(const std::string& session_folder, const std::string& out_folder,
                               const ReconstructOptions& options = {});

}  // namespace stria
