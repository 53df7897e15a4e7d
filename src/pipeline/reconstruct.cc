#include "pipeline/reconstruct.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "capture/session.h"
#include "geometry/calibration.h"
#include "pattern/colour_stripes.h"
#include "pipeline/previews.h"
#include "pipeline/reconstruct_colour.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/json_writer.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

namespace fs = std::filesystem;

class StageTimer {
 public:
  StageTimer(std::vector<StageTime>* stages, const std::string& name)
      : stages_(stages), name_(name), start_(std::chrono::steady_clock::now()) {
    LogHeading(name);
  }
  ~StageTimer() {
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    stages_->push_back({name_, seconds});
  }

 private:
  std::vector<StageTime>* stages_;
  std::string name_;
  std::chrono::steady_clock::time_point start_;
};

RigCalibration LoadCalibration(const Session& session, const ReconstructOptions& options) {
  std::string path = options.calibration_path;
  if (path.empty()) {
    if (session.manifest().calibration.empty()) {
      ThrowInputError(session.folder(), "the session records no calibration",
                      "Pass --calibration FILE (stria calibration import makes one from OpenCV files)");
    }
    path = (fs::path(session.folder()) / session.manifest().calibration).string();
  }
  RigCalibration calibration = ReadCalibration(path);
  const CameraInfo& camera = session.manifest().camera;
  if (calibration.camera.width != camera.width || calibration.camera.height != camera.height) {
    ThrowInputError(path,
                    "calibration is for a " + std::to_string(calibration.camera.width) + "x" +
                        std::to_string(calibration.camera.height) + " camera but the session's frames are " +
                        std::to_string(camera.width) + "x" + std::to_string(camera.height),
                    "Use the calibration of the camera that recorded the session");
  }
  return calibration;
}

cv::Mat ToGrey(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  return grey;
}

int WhiteFrameIndex(const std::vector<GrayFrame>& frames) {
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].kind == GrayFrame::Kind::kWhite) return static_cast<int>(i);
  }
  return -1;
}

void WriteReport(const std::string& path, const ReconstructSummary& summary) {
  JsonWriter json;
  json.BeginObject();
  json.Add("session", summary.session).Add("view", summary.view);
  json.Add("camera_width", summary.camera_width).Add("camera_height", summary.camera_height);
  json.Add("decoded_pixels", summary.decoded_pixels).Add("filtered_pixels", summary.filtered_pixels);
  json.Add("points", summary.points);
  if (summary.detected_edges > 0) {
    json.Add("detected_edges", summary.detected_edges).Add("labelled_edges", summary.labelled_edges);
  }
  if (summary.has_colour_labels) {
    json.Add("label_accuracy", summary.colour_labels.label_accuracy);
    json.Add("wrong_label_rate", summary.colour_labels.wrong_label_rate);
    json.Add("evaluated_edges", summary.colour_labels.evaluated);
  }
  if (summary.has_truth) {
    const Evaluation& e = summary.evaluation;
    json.Add("lit_pixels", e.lit_pixels);
    json.Add("mixed_pixels", e.mixed_pixels).Add("decoded_mixed_pixels", e.decoded_mixed_pixels);
    json.Add("coverage", e.coverage);
    json.Add("u_rms_px", e.u_rms_px).Add("v_rms_px", e.v_rms_px);
    json.Add("u_p95_px", e.u_p95_px).Add("v_p95_px", e.v_p95_px);
    json.Add("gross_error_rate", e.gross_error_rate);
    json.Add("depth_points", e.depth_points);
    json.Add("depth_rms_mm", e.depth_rms_mm).Add("depth_bias_mm", e.depth_bias_mm);
    json.Add("depth_p95_mm", e.depth_p95_mm);
    json.BeginArray("surfaces");
    for (const SurfaceEvaluation& s : e.surfaces) {
      json.BeginObject().Add("surface_id", s.surface_id).Add("kind", s.kind).Add("points", s.points);
      json.Add("fit_rms_mm", s.fit_rms_mm).Add("truth_rms_mm", s.truth_rms_mm);
      if (s.kind == "sphere") json.Add("radius_error_mm", s.radius_error_mm);
      json.EndObject();
    }
    json.EndArray();
  }
  if (summary.has_plane_fit) {
    json.BeginObject("plane_fit");
    json.Add("ok", summary.plane_fit.ok).Add("points", summary.plane_fit.num_points);
    json.Add("rms_mm", summary.plane_fit.rms_mm).Add("max_abs_mm", summary.plane_fit.max_abs_mm);
    json.EndObject();
  }
  json.BeginObject("seconds");
  for (const StageTime& stage : summary.stages) json.Add(stage.name, stage.seconds);
  json.EndObject();
  json.EndObject();
  WriteFileAtomic(path, json.str());
}

