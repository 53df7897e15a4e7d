// Recording a scan at the station (`stria record`): show the pattern sequence, capture each pattern in sync, and
// write the session as it goes. Writing is crash-safe (capture/session.h: each frame renamed into place, the
// manifest rewritten atomically), so an interrupted recording leaves a valid partial session, and `resume`
// captures only the patterns it lacks. When the camera is unplugged (ENODEV) the session is marked partial
// ("camera unplugged: <device>"), the frames already written stay, and DeviceGoneError reaches the caller.
//
// Stations of kind sim (capture/station.h) run the same path: the simulated rig renders what the simulated
// projector shows at each frame's exposure, through FakeV4l2Device and the real V4l2Camera and sync policy, on a
// virtual clock; the session then also gets the rig's ground truth and calibration, so it can be reconstructed
// and measured.
//
// Colour-stripe sequences (patterns.family colour-stripes; the projector's size filled in as for Gray code) open
// the camera for BGR frames (V4l2CameraOptions::colour: InputError naming the device for a mono camera or a
// pixel_formats list without a colour format) and are refused for the LightCrafter backend (grey patterns only).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "capture/station.h"

namespace stria {

struct RecordOptions {
  std::string out;         // session folder
  // The view (turntable position) to record. When `out` holds a session without frames of this view, the view is
  // added to it (a turntable scan is recorded view by view); a view it holds already needs resume or overwrite.
  int view = 0;
  double turntable_deg = 0;  // the turntable's angle for this view, degrees (stored with each frame)
  bool resume = false;     // add the missing frames of `view` to the partial session in `out`
  bool overwrite = false;  // replace a session already in `out` (every view of it)
  // After the camera is unplugged (ENODEV): wait up to this many seconds for it to come back by its path (the
  // /dev/v4l/by-id link of the station file), open it again and go on with the missing patterns; 0 = end the scan
  // (the session stays partial; --resume later).
  double reconnect_timeout_s = 0;
  int max_reconnects = 3;  // unplugs survived per run

  std::string Check() const;
};

struct RecordSummary {
  std::string out;
  int patterns = 0;         // in the sequence
  int captured = 0;         // frames written by this run
  int already_present = 0;  // frames kept from an earlier run (resume)
  int rejected_frames = 0;  // frames the sync policy discarded
  int reshows = 0;          // extra shows (software) or sequence restarts (hardware)
  int reconnects = 0;       // camera unplugs survived (RecordOptions::reconnect_timeout_s)
  double seconds = 0;       // wall time
  double latency_ms = 0;    // the latency the policy used
  std::string BriefReport() const;
};

// Records one view with the station's devices. Throws InputError for a bad station, an output folder that holds a
// session (without overwrite or resume), a device that cannot be opened, or a sync failure; DeviceGoneError when
// the camera disappears mid-scan (and, with reconnect_timeout_s, does not come back in time). In every case the
// frames written stay and the session is marked partial.
RecordSummary RecordScan(const StationConfig& station, const RecordOptions& options);

// A turntable scan at the station: views 0 .. views - 1 at first_deg + k step_deg, each recorded by RecordScan
// into the one session.
struct TurntableRecordOptions {
  int views = 12;
  double first_deg = 0;  // angle of view 0, degrees
  double step_deg = 0;   // between views, degrees; 0 = 360 / views
  std::string Check() const;
};

// Called before view `view` is recorded, with its angle: the operator turns the table (at a real station the
// command-line front end asks and waits). Returns false to stop there (the views recorded so far stay; a later
// run with resume goes on from the first view the session lacks). On a station of kind sim with sim.turntable
// the simulated table turns itself to the angle.
using TurnTable = std::function<bool(int view, int views, double angle_deg)>;

// Records every view of `turntable` with RecordScan (options.view and turntable_deg set per view); with
// options.resume, views the session holds completely are skipped and a partial one is completed. Returns one
// summary per view recorded. Throws as RecordScan.
std::vector<RecordSummary> RecordTurntableScan(const StationConfig& station, RecordOptions options,
                                               const TurntableRecordOptions& turntable, const TurnTable& turn);

// Opens the station's devices, shows each image that `make_images` gives for the projector's size (CV_8UC1 or
// CV_8UC3, width x height) and captures it in sync, as RecordScan does, but keeps the frames in memory (the
// projector response's grey ramp), in the images' order. Throws InputError for a device that cannot be opened or
// a sync failure.
using MakeProjectorImages = std::function<std::vector<cv::Mat>(int width, int height)>;
std::vector<cv::Mat> CaptureStationImages(const StationConfig& station, const MakeProjectorImages& make_images);

struct MeasureLatencySummary {
  LatencyResult result;
  std::string camera;
  std::string projector;
};

// `stria devices --measure-latency`: opens the station's devices and measures the projector-to-camera latency
// (capture/sync.h MeasureLatency) with a black and a white image.
MeasureLatencySummary MeasureStationLatency(const StationConfig& station, const LatencyOptions& options);

}  // namespace stria
