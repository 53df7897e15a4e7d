// Real data: the 5 chessboard poses of kamino410/procam-calibration (../shared/datasets/kamino-procam-graycode,
// SOURCE.md there), calibrated by Stria and compared with the upstream tool's results (first commit: rms 0.425;
// the team's OpenCV 4.6 rerun: rms 0.404, derived/). Skips with the reason where ../shared is absent.
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "calib/calibrate_session.h"
#include "geometry/calibration.h"
#include "util/test_util.h"

namespace stria {
namespace {

namespace fs = std::filesystem;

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
  CalibrationData calibration(board, 1280, 1024, 1024, 768);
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
}

}  // namespace
}  // namespace stria
