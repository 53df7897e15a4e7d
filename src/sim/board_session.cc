#include "sim/board_session.h"

#include <cmath>
#include <filesystem>
#include <random>

#include <yaml-cpp/yaml.h>

#include "capture/session.h"
#include "sim/scenes.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr int kMaxTriesPerPose = 2000;
constexpr int kNoiseDrawsPerView = 1000;
constexpr const char* kTruthFolder = "ground_truth";

// The outline of the board with its margin, board frame: the margin reaches two squares beyond the inner corners.
std::vector<Eigen::Vector3d> BoardOutline(int cols, int rows, double s) {
  std::vector<Eigen::Vector3d> outline;
  const double x0 = -2 * s, x1 = (cols + 1) * s, y0 = -2 * s, y1 = (rows + 1) * s;
  const int steps = 8;  // along each edge, so that distortion cannot hide a bulge between the corners
  for (int k = 0; k <= steps; ++k) {
    const double f = static_cast<double>(k) / steps;
    outline.emplace_back(x0 + f * (x1 - x0), y0, 0);
    outline.emplace_back(x0 + f * (x1 - x0), y1, 0);
    outline.emplace_back(x0, y0 + f * (y1 - y0), 0);
    outline.emplace_back(x1, y0 + f * (y1 - y0), 0);
  }
  return outline;
}

bool InsideWithMargin(const LensModel& lens, const Eigen::Vector3d& point, double margin) {
  Eigen::Vector2d pixel;
  if (!lens.Project(point, &pixel)) return false;
  return pixel.x() >= margin - 0.5 && pixel.y() >= margin - 0.5 && pixel.x() <= lens.width - 0.5 - margin &&
         pixel.y() <= lens.height - 0.5 - margin;
}

void EmitPoints(YAML::Emitter& out, const char* key, const std::vector<Eigen::Vector2d>& points) {
  out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (const Eigen::Vector2d& p : points) out << p.x() << p.y();
  out << YAML::EndSeq;
}

std::vector<double> ReadNumbers(const YAML::Node& node, const std::string& path, const std::string& key,
                                size_t expected) {
  if (!node[key] || !node[key].IsSequence()) ThrowInputError(path, "missing key '" + key + "'", "Rewrite the file");
  std::vector<double> values;
  try {
    for (const YAML::Node& v : node[key]) values.push_back(v.as<double>());
  } catch (const YAML::Exception& e) {
    ThrowInputError(path, "key '" + key + "' holds a non-number (" + e.what() + ")", "Rewrite the file");
  }
  if (expected > 0 && values.size() != expected) {
    ThrowInputError(path, "key '" + key + "' has " + std::to_string(values.size()) + " numbers, expected " +
                              std::to_string(expected), "Rewrite the file");
  }
  return values;
}

std::vector<Eigen::Vector2d> ToPoints(const std::vector<double>& values) {
  std::vector<Eigen::Vector2d> points;
  for (size_t i = 0; i + 1 < values.size(); i += 2) points.emplace_back(values[i], values[i + 1]);
  return points;
}

}  // namespace

std::string BoardPoseOptions::Check() const {
  STRIA_CHECK_OPTION_GE(poses, 1);
  STRIA_CHECK_OPTION_GT(min_distance_mm, 0.0);
  STRIA_CHECK_OPTION_GE(max_distance_mm, min_distance_mm);
  STRIA_CHECK_OPTION_GE(min_tilt_deg, 0.0);
  STRIA_CHECK_OPTION_GE(max_tilt_deg, min_tilt_deg);
  STRIA_CHECK_OPTION_GT(centre_fraction, 0.0);
  STRIA_CHECK_OPTION_LE(centre_fraction, 1.0);
  STRIA_CHECK_OPTION_LT(max_tilt_deg, 80.0);
  STRIA_CHECK_OPTION_GE(max_roll_deg, 0.0);
  STRIA_CHECK_OPTION_LT(max_roll_deg, 45.0);
  STRIA_CHECK_OPTION_GE(min_projector_cosine, 0.0);
  STRIA_CHECK_OPTION_LT(min_projector_cosine, 1.0);
  STRIA_CHECK_OPTION_GE(margin_px, 0.0);
  STRIA_CHECK_OPTION_GE(partial_poses, 0);
  STRIA_CHECK_OPTION_LE(partial_poses, poses);
  STRIA_CHECK_OPTION_GT(partial_min_visible, 0.0);
  STRIA_CHECK_OPTION_GE(partial_max_visible, partial_min_visible);
  STRIA_CHECK_OPTION_LT(partial_max_visible, 1.0);
  return {};
}

