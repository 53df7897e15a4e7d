// Chessboard observations for calibration: the board's inner corners found with sub-pixel accuracy in a camera
// image, and, from the decoded Gray codes around each corner, the corner's position in the projector's image.
// Every failure is a result with a reason, never an exception: a calibration simply leaves the pose out.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "decode/code_map.h"

namespace stria {

enum class BoardKind { kChessboard, kCharuco };

// A planar calibration board: a chessboard, or a ChArUco board (a chessboard with ArUco markers in its white
// squares, calib/charuco_board.h; its corners carry ids, so a partial view still gives usable corners).
// cols x rows are the INNER corners (a ChArUco board of X x Y squares has (X - 1) x (Y - 1)); square side in mm.
// Board frame: origin at the top-left inner corner, x along a row, y down the board, z into it; corner (i, j) at
// (i s, j s, 0), stored row by row (i fastest), the order cv::findChessboardCorners returns and the order of
// OpenCV's ChArUco corner ids. A ChArUco board's top-left square is black (OpenCV 4.6's layout).
struct ChessboardSpec {
  BoardKind kind = BoardKind::kChessboard;
  int cols = 9;
  int rows = 7;
  double square_mm = 20;  // mm
  double marker_mm = 0;   // ChArUco only: side of the ArUco markers, mm (< square_mm)
  std::string dictionary = "DICT_5X5_100";  // ChArUco only: OpenCV's predefined dictionary name

  std::string Check() const;
  int NumCorners() const { return cols * rows; }
  std::vector<Eigen::Vector3d> Corners() const;
  // "chessboard 9x7 inner corners, 20 mm squares" or "charuco 11x8 squares, 20 mm squares, 15 mm markers,
  // DICT_5X5_100": the calibration file's `board` key.
  std::string Describe() const;
};
using BoardSpec = ChessboardSpec;

// Parses "9x7" (inner corners, cols x rows). Throws InputError naming `where` when malformed.
ChessboardSpec ParseBoardSize(const std::string& text, double square_mm, const std::string& where);

// Parses a board given on the command line: "9x7" (a chessboard's inner corners; square side `square_mm`) or
// "charuco:SXxSY:SQUARE:MARKER:DICT" (squares, mm, mm, a DICT_* name), e.g. "charuco:11x8:20:15:DICT_5X5_100";
// "charuco:11x8" alone takes the square from `square_mm`, the marker as 0.75 of it and DICT_5X5_100. Throws
// InputError naming `where` when malformed or invalid (a dictionary too small for the board's markers too).
ChessboardSpec ParseBoard(const std::string& text, double square_mm, const std::string& where);

enum class BoardStatus { kFound, kNotFound, kPartlyOutOfView, kBlurred };
const char* BoardStatusName(BoardStatus status);

// How a chessboard's corners are refined after the search (ChArUco corners always use cv::cornerSubPix).
enum class CornerRefinement {
  kCornerSubPix,  // cv::cornerSubPix only (subpixel_half_window_px)
  // cornerSubPix, then a blurred-saddle model fitted to the image around each corner by least squares (FitSaddle
  // below): the default. On the simulated rig's rendered boards 0.018 px RMS against the exact corners where
  // cornerSubPix leaves 0.070 px; on the kamino session lower RMS and flatter boards (docs/calibration.md, "The
  // camera corners" and "The renderer's edge pixels").
  kSaddleFit,
};

struct BoardDetectOptions {
  CornerRefinement refinement = CornerRefinement::kSaddleFit;
  // cv::cornerSubPix window half-size, camera pixels: the refinement of kCornerSubPix, the start of kSaddleFit and
  // the ChArUco corners' upper limit.
  int subpixel_half_window_px = 5;
  // kSaddleFit: the pixels fitted lie within a circle of this fraction of the distance to the nearest other
  // corner (so that no other edge enters it), at most saddle_max_radius_px; a corner whose circle would be
  // smaller than 3 px keeps its cornerSubPix position.
  double saddle_radius_fraction = 0.45;
  double saddle_max_radius_px = 16;  // camera pixels
  // A board is "blurred" when it is not found and the image's edge sharpness (mean gradient magnitude on the
  // strongest 1 % of edges, divided by the image's contrast) is below this (a sharp step gives about 0.5).
  double min_sharpness = 0.08;
  // A board is "partly out of view" when it is not found and the bright region (Otsu threshold of the image)
  // covers at least this fraction of the image border.
  double border_fraction = 0.05;
  // ChArUco: fewer corners than this (interpolated from the decoded markers) and the pose is "not found"; each
  // corner needs two neighbouring markers decoded (interpolateCornersCharuco's minMarkers).
  int min_charuco_corners = 8;

