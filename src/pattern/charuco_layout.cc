#include "pattern/charuco_layout.h"

#include <cmath>

#include <opencv2/aruco/charuco.hpp>

#include "util/error.h"

namespace stria {
namespace {

struct NamedDictionary {
  const char* name;
  cv::aruco::PREDEFINED_DICTIONARY_NAME id;
};

#define STRIA_DICTIONARY_(name) {#name, cv::aruco::name}
constexpr NamedDictionary kDictionaries[] = {
    STRIA_DICTIONARY_(DICT_4X4_50),         STRIA_DICTIONARY_(DICT_4X4_100),
    STRIA_DICTIONARY_(DICT_4X4_250),        STRIA_DICTIONARY_(DICT_4X4_1000),
    STRIA_DICTIONARY_(DICT_5X5_50),         STRIA_DICTIONARY_(DICT_5X5_100),
    STRIA_DICTIONARY_(DICT_5X5_250),        STRIA_DICTIONARY_(DICT_5X5_1000),
    STRIA_DICTIONARY_(DICT_6X6_50),         STRIA_DICTIONARY_(DICT_6X6_100),
    STRIA_DICTIONARY_(DICT_6X6_250),        STRIA_DICTIONARY_(DICT_6X6_1000),
    STRIA_DICTIONARY_(DICT_7X7_50),         STRIA_DICTIONARY_(DICT_7X7_100),
    STRIA_DICTIONARY_(DICT_7X7_250),        STRIA_DICTIONARY_(DICT_7X7_1000),
    STRIA_DICTIONARY_(DICT_ARUCO_ORIGINAL), STRIA_DICTIONARY_(DICT_APRILTAG_16h5),
    STRIA_DICTIONARY_(DICT_APRILTAG_25h9),  STRIA_DICTIONARY_(DICT_APRILTAG_36h10),
    STRIA_DICTIONARY_(DICT_APRILTAG_36h11),
};
#undef STRIA_DICTIONARY_

}  // namespace

int ArucoDictionaryId(const std::string& name) {
  for (const NamedDictionary& entry : kDictionaries) {
    if (name == entry.name) return static_cast<int>(entry.id);
  }
  return -1;
}

std::string ArucoDictionaryNames() {
  std::string names;
  for (const NamedDictionary& entry : kDictionaries) names += (names.empty() ? "" : ", ") + std::string(entry.name);
  return names;
}

int ArucoDictionarySize(const std::string& name) {
  const int id = ArucoDictionaryId(name);
  STRIA_CHECK_GE(id, 0) << "unknown ArUco dictionary " << name;
  return cv::aruco::getPredefinedDictionary(id)->bytesList.rows;
}

std::vector<CharucoMarker> CharucoMarkers(int squares_x, int squares_y, double square_mm, double marker_mm,
                                          const std::string& dictionary) {
  const int id = ArucoDictionaryId(dictionary);
  STRIA_CHECK_GE(id, 0) << "unknown ArUco dictionary " << dictionary;
  STRIA_CHECK(squares_x >= 2 && squares_y >= 2 && marker_mm > 0 && marker_mm < square_mm);
  STRIA_CHECK_LE(CharucoMarkerCount(squares_x, squares_y), ArucoDictionarySize(dictionary));
  const cv::Ptr<cv::aruco::Dictionary> markers = cv::aruco::getPredefinedDictionary(id);
  const cv::Ptr<cv::aruco::CharucoBoard> board = cv::aruco::CharucoBoard::create(
      squares_x, squares_y, static_cast<float>(square_mm), static_cast<float>(marker_mm), markers);
  std::vector<CharucoMarker> out;
  for (size_t m = 0; m < board->ids.size(); ++m) {
    CharucoMarker marker;
    marker.id = board->ids[m];
    // The square OpenCV put the marker in (its float corners only pick the square; the position is recomputed in
    // double). OpenCV's board frame has its origin at the board's outer top-left corner, one square before ours.
    const double square_x = std::floor(static_cast<double>(board->objPoints[m][0].x) / square_mm);
    const double square_y = std::floor(static_cast<double>(board->objPoints[m][0].y) / square_mm);
    const double inset = (square_mm - marker_mm) / 2;
    marker.top_left_mm = cv::Point2d((square_x - 1) * square_mm + inset, (square_y - 1) * square_mm + inset);
    marker.side_mm = marker_mm;
    cv::aruco::drawMarker(markers, marker.id, markers->markerSize + 2, marker.bits, 1);
    out.push_back(marker);
  }
  return out;
}

}  // namespace stria