std::vector<Eigen::Vector3d> BoardCorners(int cols, int rows, double square_mm) {
  std::vector<Eigen::Vector3d> corners;
  for (int j = 0; j < rows; ++j) {
    for (int i = 0; i < cols; ++i) corners.emplace_back(i * square_mm, j * square_mm, 0);
  }
  return corners;
}

BoardTruth RandomBoardPoses(const RigCalibration& rig, const SimSceneOptions& scene,
                            const BoardPoseOptions& options) {
  ThrowIfInvalid(options, "BoardPoseOptions");
  ThrowIfInvalid(scene, "SimSceneOptions");
  BoardTruth truth;
  truth.cols = scene.board_cols;
  truth.rows = scene.board_rows;
  truth.square_mm = scene.board_square_mm;
  if (scene.board_marker_mm > 0) {
    truth.marker_mm = scene.board_marker_mm;
    truth.dictionary = scene.board_dictionary;
  }
  truth.calibration = rig;
  const double s = scene.board_square_mm;
  const std::vector<Eigen::Vector3d> corners = BoardCorners(truth.cols, truth.rows, s);
  const std::vector<Eigen::Vector3d> outline = BoardOutline(truth.cols, truth.rows, s);
  const Eigen::Vector3d board_centre((truth.cols - 1) * s / 2, (truth.rows - 1) * s / 2, 0);
  const Rigid3d camera_from_projector = Inverse(rig.projector_from_camera);
  const Eigen::Vector3d projector_centre = camera_from_projector.translation;
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int pose = 0; pose < options.poses; ++pose) {
    const bool partial = pose >= options.poses - options.partial_poses;
    bool found = false;
    for (int attempt = 0; attempt < kMaxTriesPerPose && !found; ++attempt) {
      const double distance =
          options.min_distance_mm + unit(rng) * (options.max_distance_mm - options.min_distance_mm);
      // The centre on a random camera ray through the middle of the image (a partial pose: the whole image and
      // a little beyond).
      const double fraction = partial ? 1.3 : options.centre_fraction;
      const double low = (1 - fraction) / 2;
      // The two draws sequenced (a call's arguments are evaluated in an unspecified order, which GCC and Clang
      // choose differently), the row's first as GCC's builds drew them, so that a seed gives the poses measured.
      const double row_draw = unit(rng);
      const double column_draw = unit(rng);
      const Eigen::Vector2d pixel((low + fraction * column_draw) * rig.camera.width,
                                  (low + fraction * row_draw) * rig.camera.height);
      Eigen::Vector3d ray;
      if (!rig.camera.Unproject(pixel, &ray)) continue;
      const Eigen::Vector3d centre = ray.normalized() * distance;
      // Facing the camera (board z along the view ray), then tilted about a random in-plane axis and rolled.
      const Rigid3d facing = LookAt(Eigen::Vector3d::Zero(), centre);  // facing_from_camera
      const double tilt =
          (options.min_tilt_deg + unit(rng) * (options.max_tilt_deg - options.min_tilt_deg)) * kDegToRad;
      const double axis_angle = unit(rng) * 2 * kPi;
      const double roll = (2 * unit(rng) - 1) * options.max_roll_deg * kDegToRad;
      const Eigen::Matrix3d rotation =
          facing.rotation.transpose() *
          AxisAngle(Eigen::Vector3d(std::cos(axis_angle), std::sin(axis_angle), 0), tilt) *
          AxisAngle(Eigen::Vector3d::UnitZ(), roll);
      const Rigid3d camera_from_board(rotation, centre - rotation * board_centre);
      const Eigen::Vector3d normal_toward_camera = -rotation.col(2);
      const Eigen::Vector3d to_projector = (projector_centre - centre).normalized();
      if (normal_toward_camera.dot(to_projector) < options.min_projector_cosine) continue;
      if (normal_toward_camera.dot(-centre.normalized()) < 0.2) continue;
      if (partial) {
        int visible = 0;
        bool lit = true;
        for (const Eigen::Vector3d& corner : corners) {
          const Eigen::Vector3d in_camera = camera_from_board * corner;
          if (!InsideWithMargin(rig.camera, in_camera, options.margin_px)) continue;
          ++visible;
          lit = lit && InsideWithMargin(rig.projector, rig.projector_from_camera * in_camera, options.margin_px);
        }
        const double seen = static_cast<double>(visible) / static_cast<double>(corners.size());
        if (!lit || seen < options.partial_min_visible || seen > options.partial_max_visible) continue;
      }
      bool inside = true;
      for (const Eigen::Vector3d& point : partial ? std::vector<Eigen::Vector3d>() : outline) {
        const Eigen::Vector3d in_camera = camera_from_board * point;
        if (!InsideWithMargin(rig.camera, in_camera, options.margin_px) ||
            !InsideWithMargin(rig.projector, rig.projector_from_camera * in_camera, options.margin_px)) {
          inside = false;
          break;
        }
      }
      if (!inside) continue;
      BoardPoseTruth pose_truth;
      pose_truth.camera_from_board = camera_from_board;
      for (const Eigen::Vector3d& corner : corners) {
        const Eigen::Vector3d in_camera = camera_from_board * corner;
        Eigen::Vector2d camera_pixel, projector_pixel;
        rig.camera.Project(in_camera, &camera_pixel);
        rig.projector.Project(rig.projector_from_camera * in_camera, &projector_pixel);
        pose_truth.camera_corners.push_back(camera_pixel);
        pose_truth.projector_corners.push_back(projector_pixel);
      }
      truth.poses.push_back(pose_truth);
      found = true;
    }
    if (!found) {
      ThrowInputError("BoardPoseOptions", "no pose keeps the " + std::to_string(truth.cols) + "x" +
                                              std::to_string(truth.rows) + " board of " + std::to_string(s) +
                                              " mm squares inside both images",
                      "Use smaller squares or larger distances");
    }
  }
  return truth;
}

