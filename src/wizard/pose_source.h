// Where the calibration wizard's board poses come from. A pose is one full Gray-code sequence (columns and rows,
// white and black) of the camera looking at the board; the wizard does not know whether it was rendered, read
// back from disk or captured at the station:
//  SimPoseSource      the simulated rig, the board at a new random pose each time (sim/board_session.h), with the
//                     rig's true calibration for tests;
//  SessionPoseSource  a recorded calibration session (capture/session.h), one view after the other;
//  StationPoseSource  the station's devices (pipeline/record.h): each capture is recorded with RecordScan as a
//                     session of its own, then read back, so the frames are on disk as the operator works.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "calib/board_detect.h"
#include "capture/station.h"
#include "geometry/calibration.h"
#include "pattern/gray_code.h"
#include "sim/board_session.h"
#include "sim/sim_rig.h"

namespace stria {

// One captured pose: frames[i] shows GrayCodeFrames(code())[i].
struct CapturedPose {
  int view = 0;              // the source's index of this capture (a retake keeps the index)
  std::string label;         // for the operator ("sim pose 3", "session view 4", ...)
  std::vector<cv::Mat> frames;
};

class PoseSource {
 public:
  virtual ~PoseSource() = default;
  // Who the poses come from (for messages and the report): a folder, a station file or "simulated rig".
  virtual std::string Name() const = 0;
  virtual GrayCodeOptions Code() const = 0;
  virtual int CameraWidth() const = 0;
  virtual int CameraHeight() const = 0;
  // The next pose (the operator has moved the board). Returns false when the source has no more poses (a
  // session's last view was read, a simulated source's pose budget is spent). Throws InputError naming the
  // source when a capture fails.
  virtual bool Next(CapturedPose* pose) = 0;
  // The last pose again (the operator kept the board still: a new exposure of the same pose). Returns false
  // when the source cannot retake (a recorded session holds one exposure per view).
  virtual bool Retake(CapturedPose* pose) = 0;
};

struct SimPoseSourceOptions {
  double scale = 0.5;          // ScaledSimCalibration scale (0.5: a 640x512 camera, a 512x384 projector)
  double noise_sigma = 0.01;   // sensor noise, fraction of full scale
  int supersampling = 3;       // rays per pixel per axis
  ChessboardSpec board;        // inner corners and square size
  int max_poses = 40;          // Next() returns false after this many poses
  // The last partial_poses of the max_poses leave part of the board out of the camera's image
  // (BoardPoseOptions::partial_poses): a ChArUco board still counts there, a chessboard is "partly out of view".
  int partial_poses = 0;
  uint64_t seed = 7;           // poses and noise
  double margin_px = 6;        // BoardPoseOptions::margin_px

  std::string Check() const;
};

// The simulated rig with a board scene: pose k is RandomBoardPoses(...).poses[k]; a retake renders the same pose
// with a new noise draw.
class SimPoseSource final : public PoseSource {
 public:
  explicit SimPoseSource(const SimPoseSourceOptions& options);
  std::string Name() const override { return "simulated rig"; }
  GrayCodeOptions Code() const override { return code_; }
  int CameraWidth() const override { return rig_.rig.camera.width; }
  int CameraHeight() const override { return rig_.rig.camera.height; }
  bool Next(CapturedPose* pose) override;
  bool Retake(CapturedPose* pose) override;

  // The truth, for tests: the rig's calibration and each pose's corners.
  const RigCalibration& true_calibration() const { return rig_.rig; }
  const BoardTruth& truth() const { return truth_; }
  const SimRigOptions& rig_options() const { return rig_; }

 private:
  void Render(int pose, int draw, CapturedPose* out) const;
  SimPoseSourceOptions options_;
  SimRigOptions rig_;
  GrayCodeOptions code_;
  BoardTruth truth_;
  int next_ = 0;
  int draws_ = 0;  // retakes so far (each gets its own noise draw)
};

// The views of a recorded Gray-code session, in order. Throws InputError naming the folder when it is not a
// Gray-code session with columns, rows and white and black frames.
class SessionPoseSource final : public PoseSource {
 public:
  explicit SessionPoseSource(const std::string& folder);
  std::string Name() const override { return folder_; }
  GrayCodeOptions Code() const override { return code_; }
  int CameraWidth() const override { return width_; }
  int CameraHeight() const override { return height_; }
  bool Next(CapturedPose* pose) override;
  bool Retake(CapturedPose* pose) override;
  int ProjectorWidth() const { return code_.projector_width; }
  int ProjectorHeight() const { return code_.projector_height; }

 private:
  std::string folder_;
  GrayCodeOptions code_;
  int width_ = 0, height_ = 0;
  std::vector<int> views_;
  size_t next_ = 0;
};

// The station: each capture (Next: the operator moved the board; Retake: the same pose again) is recorded with
// RecordScan into the session <folder>/capture_NNN (NNN = 000, 001, ... in capture order) and read back. Throws
// InputError naming the folder when it holds captures already (unless `overwrite`), and naming the station file
// when its patterns are not Gray codes with columns, rows, white and black.
class StationPoseSource final : public PoseSource {
 public:
  StationPoseSource(const StationConfig& station, const std::string& folder, bool overwrite);
  std::string Name() const override { return station_.path; }
  GrayCodeOptions Code() const override { return code_; }
  int CameraWidth() const override { return width_; }
  int CameraHeight() const override { return height_; }
  bool Next(CapturedPose* pose) override;
  bool Retake(CapturedPose* pose) override;

 private:
  bool Record(int label_view, CapturedPose* pose);
  StationConfig station_;
  std::string folder_;
  bool overwrite_;
  GrayCodeOptions code_;
  int width_ = 0, height_ = 0;
  int recorded_ = 0;  // views recorded so far
  int last_ = -1;     // the pose index of the last capture
};

// Checks that `code` can calibrate: columns, rows, white and black frames. Throws InputError naming `where`.
void CheckCalibrationCode(const GrayCodeOptions& code, const std::string& where);

}  // namespace stria
