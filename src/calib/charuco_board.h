// ChArUco board observations (OpenCV 4.6 contrib aruco, the API before 4.7's CharucoDetector): markers decoded
// with cv::aruco::detectMarkers (and refineDetectedMarkers against the board's layout), chessboard corners
// interpolated between them with cv::aruco::interpolateCornersCharuco (local homographies of the neighbouring
// markers, then cornerSubPix), every corner with its id. Because each corner is identified on its own, a pose
// where part of the board is out of view or hidden still gives the corners it shows.
#pragma once

#include <opencv2/core/mat.hpp>

#include "calib/board_detect.h"

namespace stria {

// Finds a ChArUco board (board.kind == kCharuco, board valid) in `image` (CV_8UC1 or CV_16UC1, usually the white
// frame of a Gray sequence). The result's corners are sub-pixel camera pixels with their ids (ascending; the
// board corner index of ChessboardSpec::Corners()). As DetectChessboard, failure is a result with a reason: kBlurred
// (checked first, before any search), kPartlyOutOfView (fewer than options.min_charuco_corners corners and
// bright image border), kNotFound (no marker of the board's dictionary, or too few corners: the reason says which).
BoardDetection DetectCharuco(const cv::Mat& image, const ChessboardSpec& board, const BoardDetectOptions& options = {});

}  // namespace stria
