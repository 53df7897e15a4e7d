#include "pipeline/import.h"

#include <filesystem>

#include <opencv2/core.hpp>

#include "capture/session.h"
#include "geometry/calibration.h"
#include "pattern/gray_code.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/logging.h"
#include "util/options.h"
#include "util/time_util.h"

namespace stria {
namespace {

namespace fs = std::filesystem;

int BitDepth(const cv::Mat& image) { return image.depth() == CV_16U ? 16 : 8; }

}  // namespace

std::string OpenCvGrayCodeImportOptions::Check() const {
  STRIA_CHECK_OPTION(!images.empty(), "images is empty; give the folder of captured images");
  STRIA_CHECK_OPTION_GT(projector_width, 1);
  STRIA_CHECK_OPTION_GT(projector_height, 1);
  return {};
}

int ImportOpenCvGrayCode(const OpenCvGrayCodeImportOptions& options, const std::string& out_folder) {
  ThrowIfInvalid(options, "import");
  const GrayCodeOptions code = OpenCvGrayCodeOrder(options.projector_width, options.projector_height);
  const std::vector<GrayFrame> frames = GrayCodeFrames(code);
  const std::vector<std::string> files =
      ListFiles(options.images, {".png", ".tif", ".tiff", ".bmp", ".pgm"});
  if (files.size() != frames.size()) {
    ThrowInputError(options.images,
                    "holds " + std::to_string(files.size()) + " images, but OpenCV's Gray code for a " +
                        std::to_string(options.projector_width) + "x" + std::to_string(options.projector_height) +
                        " projector has " + std::to_string(frames.size()) + " (" +
                        std::to_string(frames.size() - 2) + " patterns, then white, then black)",
                    "Check --projector and that the folder holds one capture's images only");
  }
  const fs::path session_file = fs::path(out_folder) / kManifestName;
  if (fs::exists(session_file) && !options.overwrite) {
    ThrowInputError(out_folder, "already holds a session", "Choose another folder or pass --overwrite");
  }

  SessionManifest manifest;
  manifest.status = SessionStatus::kComplete;
  manifest.patterns = ToSpec(code);
  manifest.projector.id = "unknown (imported)";
  manifest.projector.width = options.projector_width;
  manifest.projector.height = options.projector_height;
  manifest.created = UtcNowIso8601();
  manifest.software = std::string("stria ") + STRIA_VERSION;
  manifest.notes = "imported from " + fs::absolute(options.images).lexically_normal().string() +
                   " as OpenCV GrayCodePattern order (stria import --from opencv-graycode)";

  MakeDirectories(out_folder);
  cv::Scalar white_mean, black_mean;
  for (size_t i = 0; i < files.size(); ++i) {
    ImageExpectation expected;
    if (i > 0) {
      expected = {manifest.camera.width, manifest.camera.height, manifest.camera.bit_depth, manifest.camera.channels};
    }
    const cv::Mat image = ReadImage(files[i], expected);
    if (i == 0) {
      manifest.camera.id = options.camera_id;
      manifest.camera.width = image.cols;
      manifest.camera.height = image.rows;
      manifest.camera.bit_depth = BitDepth(image);
      manifest.camera.channels = image.channels();
    }
    if (frames[i].kind == GrayFrame::Kind::kWhite) white_mean = cv::mean(image);
    if (frames[i].kind == GrayFrame::Kind::kBlack) black_mean = cv::mean(image);
    FrameRecord record;
    record.file = RelativePath(files[i], out_folder);
    record.pattern = static_cast<int>(i);
    manifest.frames.push_back(record);
  }
  if (white_mean[0] <= black_mean[0]) {
    ThrowInputError(files[files.size() - 2],
                    "the white frame is not brighter than the black frame that follows it",
                    "OpenCV order puts white second to last and black last; check the file names sort that way");
  }
  if (!options.calibration.empty()) {
    ReadCalibration(options.calibration);  // refuse a broken file now rather than at reconstruction
    manifest.calibration = RelativePath(options.calibration, out_folder);
  }
  WriteFileAtomic(session_file.string(), ManifestToYaml(manifest));
  STRIA_LOG(Info) << "session " << out_folder << ": " << files.size() << " frames of " << manifest.camera.width
                  << "x" << manifest.camera.height << " referenced in place";
  return static_cast<int>(files.size());
}

}  // namespace stria
