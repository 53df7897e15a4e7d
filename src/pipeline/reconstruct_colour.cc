#include "pipeline/reconstruct_colour.h"

#include <chrono>
#include <filesystem>

#include <opencv2/core.hpp>

#include "pattern/colour_stripes.h"
#include "pipeline/previews.h"
#include "sim/ground_truth.h"
#include "triangulate/colour_edges.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/logging.h"

namespace stria {
namespace internal {
namespace {

namespace fs = std::filesystem;

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

ReconstructSummary ReconstructColourStripes(const Session& session, const RigCalibration& calibration,
                                            const std::string& out_folder, const ReconstructOptions& options,
                                            ReportWriter write_report) {
  const SessionManifest& manifest = session.manifest();
  const ColourStripeOptions pattern = ColourStripeOptionsFromSpec(manifest.patterns);
  if (calibration.projector.width != pattern.projector_width ||
      calibration.projector.height != pattern.projector_height) {
    ThrowInputError(session.folder(),
                    "the patterns are for a " + std::to_string(pattern.projector_width) + "x" +
                        std::to_string(pattern.projector_height) + " projector but the calibration's projector is " +
                        std::to_string(calibration.projector.width) + "x" +
                        std::to_string(calibration.projector.height),
                    "Use the calibration of the projector that showed the patterns");
  }
  ReconstructSummary summary;
  summary.session = session.folder();
  summary.view = options.view;
  summary.out_folder = out_folder;
  summary.camera_width = manifest.camera.width;
  summary.camera_height = manifest.camera.height;
  MakeDirectories(out_folder);

  auto start = std::chrono::steady_clock::now();
  LogHeading("read");
  const std::vector<cv::Mat> frames = session.ReadView(options.view, "reading frames");
  summary.stages.push_back({"read", SecondsSince(start)});
  const std::string where = session.folder() + " view " + std::to_string(options.view) + " pattern 0 (stripes)";
  const cv::Size camera_size(manifest.camera.width, manifest.camera.height);

  start = std::chrono::steady_clock::now();
  LogHeading("decode");
  ColourResponse response;
  const ColourResponse* calibrated = nullptr;
  if (pattern.calibration_frames) {
    response = EstimateColourResponse(frames.at(2), frames.at(3), frames.at(4), frames.at(5),
                                      session.folder() + " view " + std::to_string(options.view));
    calibrated = &response;
  }
  // How the camera sampled colour decides where the edges are placed; simulated and unknown cameras keep the
  // caller's choice (full sampling by default).
  ColourStripeDecodeOptions decode_options = options.colour;
  if (!manifest.camera.pixel_format.empty()) {
    decode_options.sampling = ColourSamplingOfPixelFormat(manifest.camera.pixel_format);
  }
  STRIA_LOG(Info) << "colour sampling: " << ColourSamplingName(decode_options.sampling)
                  << (manifest.camera.pixel_format.empty() ? "" : " (camera.pixel_format " +
                                                                      manifest.camera.pixel_format + ")");
  const ColourStripeDecodeResult decoded =
      DecodeColourStripes(pattern, frames.at(0), decode_options, calibrated, where, camera_size);
  summary.stages.push_back({"decode", SecondsSince(start)});
  summary.decoded_pixels = decoded.codes.NumValid();
  summary.labelled_edges = decoded.num_labelled;
  summary.detected_edges = static_cast<int>(decoded.edges.size());
  STRIA_LOG(Info) << decoded.num_labelled << " of " << decoded.edges.size() << " colour edges labelled";

  start = std::chrono::steady_clock::now();
  LogHeading("triangulate");
  DepthResult depth = options.colour.dense ? Triangulate(calibration, decoded.codes, options.triangulate)
                                           : TriangulateColourEdges(calibration, decoded, options.triangulate);
  summary.stages.push_back({"triangulate", SecondsSince(start)});
  summary.points = depth.num_points;
  STRIA_LOG(Info) << summary.points << " points";

  start = std::chrono::steady_clock::now();
  LogHeading("write");
  const fs::path out(out_folder);
  const cv::Mat& colour = pattern.calibration_frames ? frames.at(1) : frames.at(0);
  WriteCloudPly((out / "cloud.ply").string(), depth, colour);
  WriteFloatTiff((out / "depth.tiff").string(), depth.depth);
  WriteFloatTiff((out / "gap.tiff").string(), depth.gap);
  WriteFloatTiff((out / "u.tiff").string(), decoded.codes.u);
  WriteFloatTiff((out / "confidence.tiff").string(), decoded.codes.confidence);
  if (options.write_previews) {
    WriteFalseColourPng((out / "u.png").string(), decoded.codes.u, 0, pattern.projector_width - 1.0);
    WriteFalseColourPng((out / "confidence.png").string(), decoded.codes.confidence, 0, 1, true);
    WriteFalseColourPng((out / "depth.png").string(), depth.depth);
  }
  summary.stages.push_back({"write", SecondsSince(start)});

  if (options.evaluate && !manifest.ground_truth.empty()) {
    start = std::chrono::steady_clock::now();
    LogHeading("evaluate");
    fs::path truth_folder = fs::path(session.folder()) / manifest.ground_truth;
    const fs::path view_truth = truth_folder / ("view_" + std::to_string(options.view));
    std::error_code error;
    if (fs::is_directory(view_truth, error)) truth_folder = view_truth;
    const GroundTruth truth = ReadGroundTruth(truth_folder.string());
    summary.evaluation = EvaluateAgainstTruth(decoded.codes, depth, truth);
    summary.has_truth = true;
    cv::Mat lit;
    cv::compare(truth.label, static_cast<int>(TruthLabel::kLit), lit, cv::CMP_EQ);
    summary.colour_labels = EvaluateColourLabels(pattern, decoded, truth.u, lit);
    summary.has_colour_labels = true;
    summary.stages.push_back({"evaluate", SecondsSince(start)});
  }
  write_report((out / "report.json").string(), summary);
  return summary;
}

}  // namespace internal
}  // namespace stria
