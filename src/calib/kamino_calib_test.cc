// Real data: the 5 chessboard poses of kamino410/procam-calibration (../shared/datasets/kamino-procam-graycode,
// SOURCE.md there), calibrated by Stria and compared with the upstream tool's results (first commit: rms 0.425;
// the team's OpenCV 4.6 rerun: rms 0.404, derived/). Skips with the reason where ../shared is absent.
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/calibrate_session.h"
#include "decode/gray_decode.h"
#include "geometry/calibration.h"
#include "geometry/fit.h"
#include "triangulate/triangulate.h"
#include "util/test_util.h"

namespace stria {
namespace {

namespace fs = std::filesystem;

// The triangulated points of one pose inside the quadrilateral of the board's outer inner corners (as in
// tests/kamino_test.cc), fitted with a plane: all points and robustly (the dark squares' stray points removed).
struct Flatness {
  PlaneFit plane, robust;
};

Flatness BoardFlatness(const RigCalibration& calibration, const CodeMap& codes,
                       const std::vector<Eigen::Vector2d>& corners) {
  const DepthResult depth = Triangulate(calibration, codes);
  std::vector<cv::Point> quad;
  for (const int k : {0, 8, 62, 54}) quad.emplace_back(cvRound(corners[k].x()), cvRound(corners[k].y()));
  cv::Mat mask(codes.u.size(), CV_8UC1, cv::Scalar(0));
  cv::fillConvexPoly(mask, quad, cv::Scalar(255));
  std::vector<Eigen::Vector3d> board;
  for (int y = 0; y < mask.rows; ++y) {
    for (int x = 0; x < mask.cols; ++x) {
      const cv::Vec3f p = depth.points.at<cv::Vec3f>(y, x);
      if (mask.at<uint8_t>(y, x) != 0 && std::isfinite(p[2])) board.emplace_back(p[0], p[1], p[2]);
    }
  }
  return {FitPlane(board), FitPlaneRobust(board)};
}

TEST(KaminoCalibration, FivePosesCalibrateAndBeatTheUpstreamRms) {
  const std::string datasets = SharedDatasetsDir();
  if (datasets.empty()) GTEST_SKIP() << "../shared/datasets is absent on this machine (set STRIA_SHARED_DIR)";
  const std::string data = datasets + "/kamino-procam-graycode";
  if (!fs::is_directory(data)) GTEST_SKIP() << data << " is absent";

  const GrayCodeOptions code = OpenCvGrayCodeOrder(1024, 768);
  ChessboardSpec board;
  board.cols = 9;
  board.rows = 7;
  board.square_mm = 32.75;  // uncertain (SOURCE.md); reported with 32.75 as the issue asks
  SessionCalibrationOptions options;
  // The saddle-fitted camera corners (measured with cornerSubPix's alone: RMS camera 0.187, projector 0.126, stereo
  // 0.160 px, mean robust flatness 0.170 mm; with the saddle fit 0.166, 0.118, 0.144 px and 0.166 mm).
  options.detect.refinement = CornerRefinement::kSaddleFit;
  CalibrationData calibration(board, 1280, 1024, 1024, 768);
  std::vector<CodeMap> codes;
  for (int pose = 0; pose < 5; ++pose) {
    std::vector<cv::Mat> frames;
    for (int i = 0; i < 42; ++i) {
      char name[64];
      std::snprintf(name, sizeof(name), "/capture_%d/graycode_%02d.png", pose, i);
      frames.push_back(cv::imread(data + name, cv::IMREAD_GRAYSCALE));
      ASSERT_FALSE(frames.back().empty()) << data << name;
    }
    const PoseCheck check = ObservePose(frames, code, board, options, pose, data);
    std::cout << "pose " << pose << ": " << (check.usable ? "usable" : check.reason) << ", "
              << check.projector_corners << " projector corners, local homography RMS "
              << check.mean_homography_rms_px << " px\n";
    ASSERT_TRUE(check.usable) << check.reason;
    calibration.AddView(check.observation);
    codes.push_back(DecodeGray(code, frames, options.decode));
  }
  const CalibrationResult result = calibration.Solve(options.calibrate, data);
  std::cout << CalibrationReport(result);
  ASSERT_TRUE(result.ok) << result.failure;
  const RigCalibration& c = result.calibration;
  const RigCalibration upstream = ImportOpenCvStereo(data + "/derived/rerun_opencv4.6.0_square32.75.xml",
                                                     OpenCvStereoImportOptions{1280, 1024, 1024, 768, 1.0})
                                      .calibration;
  std::cout << "Stria RMS camera " << c.rms_camera_px << " projector " << c.rms_projector_px << " stereo "
            << c.rms_stereo_px << " px; upstream first commit 0.425, OpenCV 4.6 rerun " << upstream.rms_stereo_px
            << " px\n";
  std::cout << "camera K: Stria (" << c.camera.fx << ", " << c.camera.fy << ", " << c.camera.cx << ", "
            << c.camera.cy << ") rerun (" << upstream.camera.fx << ", " << upstream.camera.fy << ", "
            << upstream.camera.cx << ", " << upstream.camera.cy << ")\n";
  std::cout << "projector K: Stria (" << c.projector.fx << ", " << c.projector.fy << ", " << c.projector.cx << ", "
            << c.projector.cy << ") rerun (" << upstream.projector.fx << ", " << upstream.projector.fy << ", "
            << upstream.projector.cx << ", " << upstream.projector.cy << ")\n";
  const Eigen::Vector3d& t = c.projector_from_camera.translation;
  const Eigen::Vector3d& tu = upstream.projector_from_camera.translation;
  std::cout << "projector_from_camera t: Stria (" << t.x() << ", " << t.y() << ", " << t.z() << ") rerun (" << tu.x()
            << ", " << tu.y() << ", " << tu.z() << ") mm\n";
  // The same camera and comparable projector intrinsics as the upstream tool (same data, same lens model).
  EXPECT_NEAR(c.camera.fx / upstream.camera.fx, 1.0, 0.02);
  EXPECT_NEAR(c.projector.fx / upstream.projector.fx, 1.0, 0.03);
  EXPECT_LT(c.rms_stereo_px, upstream.rms_stereo_px) << "Stria's joint refinement should beat the OpenCV rerun";

  // Flatness of each triangulated board (the same decoding) with Stria's calibration, the upstream first commit's
  // (as tests/kamino_test.cc triangulates) and the OpenCV 4.6 rerun's.
  const RigCalibration first_commit = ImportOpenCvStereo(data + "/calibration_result.first_commit_ccf1cd8.xml",
                                                         OpenCvStereoImportOptions{1280, 1024, 1024, 768, 1.0})
                                          .calibration;
  std::printf("pose  points  plane RMS mm: Stria  first commit  rerun   robust RMS mm: Stria  first commit  rerun\n");
  double sum_stria = 0, sum_first = 0, sum_rerun = 0;
  for (int pose = 0; pose < 5; ++pose) {
    const std::vector<Eigen::Vector2d>& corners = calibration.views()[pose].camera;
    const Flatness stria = BoardFlatness(c, codes[pose], corners);
    const Flatness first = BoardFlatness(first_commit, codes[pose], corners);
    const Flatness rerun = BoardFlatness(upstream, codes[pose], corners);
    ASSERT_TRUE(stria.plane.ok && first.plane.ok && rerun.plane.ok) << "pose " << pose;
    std::printf("%4d  %6d  %18.3f  %12.3f  %6.3f  %19.3f  %12.3f  %6.3f\n", pose, stria.plane.num_points,
                stria.plane.rms_mm, first.plane.rms_mm, rerun.plane.rms_mm, stria.robust.rms_mm, first.robust.rms_mm,
                rerun.robust.rms_mm);
    sum_stria += stria.robust.rms_mm;
    sum_first += first.robust.rms_mm;
    sum_rerun += rerun.robust.rms_mm;
    EXPECT_LT(stria.robust.rms_mm, 0.8) << "pose " << pose;  // tests/kamino_test.cc's bound for the upstream one
  }
  std::printf("mean robust RMS: Stria %.3f, first commit %.3f, rerun %.3f mm\n", sum_stria / 5, sum_first / 5,
              sum_rerun / 5);
  // Measured: 0.170 against 0.361 and 0.345 mm (docs/calibration.md has the table).
  EXPECT_LT(sum_stria, sum_first) << "Stria's calibration should triangulate the boards flatter";
  EXPECT_LT(sum_stria, sum_rerun);
}

}  // namespace
}  // namespace stria
