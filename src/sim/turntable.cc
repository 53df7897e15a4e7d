#include "sim/turntable.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <sstream>

#include "capture/session.h"
#include "sim/scenes.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

std::string Number(double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

std::string PoseYaml(const Rigid3d& camera_from_turntable, double angle_deg) {
  std::ostringstream out;
  out << "# camera_from_turntable: X_camera = rotation X_turntable + translation (mm)\n";
  out << "angle_deg: " << Number(angle_deg) << "\nrotation: [";
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out << (r + c > 0 ? ", " : "") << Number(camera_from_turntable.rotation(r, c));
  }
  out << "]\ntranslation: [";
  for (int i = 0; i < 3; ++i) out << (i > 0 ? ", " : "") << Number(camera_from_turntable.translation[i]);
  out << "]\n";
  return out.str();
}

}  // namespace

TurntableInfo SimTurntableInfo(const SimSceneOptions& scene, const TriangleMesh& object) {
  const TurntableAxis axis = SceneTurntableAxis(scene);
  TurntableInfo info;
  info.known = true;
  for (int i = 0; i < 3; ++i) {
    info.point_mm[i] = axis.point_mm[i];
    info.axis[i] = axis.direction[i];
  }
  info.has_plate = true;
  info.plate_z_mm = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& vertex : object.vertices) info.plate_z_mm = std::min(info.plate_z_mm, vertex.z());
  return info;
}

void WriteTurntableViewTruth(const std::string& truth_folder, int view, const SimRig& rig, const TurntableAxis& axis,
                             double angle_deg) {
  const std::string view_folder = truth_folder + "/view_" + std::to_string(view);
  WriteGroundTruth(view_folder, rig.truth());
  WriteFileAtomic(view_folder + "/camera_from_turntable.yaml",
                  PoseYaml(CameraFromTurntable(axis, angle_deg), angle_deg));
}

Rigid3d CameraFromTurntableBoard(const SimSceneOptions& scene, double angle_deg) {
  return CameraFromTurntable(SceneTurntableAxis(scene), angle_deg) * StandingBoard(scene, 20);
}

std::string TurntableSimOptions::Check() const {
  STRIA_CHECK_OPTION_GE(views, 1);
  STRIA_CHECK_OPTION(std::isfinite(first_deg), "first_deg is not finite");
  STRIA_CHECK_OPTION(empty_scene == "none" || empty_scene == "white" || empty_scene == "all",
                     "empty_scene = " + empty_scene + "; must be none, white or all");
  return "";
}

TurntableAxis SceneTurntableAxis(const SimSceneOptions& scene) {
  return TurntableAxis{scene.turntable_point_mm, scene.turntable_axis};
}

TriangleMesh TurntableObjectMesh(const SimSceneOptions& scene) {
  SimSceneOptions object = scene;
  object.turntable = false;
  object.backdrop = false;
  TriangleMesh mesh = BuildScene(object).Tessellate();
  mesh.Transform(Inverse(CameraFromTurntable(SceneTurntableAxis(scene), 0)));
  return mesh;
}

void SimulateTurntableSession(const SimRigOptions& options, const TurntableSimOptions& turntable,
                              const PatternSequenceSpec& patterns, const std::string& folder, bool overwrite) {
  ThrowIfInvalid(turntable, "TurntableSimOptions");
  SimRigOptions view_options = options;
  view_options.scene.turntable = true;
  ThrowIfInvalid(view_options, "SimRigOptions");
  const int num_patterns = NumPatterns(patterns);
  const cv::Mat first = RenderFirstPattern(patterns, options.rig.projector);
  const TurntableAxis axis = SceneTurntableAxis(options.scene);

  SessionManifest manifest = SimSessionManifest(options, patterns, 1);
  const TriangleMesh object = TurntableObjectMesh(options.scene);
  manifest.turntable = SimTurntableInfo(options.scene, object);
  manifest.notes = "simulated scene '" + options.scene.name + "' on a turntable, " +
                   std::to_string(turntable.views) + " views";
  SessionWriter writer(folder, manifest, overwrite);

  const std::string truth_folder = folder + "/ground_truth";
  MakeDirectories(truth_folder);
  WriteCalibration(truth_folder + "/calibration.yaml", options.rig);
  WriteMeshPly(truth_folder + "/object.ply", object);

  Progress progress("Simulating " + options.scene.name + " on a turntable", turntable.views * num_patterns);
  for (int k = 0; k < turntable.views; ++k) {
    const double angle = turntable.first_deg + 360.0 * k / turntable.views;
    view_options.scene.turntable_deg = angle;
    const SimRig rig(view_options);
    WriteTurntableViewTruth(truth_folder, k, rig, axis, angle);
    for (int i = 0; i < num_patterns; ++i) {
      writer.AddFrame(i, rig.Render(i == 0 ? first : RenderPattern(patterns, i), k * num_patterns + i), k, -1,
                      angle);
      progress.Update(k * num_patterns + i + 1);
    }
  }
  progress.Finish();
  if (turntable.empty_scene != "none") {
    SimRigOptions empty_options = view_options;
    empty_options.scene.turntable_deg = 0;
    empty_options.scene.object_hidden = true;
    const SimRig empty_rig(empty_options);
    const int count = turntable.empty_scene == "white" ? 1 : num_patterns;
    for (int i = 0; i < count; ++i) {
      writer.AddEmptySceneFrame(
          i, empty_rig.Render(i == 0 ? first : RenderPattern(patterns, i), turntable.views * num_patterns + i));
    }
  }
  writer.Finish();
  STRIA_LOG(Info) << "simulated " << turntable.views << " views of '" << options.scene.name << "' into " << folder;
}

