#include "calib/board_detect.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/charuco_board.h"
#include "pattern/charuco_layout.h"
#include "util/error.h"
#include "util/options.h"

namespace stria {
cv::Mat BoardImageTo8Bit(const cv::Mat& image) {
  STRIA_CHECK(image.type() == CV_8UC1 || image.type() == CV_16UC1) << "board image type " << image.type();
  if (image.type() == CV_8UC1) return image;
  cv::Mat out;
  image.convertTo(out, CV_8U, 1.0 / 257.0);
  return out;
}

// Mean gradient magnitude over the strongest 1 % of pixels, divided by the image's contrast (p99 - p1).
double EdgeSharpness(const cv::Mat& gray) {
  cv::Mat gx, gy, magnitude;
  cv::Sobel(gray, gx, CV_32F, 1, 0, 3, 1.0 / 8);
  cv::Sobel(gray, gy, CV_32F, 0, 1, 3, 1.0 / 8);
  cv::magnitude(gx, gy, magnitude);
  std::vector<float> values(magnitude.begin<float>(), magnitude.end<float>());
  std::vector<uint8_t> intensities(gray.begin<uint8_t>(), gray.end<uint8_t>());
  if (values.empty()) return 0;
  const size_t top = std::max<size_t>(1, values.size() / 100);
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(top), values.end(),
                   std::greater<float>());
  double sum = 0;
  for (size_t i = 0; i < top; ++i) sum += static_cast<double>(values[i]);
  std::sort(intensities.begin(), intensities.end());
  const double contrast = intensities[intensities.size() * 99 / 100] - intensities[intensities.size() / 100];
  return contrast > 0 ? sum / static_cast<double>(top) / contrast : 0;
}

