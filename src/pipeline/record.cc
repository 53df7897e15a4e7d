#include "pipeline/record.h"

#include <linux/videodev2.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <set>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/libusb_hid_transport.h"
#include "capture/session.h"
#include "geometry/mesh.h"
#include "pattern/colour_stripes.h"
#include "pattern/gray_code.h"
#include "sim/ground_truth.h"
#include "sim/sim_rig.h"
#include "sim/turntable.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr int64_t kNsPerMs = 1'000'000;

// The simulated projector: the light changes `latency_ns` after Show, on the virtual clock.
class SimProjector final : public Projector {
 public:
  SimProjector(VirtualClock* clock, int width, int height, int64_t latency_ns)
      : clock_(clock), width_(width), height_(height), latency_ns_(latency_ns) {}
  ProjectorInfo Info() const override { return {"sim", width_, height_}; }
  void Load(const std::vector<cv::Mat>& patterns) override {
    for (const cv::Mat& image : patterns) {
      STRIA_CHECK(image.cols == width_ && image.rows == height_ &&
                  (image.type() == CV_8UC1 || image.type() == CV_8UC3));
    }
    patterns_ = patterns;
    changes_.clear();
  }
  int NumLoaded() const override { return static_cast<int>(patterns_.size()); }
  ShowResult Show(int index) override {
    STRIA_CHECK(index >= 0 && index < NumLoaded()) << index;
    const int64_t now = clock_->NowNs();
    changes_[now + latency_ns_] = index;
    clock_->Advance(kNsPerMs);  // a show takes a millisecond
    return {index, now, ShowTimeSource::kVirtual};
  }
  // The pattern lit at `time_ns`, -1 = none yet (dark).
  int LitAt(int64_t time_ns) const {
    const auto it = changes_.upper_bound(time_ns);
    return it == changes_.begin() ? -1 : std::prev(it)->second;
  }
  cv::Mat Image(int index) const { return index < 0 ? cv::Mat() : patterns_[index]; }

 private:
  VirtualClock* clock_;
  int width_;
  int height_;
  int64_t latency_ns_;
  std::vector<cv::Mat> patterns_;
  std::map<int64_t, int> changes_;
};

// The devices of a station, closed in reverse order (the camera before the fake device it uses).
struct StationDevices {
  std::unique_ptr<Clock> clock;
  VirtualClock* virtual_clock = nullptr;
  std::unique_ptr<SimRig> rig;
  std::unique_ptr<FakeV4l2Device> fake_device;
  std::unique_ptr<LibusbHidTransport> usb;
  std::unique_ptr<Projector> projector;
  SimProjector* sim_projector = nullptr;
  std::unique_ptr<SystemV4l2Io> system_io;  // real stations: the camera's system calls
  V4l2Io* camera_io = nullptr;              // what the camera runs on (the fake device or system_io)
  V4l2CameraOptions camera_options;         // to open the camera again after an unplug
  std::unique_ptr<V4l2Camera> camera;
};

// The simulated station's rig with its turntable (if any) at `turntable_deg`.
SimRigOptions SimOptions(const SimStationConfig& sim, double turntable_deg) {
  SimRigOptions options;
  options.rig = ScaledSimCalibration(sim.scale);
  options.scene.name = sim.scene;
  options.scene.distance_mm = sim.distance_mm;
  options.photometry.noise_sigma = sim.noise;
  options.photometry.camera_gamma = sim.camera_gamma;
  options.seed = sim.seed;
  if (sim.turntable) {
    options.scene.turntable_point_mm = Eigen::Vector3d(0, 0, sim.distance_mm);
    options.scene.turntable_axis = Eigen::Vector3d(sim.turntable_axis[0], sim.turntable_axis[1], sim.turntable_axis[2]);
    if (sim.scene == "board") {
      options.scene.camera_from_board = CameraFromTurntableBoard(options.scene, turntable_deg);
    } else {
      options.scene.turntable = true;
      options.scene.turntable_deg = turntable_deg;
    }
  }
  return options;
}

// True when the station projects colour patterns (the camera must then deliver BGR frames).
bool ColourPatterns(const StationConfig& station) { return station.patterns.family == kColourStripesFamily; }

