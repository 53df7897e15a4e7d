// Test support for the calib tests (not part of the library): simulated board poses with their truth, observed
// either at the observation level (true corners plus Gaussian noise) or through the simulated rig's renderer.
#pragma once

#include <cmath>
#include <cstdint>
#include <iostream>
#include <random>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core/mat.hpp>

#include "calib/calibrate.h"
#include "geometry/random_draw.h"
#include "pattern/gray_code.h"
#include "sim/board_session.h"
#include "sim/sim_rig.h"
#include "util/error.h"
#include "util/test_util.h"

namespace stria {

// Both lenses of `estimate` against `truth`: focal lengths within `focal_ratio` of the true ones, principal points
// within `principal_point_px` (GoogleTest expectations, each naming the device and parameter).
inline void ExpectIntrinsicsNear(const RigCalibration& estimate, const RigCalibration& truth, double focal_ratio,
                                 double principal_point_px) {
  const char* names[] = {"fx", "fy", "cx", "cy"};
  for (const auto& [device, lens, true_lens] :
       {std::tuple{"camera", &estimate.camera, &truth.camera},
        std::tuple{"projector", &estimate.projector, &truth.projector}}) {
    const auto params = lens->Params(), true_params = true_lens->Params();
    for (int i = 0; i < 2; ++i) {
      EXPECT_LT(std::abs(params[i] / true_params[i] - 1), focal_ratio) << device << " " << names[i];
      EXPECT_LT(std::abs(params[2 + i] - true_params[2 + i]), principal_point_px) << device << " " << names[2 + i];
    }
  }
}

// How far an estimated projector_from_camera is from the true one.
struct ExtrinsicError {
  double rotation_deg = 0;    // angle of the rotation between the two
  double translation_mm = 0;  // distance between the two translations
};

inline ExtrinsicError ProjectorFromCameraError(const RigCalibration& estimate, const RigCalibration& truth) {
  const Eigen::AngleAxisd rotation(estimate.projector_from_camera.rotation.transpose() *
                                   truth.projector_from_camera.rotation);
  return {std::abs(rotation.angle()) * 180 / M_PI,
          (estimate.projector_from_camera.translation - truth.projector_from_camera.translation).norm()};
}

// Prints each device's fx, fy, cx, cy error against `truth` with the result's sigma, then the extrinsics' error,
// which it returns.
inline ExtrinsicError PrintErrorsAgainstTruth(const CalibrationResult& result, const RigCalibration& truth) {
  const RigCalibration& c = result.calibration;
  const auto camera = c.camera.Params(), true_camera = truth.camera.Params();
  const auto projector = c.projector.Params(), true_projector = truth.projector.Params();
  for (int i = 0; i < 4; ++i) {
    std::cout << "param " << i << ": camera error " << camera[i] - true_camera[i] << " (sigma "
              << result.camera_sigma[i] << "), projector error " << projector[i] - true_projector[i] << " (sigma "
              << result.projector_sigma[i] << ")\n";
  }
  const ExtrinsicError error = ProjectorFromCameraError(c, truth);
  std::cout << "projector_from_camera error: " << error.rotation_deg << " deg, " << error.translation_mm << " mm\n";
  return error;
}

struct SyntheticBoards {
  BoardTruth truth;
  ChessboardSpec board;
};

// A dense board (15x11 inner corners of 12 mm) at strongly tilted poses (35 to 65 deg) that reach the image's
// corners of the default (full-size) rig: with the full five-coefficient model free, the principal point is the
// weakest parameter (it trades against p1, p2), and this is about the best-conditioned set of 20 poses that keeps
// the board whole in both views.
// `rig` is the truth the poses are made for (default: the full-size rig).
inline SyntheticBoards MakeSyntheticBoards(int poses, uint64_t seed,
                                           const RigCalibration& rig = DefaultSimCalibration()) {
  SimSceneOptions scene;
  scene.name = "board";
  scene.board_cols = 15;
  scene.board_rows = 11;
  scene.board_square_mm = 12;
  BoardPoseOptions options;
  options.min_tilt_deg = 35;
  options.max_tilt_deg = 65;
  options.min_distance_mm = 250;
  options.max_distance_mm = 450;
  options.centre_fraction = 0.9;
  options.poses = poses;
  options.seed = seed;
  SyntheticBoards s;
  s.truth = RandomBoardPoses(rig, scene, options);
  s.board.cols = s.truth.cols;
  s.board.rows = s.truth.rows;
  s.board.square_mm = s.truth.square_mm;
  return s;
}

// The true corners of every pose plus independent Gaussian noise of noise_px per coordinate in both devices; with
// dense_per_view > 0 also that many dense samples per pose (ViewObservation::dense): random points of the board's
// area through the true camera lens (the exact camera position) and the true projector lens (plus Gaussian noise
// of dense_noise_px per coordinate). Both sigmas must be > 0 (a noise-free solve has no sigmas to report).
inline CalibrationData ObserveWithNoise(const SyntheticBoards& s, double noise_px, std::mt19937_64& rng,
                                        int dense_per_view = 0, double dense_noise_px = 0) {
  const RigCalibration& rig = s.truth.calibration;
  CalibrationData data(s.board, rig.camera.width, rig.camera.height, rig.projector.width, rig.projector.height);
  std::normal_distribution<double> noise(0.0, noise_px);
  STRIA_CHECK(noise_px > 0 && (dense_per_view == 0 || dense_noise_px > 0));
  for (size_t v = 0; v < s.truth.poses.size(); ++v) {
    ViewObservation view;
    view.view = static_cast<int>(v);
    for (size_t k = 0; k < s.truth.poses[v].camera_corners.size(); ++k) {
      view.camera.push_back(s.truth.poses[v].camera_corners[k] + DrawVector2(noise, rng));
      view.projector.push_back(s.truth.poses[v].projector_corners[k] + DrawVector2(noise, rng));
      view.projector_valid.push_back(true);
    }
    std::uniform_real_distribution<double> along_x(0, (s.truth.cols - 1) * s.truth.square_mm);
    std::uniform_real_distribution<double> along_y(0, (s.truth.rows - 1) * s.truth.square_mm);
    std::normal_distribution<double> dense_noise(0.0, dense_per_view > 0 ? dense_noise_px : 1.0);
    const Rigid3d& camera_from_board = s.truth.poses[v].camera_from_board;
    for (int i = 0; i < dense_per_view; ++i) {
      // Sequenced (a call's arguments are evaluated in an unspecified order), y first as DrawVector2 draws.
      const double board_y = along_y(rng), board_x = along_x(rng);
      const Eigen::Vector3d in_camera = camera_from_board * Eigen::Vector3d(board_x, board_y, 0);
      const Eigen::Vector2d dense_error = DrawVector2(dense_noise, rng);
      Eigen::Vector2d camera, projector;
      if (!rig.camera.Project(in_camera, &camera) || !rig.projector.Project(rig.projector_from_camera * in_camera, &projector)) {
        continue;
      }
      view.dense.push_back({camera, projector + dense_error});
    }
    data.AddView(view);
  }
  return data;
}

// Poses of a board for the rendered tests (by default the 9x7 chessboard of 20 mm squares; a ChArUco board gets its
// markers): the simulated rig scaled by `scale` (0.5: a 640x512 camera and a 512x384 projector), 1 % sensor noise,
// `supersampling` rays per pixel per axis, tilts 20 to 50 deg; the last `partial_poses` poses partly out of the
// camera's view (BoardPoseOptions::partial_poses).
struct RenderedBoards {
  BoardTruth truth;
  ChessboardSpec board;
  GrayCodeOptions code;
  SimRigOptions rig_options;
};

inline ChessboardSpec NineBySevenBoard() {
  ChessboardSpec board;
  board.cols = 9;
  board.rows = 7;
  board.square_mm = 20;
  return board;
}

inline RenderedBoards MakeRenderedBoards(int poses, uint64_t seed, double scale = 0.5,
                                         const ChessboardSpec& board = NineBySevenBoard(), int partial_poses = 0,
                                         int supersampling = 2) {
  RenderedBoards out;
  out.board = board;
  out.rig_options.rig = ScaledSimCalibration(scale);
  out.rig_options.scene.name = "board";
  out.rig_options.scene.board_cols = board.cols;
  out.rig_options.scene.board_rows = board.rows;
  out.rig_options.scene.board_square_mm = board.square_mm;
  if (board.kind == BoardKind::kCharuco) {
    out.rig_options.scene.board_marker_mm = board.marker_mm;
    out.rig_options.scene.board_dictionary = board.dictionary;
  }
  out.rig_options.photometry.noise_sigma = 0.01;
  out.rig_options.photometry.supersampling = supersampling;
  out.rig_options.seed = seed;
  BoardPoseOptions pose_options;
  pose_options.poses = poses;
  pose_options.partial_poses = partial_poses;
  pose_options.seed = seed;
  pose_options.margin_px = 6;
  pose_options.max_tilt_deg = 50;
  out.truth = RandomBoardPoses(out.rig_options.rig, out.rig_options.scene, pose_options);
  out.code.projector_width = out.rig_options.rig.projector.width;
  out.code.projector_height = out.rig_options.rig.projector.height;
  return out;
}

// The full Gray-code sequence of pose `view` rendered with `options` (noise draw view * 1000 + frame index).
inline std::vector<cv::Mat> RenderBoardPose(const RenderedBoards& poses, const SimRigOptions& options, int view) {
  SimRigOptions pose_options = options;
  pose_options.scene.camera_from_board = poses.truth.poses[view].camera_from_board;
  const SimRig rig(pose_options);
  std::vector<cv::Mat> frames;
  const std::vector<GrayFrame> sequence = GrayCodeFrames(poses.code);
  for (size_t i = 0; i < sequence.size(); ++i) {
    frames.push_back(rig.Render(RenderGrayFrame(poses.code, sequence[i]), view * 1000 + static_cast<int>(i)));
  }
  return frames;
}

}  // namespace stria
