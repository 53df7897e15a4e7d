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
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/structured_light.hpp>

#include "geometry/calibration.h"
#include "pipeline/import.h"
#include "pipeline/reconstruct.h"
#include "triangulate/triangulate.h"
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

// The board's points: those inside the quadrilateral of the outer inner corners of the 9x7 chessboard, found
// in the white frame. (The paper is a different surface from the wall around it; SOURCE.md.)
struct BoardFit {
  bool found = false;
  PlaneFit plane;         // all board points
  PlaneFit plane_robust;  // FitPlaneRobust: stray points (dark squares' dropouts) removed
};

// Points from a depth map (Z, mm) and the camera's undistorted rays (z = 1).
cv::Mat PointsFromDepth(const cv::Mat& depth, const cv::Mat& rays) {
  cv::Mat points(depth.size(), CV_32FC3);
  for (int y = 0; y < depth.rows; ++y) {
    for (int x = 0; x < depth.cols; ++x) {
      const float z = depth.at<float>(y, x);
      const cv::Vec2f r = rays.at<cv::Vec2f>(y, x);
      points.at<cv::Vec3f>(y, x) = cv::Vec3f(r[0] * z, r[1] * z, z);
    }
  }
  return points;
}

BoardFit FitBoardPlane(const std::string& white_file, const cv::Mat& points) {
  BoardFit result;
  const cv::Mat white = cv::imread(white_file, cv::IMREAD_GRAYSCALE);
  std::vector<cv::Point2f> corners;
  result.found = cv::findChessboardCorners(white, cv::Size(9, 7), corners);
  if (!result.found) return result;
  const std::vector<cv::Point> quad = {corners[0], corners[8], corners[62], corners[54]};
  cv::Mat mask(white.size(), CV_8UC1, cv::Scalar(0));
  cv::fillConvexPoly(mask, quad, cv::Scalar(255));
  std::vector<Eigen::Vector3d> board;
  for (int y = 0; y < points.rows; ++y) {
    for (int x = 0; x < points.cols; ++x) {
      const cv::Vec3f p = points.at<cv::Vec3f>(y, x);
      if (mask.at<uint8_t>(y, x) != 0 && std::isfinite(p[2])) board.emplace_back(p[0], p[1], p[2]);
    }
  }
  result.plane = FitPlane(board);
  result.plane_robust = FitPlaneRobust(board);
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

  const cv::Mat rays = CameraRayTable(imported.calibration.camera);
  std::printf("pose  decoded%%  points   board_points  board_rms  robust_rms  opencv_decoded  both    agree%%\n");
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
    reconstruct.write_previews = pose == 0;
    const ReconstructSummary summary = Reconstruct(session, session + "/reconstruction", reconstruct);
    const cv::Mat u = ReadImage(session + "/reconstruction/u.tiff");
    const cv::Mat v = ReadImage(session + "/reconstruction/v.tiff");
    const std::vector<std::string> files = ListFiles(images, {".png"});
    const Agreement agreement = CompareWithOpenCv(files, u, v);
    const BoardFit board =
        FitBoardPlane(files[40], PointsFromDepth(ReadImage(session + "/reconstruction/depth.tiff"), rays));
    const double pixels = 1280.0 * 1024.0;
    const double agree = agreement.both_decoded > 0 ? double(agreement.agree) / agreement.both_decoded : 0;
    std::printf("%4d  %7.2f  %7d  %12d  %9.4f  %10.4f  %14d  %6d  %6.2f\n", pose,
                100 * summary.decoded_pixels / pixels, summary.points, board.plane.num_points, board.plane.rms_mm,
                board.plane_robust.rms_mm, agreement.opencv_decoded, agreement.both_decoded, 100 * agree);

    // Tolerances, from the run recorded in docs/results.md (robust board RMS 0.18 to 0.58). Lengths are in the
    // calibration's units: its T is in board squares times the square size the upstream script was given (about
    // 32.75 mm; SOURCE.md). The wall around the board is not used: the upstream distortion polynomials (k3 of 3.1
    // and -7.8) were fitted on board corners only and bend the rays outside the board's area.
    EXPECT_GT(summary.decoded_pixels, 0.5 * pixels) << "pose " << pose;
    ASSERT_TRUE(board.found) << "pose " << pose << ": no 9x7 chessboard in " << files[40];
    ASSERT_TRUE(board.plane.ok) << "pose " << pose;
    EXPECT_LT(board.plane_robust.rms_mm, 0.8) << "pose " << pose;
    EXPECT_GT(agree, 0.99) << "pose " << pose;
  }
}

}  // namespace
}  // namespace stria
