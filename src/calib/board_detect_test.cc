// The chessboard corners of DetectChessboard against the simulated rig's exact corners: the saddle fit
// (CornerRefinement::kSaddleFit) and cv::cornerSubPix on the same rendered white frames.
#include "calib/board_detect.h"

#include <cmath>
#include <iostream>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib_test_boards.h"
#include "util/test_util.h"

namespace stria {
namespace {

// 2-D RMS of detected - true corners over `views` rendered white frames (the rig scaled by 0.5, 1 % noise,
// supersampling 2, the 9x7 board of 20 mm at 20-50 deg; the poses of calibrate_session_accuracy_test, seed 21).
double CornerRms(const RenderedBoards& poses, int views, const BoardDetectOptions& options, int* fallbacks) {
  const std::vector<GrayFrame> sequence = GrayCodeFrames(poses.code);
  STRIA_CHECK(sequence.front().kind == GrayFrame::Kind::kWhite);
  double sum = 0;
  int count = 0;
  for (int view = 0; view < views; ++view) {
    SimRigOptions rig_options = poses.rig_options;
    rig_options.scene.camera_from_board = poses.truth.poses[view].camera_from_board;
    const SimRig rig(rig_options);
    const cv::Mat white = rig.Render(RenderGrayFrame(poses.code, sequence.front()), view * 1000);
    const BoardDetection detection = DetectChessboard(white, poses.board, options);
    EXPECT_EQ(detection.status, BoardStatus::kFound) << "view " << view << ": " << detection.reason;
    if (detection.status != BoardStatus::kFound) continue;
    *fallbacks += detection.saddle_fallbacks;
    for (int k = 0; k < poses.board.NumCorners(); ++k) {
      sum += (detection.corners[k] - poses.truth.poses[view].camera_corners[k]).squaredNorm();
      ++count;
    }
  }
  return count > 0 ? std::sqrt(sum / count) : 1e9;
}

TEST(BoardDetect, SaddleFitCornersAgainstTheTruth) {
  const int views = kSanitizedBuild ? 2 : 6;
  const RenderedBoards poses = MakeRenderedBoards(views, 21);
  BoardDetectOptions subpix;
  subpix.refinement = CornerRefinement::kCornerSubPix;
  int fallbacks = 0, unused = 0;
  BoardDetectOptions saddle;
  saddle.refinement = CornerRefinement::kSaddleFit;
  const double saddle_rms = CornerRms(poses, views, saddle, &fallbacks);
  const double subpix_rms = CornerRms(poses, views, subpix, &unused);
  std::cout << "camera corners against the truth (2-D RMS, " << views << " views): saddle fit " << saddle_rms
            << " px (" << fallbacks << " fallbacks), cornerSubPix " << subpix_rms << " px\n";
  // Measured on these 6 views: saddle 0.014 px, cornerSubPix 0.067 px (20 views: 0.018 and 0.070); before the
  // renderer traced edge pixels with 8 x 8 rays, 0.033 and 0.142 px.
  EXPECT_LT(saddle_rms, 0.03);
  EXPECT_LT(saddle_rms, 0.5 * subpix_rms);
  EXPECT_EQ(fallbacks, 0);
}

// A corner rendered without noise, fitted from starts up to 1 px off: the fit returns to the same point (its
// result does not depend on the start, which cornerSubPix's window does), and a start far from any corner (on a
// plain square) fails instead of returning a point.
TEST(BoardDetect, SaddleFitIndependentOfItsStartAndFailsOffACorner) {
  RenderedBoards poses = MakeRenderedBoards(1, 21);
  poses.rig_options.photometry.noise_sigma = 0;
  poses.rig_options.scene.camera_from_board = poses.truth.poses[0].camera_from_board;
  const SimRig rig(poses.rig_options);
  const cv::Mat white = BoardImageTo8Bit(rig.Render(RenderGrayFrame(poses.code, GrayCodeFrames(poses.code)[0]), 0));
  const std::vector<Eigen::Vector2d>& truth = poses.truth.poses[0].camera_corners;
  const int cols = poses.board.cols;
  const int k = 3 * cols + 4;  // a middle corner
  const Eigen::Vector2d row_direction = truth[k + 1] - truth[k - 1];
  const Eigen::Vector2d column_direction = truth[k + cols] - truth[k - cols];
  const double radius = 0.45 * std::min(row_direction.norm(), column_direction.norm()) / 2;
  Eigen::Vector2d reference;
  ASSERT_TRUE(FitSaddle(white, truth[k], row_direction, column_direction, radius, &reference));
  EXPECT_LT((reference - truth[k]).norm(), 0.1);
  for (const Eigen::Vector2d& offset : {Eigen::Vector2d(0.7, -0.7), Eigen::Vector2d(-1, 0), Eigen::Vector2d(0, 1)}) {
    Eigen::Vector2d fitted;
    ASSERT_TRUE(FitSaddle(white, truth[k] + offset, row_direction, column_direction, radius, &fitted));
    EXPECT_LT((fitted - reference).norm(), 0.02) << offset.transpose();
  }
  // The middle of the square right of and below the corner: no saddle there.
  const Eigen::Vector2d square_centre = (truth[k] + truth[k + 1] + truth[k + cols] + truth[k + cols + 1]) / 4;
  Eigen::Vector2d untouched(-1, -1);
  EXPECT_FALSE(FitSaddle(white, square_centre, row_direction, column_direction, 0.6 * radius, &untouched));
  EXPECT_EQ(untouched, Eigen::Vector2d(-1, -1));
}

}  // namespace
}  // namespace stria