// Fraction of the image border's pixels in the bright (Otsu) class.
double BrightBorderFraction(const cv::Mat& gray) {
  cv::Mat binary;
  cv::threshold(gray, binary, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  int bright = 0, total = 0;
  for (int x = 0; x < binary.cols; ++x) {
    bright += (binary.at<uint8_t>(0, x) > 0) + (binary.at<uint8_t>(binary.rows - 1, x) > 0);
    total += 2;
  }
  for (int y = 0; y < binary.rows; ++y) {
    bright += (binary.at<uint8_t>(y, 0) > 0) + (binary.at<uint8_t>(y, binary.cols - 1) > 0);
    total += 2;
  }
  return total > 0 ? static_cast<double>(bright) / total : 0;
}


std::string ChessboardSpec::Check() const {
  STRIA_CHECK_OPTION_GE(cols, 2);
  STRIA_CHECK_OPTION_GE(rows, 2);
  STRIA_CHECK_OPTION_GT(square_mm, 0.0);
  if (kind == BoardKind::kChessboard) {
    STRIA_CHECK_OPTION(cols != rows, "cols = rows = " + std::to_string(cols) +
                                         "; a square corner grid is ambiguous under rotation, use cols != rows");
    return {};
  }
  // ChArUco: the markers' ids resolve the rotation, so square grids are fine.
  STRIA_CHECK_OPTION_GT(marker_mm, 0.0);
  STRIA_CHECK_OPTION_LT(marker_mm, square_mm);
  STRIA_CHECK_OPTION(ArucoDictionaryId(dictionary) >= 0,
                     "dictionary = " + dictionary + "; must be one of " + ArucoDictionaryNames());
  const int markers = CharucoMarkerCount(cols + 1, rows + 1);
  STRIA_CHECK_OPTION(markers <= ArucoDictionarySize(dictionary),
                     "dictionary = " + dictionary + " has " + std::to_string(ArucoDictionarySize(dictionary)) +
                         " markers; a board of " + std::to_string(cols + 1) + "x" + std::to_string(rows + 1) +
                         " squares needs " + std::to_string(markers) + ", use a larger dictionary");
  return {};
}

std::string ChessboardSpec::Describe() const {
  std::ostringstream out;
  if (kind == BoardKind::kChessboard) {
    out << "chessboard " << cols << "x" << rows << " inner corners, " << square_mm << " mm squares";
  } else {
    out << "charuco " << cols + 1 << "x" << rows + 1 << " squares, " << square_mm << " mm squares, " << marker_mm
        << " mm markers, " << dictionary;
  }
  return out.str();
}

std::vector<Eigen::Vector3d> ChessboardSpec::Corners() const {
  std::vector<Eigen::Vector3d> corners;
  for (int j = 0; j < rows; ++j) {
    for (int i = 0; i < cols; ++i) corners.emplace_back(i * square_mm, j * square_mm, 0);
  }
  return corners;
}

ChessboardSpec ParseBoardSize(const std::string& text, double square_mm, const std::string& where) {
  ChessboardSpec board;
  board.square_mm = square_mm;
  const size_t x = text.find('x');
  try {
    if (x == std::string::npos) throw std::invalid_argument("no x");
    size_t used = 0;
    board.cols = std::stoi(text.substr(0, x), &used);
    if (used != x) throw std::invalid_argument("cols");
    board.rows = std::stoi(text.substr(x + 1), &used);
    if (used != text.size() - x - 1) throw std::invalid_argument("rows");
  } catch (const std::exception&) {
    ThrowInputError(where, "'" + text + "' is not a board size", "Give the inner corners as COLSxROWS, e.g. 9x7");
  }
  const std::string violation = board.Check();
  if (!violation.empty()) ThrowInputError(where, violation, "Fix the board size or square size");
  return board;
}

ChessboardSpec ParseBoard(const std::string& text, double square_mm, const std::string& where) {
  const std::string prefix = "charuco";
  if (text.compare(0, prefix.size(), prefix) != 0) return ParseBoardSize(text, square_mm, where);
  const std::string remedy = "Give a ChArUco board as charuco:SXxSY:SQUARE_MM:MARKER_MM:DICT (squares, not inner "
                             "corners), e.g. charuco:11x8:20:15:DICT_5X5_100";
  std::vector<std::string> fields;
  size_t begin = 0;
  while (true) {
    const size_t colon = text.find(':', begin);
    fields.push_back(text.substr(begin, colon == std::string::npos ? std::string::npos : colon - begin));
    if (colon == std::string::npos) break;
    begin = colon + 1;
  }
  if (fields[0] != prefix || fields.size() < 2 || fields.size() > 5) {
    ThrowInputError(where, "'" + text + "' is not a ChArUco board", remedy);
  }
  ChessboardSpec board;
  board.kind = BoardKind::kCharuco;
  const auto number = [&](const std::string& field) {
    size_t used = 0;
    double value = 0;
    try {
      value = std::stod(field, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != field.size()) {
      ThrowInputError(where, "'" + field + "' in '" + text + "' is not a number", remedy);
    }
    return value;
  };
  const size_t x = fields[1].find('x');
  if (x == std::string::npos) ThrowInputError(where, "'" + fields[1] + "' is not SXxSY squares", remedy);
  const double squares_x = number(fields[1].substr(0, x)), squares_y = number(fields[1].substr(x + 1));
  if (squares_x != std::floor(squares_x) || squares_y != std::floor(squares_y) || squares_x < 3 || squares_y < 3 ||
      squares_x > 1000 || squares_y > 1000) {
    ThrowInputError(where, "'" + fields[1] + "': a ChArUco board needs whole numbers of at least 3 squares", remedy);
  }
  board.cols = static_cast<int>(squares_x) - 1;
  board.rows = static_cast<int>(squares_y) - 1;
  board.square_mm = fields.size() > 2 ? number(fields[2]) : square_mm;
  board.marker_mm = fields.size() > 3 ? number(fields[3]) : 0.75 * board.square_mm;
  if (fields.size() > 4) board.dictionary = fields[4];
  const std::string violation = board.Check();
  if (!violation.empty()) ThrowInputError(where, violation, remedy);
  return board;
}

const char* BoardStatusName(BoardStatus status) {
  switch (status) {
    case BoardStatus::kFound: return "found";
    case BoardStatus::kNotFound: return "not found";
    case BoardStatus::kPartlyOutOfView: return "partly out of view";
    case BoardStatus::kBlurred: return "blurred";
  }
  return "?";
}

std::string BoardDetectOptions::Check() const {
  STRIA_CHECK_OPTION_GE(subpixel_half_window_px, 1);
  STRIA_CHECK_OPTION_GT(saddle_radius_fraction, 0.0);
  STRIA_CHECK_OPTION_LE(saddle_radius_fraction, 0.5);
  STRIA_CHECK_OPTION_GE(saddle_max_radius_px, 3.0);
  STRIA_CHECK_OPTION_GE(min_sharpness, 0.0);
  STRIA_CHECK_OPTION_GE(border_fraction, 0.0);
  STRIA_CHECK_OPTION_GE(min_charuco_corners, 4);
  return {};
}

BoardDetection DetectChessboard(const cv::Mat& image, const ChessboardSpec& board,
                                const BoardDetectOptions& options) {
  STRIA_CHECK(board.Check().empty()) << board.Check();
  STRIA_CHECK(options.Check().empty()) << options.Check();
  const cv::Mat gray = BoardImageTo8Bit(image);
  BoardDetection detection;
  detection.sharpness = EdgeSharpness(gray);
  const cv::Size pattern(board.cols, board.rows);
  std::vector<cv::Point2f> corners;
  const bool sharp = detection.sharpness >= options.min_sharpness;
  bool found = sharp && cv::findChessboardCornersSB(gray, pattern, corners, cv::CALIB_CB_NORMALIZE_IMAGE);
  if (sharp && !found) {
    corners.clear();
    found = cv::findChessboardCornersSB(gray, pattern, corners, cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE);
  }
  if (sharp && !found) {
    corners.clear();
    found = cv::findChessboardCorners(gray, pattern, corners,
                                      cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
  }
  if (found && detection.sharpness < options.min_sharpness) {
    found = false;  // corners from a blurred image are biased: the pose is left out with its reason
  }
  if (!found || static_cast<int>(corners.size()) != board.NumCorners()) {
    if (detection.sharpness < options.min_sharpness) {
      detection.status = BoardStatus::kBlurred;
      detection.reason = "the image is blurred (edge sharpness " + std::to_string(detection.sharpness) +
                         " < " + std::to_string(options.min_sharpness) + "): refocus or hold the board still";
    } else if (BrightBorderFraction(gray) >= options.border_fraction) {
      detection.status = BoardStatus::kPartlyOutOfView;
      detection.reason = "the board was not found and bright parts of the image reach its border: the board is "
                         "probably partly out of view; move it fully into the camera's and projector's view";
    } else {
      detection.status = BoardStatus::kNotFound;
      detection.reason = "no " + std::to_string(board.cols) + "x" + std::to_string(board.rows) +
                         " chessboard found: check the board size (inner corners), lighting and focus";
    }
    return detection;
  }
  cv::cornerSubPix(gray, corners, cv::Size(options.subpixel_half_window_px, options.subpixel_half_window_px),
                   cv::Size(-1, -1), cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-4));
  const cv::Point2f& first = corners.front();
  const cv::Point2f& last = corners.back();
  if (first.x + first.y > last.x + last.y) std::reverse(corners.begin(), corners.end());
  for (const cv::Point2f& c : corners) detection.corners.emplace_back(c.x, c.y);
  for (int k = 0; k < board.NumCorners(); ++k) detection.ids.push_back(k);
  if (options.refinement == CornerRefinement::kSaddleFit) {
    const std::vector<Eigen::Vector2d> start = detection.corners;
    const auto at = [&](int i, int j) { return start[static_cast<size_t>(j * board.cols + i)]; };
    for (int j = 0; j < board.rows; ++j) {
      for (int i = 0; i < board.cols; ++i) {
        const size_t index = static_cast<size_t>(j * board.cols + i);
        const Eigen::Vector2d c = start[index];
        double nearest = std::numeric_limits<double>::infinity();
        for (size_t m = 0; m < start.size(); ++m) {
          if (m != index) nearest = std::min(nearest, (start[m] - c).norm());
        }
        const double radius = std::min(options.saddle_max_radius_px, options.saddle_radius_fraction * nearest);
        const Eigen::Vector2d row_direction = at(std::min(i + 1, board.cols - 1), j) - at(std::max(i - 1, 0), j);
        const Eigen::Vector2d column_direction = at(i, std::min(j + 1, board.rows - 1)) - at(i, std::max(j - 1, 0));
        Eigen::Vector2d& refined = detection.corners[index];
        if (radius < 3 || !FitSaddle(gray, c, row_direction, column_direction, radius, &refined)) {
          ++detection.saddle_fallbacks;
        }
      }
    }
  }
  detection.status = BoardStatus::kFound;
  return detection;
}

bool FitSaddle(const cv::Mat& gray, const Eigen::Vector2d& start, const Eigen::Vector2d& row_direction,
               const Eigen::Vector2d& column_direction, double radius_px, Eigen::Vector2d* corner) {
  STRIA_CHECK_EQ(gray.type(), CV_8UC1);
  STRIA_CHECK(radius_px > 0) << radius_px;
  if (!start.allFinite() || !(row_direction.squaredNorm() > 0) || !(column_direction.squaredNorm() > 0)) return false;
  struct Pixel {
    double dx, dy, value;  // offset from `start`, px; intensity in [0, 1]
  };
  std::vector<Pixel> pixels;
  const int x0 = std::max(0, static_cast<int>(std::floor(start.x() - radius_px)));
  const int x1 = std::min(gray.cols - 1, static_cast<int>(std::ceil(start.x() + radius_px)));
  const int y0 = std::max(0, static_cast<int>(std::floor(start.y() - radius_px)));
  const int y1 = std::min(gray.rows - 1, static_cast<int>(std::ceil(start.y() + radius_px)));
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const double dx = x - start.x(), dy = y - start.y();
      if (dx * dx + dy * dy <= radius_px * radius_px) pixels.push_back({dx, dy, gray.at<uint8_t>(y, x) / 255.0});
    }
  }
  constexpr int kParams = 9;  // cx, cy (from start), theta1, theta2, log blur, a, b, gx, gy
  using Vector9 = Eigen::Matrix<double, kParams, 1>;
  using Matrix9 = Eigen::Matrix<double, kParams, kParams>;
  if (pixels.size() < 4 * kParams) return false;
  Vector9 q = Vector9::Zero();
  // An edge along the board's rows has the row direction: its angle is that direction's.
  q(2) = std::atan2(row_direction.y(), row_direction.x());
  q(3) = std::atan2(column_direction.y(), column_direction.x());
  q(4) = std::log(0.5);
  constexpr double kPixelAreaVariance = 1.0 / 12;  // px^2
  const double kMinLogLensBlur = std::log(1e-3);     // px
  const double two_over_root_pi = 2 / std::sqrt(M_PI);
  // Residuals and (optionally) the Jacobian at q; returns the sum of squares.
  const auto evaluate = [&](const Vector9& p, Eigen::MatrixXd* jacobian, Eigen::VectorXd* residuals) {
    const double sin1 = std::sin(p(2)), cos1 = std::cos(p(2)), sin2 = std::sin(p(3)), cos2 = std::cos(p(3));
    // The blur: the pixel's area (a box of variance 1/12 px^2, as a Gaussian) and the lens (exp(p(4)) px).
    const double lens_variance = std::exp(2 * p(4));
    const double variance = kPixelAreaVariance + lens_variance;
    const double k = 1 / std::sqrt(2 * variance);
    const double blur_derivative = lens_variance / variance;  // d z / d p(4) = -z lens_variance / variance
    double cost = 0;
    for (size_t n = 0; n < pixels.size(); ++n) {
      const Pixel& px = pixels[n];
      const double x = px.dx - p(0), y = px.dy - p(1);
      const double z1 = (-sin1 * x + cos1 * y) * k, z2 = (-sin2 * x + cos2 * y) * k;
      const double e1 = std::erf(z1), e2 = std::erf(z2);
      const double saddle = e1 * e2;
      const double gain = 1 + p(7) * px.dx + p(8) * px.dy;
      const double albedo = p(5) + p(6) * saddle;
      const double r = albedo * gain - px.value;
      cost += r * r;
      if (residuals != nullptr) (*residuals)(static_cast<Eigen::Index>(n)) = r;
      if (jacobian == nullptr) continue;
      const double d1 = two_over_root_pi * std::exp(-z1 * z1) * e2;  // d saddle / d z1
      const double d2 = two_over_root_pi * std::exp(-z2 * z2) * e1;  // d saddle / d z2
      const double b_gain = p(6) * gain;
      auto row = jacobian->row(static_cast<Eigen::Index>(n));
      row(0) = b_gain * k * (d1 * sin1 + d2 * sin2);
      row(1) = b_gain * k * (-d1 * cos1 - d2 * cos2);
      row(2) = b_gain * k * d1 * (-cos1 * x - sin1 * y);
      row(3) = b_gain * k * d2 * (-cos2 * x - sin2 * y);
      row(4) = -b_gain * (d1 * z1 + d2 * z2) * blur_derivative;
      row(5) = gain;
      row(6) = saddle * gain;
      row(7) = albedo * px.dx;
      row(8) = albedo * px.dy;
    }
    return cost;
  };
  // The mean and contrast for the starting geometry, by linear least squares (only a and b enter linearly).
  {
    Eigen::MatrixXd jacobian(static_cast<Eigen::Index>(pixels.size()), kParams);
    Eigen::VectorXd residuals(static_cast<Eigen::Index>(pixels.size()));
    evaluate(q, &jacobian, &residuals);  // with a = b = g = 0 the residuals are minus the pixel values
    q.segment<2>(5) = jacobian.middleCols<2>(5).colPivHouseholderQr().solve(-residuals);
  }
  Eigen::MatrixXd jacobian(static_cast<Eigen::Index>(pixels.size()), kParams);
  Eigen::VectorXd residuals(static_cast<Eigen::Index>(pixels.size()));
  double cost = evaluate(q, &jacobian, &residuals);
  double lambda = 1e-3;
  bool converged = false;
  for (int iteration = 0; iteration < 50 && !converged; ++iteration) {
    const Matrix9 normal = jacobian.transpose() * jacobian;
    const Vector9 gradient = jacobian.transpose() * residuals;
    bool improved = false;
    while (!improved && lambda < 1e8) {
      Matrix9 damped = normal;
      damped.diagonal() += lambda * normal.diagonal().cwiseMax(1e-12);
      const Vector9 step = damped.ldlt().solve(-gradient);
      if (!step.allFinite()) return false;
      Vector9 trial = q + step;
      trial(4) = std::max(trial(4), kMinLogLensBlur);  // a sharper lens than this is no different in the model
      const double trial_cost = evaluate(trial, nullptr, nullptr);
      if (trial_cost < cost) {
        q = trial;
        cost = evaluate(q, &jacobian, &residuals);
        lambda = std::max(lambda / 10, 1e-9);
        improved = true;
        converged = step.head<2>().norm() < 1e-4;  // px
      } else {
        lambda *= 10;
      }
    }
    if (!improved) converged = true;  // no step lowers the cost: at the minimum to numerical precision
  }
  const double blur = std::exp(q(4));
  const bool plausible = converged && q.head<2>().norm() <= std::min(1.5, 0.25 * radius_px) && blur < 0.5 * radius_px && std::abs(q(6)) > 0.02 && std::abs(std::sin(q(2) - q(3))) > 0.2;
  if (!plausible) return false;
  *corner = start + q.head<2>();
  return true;
}

