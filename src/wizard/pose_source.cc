#include "wizard/pose_source.h"

#include <cstdio>
#include <filesystem>

#include "capture/session.h"
#include "pipeline/record.h"
#include "util/error.h"
#include "util/options.h"

namespace stria {

void CheckCalibrationCode(const GrayCodeOptions& code, const std::string& where) {
  if (!code.columns || !code.rows) {
    ThrowInputError(where, "the Gray-code sequence lacks " + std::string(code.columns ? "row" : "column") + " codes",
                    "Calibrate with both column and row codes");
  }
  if (code.white_black == GrayCodeOptions::WhiteBlack::kNone) {
    ThrowInputError(where, "the Gray-code sequence has no white and black frames",
                    "Calibrate with white and black frames (the board is found in the white one)");
  }
}

std::string SimPoseSourceOptions::Check() const {
  STRIA_CHECK_OPTION_GT(scale, 0.0);
  STRIA_CHECK_OPTION_GE(noise_sigma, 0.0);
  STRIA_CHECK_OPTION_GE(supersampling, 1);
  STRIA_CHECK_OPTION_GE(max_poses, 1);
  STRIA_CHECK_OPTION(partial_poses >= 0 && partial_poses <= max_poses,
                     "partial_poses = " + std::to_string(partial_poses) + "; must be in [0, max_poses]");
  STRIA_CHECK_OPTION_GE(margin_px, 0.0);
  const std::string violation = board.Check();
  if (!violation.empty()) return "board." + violation;
  return {};
}

SimPoseSource::SimPoseSource(const SimPoseSourceOptions& options) : options_(options) {
  ThrowIfInvalid(options, "SimPoseSourceOptions");
  rig_.rig = ScaledSimCalibration(options.scale);
  rig_.scene.name = "board";
  rig_.scene.board_cols = options.board.cols;
  rig_.scene.board_rows = options.board.rows;
  rig_.scene.board_square_mm = options.board.square_mm;
  if (options.board.kind == BoardKind::kCharuco) {  // markers in the white squares (sim/charuco_scene.cc)
    rig_.scene.board_marker_mm = options.board.marker_mm;
    rig_.scene.board_dictionary = options.board.dictionary;
  }
  rig_.photometry.noise_sigma = options.noise_sigma;
  rig_.photometry.supersampling = options.supersampling;
  rig_.seed = options.seed;
  BoardPoseOptions poses;
  poses.poses = options.max_poses;
  poses.seed = options.seed;
  poses.margin_px = options.margin_px;
  poses.partial_poses = options.partial_poses;
  truth_ = RandomBoardPoses(rig_.rig, rig_.scene, poses);
  code_.projector_width = rig_.rig.projector.width;
  code_.projector_height = rig_.rig.projector.height;
}

void SimPoseSource::Render(int pose, int draw, CapturedPose* out) const {
  SimRigOptions options = rig_;
  options.scene.camera_from_board = truth_.poses[pose].camera_from_board;
  const SimRig rig(options);
  out->view = pose;
  out->label = "simulated pose " + std::to_string(pose + 1);
  out->frames.clear();
  const std::vector<GrayFrame> sequence = GrayCodeFrames(code_);
  for (size_t i = 0; i < sequence.size(); ++i) {
    // Noise draws: pose k's first exposure uses k * 1000 + i (as SimulateBoardSession); retakes go above 10^6.
    const int frame = draw * 1000000 + pose * 1000 + static_cast<int>(i);
    out->frames.push_back(rig.Render(RenderGrayFrame(code_, sequence[i]), frame));
  }
}

bool SimPoseSource::Next(CapturedPose* pose) {
  if (next_ >= static_cast<int>(truth_.poses.size())) return false;
  Render(next_++, 0, pose);
  return true;
}

bool SimPoseSource::Retake(CapturedPose* pose) {
  if (next_ == 0) return false;
  Render(next_ - 1, ++draws_, pose);
  return true;
}

SessionPoseSource::SessionPoseSource(const std::string& folder) : folder_(folder) {
  const Session session = Session::Open(folder);
  const SessionManifest& manifest = session.manifest();
  if (manifest.patterns.family != "gray") {
    ThrowInputError(folder, "the session's patterns are '" + manifest.patterns.family + "', not Gray codes",
                    "Record calibration poses with Gray codes");
  }
  code_ = GrayCodeOptionsFromSpec(manifest.patterns);
  CheckCalibrationCode(code_, folder);
  width_ = manifest.camera.width;
  height_ = manifest.camera.height;
  views_ = session.Views();
}

bool SessionPoseSource::Next(CapturedPose* pose) {
  if (next_ >= views_.size()) return false;
  const Session session = Session::Open(folder_);
  pose->view = views_[next_];
  pose->label = "session view " + std::to_string(views_[next_]);
  pose->frames = session.ReadView(views_[next_]);
  ++next_;
  return true;
}

bool SessionPoseSource::Retake(CapturedPose* /*pose*/) { return false; }

StationPoseSource::StationPoseSource(const StationConfig& station, const std::string& folder, bool overwrite)
    : station_(station), folder_(folder), overwrite_(overwrite) {
  if (station.patterns.family != "gray") {
    ThrowInputError(station.path, "patterns.family is '" + station.patterns.family + "'",
                    "Calibrate with patterns.family: gray");
  }
  if (!overwrite && std::filesystem::exists(std::filesystem::path(folder) / "capture_000")) {
    ThrowInputError(folder, "holds calibration captures already", "Choose a new folder, or pass --overwrite");
  }
}

bool StationPoseSource::Record(int label_view, CapturedPose* pose) {
  char name[32];
  std::snprintf(name, sizeof name, "/capture_%03d", recorded_);
  RecordOptions options;
  options.out = folder_ + name;
  options.overwrite = overwrite_;
  RecordScan(station_, options);
  const Session session = Session::Open(options.out);
  if (recorded_ == 0) {
    code_ = GrayCodeOptionsFromSpec(session.manifest().patterns);
    CheckCalibrationCode(code_, station_.path);
    width_ = session.manifest().camera.width;
    height_ = session.manifest().camera.height;
  }
  pose->view = label_view;
  pose->label = "station pose " + std::to_string(label_view + 1) + " (" + options.out + ")";
  pose->frames = session.ReadView(0);
  ++recorded_;
  return true;
}

bool StationPoseSource::Next(CapturedPose* pose) { return Record(++last_, pose); }

bool StationPoseSource::Retake(CapturedPose* pose) {
  if (last_ < 0) return false;
  return Record(last_, pose);
}

}  // namespace stria
