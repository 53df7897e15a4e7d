// The real third-party capture in ../shared/datasets/kamino-procam-graycode (5 poses of a flat chessboard on a
// wall, OpenCV GrayCodePattern order, 1280x1024 camera, 1024x768 projector; read its SOURCE.md): imported in
// place, decoded and triangulated with the upstream first-commit calibration; the board must come out flat, and
// our decoding must agree with OpenCV 4.6's GrayCodePattern::getProjPixel where both decode.
// Skipped, saying why, where the dataset is absent.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/structured_light.hpp>

#include "geometry/calibration.h"
#include "pipeline/import.h"
#include "pipeline/reconstruct.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/test_util.h"

namespace stria {
namespace {

namespace fs = std::filesystem;

constexpr int kProjectorWidth = 1024;
constexpr int kProjectorHeight = 768;
// The thresholds of the upstream README example (calibrate.py -black_thr 40 -white_thr 5).
constexpr int kOpenCvBlackThreshold = 40;
constexpr int kOpenCvWhiteThreshold = 5;

struct Agreement {
  int opencv_decoded = 0;
  int both_decoded = 0;
  int agree = 0;  // both decoded and within 1 projector px on both axes
};

Agreement CompareWithOpenCv(const std::vector<std::string>& files, const cv::Mat& u, const cv::Mat& v) {
  std::vector<cv::Mat> images;
  for (const std::string& file : files) images.push_back(cv::imread(file, cv::IMREAD_GRAYSCALE));
  const cv::Mat black = images.back();
  images.pop_back();
  const cv::Mat white = images.back();
  images.pop_back();
  cv::structured_light::GrayCodePattern::Params params;
  params.width = kProjectorWidth;
  params.height = kProjectorHeight;
  const cv::Ptr<cv::structured_light::GrayCodePattern> opencv = cv::structured_light::GrayCodePattern::create(params);
  opencv->setBlackThreshold(kOpenCvBlackThreshold);
  opencv->setWhiteThreshold(kOpenCvWhiteThreshold);
  Agreement result;
  for (int y = 0; y < white.rows; ++y) {
    for (int x = 0; x < white.cols; ++x) {
      if (white.at<uint8_t>(y, x) - black.at<uint8_t>(y, x) <= kOpenCvBlackThreshold) continue;
      cv::Point projector;
      if (opencv->getProjPixel(images, x, y, projector)) continue;  // true means "error" in OpenCV's API
      ++result.opencv_decoded;
      const float ours_u = u.at<float>(y, x);
      const float ours_v = v.at<float>(y, x);
      if (!std::isfinite(ours_u) || !std::isfinite(ours_v)) continue;
      ++result.both_decoded;
      if (std::abs(ours_u - static_cast<float>(projector.x)) <= 1.0f &&
          std::abs(ours_v - static_cast<float>(projector.y)) <= 1.0f) {
        ++result.agree;
      }
    }
  }
  return result;
}

TEST(KaminoTest, BoardPosesDecodeFlatAndAgreeWithOpenCv) {
  const std::string datasets = SharedDatasetsDir();
  if (datasets.empty()) GTEST_SKIP() << "../shared/datasets is absent on this machine (set STRIA_SHARED_DIR)";
  const fs::path data = fs::path(datasets) / "kamino-procam-graycode";
  if (!fs::is_directory(data)) GTEST_SKIP() << data << " is absent";

  const std::string folder = MakeTestFolder();
  OpenCvStereoImportOptions import_options;
  import_options.camera_width = 1280;
  import_options.camera_height = 1024;
  import_options.projector_width = kProjectorWidth;
  import_options.projector_height = kProjectorHeight;
  const OpenCvStereoImport imported =
      ImportOpenCvStereo((data / "calibration_result.first_commit_ccf1cd8.xml").string(), import_options);
  const std::string calibration = folder + "/kamino.yaml";
  WriteCalibration(calibration, imported.calibration);

  std::printf("pose  decoded%%  points   plane_rms  plane_max  opencv_decoded  both  agree%%\n");
  for (int pose = 0; pose < 5; ++pose) {
    const std::string images = (data / ("capture_" + std::to_string(pose))).string();
    const std::string session = folder + "/pose" + std::to_string(pose);
    OpenCvGrayCodeImportOptions options;
    options.images = images;
    options.projector_width = kProjectorWidth;
    options.projector_height = kProjectorHeight;
    options.calibration = calibration;
    ASSERT_EQ(ImportOpenCvGrayCode(options, session), 42);

    ReconstructOptions reconstruct;
    reconstruct.fit_plane = true;
    reconstruct.write_previews = pose == 0;
    const ReconstructSummary summary = Reconstruct(session, session + "/reconstruction", reconstruct);
    const cv::Mat u = ReadImage(session + "/reconstruction/u.tiff");
    const cv::Mat v = ReadImage(session + "/reconstruction/v.tiff");
    const Agreement agreement = CompareWithOpenCv(ListFiles(images, {".png"}), u, v);
    const double pixels = 1280.0 * 1024.0;
    const double agree = agreement.both_decoded > 0 ? double(agreement.agree) / agreement.both_decoded : 0;
    std::printf("%4d  %7.2f  %7d  %9.4f  %9.4f  %14d  %6d  %6.2f\n", pose, 100 * summary.decoded_pixels / pixels,
                summary.points, summary.plane_fit.rms_mm, summary.plane_fit.max_abs_mm, agreement.opencv_decoded,
                agreement.both_decoded, 100 * agree);

    // Tolerances, from the run recorded in docs/results.md: the board lights most of the image, and the plane
    // fits in units of the board's squares (the calibration's T is in those units; SOURCE.md).
    EXPECT_GT(summary.decoded_pixels, 0.5 * pixels) << "pose " << pose;
    ASSERT_TRUE(summary.plane_fit.ok) << "pose " << pose;
    EXPECT_LT(summary.plane_fit.rms_mm, 0.5) << "pose " << pose;
    EXPECT_GT(agree, 0.99) << "pose " << pose;
  }
}

}  // namespace
}  // namespace stria
