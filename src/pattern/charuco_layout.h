// The printed layout of a ChArUco board (OpenCV 4.6 contrib aruco): a chessboard of squares_x x squares_y squares
// whose top-left square is black, with one ArUco marker centred in every white square, ids 0, 1, ... row by row.
// The simulated rig renders it (sim/scenes.h, "board" scene) and the detector (calib/charuco_board.h) names its
// dictionary through the same table, so both agree with what cv::aruco::CharucoBoard::create prints.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

namespace stria {

// OpenCV's predefined dictionary id of a name such as "DICT_5X5_100" (cv::aruco::PREDEFINED_DICTIONARY_NAME),
// or -1 when the name is not one.
int ArucoDictionaryId(const std::string& name);
// The names ArucoDictionaryId knows, comma-separated (for error messages).
std::string ArucoDictionaryNames();
// Number of markers in the dictionary `name` (must be known: a caller bug otherwise).
int ArucoDictionarySize(const std::string& name);
// Markers a board of squares_x x squares_y squares carries: one per white square, floor(x y / 2).
inline int CharucoMarkerCount(int squares_x, int squares_y) { return squares_x * squares_y / 2; }

struct CharucoMarker {
  int id = 0;
  // Top-left corner of the marker in the board frame of calib/board_detect.h (origin at the top-left INNER
  // corner, x along a row, y down; mm) and its side in mm.
  cv::Point2d top_left_mm;
  double side_mm = 0;
  // The marker's cells, (bits + 2) x (bits + 2) with the one-cell black border, row 0 at the top (board -y
  // side), CV_8UC1: 0 black, 255 white. Cell (r, c) covers [top_left + c side / n, + side / n) in x and the same
  // with r in y, n = bits.cols.
  cv::Mat bits;
};

// The markers of the board (square and marker sides in mm, marker < square; dictionary known and large enough),
// in id order. Calls cv::aruco::CharucoBoard::create and drawMarker, so it is OpenCV's layout.
std::vector<CharucoMarker> CharucoMarkers(int squares_x, int squares_y, double square_mm, double marker_mm,
                                          const std::string& dictionary);

}  // namespace stria