BoardDetection DetectBoard(const cv::Mat& image, const ChessboardSpec& board, const BoardDetectOptions& options) {
  return board.kind == BoardKind::kCharuco ? DetectCharuco(image, board, options)
                                           : DetectChessboard(image, board, options);
}

std::string ProjectorCornerOptions::Check() const {
  STRIA_CHECK_OPTION_GE(half_window_px, 0.0);
  STRIA_CHECK_OPTION_GE(min_points, 8);
  STRIA_CHECK_OPTION_GT(max_fit_rms_px, 0.0);
  STRIA_CHECK_OPTION_GT(ransac_threshold_px, 0.0);
  return {};
}

std::vector<ProjectorCorner> ProjectorCorners(const CodeMap& codes, const std::vector<Eigen::Vector2d>& camera_corners,
                                              const ProjectorCornerOptions& options) {
  STRIA_CHECK(codes.HasU() && codes.HasV()) << "projector corners need column and row codes";
  STRIA_CHECK(options.Check().empty()) << options.Check();
  std::vector<ProjectorCorner> result(camera_corners.size());
  for (size_t k = 0; k < camera_corners.size(); ++k) {
    const Eigen::Vector2d& corner = camera_corners[k];
    double half = options.half_window_px;
    if (half <= 0) {
      double nearest = 1e30;
      for (size_t m = 0; m < camera_corners.size(); ++m) {
        if (m != k) nearest = std::min(nearest, (camera_corners[m] - corner).norm());
      }
      half = 0.6 * nearest;
    }
    const int x0 = std::max(0, static_cast<int>(std::floor(corner.x() - half)));
    const int x1 = std::min(codes.u.cols - 1, static_cast<int>(std::ceil(corner.x() + half)));
    const int y0 = std::max(0, static_cast<int>(std::floor(corner.y() - half)));
    const int y1 = std::min(codes.u.rows - 1, static_cast<int>(std::ceil(corner.y() + half)));
    std::vector<cv::Point2d> camera, projector;
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        if (codes.label.at<uint8_t>(y, x) != static_cast<uint8_t>(CodeLabel::kValid)) continue;
        const float u = codes.u.at<float>(y, x);
        const float v = codes.v.at<float>(y, x);
        if (!std::isfinite(u) || !std::isfinite(v)) continue;
        // Relative to the corner, for conditioning.
        camera.emplace_back(x - corner.x(), y - corner.y());
        projector.emplace_back(u, v);
      }
    }
    ProjectorCorner& out = result[k];
    out.points = static_cast<int>(camera.size());
    if (out.points < options.min_points) {
      out.reason = "only " + std::to_string(out.points) + " decoded pixels around the corner (need " +
                   std::to_string(options.min_points) + ")";
      continue;
    }
    // RANSAC keeps mis-decoded pixels (dark squares near the contrast threshold, mixed pixels) out; OpenCV
    // refits the homography to the inliers by least squares.
    std::vector<uint8_t> inlier_mask;
    const cv::Mat h = cv::findHomography(camera, projector, cv::RANSAC, options.ransac_threshold_px, inlier_mask,
                                         2000, 0.999);
    if (h.empty()) {
      out.reason = "the local homography is degenerate";
      continue;
    }
    std::vector<cv::Point2d> camera_inliers, projector_inliers;
    for (size_t i = 0; i < camera.size(); ++i) {
      if (inlier_mask[i]) {
        camera_inliers.push_back(camera[i]);
        projector_inliers.push_back(projector[i]);
      }
    }
    camera.swap(camera_inliers);
    projector.swap(projector_inliers);
    out.points = static_cast<int>(camera.size());
    if (out.points < options.min_points) {
      out.reason = "only " + std::to_string(out.points) + " decoded pixels around the corner agree on a homography (need " +
                   std::to_string(options.min_points) + ")";
      continue;
    }
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> homography(h.ptr<double>());
    double sum = 0;
    for (size_t i = 0; i < camera.size(); ++i) {
      const Eigen::Vector3d mapped = homography * Eigen::Vector3d(camera[i].x, camera[i].y, 1);
      sum += (mapped.head<2>() / mapped.z() - Eigen::Vector2d(projector[i].x, projector[i].y)).squaredNorm();
    }
    out.fit_rms_px = std::sqrt(sum / static_cast<double>(camera.size()));
    const Eigen::Vector3d at_corner = homography * Eigen::Vector3d(0, 0, 1);
    out.pixel = at_corner.head<2>() / at_corner.z();
    if (out.fit_rms_px > options.max_fit_rms_px) {
      out.reason = "the local homography fits the decoded pixels to " + std::to_string(out.fit_rms_px) +
                   " px RMS (limit " + std::to_string(options.max_fit_rms_px) + ")";
      continue;
    }
    out.valid = true;
  }
  return result;
}

}  // namespace stria