// `value` with `digits` decimals; `sign` forces a leading + for positive values.
std::string Fixed(double value, int digits, bool sign = false) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), sign ? "%+.*f" : "%.*f", digits, value);
  return buffer;
}

}  // namespace

std::string ReconstructOptions::Check() const {
  STRIA_CHECK_OPTION_GE(view, 0);
  std::string violation = decode.Check();
  if (!violation.empty()) return "decode." + violation;
  violation = colour.Check();
  if (!violation.empty()) return "colour." + violation;
  violation = filter.Check();
  if (!violation.empty()) return "filter." + violation;
  violation = triangulate.Check();
  if (!violation.empty()) return "triangulate." + violation;
  return {};
}

std::string ReconstructSummary::BriefReport() const {
  std::ostringstream out;
  out << "view " << view << ": " << decoded_pixels << " pixels decoded, " << points << " points";
  if (detected_edges > 0) out << ", " << labelled_edges << " of " << detected_edges << " colour edges labelled";
  if (has_colour_labels) {
    out << "\n  colour labels against truth: " << Fixed(100 * colour_labels.label_accuracy, 2) << " % right, "
        << Fixed(100 * colour_labels.wrong_label_rate, 3) << " % wrong";
  }
  if (has_truth) {
    const Evaluation& e = evaluation;
    out << "\n  against truth: coverage " << Fixed(100 * e.coverage, 2) << " %";
    if (std::isfinite(e.u_rms_px)) out << ", u RMS " << Fixed(e.u_rms_px, 3) << " px";
    if (std::isfinite(e.v_rms_px)) out << ", v RMS " << Fixed(e.v_rms_px, 3) << " px";
    out << ", gross errors " << Fixed(100 * e.gross_error_rate, 3) << " %";
    if (std::isfinite(e.depth_rms_mm)) out << ", depth RMS " << Fixed(e.depth_rms_mm, 3) << " mm";
    for (const SurfaceEvaluation& s : e.surfaces) {
      out << "\n  surface " << s.surface_id << " (" << s.kind << ", " << s.points << " points): fit RMS "
          << Fixed(s.fit_rms_mm, 3) << " mm, to truth " << Fixed(s.truth_rms_mm, 3) << " mm";
      if (s.kind == "sphere") out << ", radius error " << Fixed(s.radius_error_mm, 3, true) << " mm";
    }
  }
  if (has_plane_fit && plane_fit.ok) {
    out << "\n  plane fit: " << plane_fit.num_points << " points, RMS " << Fixed(plane_fit.rms_mm, 3)
        << " mm";
  }
  out << "\n  written to " << out_folder << ": cloud.ply, depth.tiff, previews, report.json";
  return out.str();
}