std::unique_ptr<StationDevices> OpenStation(const StationConfig& station, double turntable_deg = 0) {
  auto devices = std::make_unique<StationDevices>();
  const bool colour = ColourPatterns(station);
  if (colour && station.projector_kind == "lightcrafter") {
    ThrowInputError(station.path, "patterns.family colour-stripes needs a colour projector image, but the "
                                  "LightCrafter backend projects 8-bit grey patterns",
                    "Use projector.kind display (the LightCrafter as an HDMI display shows colour) for colour "
                    "stripes, or project Gray code");
  }
  if (station.camera_kind == "sim") {
    if (station.sync_policy != "software") {
      ThrowInputError(station.path, "sim stations use sync.policy software",
                      "The simulated projector has no trigger output");
    }
    auto clock = std::make_unique<VirtualClock>();
    devices->virtual_clock = clock.get();
    devices->clock = std::move(clock);
    devices->rig = std::make_unique<SimRig>(SimOptions(station.sim, turntable_deg));
    const LensModel& camera = devices->rig->options().rig.camera;
    const LensModel& projector = devices->rig->options().rig.projector;
    FakeV4l2DeviceOptions fake;
    fake.path = station.camera.device;
    fake.by_id.clear();
    fake.card = "Stria simulated camera";
    fake.driver = "stria-sim";
    // A colour camera: grey frames (luma) for grey patterns, and YUYV (the usual UVC colour format) or Bayer.
    fake.formats = {{V4L2_PIX_FMT_GREY, {{camera.width, camera.height}}, {station.sim.fps}},
                    {V4L2_PIX_FMT_YUYV, {{camera.width, camera.height}}, {station.sim.fps}},
                    {V4L2_PIX_FMT_SRGGB8, {{camera.width, camera.height}}, {station.sim.fps}}};
    fake.timestamp_soe = station.sim.timestamp_soe;
    fake.replug_after_ms = station.sim.replug_after_ms;
    devices->fake_device = std::make_unique<FakeV4l2Device>(fake, devices->virtual_clock);
    for (const FakeFault& fault : station.sim.faults) devices->fake_device->AddFault(fault);
    auto sim_projector = std::make_unique<SimProjector>(
        devices->virtual_clock, projector.width, projector.height,
        static_cast<int64_t>(station.sim.latency_ms * kNsPerMs));
    devices->sim_projector = sim_projector.get();
    devices->projector = std::move(sim_projector);
    // A frame shows what was lit over its exposure: one render when nothing changed, the mean of the two when
    // the pattern changed during it (a torn frame, which the sync policy must avoid).
    const SimRig* rig = devices->rig.get();
    const SimProjector* lit = devices->sim_projector;
    const FakeV4l2Device* device = devices->fake_device.get();
    devices->fake_device->SetFrameSource([rig, lit, device](int64_t start, int64_t sequence, cv::Size) {
      const int64_t exposure = int64_t{device->ControlValue(V4L2_CID_EXPOSURE_ABSOLUTE)} * 100'000;
      const int first = lit->LitAt(start);
      const int last = lit->LitAt(start + exposure - 1);
      cv::Mat a = rig->Render(lit->Image(first), static_cast<int>(sequence));
      if (first == last) return a;
      cv::Mat b = rig->Render(lit->Image(last), static_cast<int>(sequence));
      // Dark (no pattern yet) renders grey; a colour pattern after it, colour.
      if (a.channels() == 1 && b.channels() == 3) cv::cvtColor(a, a, cv::COLOR_GRAY2BGR);
      if (a.channels() == 3 && b.channels() == 1) cv::cvtColor(b, b, cv::COLOR_GRAY2BGR);
      cv::Mat mixed;
      cv::addWeighted(a, 0.5, b, 0.5, 0, mixed);
      return mixed;
    });
    V4l2CameraOptions options = station.camera;
    options.width = camera.width;
    options.height = camera.height;
    options.fps = station.sim.fps;
    options.colour = colour;
    devices->camera_options = options;
    devices->camera_io = devices->fake_device.get();
    devices->camera = std::make_unique<V4l2Camera>(options, devices->camera_io, devices->virtual_clock);
    return devices;
  }
  devices->clock = std::make_unique<MonotonicClock>();
  if (station.projector_kind == "display") {
    devices->projector = std::make_unique<DisplayProjector>(station.display, devices->clock.get());
  } else if (station.projector_kind == "v4l2_output") {
    V4l2OutputProjectorOptions output = station.v4l2_output;
    output.colour = colour;  // colour stripes on an RGB output format (refused when the output has none)
    devices->projector = std::make_unique<V4l2OutputProjector>(output, nullptr, devices->clock.get());
  } else {
    devices->usb = std::make_unique<LibusbHidTransport>();
    devices->projector =
        std::make_unique<Dlpc350Projector>(devices->usb.get(), devices->clock.get(), station.lightcrafter);
  }
  V4l2CameraOptions camera = station.camera;
  camera.colour = colour;
  devices->system_io = std::make_unique<SystemV4l2Io>();
  devices->camera_io = devices->system_io.get();
  devices->camera_options = camera;
  devices->camera = std::make_unique<V4l2Camera>(camera, devices->camera_io, devices->clock.get());
  return devices;
}

