// Scan sessions on disk (docs/session-format.md): a folder with a manifest, session.yaml, and one lossless
// image per frame. Writing is crash-safe: every frame goes to a temporary name and is renamed into place, and
// the manifest is rewritten atomically after each frame, so a killed writer leaves a valid partial session.
// Frames may live outside the folder (relative paths with "../"), so a third party's images need no copying.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "pattern/pattern_sequence.h"

namespace stria {

struct CameraInfo {
  std::string id = "unknown";  // device identity: "sim", "/dev/video0 (Logitech C920, serial ...)"
  int width = 0;               // pixels
  int height = 0;              // pixels
  int bit_depth = 8;           // 8 or 16
  int channels = 1;            // 1 grey, 3 BGR
  // The V4L2 pixel format the frames were captured in ("YUYV", "RGGB", ...; how a colour camera sampled colour,
  // which the colour-stripe decoder models); "" = unknown or simulated (every channel at every pixel).
  std::string pixel_format;
  double exposure_us = -1;     // -1 = unknown
  double gain = -1;            // -1 = unknown
};

struct ProjectorInfo {
  std::string id = "unknown";
  int width = 0;   // pixels
  int height = 0;  // pixels
};

struct FrameRecord {
  std::string file;           // relative to the session folder
  int pattern = 0;            // index into the pattern sequence
  int view = 0;               // turntable / pose index
  int64_t timestamp_ns = -1;  // capture time (CLOCK_MONOTONIC), -1 = unknown
  double turntable_deg = 0;   // turntable angle of the view
};

enum class SessionStatus { kComplete, kPartial };

// The turntable of a multi-view session: its axis in the camera frame (docs/session-format.md `turntable:`,
// docs/conventions.md "turntable frame"). A view at turntable_deg = a shows the object turned by a degrees,
// right-handed about `axis`, through `point_mm`.
struct TurntableInfo {
  bool known = false;  // false: no turntable key (single-view sessions, or poses not known)
  double point_mm[3] = {0, 0, 500};  // a point on the axis, camera frame, mm
  double axis[3] = {0, -1, 0};       // the axis direction, camera frame (normalised by readers; not zero)
  bool has_plate = false;            // the plate's height is known
  double plate_z_mm = 0;             // turntable-frame z of the plate's top (the object stands on it), mm
};

struct SessionManifest {
  int format_version = 1;
  CameraInfo camera;
  ProjectorInfo projector;
  PatternSequenceSpec patterns;
  std::vector<FrameRecord> frames;
  SessionStatus status = SessionStatus::kPartial;
  std::string status_reason;  // why partial ("writer interrupted", "camera unplugged: /dev/video0")
  std::string ground_truth;   // folder with simulator ground truth, relative; empty when none
  std::string calibration;    // calibration file recorded with the scan, relative; empty when none
  TurntableInfo turntable;    // the turntable axis of a multi-view session (`known` false when absent)
  // The empty-scene capture (docs/session-format.md `empty_scene`): frames of the scene without the object (the
  // plate and the backdrop as they stand in every view), one per pattern captured (any subset; `view` unused).
  std::vector<FrameRecord> empty_scene;
  std::string created;        // ISO 8601 UTC
  std::string software;       // "stria 0.1.0"
  std::string notes;          // free text (importer provenance, operator remarks)
};

inline constexpr const char* kManifestName = "session.yaml";

// Serialises a manifest to YAML text and back (docs/session-format.md lists the keys and their defaults, so a
// hand-written manifest needs only the format version, the camera and projector sizes, the patterns and the
// frames). ParseManifest throws InputError naming `where` (the file), the line and the key that is missing or
// malformed: an unknown format version, a bit depth other than 8/16, channels other than 1/3, a pattern spec
// NumPatterns rejects, a frame whose pattern is outside the sequence, a negative view, a (view, pattern) listed
// twice, malformed YAML (with yaml-cpp's line and column). Unknown keys are ignored with a warning.
std::string ManifestToYaml(const SessionManifest& manifest);
SessionManifest ParseManifest(const std::string& yaml_text, const std::string& where);

// Writes a session frame by frame.
class SessionWriter {
 public:
  // Creates `folder` (and frames/) and writes a partial manifest with no frames ("recording in progress");
  // fills `created` and `software` when empty. Throws InputError when the folder already holds a session (a
  // session.yaml or a non-empty frames/) unless `overwrite`, which deletes only session.yaml and frames/; or when
  // it cannot be written; or when NumPatterns rejects the pattern spec. `manifest.frames` must be empty.
  SessionWriter(const std::string& folder, SessionManifest manifest, bool overwrite = false);
  // Reopens the partial session in `folder` to add the frames it lacks (`stria record --resume`): the manifest
  // is read and validated as Session::Open does, its frames are kept and it is marked "recording in progress"
  // again. Throws InputError naming the folder when it holds no session or a complete one.
  struct Resume {};
  SessionWriter(const std::string& folder, Resume);
  // Reopens the session in `folder`, complete or partial, to add the frames of further views (a turntable scan
  // recorded view by view: `stria record --view K`); it is partial ("recording in progress") until Finish.
  // Throws InputError naming the folder when it holds no session.
  struct AddViews {};
  SessionWriter(const std::string& folder, AddViews);
  ~SessionWriter();  // an unfinished session stays partial ("writer closed before Finish")
  SessionWriter(const SessionWriter&) = delete;
  SessionWriter& operator=(const SessionWriter&) = delete;