std::string TurntableBoardSimOptions::Check() const {
  STRIA_CHECK_OPTION_GE(views, 1);
  STRIA_CHECK_OPTION(std::isfinite(first_deg) && std::isfinite(step_deg), "first_deg or step_deg is not finite");
  return "";
}

Rigid3d StandingBoard(const SimSceneOptions& scene, double offset_mm) {
  // Board x = turntable x, board y (down the board) = -turntable z, board z (into the board) = turntable y.
  Eigen::Matrix3d turntable_from_board;
  turntable_from_board << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  const Eigen::Vector3d centre_in_board((scene.board_cols - 1) * scene.board_square_mm / 2,
                                        (scene.board_rows - 1) * scene.board_square_mm / 2, 0);
  return Rigid3d(turntable_from_board, Eigen::Vector3d(0, -offset_mm, 0) - turntable_from_board * centre_in_board);
}

void SimulateTurntableBoardSession(const SimRigOptions& options, const TurntableBoardSimOptions& board,
                                   const PatternSequenceSpec& patterns, const std::string& folder, bool overwrite) {
  ThrowIfInvalid(board, "TurntableBoardSimOptions");
  SimRigOptions view_options = options;
  view_options.scene.name = "board";
  view_options.scene.turntable = false;
  ThrowIfInvalid(view_options, "SimRigOptions");
  const int num_patterns = NumPatterns(patterns);
  const cv::Mat first = RenderFirstPattern(patterns, options.rig.projector);
  const TurntableAxis axis = SceneTurntableAxis(options.scene);
  const Rigid3d turntable_from_board =
      board.standing_default ? StandingBoard(options.scene, 20) : board.turntable_from_board;

  SessionManifest manifest = SimSessionManifest(options, patterns, 1);
  manifest.notes = "simulated board on a turntable, " + std::to_string(board.views) + " views";
  SessionWriter writer(folder, manifest, overwrite);
  const std::string truth_folder = folder + "/ground_truth";
  MakeDirectories(truth_folder);
  WriteCalibration(truth_folder + "/calibration.yaml", options.rig);
  const Eigen::Vector3d direction = axis.direction.normalized();
  std::ostringstream truth;
  truth << "# the true turntable axis (camera frame, mm) and each view's angle\n"
        << "turntable: {point_x_mm: " << Number(axis.point_mm.x()) << ", point_y_mm: " << Number(axis.point_mm.y())
        << ", point_z_mm: " << Number(axis.point_mm.z()) << ", axis_x: " << Number(direction.x())
        << ", axis_y: " << Number(direction.y()) << ", axis_z: " << Number(direction.z()) << "}\nangles_deg: [";

  Progress progress("Simulating a board on a turntable", board.views * num_patterns);
  for (int k = 0; k < board.views; ++k) {
    const double angle = board.first_deg + board.step_deg * k;
    truth << (k > 0 ? ", " : "") << Number(angle);
    view_options.scene.camera_from_board = CameraFromTurntable(axis, angle) * turntable_from_board;
    const SimRig rig(view_options);
    for (int i = 0; i < num_patterns; ++i) {
      writer.AddFrame(i, rig.Render(i == 0 ? first : RenderPattern(patterns, i), k * num_patterns + i), k, -1,
                      angle);
      progress.Update(k * num_patterns + i + 1);
    }
  }
  progress.Finish();
  truth << "]\n";
  WriteFileAtomic(truth_folder + "/turntable_axis.yaml", truth.str());
  writer.Finish();
}

}  // namespace stria