PatternSequenceSpec StationPatterns(const StationConfig& station, const ProjectorInfo& projector) {
  PatternSequenceSpec spec = station.patterns;
  if (spec.family == "gray") {
    GrayCodeOptions gray;
    gray.projector_width = projector.width;
    gray.projector_height = projector.height;
    PatternSequenceSpec defaults = ToSpec(gray);
    for (const auto& [key, value] : station.patterns.params) defaults.params[key] = value;
    spec = defaults;
  } else if (spec.family == kColourStripesFamily) {
    ColourStripeOptions stripes;
    stripes.projector_width = projector.width;
    stripes.projector_height = projector.height;
    PatternSequenceSpec defaults = ToSpec(stripes);
    for (const auto& [key, value] : station.patterns.params) defaults.params[key] = value;
    spec = defaults;
  }
  NumPatterns(spec);  // InputError for a bad family or parameter
  return spec;
}

}  // namespace

std::string RecordOptions::Check() const {
  STRIA_CHECK_OPTION(!out.empty(), "out is empty; give the session folder");
  STRIA_CHECK_OPTION_GE(view, 0);
  STRIA_CHECK_OPTION(std::isfinite(turntable_deg), "turntable_deg is not finite");
  STRIA_CHECK_OPTION(!(resume && overwrite), "resume and overwrite exclude each other");
  STRIA_CHECK_OPTION_GE(reconnect_timeout_s, 0.0);
  STRIA_CHECK_OPTION_GE(max_reconnects, 0);
  return {};
}

std::string RecordSummary::BriefReport() const {
  std::ostringstream text;
  text << "recorded " << captured << " of " << patterns << " frames";
  if (already_present > 0) text << " (" << already_present << " kept from the earlier run)";
  text << " in " << seconds << " s into " << out << "\n";
  text << "sync: latency " << latency_ms << " ms, " << rejected_frames << " frames rejected, " << reshows
       << " re-shows";
  if (reconnects > 0) text << ", " << reconnects << " camera reconnect" << (reconnects > 1 ? "s" : "");
  return text.str();
}