void SimulateBoardSession(const SimRigOptions& options, const PatternSequenceSpec& patterns, const BoardTruth& truth,
                          const std::string& folder, bool overwrite) {
  const int num_patterns = NumPatterns(patterns);
  std::vector<cv::Mat> images = {RenderFirstPattern(patterns, options.rig.projector)};
  for (int i = 1; i < num_patterns; ++i) images.push_back(RenderPattern(patterns, i));
  SessionManifest manifest = SimSessionManifest(options, patterns, 1);
  manifest.notes = "simulated calibration session: " + std::to_string(truth.cols) + "x" + std::to_string(truth.rows) +
                   (truth.marker_mm > 0 ? " ChArUco (" + truth.dictionary + ")" : "") + " board, " + std::to_string(truth.poses.size()) + " poses";
  SessionWriter writer(folder, manifest, overwrite);
  const std::string truth_folder = folder + "/" + kTruthFolder;
  MakeDirectories(truth_folder);
  WriteCalibration(truth_folder + "/calibration.yaml", options.rig);
  WriteBoardTruth(truth_folder + "/board.yaml", truth);

  Progress progress("Simulating board poses", static_cast<int64_t>(truth.poses.size()) * num_patterns);
  for (size_t view = 0; view < truth.poses.size(); ++view) {
    SimRigOptions pose_options = options;
    pose_options.scene.name = "board";
    pose_options.scene.board_cols = truth.cols;
    pose_options.scene.board_rows = truth.rows;
    pose_options.scene.board_square_mm = truth.square_mm;
    pose_options.scene.board_marker_mm = truth.marker_mm;
    if (truth.marker_mm > 0) pose_options.scene.board_dictionary = truth.dictionary;
    pose_options.scene.camera_from_board = truth.poses[view].camera_from_board;
    const SimRig rig(pose_options);
    for (int i = 0; i < num_patterns; ++i) {
      writer.AddFrame(i, rig.Render(images[i], static_cast<int>(view) * kNoiseDrawsPerView + i),
                      static_cast<int>(view));
      progress.Update(static_cast<int64_t>(view) * num_patterns + i + 1);
    }
  }
  progress.Finish();
  writer.Finish();
  STRIA_LOG(Info) << "simulated " << truth.poses.size() << " board poses into " << folder;
}

