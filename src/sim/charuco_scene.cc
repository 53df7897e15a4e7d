// The simulated ChArUco board: one face (the board with its one-square margin) whose albedo is computed at each
// hit from the board's layout, so that square edges and marker cells are exact in the board frame.
#include <cmath>
#include <memory>
#include <vector>

#include "geometry/rigid3.h"
#include "pattern/charuco_layout.h"
#include "sim/scenes.h"

namespace stria {
namespace {

struct CharucoAlbedo {
  int squares_x = 0, squares_y = 0;
  double square_mm = 0;
  double white = 1, black = 0;
  Rigid3d board_from_camera;
  std::vector<CharucoMarker> markers;
  std::vector<int> marker_of_square;  // squares_x * squares_y, -1 for black squares

  double At(const Eigen::Vector3d& point_in_camera) const {
    const Eigen::Vector3d p = board_from_camera * point_in_camera;
    // Square (a, b) counted from the board's top-left square (OpenCV's), which is black.
    const int a = static_cast<int>(std::floor(p.x() / square_mm)) + 1;
    const int b = static_cast<int>(std::floor(p.y() / square_mm)) + 1;
    if (a < 0 || b < 0 || a >= squares_x || b >= squares_y) return white;  // the margin
    const int marker = marker_of_square[static_cast<size_t>(b * squares_x + a)];
    if (marker < 0) return black;
    const CharucoMarker& m = markers[static_cast<size_t>(marker)];
    const int cells = m.bits.cols;
    const double u = (p.x() - m.top_left_mm.x) / m.side_mm * cells;
    const double v = (p.y() - m.top_left_mm.y) / m.side_mm * cells;
    if (u < 0 || v < 0 || u >= cells || v >= cells) return white;
    return m.bits.at<uint8_t>(static_cast<int>(v), static_cast<int>(u)) > 0 ? white : black;
  }
};

}  // namespace

void AddCharucoBoard(const SimSceneOptions& options, Scene* scene) {
  const double s = options.board_square_mm;
  auto albedo = std::make_shared<CharucoAlbedo>();
  albedo->squares_x = options.board_cols + 1;
  albedo->squares_y = options.board_rows + 1;
  albedo->square_mm = s;
  albedo->white = options.albedo;
  albedo->black = options.board_black_albedo;
  albedo->board_from_camera = Inverse(options.camera_from_board);
  albedo->markers = CharucoMarkers(albedo->squares_x, albedo->squares_y, s, options.board_marker_mm,
                                   options.board_dictionary);
  albedo->marker_of_square.assign(static_cast<size_t>(albedo->squares_x * albedo->squares_y), -1);
  for (size_t m = 0; m < albedo->markers.size(); ++m) {
    const cv::Point2d centre = albedo->markers[m].top_left_mm + cv::Point2d(1, 1) * (options.board_marker_mm / 2);
    const int a = static_cast<int>(std::floor(centre.x / s)) + 1;
    const int b = static_cast<int>(std::floor(centre.y / s)) + 1;
    albedo->marker_of_square[static_cast<size_t>(b * albedo->squares_x + a)] = static_cast<int>(m);
  }
  // The squares span [-s, cols s] x [-s, rows s]; the margin adds one square on every side (as the chessboard).
  const double x0 = -2 * s, x1 = (options.board_cols + 1) * s, y0 = -2 * s, y1 = (options.board_rows + 1) * s;
  std::vector<Eigen::Vector3d> corners = {{x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}};
  for (Eigen::Vector3d& corner : corners) corner = options.camera_from_board * corner;
  // Counter-clockwise seen from the camera side (board -z).
  const Eigen::Vector3d toward_camera = options.camera_from_board.rotation * -Eigen::Vector3d::UnitZ();
  if ((corners[1] - corners[0]).cross(corners[2] - corners[0]).dot(toward_camera) < 0) {
    std::swap(corners[1], corners[3]);
  }
  SceneFace face = MakeFace(corners, 1, options.albedo);
  face.albedo_at = [albedo](const Eigen::Vector3d& point) { return albedo->At(point); };
  scene->faces.push_back(face);
}

}  // namespace stria
