// Projector-camera response and display latency, measured by the calibration wizard and stored in the station
// file (docs/devices.md, "response" section and sync.latency_ms).
//
// Response model: a camera pixel's value v (fraction of full scale) under a uniform projector level x (fraction
// of full scale) obeys  v^gamma = a + b x  (a: ambient light and black level, b: the pixel's gain), so gamma is the
// exponent that makes the camera's reading linear in the projector's input level. For a linear projector (a DLP in
// pattern mode; the simulated one) it is the camera's gamma (sim: v = linear^(1 / camera_gamma)); a projector with
// a gamma of its own (light = x^g) only fits approximately (exactly when the ambient term a is 0: gamma = camera
// gamma / g), and fit_rms says how well. It is fitted to a grey ramp over every lit, unclipped pixel of a
// subsample: per pixel a and b by linear least squares for a given gamma, gamma by golden-section search on the
// RMS value-domain residual.
//
// Latency: the per-trial latencies of capture/sync.h MeasureLatency (black/white toggles); the value to store is
// the 95th percentile (nearest rank) plus a margin, rounded up to whole milliseconds.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "capture/station.h"

namespace stria {

struct ResponseOptions {
  int levels = 17;               // grey levels of the ramp, evenly spaced from 0 to 255 (>= 4)
  double min_lit = 0.10;         // pixels whose white - black exceeds this (fraction of full scale) are used
  double clip_level = 0.98;      // pixels reaching this in any frame are left out (clipped)
  int max_pixels = 4000;         // pixels used, an even subsample of the usable ones
  int smoothing_px = 3;          // box filter of each frame before sampling (odd, 1 = none): averages sensor noise
  double min_gamma = 0.2, max_gamma = 5.0;  // search interval

  std::string Check() const;
};

struct ResponseCurve {
  std::vector<double> levels;    // projector levels, fraction of full scale
  std::vector<double> values;    // mean camera value of the used pixels per level, fraction of full scale
  double gamma = 1.0;            // v^gamma = a + b x
  double fit_rms = 0;            // RMS residual of the fit in camera value (fraction of full scale)
  int pixels = 0;                // pixels used
};

// The grey ramp: options.levels uniform images (CV_8UC1 of the projector's size), evenly spaced from 0 to 255;
// `levels` receives each image's level as a fraction of full scale.
std::vector<cv::Mat> ResponseRamp(int projector_width, int projector_height, const ResponseOptions& options,
                                  std::vector<double>* levels);

// Shows `projector_image` (CV_8UC1 of the projector's size) and returns the camera frame that saw it.
using ShowAndCapture = std::function<cv::Mat(const cv::Mat& projector_image)>;

// Shows the ramp (uniform images), captures each level and fits the model. Throws InputError naming `where` when
// fewer than 100 pixels are lit and unclipped at every level ("aim the projector at a matte surface in view, check
// the exposure").
ResponseCurve MeasureResponse(const ShowAndCapture& show_and_capture, int projector_width, int projector_height,
                              const ResponseOptions& options, const std::string& where);

// The ramp at a station: shown and captured in sync through its devices (pipeline/record.h CaptureStationImages:
// the real projector and camera, or a station of kind sim) and fitted. Throws InputError naming the station file
// for too few usable pixels, or as CaptureStationImages for its devices.
ResponseCurve MeasureStationResponse(const StationConfig& station, const ResponseOptions& options);

// The fit alone: frames[i] is the camera frame under level options-ramp level i (all CV_8UC1 or all CV_16UC1,
// same size, at least 4).
ResponseCurve FitResponse(const std::vector<cv::Mat>& frames, const std::vector<double>& levels,
                          const ResponseOptions& options, const std::string& where);

struct LatencyEstimate {
  int trials = 0;
  double median_ms = 0;
  double p95_ms = 0;          // nearest-rank 95th percentile
  double margin_ms = 0;
  double recommended_ms = 0;  // ceil(p95 + margin): the value for sync.latency_ms
};

// From per-trial latencies (non-empty, else InternalError) and a margin in ms (>= 0).
LatencyEstimate EstimateLatency(const std::vector<double>& latencies_ms, double margin_ms);

// Stores the measurements in the station file at `path`, keeping its comments and every other line: sets
// sync.latency_ms (adding the key or the section when absent) and replaces the "response:" section with
//   response: {gamma, fit_rms, levels: [...], values: [...], latency_p95_ms, latency_margin_ms, measured: <UTC>}.
// latency.trials == 0 (not measured) leaves sync.latency_ms alone; response.pixels == 0 leaves the response section. Throws InputError naming the file
// when it cannot be read or written.
void UpdateStationResponse(const std::string& path, const ResponseCurve& response, const LatencyEstimate& latency);

}  // namespace stria