  // Writes frames/v<view>_<pattern, 3 digits>_<PatternName>.png (temp + rename), appends the record and
  // rewrites the manifest atomically. The image must match the manifest's camera size, depth and channels, the
  // pattern be in the sequence, the view >= 0 and (view, pattern) new (InternalError otherwise).
  void AddFrame(int pattern, const cv::Mat& image, int view = 0, int64_t timestamp_ns = -1,
                double turntable_deg = 0);
  // Writes frames/empty_<pattern, 3 digits>_<PatternName>.png, a frame of the empty-scene capture (the scene
  // without the object), and rewrites the manifest. Same image checks as AddFrame; a pattern listed twice is an
  // InternalError. Finish does not require any.
  void AddEmptySceneFrame(int pattern, const cv::Mat& image);
  // Marks the session complete. Throws InputError when there are no frames or a pattern of some view has no
  // frame (the session stays open: add the missing frames, or Abort).
  void Finish();
  // Marks the session partial with a reason (e.g. the camera was unplugged); frames written stay.
  void Abort(const std::string& reason);

  const std::string& folder() const { return folder_; }
  const SessionManifest& manifest() const { return manifest_; }

 private:
  void WriteManifest();
  std::string folder_;
  SessionManifest manifest_;
  int num_patterns_ = 0;
  bool closed_ = false;
};

// A session opened for reading: the manifest is parsed and validated; frames are read on demand.
class Session {
 public:
  // Throws InputError when the folder or manifest is missing or malformed, or when a listed frame file does not
  // exist (the message names the file and the pattern). A partial session opens, with a warning in the log.
  static Session Open(const std::string& folder);

  const std::string& folder() const { return folder_; }
  const SessionManifest& manifest() const { return manifest_; }
  std::vector<int> Views() const;  // distinct view indices, sorted

  // Path of a frame's file (the folder joined with the record's relative path).
  std::string FramePath(const FrameRecord& frame) const;

  // Reads every frame of `view`, ordered by pattern index (result[i] shows pattern i). Throws InputError when the
  // view has no frames, a pattern has no frame (naming the view, the pattern and a partial session's reason), or
  // a file is unreadable, truncated, or of the wrong size, depth or channels (naming the file). `progress`
  // labels a progress line on a terminal when not empty.
  std::vector<cv::Mat> ReadView(int view, const std::string& progress = "") const;

  // The empty-scene capture, indexed by pattern: result[i] shows pattern i without the object, or is empty when
  // pattern i was not captured; an empty vector when the session has none. Throws InputError naming the file
  // when one is unreadable or of the wrong size, depth or channels.
  std::vector<cv::Mat> ReadEmptyScene() const;

 private:
  std::string folder_;
  SessionManifest manifest_;
};

}  // namespace stria