RecordSummary RecordScan(const StationConfig& station, const RecordOptions& options) {
  ThrowIfInvalid(options, "RecordOptions");
  const auto wall_start = std::chrono::steady_clock::now();
  // A session in `out` without frames of this view gets the view added (a turntable scan, view by view).
  bool add_view = false;
  if (!options.resume && !options.overwrite && std::filesystem::exists(options.out + "/" + kManifestName)) {
    const SessionManifest existing = Session::Open(options.out).manifest();
    const bool has_view = std::any_of(existing.frames.begin(), existing.frames.end(),
                                      [&](const FrameRecord& frame) { return frame.view == options.view; });
    if (has_view) {
      ThrowInputError(options.out, "already holds a session with view " + std::to_string(options.view),
                      "Choose another folder, record another view (--view), add the missing frames of a partial "
                      "view (--resume) or replace the whole session (--overwrite)");
    }
    add_view = true;
  }
  const bool sim = station.camera_kind == "sim";
  const bool sim_turntable = sim && station.sim.turntable;
  if (sim_turntable) {
    STRIA_LOG(Info) << "the simulated turntable turns to " << options.turntable_deg << " deg (view " << options.view
                    << ")";
  }
  std::unique_ptr<StationDevices> devices = OpenStation(station, options.turntable_deg);
  Projector& projector = *devices->projector;
  V4l2Camera& camera = *devices->camera;

  const PatternSequenceSpec spec = StationPatterns(station, projector.Info());
  const int num_patterns = NumPatterns(spec);
  std::vector<cv::Mat> images;
  for (int i = 0; i < num_patterns; ++i) images.push_back(RenderPattern(spec, i));
  projector.Load(images);

  const std::string truth_folder = options.out + "/ground_truth";
  std::unique_ptr<SessionWriter> writer;
  if (options.resume || add_view) {
    // Checked before the writer reopens the session, so a refused run leaves it as it was.
    const SessionManifest m = Session::Open(options.out).manifest();
    if (m.patterns.family != spec.family || m.patterns.params != spec.params ||
        m.camera.width != camera.Info().width || m.camera.height != camera.Info().height) {
      ThrowInputError(options.out, "the session was recorded with other patterns or another camera size",
                      "Record with the station file it was recorded with, or into a new folder");
    }
    if (options.resume) {
      writer = std::make_unique<SessionWriter>(options.out, SessionWriter::Resume{});
    } else {
      writer = std::make_unique<SessionWriter>(options.out, SessionWriter::AddViews{});
    }
  } else {
    SessionManifest manifest;
    manifest.camera = camera.Info();
    manifest.projector = projector.Info();
    manifest.patterns = spec;
    manifest.notes = "recorded by stria record with " + station.path;
    if (sim) {
      manifest.ground_truth = "ground_truth";
      manifest.calibration = "ground_truth/calibration.yaml";
      manifest.notes += " (simulated scene '" + station.sim.scene + "'" + (sim_turntable ? " on a turntable" : "") + ")";
    } else if (!station.calibration.empty()) {
      manifest.calibration = "calibration.yaml";
    }
    // The simulated object's turntable is known (the board's is what the board session calibrates).
    const SimSceneOptions& scene = sim ? devices->rig->options().scene : SimSceneOptions();
    const bool object_on_table = sim_turntable && station.sim.scene != "board";
    if (object_on_table) manifest.turntable = SimTurntableInfo(scene, TurntableObjectMesh(scene));
    writer = std::make_unique<SessionWriter>(options.out, manifest, options.overwrite);
    if (sim_turntable) {
      MakeDirectories(truth_folder);
      WriteCalibration(truth_folder + "/calibration.yaml", devices->rig->options().rig);
      if (object_on_table) WriteMeshPly(truth_folder + "/object.ply", TurntableObjectMesh(scene));
    } else if (sim) {
      WriteGroundTruth(truth_folder, devices->rig->truth());
      WriteMeshPly(truth_folder + "/scene.ply", devices->rig->scene_mesh());
    } else if (!station.calibration.empty()) {
      WriteFileAtomic(options.out + "/calibration.yaml", ReadFile(station.calibration));
    }
  }
  if (sim_turntable) {
    WriteTurntableViewTruth(truth_folder, options.view, *devices->rig,
                            SceneTurntableAxis(devices->rig->options().scene), options.turntable_deg);
  }

  std::set<int> present;
  for (const FrameRecord& frame : writer->manifest().frames) {
    if (frame.view == options.view) present.insert(frame.pattern);
  }
  std::vector<int> missing;
  for (int i = 0; i < num_patterns; ++i) {
    if (present.count(i) == 0) missing.push_back(i);
  }
  RecordSummary summary;
  summary.out = options.out;
  summary.patterns = num_patterns;
  summary.already_present = static_cast<int>(present.size());
  summary.latency_ms = station.sync.latency_ms;

  const std::unique_ptr<SyncPolicy> policy = MakeSyncPolicy(station.sync_policy, station.sync, station.path);
  LogHeading("record " + std::to_string(missing.size()) + " patterns (" + policy->Name() + " sync, latency " +
             std::to_string(static_cast<int>(station.sync.latency_ms)) + " ms) into " + options.out);
  Progress progress("Recording", static_cast<int64_t>(missing.size()));
  const std::string camera_device = camera.device();
  const auto on_frame = [&](const SyncedFrame& synced) {
    writer->AddFrame(synced.pattern, synced.frame.image, options.view, synced.frame.timestamp_ns,
                     options.turntable_deg);
    ++summary.captured;
    summary.rejected_frames += synced.rejected_frames;
    summary.reshows += synced.shows - 1;
    progress.Update(summary.captured);
  };
  // After an unplug (with reconnect_timeout_s): close the camera, wait for its path to come back, open it again
  // and capture the patterns still missing; every frame written so far stays in the session.
  while (true) {
    std::string gone;
    try {
      policy->Acquire(projector, *devices->camera, missing, on_frame);
      break;
    } catch (const DeviceGoneError& e) {
      gone = e.what();
    } catch (const InputError& e) {
      progress.Finish();
      writer->Abort(e.what());
      throw;
    }
    const int timeout_ms = static_cast<int>(std::lround(options.reconnect_timeout_s * 1000));
    if (timeout_ms <= 0 || summary.reconnects >= options.max_reconnects) {
      progress.Finish();
      writer->Abort("camera unplugged: " + camera_device);
      throw DeviceGoneError(gone);
    }
    devices->camera.reset();  // the kernel brings the node back only once every descriptor is closed
    STRIA_LOG(Warning) << gone << "; waiting up to " << options.reconnect_timeout_s << " s for it to come back";
    if (!WaitForV4l2Device(*devices->camera_io, *devices->clock, camera_device, timeout_ms)) {
      progress.Finish();
      writer->Abort("camera unplugged: " + camera_device);
      std::ostringstream waited;
      waited << options.reconnect_timeout_s << " s";
      throw DeviceGoneError(InputMessage(camera_device, "camera unplugged and not back within " + waited.str(),
                                         "Reconnect it and run again with --resume; frames already captured are "
                                         "kept"));
    }
    try {
      devices->camera = std::make_unique<V4l2Camera>(devices->camera_options, devices->camera_io,
                                                     devices->clock.get());
    } catch (const InputError& e) {
      progress.Finish();
      writer->Abort(std::string("camera back but not usable: ") + e.what());
      throw;
    }
    ++summary.reconnects;
    STRIA_LOG(Info) << camera_device << ": camera back; capturing the patterns still missing";
    std::set<int> have;
    for (const FrameRecord& frame : writer->manifest().frames) {
      if (frame.view == options.view) have.insert(frame.pattern);
    }
    std::vector<int> still_missing;
    for (int i : missing) {
      if (have.count(i) == 0) still_missing.push_back(i);
    }
    missing = still_missing;
  }
  progress.Finish();
  writer->Finish();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return summary;
}

