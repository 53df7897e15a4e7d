#include "sim/board_session.h"

#include <cmath>

#include <gtest/gtest.h>

#include "util/test_util.h"

namespace stria {
namespace {

TEST(BoardSession, PosesKeepEveryCornerInBothImagesWithVariedTilts) {
  SimSceneOptions scene;
  scene.name = "board";
  BoardPoseOptions options;
  options.poses = 20;
  const RigCalibration rig = DefaultSimCalibration();
  const BoardTruth truth = RandomBoardPoses(rig, scene, options);
  ASSERT_EQ(truth.poses.size(), 20u);
  double max_tilt = 0, min_tilt = 90;
  for (const BoardPoseTruth& pose : truth.poses) {
    ASSERT_EQ(pose.camera_corners.size(), 63u);
    for (size_t k = 0; k < pose.camera_corners.size(); ++k) {
      EXPECT_TRUE(rig.camera.InImage(pose.camera_corners[k]));
      EXPECT_TRUE(rig.projector.InImage(pose.projector_corners[k]));
    }
    const Eigen::Vector3d normal = pose.camera_from_board.rotation.col(2);
    const double tilt = std::acos(normal.dot(pose.camera_from_board.translation.normalized())) * 180 / M_PI;
    max_tilt = std::max(max_tilt, tilt);
    min_tilt = std::min(min_tilt, tilt);
  }
  EXPECT_GT(max_tilt - min_tilt, 15.0) << "tilts should vary";
  // Deterministic in the seed.
  const BoardTruth again = RandomBoardPoses(rig, scene, options);
  EXPECT_EQ(again.poses[5].camera_corners[7], truth.poses[5].camera_corners[7]);
}

TEST(BoardSession, TruthFileRoundTrips) {
  SimSceneOptions scene;
  scene.name = "board";
  BoardPoseOptions options;
  options.poses = 3;
  const BoardTruth truth = RandomBoardPoses(DefaultSimCalibration(), scene, options);
  const std::string folder = MakeTestFolder();
  WriteBoardTruth(folder + "/board.yaml", truth);
  WriteCalibration(folder + "/calibration.yaml", truth.calibration);
  const BoardTruth read = ReadBoardTruth(folder + "/board.yaml");
  ASSERT_EQ(read.poses.size(), 3u);
  EXPECT_EQ(read.cols, 9);
  EXPECT_NEAR((read.poses[2].camera_corners[10] - truth.poses[2].camera_corners[10]).norm(), 0, 1e-9);
  EXPECT_NEAR((read.poses[1].camera_from_board.translation - truth.poses[1].camera_from_board.translation).norm(), 0,
              1e-9);
}

TEST(BoardSession, TooLargeBoardIsAnInputError) {
  SimSceneOptions scene;
  scene.name = "board";
  scene.board_square_mm = 200;
  BoardPoseOptions options;
  options.poses = 1;
  EXPECT_NE(InputErrorText([&] { RandomBoardPoses(DefaultSimCalibration(), scene, options); })
                .find("no pose keeps the 9x7 board"),
            std::string::npos);
}

}  // namespace
}  // namespace stria
