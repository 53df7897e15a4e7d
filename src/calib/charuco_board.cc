#include "calib/charuco_board.h"

#include <algorithm>
#include <numeric>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgproc.hpp>

#include "pattern/charuco_layout.h"
#include "util/error.h"

namespace stria {

BoardDetection DetectCharuco(const cv::Mat& image, const ChessboardSpec& board, const BoardDetectOptions& options) {
  STRIA_CHECK(board.kind == BoardKind::kCharuco);
  STRIA_CHECK(board.Check().empty()) << board.Check();
  STRIA_CHECK(options.Check().empty()) << options.Check();
  const cv::Mat gray = BoardImageTo8Bit(image);
  BoardDetection detection;
  detection.sharpness = EdgeSharpness(gray);
  if (detection.sharpness < options.min_sharpness) {
    detection.status = BoardStatus::kBlurred;
    detection.reason = "the image is blurred (edge sharpness " + std::to_string(detection.sharpness) + " < " +
                       std::to_string(options.min_sharpness) + "): refocus or hold the board still";
    return detection;
  }
  const cv::Ptr<cv::aruco::Dictionary> dictionary = cv::aruco::getPredefinedDictionary(ArucoDictionaryId(board.dictionary));
  const cv::Ptr<cv::aruco::CharucoBoard> layout =
      cv::aruco::CharucoBoard::create(board.cols + 1, board.rows + 1, static_cast<float>(board.square_mm),
                                      static_cast<float>(board.marker_mm), dictionary);
  const cv::Ptr<cv::aruco::DetectorParameters> parameters = cv::aruco::DetectorParameters::create();
  std::vector<std::vector<cv::Point2f>> marker_corners, rejected;
  std::vector<int> marker_ids;
  cv::aruco::detectMarkers(gray, dictionary, marker_corners, marker_ids, parameters, rejected);
  if (!marker_ids.empty()) {
    // Markers the first pass missed, searched where the board's layout puts them.
    const cv::Ptr<cv::aruco::Board> as_board = layout.staticCast<cv::aruco::Board>();
    cv::aruco::refineDetectedMarkers(gray, as_board, marker_corners, marker_ids, rejected);
  }
  // Markers of the dictionary that are not on this board (another board in view, a false decode) are dropped.
  const int num_markers = CharucoMarkerCount(board.cols + 1, board.rows + 1);
  std::vector<std::vector<cv::Point2f>> kept_corners;
  std::vector<int> kept_ids;
  for (size_t m = 0; m < marker_ids.size(); ++m) {
    if (marker_ids[m] >= 0 && marker_ids[m] < num_markers) {
      kept_corners.push_back(marker_corners[m]);
      kept_ids.push_back(marker_ids[m]);
    }
  }
  detection.markers = static_cast<int>(kept_ids.size());
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
  if (!kept_ids.empty()) {
    cv::aruco::interpolateCornersCharuco(kept_corners, kept_ids, gray, layout, corners, ids);
  }
  if (static_cast<int>(corners.size()) < options.min_charuco_corners) {
    const std::string seen = std::to_string(detection.markers) + " of " + std::to_string(num_markers) + " " +
                             board.dictionary + " markers and " + std::to_string(corners.size()) + " corners";
    if (BrightBorderFraction(gray) >= options.border_fraction && detection.markers > 0) {
      detection.status = BoardStatus::kPartlyOutOfView;
      detection.reason = "too few ChArUco corners (" + seen + ", need " +
                         std::to_string(options.min_charuco_corners) +
                         ") and bright parts of the image reach its border: move more of the board into view";
    } else {
      detection.status = BoardStatus::kNotFound;
      detection.reason = detection.markers == 0
                             ? "no marker of the " + board.Describe() +
                                   " found: check the board, its dictionary and marker size, lighting and focus"
                             : "too few ChArUco corners (" + seen + ", need " +
                                   std::to_string(options.min_charuco_corners) +
                                   "): show more of the board, closer or less tilted";
    }
    return detection;
  }
  // OpenCV's own refinement inside interpolateCornersCharuco is coarse (0.7 px RMS on the simulated board), so
  // every corner is refined again, with a window that stays clear of the markers' edges: half of it at most
  // 0.45 x the distance to the nearest marker corner (the marker's border sits (square - marker) / 2 from the
  // chessboard corner along both axes), at least 2 px, at most subpixel_half_window_px.
  for (cv::Point2f& corner : corners) {
    double nearest = 1e30;
    for (const std::vector<cv::Point2f>& marker : kept_corners) {
      for (const cv::Point2f& c : marker) nearest = std::min(nearest, static_cast<double>(cv::norm(c - corner)));
    }
    const int half = std::clamp(static_cast<int>(0.45 * nearest), 2, options.subpixel_half_window_px);
    std::vector<cv::Point2f> one = {corner};
    cv::cornerSubPix(gray, one, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-4));
    corner = one[0];
  }
  std::vector<size_t> order(ids.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return ids[a] < ids[b]; });
  for (const size_t k : order) {
    detection.corners.emplace_back(corners[k].x, corners[k].y);
    detection.ids.push_back(ids[k]);
  }
  detection.status = BoardStatus::kFound;
  return detection;
}

}  // namespace stria
