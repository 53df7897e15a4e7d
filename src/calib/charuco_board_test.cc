// ChArUco boards: the board description and its parsing, detection on the simulated rig's rendered board against
// the exact corners (whole and partial views), and the whole calibration from ChArUco poses, some of them partly
// out of view, against the rig's true calibration (the tolerances of calibrate_session_accuracy_test's chessboard).
#include "calib/charuco_board.h"

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "calib/calib_test_boards.h"
#include "calib/calibrate_session.h"
#include "sim/board_session.h"
#include "sim/sim_rig.h"
#include "util/test_util.h"

namespace stria {
namespace {

constexpr double kScale = 0.5;  // a 640x512 camera and a 512x384 projector keep the test fast
#ifdef STRIA_SANITIZED_BUILD
constexpr int kPoses = 10;  // ASan: fewer poses, the same asserts
constexpr int kPartialPoses = 3;
#else
constexpr int kPoses = 16;
constexpr int kPartialPoses = 4;
#endif

ChessboardSpec Board() { return ParseBoard("charuco:10x8:20:15:DICT_4X4_50", 0, "test"); }

// The shared rendered-board fixture (calib_test_boards.h) with this file's ChArUco board and rig scale.
RenderedBoards MakePoses(int poses, int partial, uint64_t seed) {
  return MakeRenderedBoards(poses, seed, kScale, Board(), partial);
}

std::vector<cv::Mat> Render(const RenderedBoards& poses, int view) {
  return RenderBoardPose(poses, poses.rig_options, view);
}

cv::Mat RenderWhite(const RenderedBoards& poses, int view) {
  SimRigOptions pose_options = poses.rig_options;
  pose_options.scene.camera_from_board = poses.truth.poses[view].camera_from_board;
  const cv::Mat white(poses.code.projector_height, poses.code.projector_width, CV_8UC1, cv::Scalar(255));
  return SimRig(pose_options).Render(white, view * 1000);
}

bool InsideImage(const Eigen::Vector2d& pixel, const LensModel& lens) {
  return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() <= lens.width - 0.5 && pixel.y() <= lens.height - 0.5;
}

TEST(CharucoBoard, ParsesTheCommandLineFormAndExplainsMistakes) {
  const ChessboardSpec board = ParseBoard("charuco:11x8:20:15:DICT_5X5_100", 0, "--board");
  EXPECT_EQ(board.kind, BoardKind::kCharuco);
  EXPECT_EQ(board.cols, 10);  // inner corners = squares - 1
  EXPECT_EQ(board.rows, 7);
  EXPECT_EQ(board.square_mm, 20);
  EXPECT_EQ(board.marker_mm, 15);
  EXPECT_EQ(board.dictionary, "DICT_5X5_100");
  EXPECT_EQ(board.Describe(), "charuco 11x8 squares, 20 mm squares, 15 mm markers, DICT_5X5_100");
  // Short form: square from --square, marker 0.75 of it, DICT_5X5_100.
  const ChessboardSpec short_form = ParseBoard("charuco:6x6", 40, "--board");
  EXPECT_EQ(short_form.marker_mm, 30);
  EXPECT_EQ(short_form.dictionary, "DICT_5X5_100");
  EXPECT_EQ(short_form.cols, short_form.rows);  // a square ChArUco grid is fine: the ids fix its rotation
  // A chessboard is still "COLSxROWS".
  const ChessboardSpec chessboard = ParseBoard("9x7", 20, "--board");
  EXPECT_EQ(chessboard.kind, BoardKind::kChessboard);
  EXPECT_EQ(chessboard.Describe(), "chessboard 9x7 inner corners, 20 mm squares");

  EXPECT_NE(InputErrorText([] { ParseBoard("charuco:11x8:20:15:DICT_9X9_1", 0, "--board"); })
                .find("--board: dictionary = DICT_9X9_1; must be one of DICT_4X4_50"),
            std::string::npos);
  EXPECT_NE(InputErrorText([] { ParseBoard("charuco:11x8:20:25", 0, "--board"); })
                .find("marker_mm = 25; must be < 20"),
            std::string::npos);
  EXPECT_NE(InputErrorText([] { ParseBoard("charuco:15x11:20:15:DICT_4X4_50", 0, "--board"); })
                .find("DICT_4X4_50 has 50 markers; a board of 15x11 squares needs 82"),
            std::string::npos);
  EXPECT_NE(InputErrorText([] { ParseBoard("charuco:11:20", 0, "--board"); }).find("is not SXxSY squares"),
            std::string::npos);
  EXPECT_NE(InputErrorText([] { ParseBoard("charuco:11x8:2o", 0, "--board"); }).find("'2o' in"), std::string::npos);
  EXPECT_NE(InputErrorText([] { ParseBoard("charuco:11x8:20:15:DICT_5X5_100:9", 0, "--board"); })
                .find("e.g. charuco:11x8:20:15:DICT_5X5_100"),
            std::string::npos);
}

// The rendered board is OpenCV's layout: every corner is found with its id, at the exact corner; a partial view
// gives its corners in view with the right ids, where a chessboard detector finds nothing.
TEST(CharucoBoard, DetectsWholeAndPartialBoardsAtTheTrueCorners) {
  const RenderedBoards poses = MakePoses(2, 1, 5);
  const LensModel& camera = poses.rig_options.rig.camera;
  for (int view = 0; view < 2; ++view) {
    const cv::Mat white = RenderWhite(poses, view);
    const BoardDetection detection = DetectCharuco(white, poses.board);
    ASSERT_EQ(detection.status, BoardStatus::kFound) << detection.reason;
    const BoardPoseTruth& truth = poses.truth.poses[view];
    int in_view = 0;
    for (const Eigen::Vector2d& corner : truth.camera_corners) in_view += InsideImage(corner, camera);
    double sum = 0;
    for (size_t k = 0; k < detection.ids.size(); ++k) {
      sum += (detection.corners[k] - truth.camera_corners[detection.ids[k]]).squaredNorm();
    }
    const double rms = std::sqrt(sum / static_cast<double>(detection.ids.size()));
    std::cout << "view " << view << ": " << detection.ids.size() << " of " << in_view << " corners in view ("
              << poses.board.NumCorners() << " on the board), " << detection.markers << " markers, error "
              << rms << " px RMS\n";
    EXPECT_LT(rms, 0.25);
    if (view == 0) {
      EXPECT_EQ(static_cast<int>(detection.ids.size()), poses.board.NumCorners());
    } else {
      EXPECT_LT(in_view, poses.board.NumCorners());
      EXPECT_GE(static_cast<int>(detection.ids.size()), in_view * 3 / 4);
      ChessboardSpec chessboard = poses.board;
      chessboard.kind = BoardKind::kChessboard;
      EXPECT_NE(DetectChessboard(white, chessboard).status, BoardStatus::kFound);
    }
  }
}

TEST(CharucoBoard, BlankImageAndWrongDictionaryGetReasons) {
  const RenderedBoards poses = MakePoses(1, 0, 6);
  const cv::Mat white = RenderWhite(poses, 0);
  ChessboardSpec wrong = poses.board;
  wrong.dictionary = "DICT_6X6_50";
  const BoardDetection missing = DetectCharuco(white, wrong);
  EXPECT_EQ(missing.status, BoardStatus::kNotFound);
  EXPECT_NE(missing.reason.find("no marker of the charuco 10x8 squares"), std::string::npos) << missing.reason;
  const cv::Mat blurred = [&] {
    cv::Mat out;
    cv::GaussianBlur(white, out, cv::Size(0, 0), 6);
    return out;
  }();
  EXPECT_EQ(DetectCharuco(blurred, poses.board).status, BoardStatus::kBlurred);
}

TEST(CharucoBoard, CalibratesFromPosesPartlyOutOfView) {
  const RenderedBoards poses = MakePoses(kPoses, kPartialPoses, 23);
  const SessionCalibrationOptions options;
  const RigCalibration& rig = poses.rig_options.rig;
  CalibrationData data(poses.board, rig.camera.width, rig.camera.height, rig.projector.width, rig.projector.height);
  double camera_sum = 0, projector_sum = 0;
  int camera_count = 0, projector_count = 0, partial_used = 0;
  for (int view = 0; view < kPoses; ++view) {
    const PoseCheck check = ObservePose(Render(poses, view), poses.code, poses.board, options, view, "test");
    ASSERT_TRUE(check.usable) << "pose " << view << ": " << check.reason;
    const BoardPoseTruth& truth = poses.truth.poses[view];
    int seen = 0;
    for (int k = 0; k < poses.board.NumCorners(); ++k) {
      if (!check.observation.CameraValid(k)) continue;
      ++seen;
      camera_sum += (check.observation.camera[k] - truth.camera_corners[k]).squaredNorm();
      ++camera_count;
      if (check.observation.projector_valid[k]) {
        projector_sum += (check.observation.projector[k] - truth.projector_corners[k]).squaredNorm();
        ++projector_count;
      }
    }
    if (seen < poses.board.NumCorners()) {
      ++partial_used;
      std::cout << "pose " << view << ": partial view, " << seen << " of " << poses.board.NumCorners()
                << " corners, " << check.projector_corners << " with a projector position\n";
    }
    EXPECT_GE(check.projector_corners, seen - 3) << "pose " << view;
    data.AddView(check.observation);
  }
  EXPECT_EQ(partial_used, kPartialPoses);  // every partial pose was used (a chessboard would lose all of them)
  const double camera_rms = std::sqrt(camera_sum / camera_count);
  const double projector_rms = std::sqrt(projector_sum / projector_count);
  std::cout << "corner error vs truth (2-D RMS): camera " << camera_rms << " px over " << camera_count
            << " corners, projector " << projector_rms << " px over " << projector_count << "\n";
  EXPECT_LT(camera_rms, 0.25);
  EXPECT_LT(projector_rms, 0.2);

  const CalibrationResult result = data.Solve(options.calibrate);
  ASSERT_TRUE(result.ok) << result.failure;
  std::cout << CalibrationReport(result);
  const RigCalibration& c = result.calibration;
  const ExtrinsicError extrinsic = PrintErrorsAgainstTruth(result, rig);
  // The bounds calibrate_session_accuracy_test (chessboard, 20 poses) had before the renderer's edge pass and the
  // saddle-fitted corners tightened its own; ChArUco corners keep cornerSubPix (measured: principal points within
  // 0.88 px at sigmas of 0.50-0.71, 0.032 deg, 0.41 mm).
  ExpectIntrinsicsNear(c, rig, 2e-3, 1.5);
  EXPECT_LT(extrinsic.rotation_deg, 0.1);
  EXPECT_LT(extrinsic.translation_mm, 0.5);
  EXPECT_LT(c.rms_stereo_px, 0.2);
  EXPECT_LE(result.heldout_rms_px, 1.15 * result.training_rms_px);
}

}  // namespace
}  // namespace stria