ReconstructSummary Reconstruct(const std::string& session_folder, const std::string& out_folder,
                               const ReconstructOptions& options) {
  ThrowIfInvalid(options, "ReconstructOptions");
  ReconstructSummary summary;
  summary.session = session_folder;
  summary.view = options.view;
  summary.out_folder = out_folder;

  const Session session = Session::Open(session_folder);
  const SessionManifest& manifest = session.manifest();
  if (manifest.patterns.family == kColourStripesFamily) {
    return internal::ReconstructColourStripes(session, LoadCalibration(session, options), out_folder, options,
                                              &WriteReport);
  }
  if (manifest.patterns.family != "gray") {
    ThrowInputError(session_folder, "pattern family '" + manifest.patterns.family + "' cannot be reconstructed yet",
                    "Stria reconstructs Gray-code and colour-stripe sessions");
  }
  const GrayCodeOptions code = GrayCodeOptionsFromSpec(manifest.patterns);
  const RigCalibration calibration = LoadCalibration(session, options);
  if (calibration.projector.width != code.projector_width || calibration.projector.height != code.projector_height) {
    ThrowInputError(session_folder,
                    "the patterns are for a " + std::to_string(code.projector_width) + "x" +
                        std::to_string(code.projector_height) + " projector but the calibration's projector is " +
                        std::to_string(calibration.projector.width) + "x" +
                        std::to_string(calibration.projector.height),
                    "Use the calibration of the projector that showed the patterns");
  }
  summary.camera_width = manifest.camera.width;
  summary.camera_height = manifest.camera.height;
  MakeDirectories(out_folder);

  std::vector<cv::Mat> frames;
  {
    StageTimer timer(&summary.stages, "read");
    frames = session.ReadView(options.view, "reading frames");
  }
  const std::vector<GrayFrame> gray_frames = GrayCodeFrames(code);
  const int white = WhiteFrameIndex(gray_frames);
  const cv::Mat colour = white >= 0 ? frames[static_cast<size_t>(white)].clone() : cv::Mat();
  for (cv::Mat& frame : frames) frame = ToGrey(frame);

  CodeMap codes;
  {
    StageTimer timer(&summary.stages, "decode");
    codes = DecodeGray(code, frames, options.decode);
  }
  frames.clear();
  if (!options.skip_filter) {
    StageTimer timer(&summary.stages, "filter");
    summary.filtered_pixels = FilterInconsistentCodes(options.filter, &codes);
    STRIA_LOG(Info) << summary.filtered_pixels << " pixels disagree with their neighbours and were removed";
  }
  summary.decoded_pixels = codes.NumValid();
  STRIA_LOG(Info) << summary.decoded_pixels << " of " << codes.label.total() << " pixels decoded";

  DepthResult depth;
  {
    StageTimer timer(&summary.stages, "triangulate");
    depth = Triangulate(calibration, codes, options.triangulate);
  }
  summary.points = depth.num_points;
  STRIA_LOG(Info) << summary.points << " points";
  if (summary.points == 0) {
    STRIA_LOG(Warning) << "no points: check the calibration, the exposure (white vs black frames) and the "
                          "decode thresholds";
  }

  {
    StageTimer timer(&summary.stages, "write");
    const fs::path out(out_folder);
    WriteCloudPly((out / "cloud.ply").string(), depth, colour);
    WriteFloatTiff((out / "depth.tiff").string(), depth.depth);
    WriteFloatTiff((out / "gap.tiff").string(), depth.gap);
    if (codes.HasU()) WriteFloatTiff((out / "u.tiff").string(), codes.u);
    if (codes.HasV()) WriteFloatTiff((out / "v.tiff").string(), codes.v);
    WriteFloatTiff((out / "confidence.tiff").string(), codes.confidence);
    if (options.write_previews) {
      if (codes.HasU()) WriteFalseColourPng((out / "u.png").string(), codes.u, 0, code.projector_width - 1.0);
      if (codes.HasV()) WriteFalseColourPng((out / "v.png").string(), codes.v, 0, code.projector_height - 1.0);
      WriteFalseColourPng((out / "confidence.png").string(), codes.confidence, 0, 1, true);
      WriteFalseColourPng((out / "depth.png").string(), depth.depth);
    }
  }

  if (options.evaluate && !manifest.ground_truth.empty()) {
    StageTimer timer(&summary.stages, "evaluate");
    // Multi-view sessions keep each view's truth in ground_truth/view_<k>/ (docs/session-format.md).
    fs::path truth_folder = fs::path(session_folder) / manifest.ground_truth;
    const fs::path view_truth = truth_folder / ("view_" + std::to_string(options.view));
    std::error_code error;
    if (fs::is_directory(view_truth, error)) truth_folder = view_truth;
    const GroundTruth truth = ReadGroundTruth(truth_folder.string());
    summary.evaluation = EvaluateAgainstTruth(codes, depth, truth);
    summary.has_truth = true;
  }
  if (options.fit_plane) {
    std::vector<Eigen::Vector3d> points;
    points.reserve(static_cast<size_t>(depth.num_points));
    for (int y = 0; y < depth.points.rows; ++y) {
      for (int x = 0; x < depth.points.cols; ++x) {
        const cv::Vec3f p = depth.points.at<cv::Vec3f>(y, x);
        if (std::isfinite(p[2])) points.emplace_back(p[0], p[1], p[2]);
      }
    }
    summary.plane_fit = FitPlaneRobust(points);
    summary.has_plane_fit = true;
  }
  WriteReport((fs::path(out_folder) / "report.json").string(), summary);
  return summary;
}

}  // namespace stria
