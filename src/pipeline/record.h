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

#include <string>

#include "capture/station.h"

namespace stria {

struct RecordOptions {
  std::string out;         // session folder
  int view = 0;            // the view (turntable position) to record
  bool resume = false;     // add the missing frames of `view` to the partial session in `out`
  bool overwrite = false;  // replace a session already in `out`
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

struct MeasureLatencySummary {
  LatencyResult result;
  std::string camera;
  std::string projector;
};

// `stria devices --measure-latency`: opens the station's devices and measures the projector-to-camera latency
// (capture/sync.h MeasureLatency) with a black and a white image.
MeasureLatencySummary MeasureStationLatency(const StationConfig& station, const LatencyOptions& options);

}  // namespace stria