void WriteBoardTruth(const std::string& path, const BoardTruth& truth) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "cols" << YAML::Value << truth.cols;
  out << YAML::Key << "rows" << YAML::Value << truth.rows;
  out << YAML::Key << "square_mm" << YAML::Value << truth.square_mm;
  if (truth.marker_mm > 0) {
    out << YAML::Key << "marker_mm" << YAML::Value << truth.marker_mm;
    out << YAML::Key << "dictionary" << YAML::Value << truth.dictionary;
  }
  out << YAML::Key << "poses" << YAML::Value << YAML::BeginSeq;
  for (const BoardPoseTruth& pose : truth.poses) {
    out << YAML::BeginMap;
    out << YAML::Key << "camera_from_board_R" << YAML::Value << YAML::Flow << YAML::BeginSeq;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) out << pose.camera_from_board.rotation(r, c);
    }
    out << YAML::EndSeq;
    const Eigen::Vector3d& t = pose.camera_from_board.translation;
    out << YAML::Key << "camera_from_board_t" << YAML::Value << YAML::Flow << YAML::BeginSeq << t.x() << t.y()
        << t.z() << YAML::EndSeq;
    EmitPoints(out, "camera_corners", pose.camera_corners);
    EmitPoints(out, "projector_corners", pose.projector_corners);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  WriteFileAtomic(path, std::string(out.c_str()) + "\n");
}

BoardTruth ReadBoardTruth(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::Load(ReadFile(path));
  } catch (const YAML::Exception& e) {
    ThrowInputError(path, std::string("malformed YAML: ") + e.what(), "Rewrite the file");
  }
  BoardTruth truth;
  try {
    truth.cols = root["cols"].as<int>();
    truth.rows = root["rows"].as<int>();
    truth.square_mm = root["square_mm"].as<double>();
    if (root["marker_mm"]) {
      truth.marker_mm = root["marker_mm"].as<double>();
      truth.dictionary = root["dictionary"].as<std::string>();
    }
  } catch (const YAML::Exception& e) {
    ThrowInputError(path, "missing or malformed cols, rows, square_mm, marker_mm or dictionary", "Rewrite the file");
  }
  const size_t num_corners = static_cast<size_t>(truth.cols) * truth.rows;
  for (const YAML::Node& node : root["poses"]) {
    BoardPoseTruth pose;
    const std::vector<double> r = ReadNumbers(node, path, "camera_from_board_R", 9);
    const std::vector<double> t = ReadNumbers(node, path, "camera_from_board_t", 3);
    for (int k = 0; k < 9; ++k) pose.camera_from_board.rotation(k / 3, k % 3) = r[k];
    pose.camera_from_board.translation = Eigen::Vector3d(t[0], t[1], t[2]);
    pose.camera_corners = ToPoints(ReadNumbers(node, path, "camera_corners", 2 * num_corners));
    pose.projector_corners = ToPoints(ReadNumbers(node, path, "projector_corners", 2 * num_corners));
    truth.poses.push_back(pose);
  }
  const std::string calibration = (std::filesystem::path(path).parent_path() / "calibration.yaml").string();
  truth.calibration = ReadCalibration(calibration);
  return truth;
}

}  // namespace stria
