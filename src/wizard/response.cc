#include "wizard/response.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "pipeline/record.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/options.h"
#include "util/time_util.h"

namespace stria {
namespace {

struct PixelSeries {
  std::vector<std::vector<double>> values;  // per pixel, per level
};

// RMS value-domain residual of the model at `gamma`, each pixel's a and b fitted in the transformed domain.
double FitError(const PixelSeries& series, const std::vector<double>& levels, double gamma) {
  const size_t n = levels.size();
  double sx = 0, sxx = 0;
  for (const double x : levels) {
    sx += x;
    sxx += x * x;
  }
  const double det = static_cast<double>(n) * sxx - sx * sx;
  double sum = 0;
  size_t count = 0;
  std::vector<double> t(n);
  for (const std::vector<double>& v : series.values) {
    double sy = 0, sxy = 0;
    for (size_t i = 0; i < n; ++i) {
      t[i] = std::pow(std::max(v[i], 1e-6), gamma);
      sy += t[i];
      sxy += levels[i] * t[i];
    }
    const double b = (static_cast<double>(n) * sxy - sx * sy) / det;
    const double a = (sy - b * sx) / static_cast<double>(n);
    for (size_t i = 0; i < n; ++i) {
      const double predicted = std::pow(std::max(a + b * levels[i], 1e-12), 1.0 / gamma);
      sum += (predicted - v[i]) * (predicted - v[i]);
      ++count;
    }
  }
  return std::sqrt(sum / static_cast<double>(std::max<size_t>(count, 1)));
}

std::string Numbers(const std::vector<double>& values, int precision) {
  std::ostringstream out;
  out << std::setprecision(precision) << "[";
  for (size_t i = 0; i < values.size(); ++i) out << (i ? ", " : "") << values[i];
  out << "]";
  return out.str();
}

bool IsTopLevelKey(const std::string& line) {
  return !line.empty() && line[0] != ' ' && line[0] != '\t' && line[0] != '#' && line.find(':') != std::string::npos;
}

}  // namespace

std::string ResponseOptions::Check() const {
  STRIA_CHECK_OPTION_GE(levels, 4);
  STRIA_CHECK_OPTION_LE(levels, 256);
  STRIA_CHECK_OPTION_GT(min_lit, 0.0);
  STRIA_CHECK_OPTION_GT(clip_level, 0.0);
  STRIA_CHECK_OPTION_LE(clip_level, 1.0);
  STRIA_CHECK_OPTION_GE(max_pixels, 100);
  STRIA_CHECK_OPTION_GE(smoothing_px, 1);
  if (smoothing_px % 2 == 0) return "smoothing_px = " + std::to_string(smoothing_px) + "; must be odd";
  STRIA_CHECK_OPTION_GT(min_gamma, 0.0);
  STRIA_CHECK_OPTION_GT(max_gamma, min_gamma);
  return {};
}

ResponseCurve FitResponse(const std::vector<cv::Mat>& frames, const std::vector<double>& levels,
                          const ResponseOptions& options, const std::string& where) {
  ThrowIfInvalid(options, "ResponseOptions");
  STRIA_CHECK(frames.size() == levels.size() && frames.size() >= 4);
  std::vector<cv::Mat> smooth;
  for (const cv::Mat& frame : frames) {
    STRIA_CHECK(frame.size() == frames[0].size() && frame.type() == frames[0].type() && frame.channels() == 1);
    cv::Mat f;
    frame.convertTo(f, CV_32F, 1.0 / (frame.depth() == CV_16U ? 65535.0 : 255.0));
    if (options.smoothing_px > 1) cv::blur(f, f, cv::Size(options.smoothing_px, options.smoothing_px));
    smooth.push_back(f);
  }
  const size_t first = static_cast<size_t>(std::min_element(levels.begin(), levels.end()) - levels.begin());
  const size_t last = static_cast<size_t>(std::max_element(levels.begin(), levels.end()) - levels.begin());
  std::vector<cv::Point> usable;
  const float min_lit = static_cast<float>(options.min_lit), clip = static_cast<float>(options.clip_level);
  for (int y = 0; y < smooth[0].rows; ++y) {
    for (int x = 0; x < smooth[0].cols; ++x) {
      if (smooth[last].at<float>(y, x) - smooth[first].at<float>(y, x) < min_lit) continue;
      bool clipped = false;
      for (const cv::Mat& f : smooth) clipped = clipped || f.at<float>(y, x) >= clip;
      if (!clipped) usable.emplace_back(x, y);
    }
  }
  if (usable.size() < 100) {
    ThrowInputError(where,
                    "only " + std::to_string(usable.size()) +
                        " camera pixels are lit by the projector and unclipped over the grey ramp (need 100)",
                    "Aim the projector at a matte surface in the camera's view and check the exposure");
  }
  PixelSeries series;
  const size_t step = std::max<size_t>(1, usable.size() / static_cast<size_t>(options.max_pixels));
  for (size_t k = 0; k < usable.size(); k += step) {
    std::vector<double> v;
    for (const cv::Mat& f : smooth) v.push_back(f.at<float>(usable[k]));
    series.values.push_back(std::move(v));
  }
  ResponseCurve curve;
  curve.levels = levels;
  curve.pixels = static_cast<int>(series.values.size());
  for (size_t i = 0; i < levels.size(); ++i) {
    double sum = 0;
    for (const std::vector<double>& v : series.values) sum += v[i];
    curve.values.push_back(sum / static_cast<double>(series.values.size()));
  }
  // Golden-section search in log gamma.
  const double phi = 0.5 * (std::sqrt(5.0) - 1.0);
  double lo = std::log(options.min_gamma), hi = std::log(options.max_gamma);
  double c = hi - phi * (hi - lo), d = lo + phi * (hi - lo);
  double fc = FitError(series, levels, std::exp(c)), fd = FitError(series, levels, std::exp(d));
  for (int iteration = 0; iteration < 60 && hi - lo > 1e-6; ++iteration) {
    if (fc < fd) {
      hi = d;
      d = c;
      fd = fc;
      c = hi - phi * (hi - lo);
      fc = FitError(series, levels, std::exp(c));
    } else {
      lo = c;
      c = d;
      fc = fd;
      d = lo + phi * (hi - lo);
      fd = FitError(series, levels, std::exp(d));
    }
  }
  curve.gamma = std::exp(0.5 * (lo + hi));
  curve.fit_rms = FitError(series, levels, curve.gamma);
  return curve;
}

std::vector<cv::Mat> ResponseRamp(int projector_width, int projector_height, const ResponseOptions& options,
                                  std::vector<double>* levels) {
  ThrowIfInvalid(options, "ResponseOptions");
  STRIA_CHECK(projector_width > 0 && projector_height > 0);
  std::vector<cv::Mat> images;
  levels->clear();
  for (int i = 0; i < options.levels; ++i) {
    const int level = static_cast<int>(std::lround(255.0 * i / (options.levels - 1)));
    images.emplace_back(projector_height, projector_width, CV_8UC1, cv::Scalar(level));
    levels->push_back(level / 255.0);
  }
  return images;
}

ResponseCurve MeasureStationResponse(const StationConfig& station, const ResponseOptions& options) {
  std::vector<double> levels;
  const std::vector<cv::Mat> frames = CaptureStationImages(
      station, [&](int width, int height) { return ResponseRamp(width, height, options, &levels); });
  return FitResponse(frames, levels, options, station.path);
}

ResponseCurve MeasureResponse(const ShowAndCapture& show_and_capture, int projector_width, int projector_height,
                              const ResponseOptions& options, const std::string& where) {
  std::vector<double> levels;
  std::vector<cv::Mat> frames;
  for (const cv::Mat& image : ResponseRamp(projector_width, projector_height, options, &levels)) {
    frames.push_back(show_and_capture(image));
  }
  return FitResponse(frames, levels, options, where);
}

LatencyEstimate EstimateLatency(const std::vector<double>& latencies_ms, double margin_ms) {
  STRIA_CHECK(!latencies_ms.empty());
  STRIA_CHECK_GE(margin_ms, 0.0);
  std::vector<double> sorted = latencies_ms;
  std::sort(sorted.begin(), sorted.end());
  LatencyEstimate estimate;
  estimate.trials = static_cast<int>(sorted.size());
  estimate.median_ms = sorted[sorted.size() / 2];
  const size_t rank = static_cast<size_t>(std::ceil(0.95 * static_cast<double>(sorted.size())));
  estimate.p95_ms = sorted[std::max<size_t>(rank, 1) - 1];
  estimate.margin_ms = margin_ms;
  estimate.recommended_ms = std::ceil(estimate.p95_ms + margin_ms);
  return estimate;
}

void UpdateStationResponse(const std::string& path, const ResponseCurve& response, const LatencyEstimate& latency) {
  std::vector<std::string> lines;
  {
    std::istringstream in(ReadFile(path));
    std::string line;
    while (std::getline(in, line)) lines.push_back(line);
  }
  std::vector<std::string> out;
  bool in_response = false, in_sync = false, sync_seen = false, latency_set = false;
  std::ostringstream latency_value;
  latency_value << latency.recommended_ms;
  const std::string latency_line = "  latency_ms: " + latency_value.str() + "   # measured by stria calibrate: p95 " +
                                   std::to_string(latency.p95_ms) + " ms + margin " +
                                   std::to_string(latency.margin_ms) + " ms";
  for (const std::string& line : lines) {
    if (IsTopLevelKey(line)) {
      if (in_sync && !latency_set && latency.trials > 0) {
        out.push_back(latency_line);
        latency_set = true;
      }
      in_response = response.pixels > 0 && line.rfind("response:", 0) == 0;
      in_sync = line.rfind("sync:", 0) == 0;
      sync_seen = sync_seen || in_sync;
      if (in_response) continue;
      out.push_back(line);
      continue;
    }
    if (in_response) continue;
    if (in_sync && latency.trials > 0 && line.find_first_not_of(' ') != std::string::npos &&
        line.compare(line.find_first_not_of(' '), 11, "latency_ms:") == 0) {
      out.push_back(latency_line);
      latency_set = true;
      continue;
    }
    out.push_back(line);
  }
  if (in_sync && !latency_set && latency.trials > 0) {
    out.push_back(latency_line);
    latency_set = true;
  }
  if (!sync_seen && latency.trials > 0) {
    out.push_back("sync:");
    out.push_back(latency_line);
  }
  if (response.pixels > 0) {
    std::ostringstream block;
    block << "response:                  # measured by stria calibrate (docs/devices.md)\n";
    block << "  gamma: " << std::setprecision(6) << response.gamma
          << "              # camera value^gamma is linear in projected light\n";
    block << "  fit_rms: " << response.fit_rms << "\n";
    block << "  pixels: " << response.pixels << "\n";
    block << "  levels: " << Numbers(response.levels, 6) << "\n";
    block << "  values: " << Numbers(response.values, 6) << "\n";
    if (latency.trials > 0) {
      block << "  latency_p95_ms: " << latency.p95_ms << "\n";
      block << "  latency_margin_ms: " << latency.margin_ms << "\n";
      block << "  latency_trials: " << latency.trials << "\n";
    }
    block << "  measured: " << UtcNowIso8601();
    out.push_back(block.str());
  }
  std::string text;
  for (const std::string& line : out) text += line + "\n";
  WriteFileAtomic(path, text);
}

}  // namespace stria