std::string TurntableRecordOptions::Check() const {
  STRIA_CHECK_OPTION_GE(views, 1);
  STRIA_CHECK_OPTION(std::isfinite(first_deg) && std::isfinite(step_deg), "first_deg or step_deg is not finite");
  return {};
}

std::vector<RecordSummary> RecordTurntableScan(const StationConfig& station, RecordOptions options,
                                               const TurntableRecordOptions& turntable, const TurnTable& turn) {
  ThrowIfInvalid(turntable, "TurntableRecordOptions");
  const double step = turntable.step_deg != 0 ? turntable.step_deg : 360.0 / turntable.views;
  const bool resume = options.resume;
  std::vector<RecordSummary> summaries;
  for (int k = 0; k < turntable.views; ++k) {
    options.view = k;
    options.turntable_deg = turntable.first_deg + step * k;
    options.resume = false;
    if (resume && std::filesystem::exists(options.out + "/" + kManifestName)) {
      const Session session = Session::Open(options.out);
      const int num_patterns = NumPatterns(session.manifest().patterns);
      int present = 0;
      for (const FrameRecord& frame : session.manifest().frames) present += frame.view == k ? 1 : 0;
      if (present == num_patterns) {
        STRIA_LOG(Info) << options.out << ": view " << k << " is recorded already";
        continue;
      }
      options.resume = present > 0;  // complete the view; a view without frames is added
    }
    if (!turn(k, turntable.views, options.turntable_deg)) {
      STRIA_LOG(Warning) << "stopped before view " << k << " of " << turntable.views << "; the views recorded stay in "
                         << options.out << " (go on later with --resume)";
      break;
    }
    // The first view of a new recording replaces an earlier session only when asked; later views add to it.
    if (k > 0) options.overwrite = false;
    summaries.push_back(RecordScan(station, options));
  }
  return summaries;
}

std::vector<cv::Mat> CaptureStationImages(const StationConfig& station, const MakeProjectorImages& make_images) {
  std::unique_ptr<StationDevices> devices = OpenStation(station);
  const ProjectorInfo info = devices->projector->Info();
  const std::vector<cv::Mat> images = make_images(info.width, info.height);
  devices->projector->Load(images);
  const std::unique_ptr<SyncPolicy> policy = MakeSyncPolicy(station.sync_policy, station.sync, station.path);
  std::vector<int> order(images.size());
  for (size_t i = 0; i < images.size(); ++i) order[i] = static_cast<int>(i);
  std::vector<cv::Mat> frames(images.size());
  policy->Acquire(*devices->projector, *devices->camera, order,
                  [&](const SyncedFrame& synced) { frames[synced.pattern] = synced.frame.image.clone(); });
  return frames;
}

MeasureLatencySummary MeasureStationLatency(const StationConfig& station, const LatencyOptions& options) {
  std::unique_ptr<StationDevices> devices = OpenStation(station);
  const ProjectorInfo info = devices->projector->Info();
  devices->projector->Load({cv::Mat(info.height, info.width, CV_8UC1, cv::Scalar(0)),
                            cv::Mat(info.height, info.width, CV_8UC1, cv::Scalar(255))});
  LatencyOptions latency = options;
  latency.pattern_black = 0;
  latency.pattern_white = 1;
  MeasureLatencySummary summary;
  summary.result = MeasureLatency(*devices->projector, *devices->camera, latency);
  summary.camera = devices->camera->Info().id;
  summary.projector = info.id;
  return summary;
}

}  // namespace stria