  std::string Check() const;
};

struct BoardDetection {
  BoardStatus status = BoardStatus::kNotFound;
  std::string reason;                    // for the operator: "" when found
  std::vector<Eigen::Vector2d> corners;  // camera pixels (pixel-centre convention), ChessboardSpec order
  // ids[k]: the board corner (index into ChessboardSpec::Corners()) that corners[k] is. A chessboard gives all
  // corners, ids 0..N-1; a ChArUco board the corners it saw, ascending ids (a partial view gives fewer).
  std::vector<int> ids;
  int markers = 0;                       // ChArUco: markers decoded
  // kSaddleFit: corners whose fit failed (did not converge, moved more than 1.5 px or a quarter of its radius
  // from the cornerSubPix start, or gave an implausible blur or contrast) and kept the cornerSubPix position.
  int saddle_fallbacks = 0;
  double sharpness = 0;                  // the measure of BoardDetectOptions::min_sharpness
};

// Finds the board in `image` (CV_8UC1 or CV_16UC1; usually the all-white frame of a Gray sequence), with
// cv::findChessboardCornersSB (then with CALIB_CB_EXHAUSTIVE) and, when that fails, cv::findChessboardCorners;
// refines corners with cv::cornerSubPix and then (options.refinement = kSaddleFit) FitSaddle. A blurred image (sharpness below min_sharpness) is reported as kBlurred
// without a search, even if a board could be found in it (its corners would be biased). Orders the corners so that the first lies in the image's upper left half (the board's
// 180° ambiguity resolved by image position).
BoardDetection DetectChessboard(const cv::Mat& image, const ChessboardSpec& board,
                                const BoardDetectOptions& options = {});

// Shared by the detectors: a CV_8UC1 or CV_16UC1 image as 8 bits; the edge sharpness of
// BoardDetectOptions::min_sharpness; the fraction of the image border in the bright (Otsu) class.
cv::Mat BoardImageTo8Bit(const cv::Mat& image);
double EdgeSharpness(const cv::Mat& gray);
double BrightBorderFraction(const cv::Mat& gray);

// The saddle fit of CornerRefinement::kSaddleFit for one corner of a chessboard in `gray` (CV_8UC1). Model of
// the pixels p within `radius_px` of `start` (pixel-centre convention):
//   I(p) = (a + b erf(n1.(p - c) / (sqrt(2) s)) erf(n2.(p - c) / (sqrt(2) s))) (1 + g.(p - start)),
// two straight edges through the corner c with unit normals n1, n2 (angles free, so any perspective view of the
// corner fits), a Gaussian blur s (the lens and the pixel's area together), the squares' mean and contrast a, b,
// and a linear illumination gradient g; fitted by Levenberg-Marquardt with analytic derivatives. `row_direction`
// and `column_direction` (image vectors along the board's rows and columns at the corner, e.g. between its
// neighbours) start the edge angles. Unlike cv::cornerSubPix, which interpolates the image and its gradients, it
// compares the model with the pixels as they are, so it has no interpolation bias and no assumption that the
// window is symmetric. Returns false (and leaves *corner alone) when the fit fails (see saddle_fallbacks).
bool FitSaddle(const cv::Mat& gray, const Eigen::Vector2d& start, const Eigen::Vector2d& row_direction,
               const Eigen::Vector2d& column_direction, double radius_px, Eigen::Vector2d* corner);

// Either detector, by board.kind: DetectChessboard or DetectCharuco (calib/charuco_board.h).
BoardDetection DetectBoard(const cv::Mat& image, const ChessboardSpec& board, const BoardDetectOptions& options = {});

struct ProjectorCornerOptions {
  // Half-size of the square window of decoded camera pixels around a corner; 0 = 0.6 of the distance to the
  // nearest neighbouring corner (so the window spans the four squares at the corner).
  double half_window_px = 0;
  int min_points = 40;            // fewer decoded inlier pixels in the window: the corner is rejected
  double ransac_threshold_px = 0.5;  // RANSAC inlier distance of a decoded pixel to the homography, projector px
  double max_fit_rms_px = 0.5;    // a local homography fitting its inliers worse than this (projector px): rejected

  std::string Check() const;
};

struct ProjectorCorner {
  bool valid = false;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // projector pixel of the corner
  double fit_rms_px = 0;  // RMS of the local homography's residuals (projector px, 2-D magnitudes)
  int points = 0;         // decoded pixels used (RANSAC inliers)
  std::string reason;     // why not valid
};

// Per camera corner, the projector position from a local homography (camera -> projector) fitted to the decoded
// pixels (both u and v valid) in a window around it: RANSAC, then least squares on its inliers. `codes` must hold
// u and v.
std::vector<ProjectorCorner> ProjectorCorners(const CodeMap& codes, const std::vector<Eigen::Vector2d>& camera_corners,
                                              const ProjectorCornerOptions& options = {});

}  // namespace stria
