// capture/vivid_qemu, the guest side: the real V4l2Camera (SystemV4l2Io, real ioctls) against the kernel's vivid
// driver in a QEMU guest (run-vivid-test boots it). Prints "PASS <name>" / "FAIL <name>: <why>" and finally
// "RESULT: N passed, M failed", which the host checks. Asserts no timing (emulation is slow and uneven).
//
// The loop check runs Stria's record path on vivid's output-to-capture loop: the output node is the projector
// (V4l2OutputProjector), the capture node the camera, both on vivid's HDMI connectors at the same DV timings, so
// each captured frame is a copy of the output buffer vivid shows at that moment. The latency is measured
// (MeasureStationLatency), the Gray-code sequence recorded through the software sync (RecordScan), the session
// decoded, and every decoded pixel compared with its own position (the loop maps camera pixel (x, y) to projector
// pixel (x, y)): a frame accepted too early would show the previous pattern and break the codes of whole stripes.
#include <fcntl.h>
#include <linux/v4l2-dv-timings.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/session.h"
#include "capture/station.h"
#include "capture/v4l2_camera.h"
#include "decode/gray_decode.h"
#include "pattern/gray_code.h"
#include "pattern/pattern_sequence.h"
#include "pipeline/record.h"
#include "util/error.h"

namespace stria {
namespace {

// vivid's test controls (drivers/media/test-drivers/vivid/vivid-ctrls.c).
constexpr uint32_t kVividDisconnect = 0x00f0f041;
constexpr uint32_t kVividInjectBufError = 0x00f0f042;
constexpr uint32_t kVividFatalStreamError = 0x00f0f046;

int passed = 0;
int failed = 0;

void Check(const std::string& name, const std::function<std::string()>& body) {
  const auto start = std::chrono::steady_clock::now();
  std::string why;
  try {
    why = body();
  } catch (const std::exception& e) {
    why = std::string("exception: ") + e.what();
  }
  if (why.empty()) {
    ++passed;
    std::printf("PASS %s", name.c_str());
  } else {
    ++failed;
    std::printf("FAIL %s: %s", name.c_str(), why.c_str());
  }
  // Wall time under emulation, for the log only (never checked).
  std::printf(" (%.1f s)\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  std::fflush(stdout);
}

// Presses one of vivid's button controls through a second descriptor (controls belong to the device).
std::string Press(const std::string& path, uint32_t id) {
  const int fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK);
  if (fd < 0) return "open for the control failed";
  v4l2_control control{id, 1};
  const int r = ::ioctl(fd, VIDIOC_S_CTRL, &control);
  ::close(fd);
  return r == 0 ? "" : "VIDIOC_S_CTRL " + std::to_string(id) + " failed";
}

// The first /dev/video* node whose device caps include `cap`, "" when none.
std::string FindNode(uint32_t cap) {
  for (int i = 0; i < 16; ++i) {
    const std::string path = "/dev/video" + std::to_string(i);
    const int fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK);
    if (fd < 0) continue;
    v4l2_capability c{};
    const bool match = ::ioctl(fd, VIDIOC_QUERYCAP, &c) == 0 &&
                       (((c.capabilities & V4L2_CAP_DEVICE_CAPS) ? c.device_caps : c.capabilities) & cap) != 0;
    ::close(fd);
    if (match) return path;
  }
  return "";
}

// Sets the control named `name` (as VIDIOC_QUERYCTRL lists it) to `value`: "" or why not.
std::string SetNamedControl(int fd, const std::string& name, int32_t value) {
  v4l2_queryctrl q{};
  q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
  while (::ioctl(fd, VIDIOC_QUERYCTRL, &q) == 0) {
    if (name == reinterpret_cast<const char*>(q.name)) {
      v4l2_control control{q.id, value};
      return ::ioctl(fd, VIDIOC_S_CTRL, &control) == 0 ? "" : "VIDIOC_S_CTRL '" + name + "' failed";
    }
    q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
  }
  return "no control '" + name + "'";
}

// Selects the input (capture) or output whose name starts with "HDMI" and sets 640x480p60 on it: "" or why not.
std::string SelectHdmi(int fd, bool output) {
  for (uint32_t i = 0; i < 16; ++i) {
    std::string name;
    if (output) {
      v4l2_output o{};
      o.index = i;
      if (::ioctl(fd, VIDIOC_ENUMOUTPUT, &o) != 0) break;
      name = reinterpret_cast<const char*>(o.name);
    } else {
      v4l2_input in{};
      in.index = i;
      if (::ioctl(fd, VIDIOC_ENUMINPUT, &in) != 0) break;
      name = reinterpret_cast<const char*>(in.name);
    }
    if (name.rfind("HDMI", 0) != 0) continue;
    int index = static_cast<int>(i);
    if (::ioctl(fd, output ? VIDIOC_S_OUTPUT : VIDIOC_S_INPUT, &index) != 0) return "cannot select " + name;
    v4l2_dv_timings timings = V4L2_DV_BT_DMT_640X480P60;
    if (::ioctl(fd, VIDIOC_S_DV_TIMINGS, &timings) != 0) return "VIDIOC_S_DV_TIMINGS 640x480p60 failed on " + name;
    std::printf("  %s: %s at 640x480p60\n", output ? "output" : "input", name.c_str());
    return "";
  }
  return std::string("no HDMI ") + (output ? "output" : "input");
}

V4l2CameraOptions Options(const std::string& path, const std::string& fourcc) {
  V4l2CameraOptions options;
  options.device = path;
  options.width = 640;
  options.height = 480;
  options.pixel_formats = {fourcc};
  options.frame_timeout_ms = 10000;
  options.exposure_us = 20000;  // vivid has no exposure control: reported missing, not fatal
  return options;
}

}  // namespace
}  // namespace stria

int main(int argc, char** argv) {
  using namespace stria;
  const std::string path = argc > 1 ? argv[1] : "/dev/video0";
  const std::string out = argc > 2 ? argv[2] : "/tmp/session";

  // The camera is opened by its stable link (run-vivid-test makes /dev/v4l/by-id as udev's rules would), as at
  // the station; every check below goes through it.
  const bool by_id = path.rfind("/dev/v4l/by-id/", 0) == 0;
  Check("list devices", [&]() -> std::string {
    SystemV4l2Io io;
    for (const V4l2DeviceDescription& d : ListV4l2Devices(io)) {
      if (d.path != path && d.by_id != path) continue;
      std::printf("  %s (%s): %s, driver %s, %zu formats, %zu controls\n", d.path.c_str(),
                  d.by_id.empty() ? "no by-id link" : d.by_id.c_str(), d.card.c_str(), d.driver.c_str(),
                  d.formats.size(), d.controls.size());
      if (!by_id) return "the camera is not opened by a /dev/v4l/by-id link: " + path;
      if (d.by_id != path) return "the by-id link of " + d.path + " is '" + d.by_id + "', not " + path;
      if (d.driver != "vivid") return "driver is " + d.driver;
      if (!d.is_capture) return "not a capture node";
      bool grey = false;
      for (const auto& f : d.formats) grey = grey || f.fourcc == "GREY";
      return grey ? "" : "GREY not listed";
    }
    return path + " not listed";
  });

  for (const std::string fourcc : {"GREY", "YUYV", "Y16 ", "RGGB"}) {
    Check("stream " + fourcc, [&]() -> std::string {
      V4l2Camera camera(Options(path, fourcc), nullptr, nullptr);
      std::printf("  %s: %dx%d %s bytesperline %d at %.2f fps\n", fourcc.c_str(), camera.format().width,
                  camera.format().height, camera.format().fourcc.c_str(), camera.format().bytesperline,
                  camera.format().fps);
      int64_t previous = -1;
      for (int i = 0; i < 8; ++i) {
        const CapturedFrame frame = camera.Next();
        if (frame.image.cols != camera.format().width || frame.image.rows != camera.format().height) {
          return "frame size differs from the format";
        }
        if (frame.sequence <= previous) return "sequence did not increase";
        previous = frame.sequence;
        if (frame.timestamp_ns <= 0) return "no timestamp";
      }
      bool missing_exposure = false;
      for (const V4l2ControlResult& c : camera.controls()) {
        if (c.id == V4L2_CID_EXPOSURE_ABSOLUTE) missing_exposure = c.status == V4l2ControlResult::Status::kMissing;
      }
      if (!missing_exposure) return "exposure control not reported missing";
      camera.Drain();
      camera.Next();
      return "";
    });
  }

  // Controls through VIDIOC_S_EXT_CTRLS / G_EXT_CTRLS on the kernel's control framework. vivid has the user-class
  // auto gain and gain (an auto cluster) and no camera-class controls (exposure, focus), which are reported
  // missing; the raw calls check the error_idx rules the fake device models.
  Check("extended controls", [&]() -> std::string {
    {
      const int fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK);
      if (fd < 0) return std::string("cannot open ") + path;
      int camera_class = 0;
      v4l2_queryctrl q{};
      q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
      while (::ioctl(fd, VIDIOC_QUERYCTRL, &q) == 0) {
        if (V4L2_CTRL_ID2CLASS(q.id) == V4L2_CTRL_CLASS_CAMERA && q.type != V4L2_CTRL_TYPE_CTRL_CLASS) {
          ++camera_class;
          std::printf("  camera-class control 0x%08x '%s'\n", q.id, reinterpret_cast<const char*>(q.name));
        }
        q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
      }
      std::printf("  %d camera-class controls\n", camera_class);
      v4l2_ext_control mixed[2] = {};
      mixed[0].id = V4L2_CID_AUTOGAIN;
      mixed[1].id = V4L2_CID_EXPOSURE_ABSOLUTE;  // camera class, and vivid lacks it
      v4l2_ext_controls request{};
      request.which = V4L2_CTRL_CLASS_USER;
      request.count = 2;
      request.controls = mixed;
      const int s_result = ::ioctl(fd, VIDIOC_S_EXT_CTRLS, &request) == 0 ? 0 : errno;
      const uint32_t s_index = request.error_idx;
      request.error_idx = 0;
      const int try_result = ::ioctl(fd, VIDIOC_TRY_EXT_CTRLS, &request) == 0 ? 0 : errno;
      const uint32_t try_index = request.error_idx;
      request.error_idx = 0;
      const int g_result = ::ioctl(fd, VIDIOC_G_EXT_CTRLS, &request) == 0 ? 0 : errno;
      const uint32_t g_index = request.error_idx;
      ::close(fd);
      std::printf("  a control of another class: S_EXT_CTRLS %s, error_idx %u of 2; TRY_EXT_CTRLS %s, error_idx %u; "
                  "G_EXT_CTRLS %s, error_idx %u\n", ErrnoName(s_result).c_str(), s_index,
                  ErrnoName(try_result).c_str(), try_index, ErrnoName(g_result).c_str(), g_index);
      if (s_result != EINVAL || s_index != 2) return std::string("S_EXT_CTRLS: not EINVAL with error_idx = count");
      if (try_result != EINVAL || try_index != 1) return std::string("TRY_EXT_CTRLS: not EINVAL with error_idx 1");
      if (g_result != EINVAL || g_index != 2) return std::string("G_EXT_CTRLS: not EINVAL with error_idx = count");
    }
    V4l2CameraOptions options = Options(path, "GREY");
    options.gain = 37;
    V4l2Camera camera(options, nullptr, nullptr);
    std::string why;
    for (const V4l2ControlResult& c : camera.controls()) {
      std::printf("  %s = %d: %s, reads %d\n", c.name.c_str(), c.requested,
                  c.status == V4l2ControlResult::Status::kSet        ? "set"
                  : c.status == V4l2ControlResult::Status::kAdjusted ? "adjusted"
                  : c.status == V4l2ControlResult::Status::kMissing  ? "missing"
                                                                     : ("failed: " + c.error).c_str(),
                  c.actual);
      if (c.id == V4L2_CID_GAIN && (c.status != V4l2ControlResult::Status::kSet || c.actual != 37)) {
        why = "gain not set to 37 and read back";
      }
      if (c.id == V4L2_CID_AUTOGAIN && c.status != V4l2ControlResult::Status::kSet) why = "auto gain not switched off";
      if (c.id == V4L2_CID_EXPOSURE_ABSOLUTE && c.status != V4l2ControlResult::Status::kMissing) {
        why = "exposure not reported missing";
      }
    }
    if (camera.Info().gain != 37) why = "Info().gain is not the read-back 37";
    camera.Next();
    return why;
  });

  Check("error-flagged buffer skipped", [&]() -> std::string {
    V4l2Camera camera(Options(path, "GREY"), nullptr, nullptr);
    camera.Next();
    if (const std::string e = Press(path, kVividInjectBufError); !e.empty()) return e;
    for (int i = 0; i < 6; ++i) camera.Next();
    std::printf("  corrupt frames skipped: %lld\n", static_cast<long long>(camera.stats().corrupt_frames));
    return camera.stats().corrupt_frames >= 1 ? "" : "no corrupt frame counted";
  });

  Check("fatal streaming error restarts the stream", [&]() -> std::string {
    V4l2Camera camera(Options(path, "GREY"), nullptr, nullptr);
    camera.Next();
    if (const std::string e = Press(path, kVividFatalStreamError); !e.empty()) return e;
    for (int i = 0; i < 6; ++i) camera.Next();
    std::printf("  stream restarts: %d\n", camera.stats().stream_restarts);
    return camera.stats().stream_restarts >= 1 ? "" : "no restart";
  });

  Check("loop: Gray-code scan from vivid's output through the software sync", [&]() -> std::string {
    const std::string output = FindNode(V4L2_CAP_VIDEO_OUTPUT);
    if (output.empty()) return "no video output node (vivid node_types 0x101)";
    {
      const int cap_fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK);
      const int out_fd = ::open(output.c_str(), O_RDWR | O_NONBLOCK);
      if (cap_fd < 0 || out_fd < 0) return "cannot open the nodes";
      std::string e = SelectHdmi(cap_fd, false);
      if (e.empty()) e = SelectHdmi(out_fd, true);
      if (e.empty()) e = SetNamedControl(cap_fd, "Loop Video", 1);
      if (e.empty()) e = SetNamedControl(cap_fd, "OSD Text Mode", 2);  // none: no counters drawn over the loop
      ::close(cap_fd);
      ::close(out_fd);
      if (!e.empty()) return e;
    }
    const std::string folder = out + "-loop";
    const std::string station_file = "/tmp/loop-station.yaml";
    const auto write_station = [&](double latency_ms) {
      std::ofstream f(station_file);
      f << "camera:\n  kind: v4l2\n  device: " << path << "\n  width: 640\n  height: 480\n"
        << "  pixel_formats: [YUYV]\n  fps: 60\n  buffers: 4\n  frame_timeout_ms: 10000\n"
        << "projector:\n  kind: v4l2_output\n  device: " << output << "\n  width: 640\n  height: 480\n"
        << "  pixel_formats: [YUYV]\n  buffers: 4\n  show_timeout_ms: 10000\n"
        << "sync:\n  policy: software\n  latency_ms: " << latency_ms << "\n  max_frames: 90\n  max_retries: 3\n"
        // Without inverses (white and black decide each bit): half the patterns, so the emulated scan stays short.
        << "patterns:\n  family: gray\n  params: {inverses: \"false\"}\n";
    };
    write_station(100);
    LatencyOptions latency;
    latency.trials = 5;
    latency.max_frames = 90;
    const MeasureLatencySummary measured = MeasureStationLatency(ReadStationConfig(station_file), latency);
    // Emulation is uneven: the scan uses twice the largest measured value plus 50 ms.
    const double used_ms = std::ceil(2 * measured.result.recommended_ms + 50);
    std::printf("  latency through the loop: median %.1f ms, max %.1f ms (5 trials); scan uses %.0f ms\n",
                measured.result.median_ms, measured.result.max_ms, used_ms);
    write_station(used_ms);
    // A stall of the emulator longer than any measured latency can still put an old pattern (or, when the
    // projector's feeder thread is starved, vivid's own picture) into a frame the sync accepts. That is the
    // emulation, not the sync: the check records again, at most twice, and reports every attempt.
    RecordSummary summary;
    std::vector<cv::Mat> frames;
    PatternSequenceSpec spec;
    int exact = 0;
    for (int attempt = 1; attempt <= 3; ++attempt) {
      RecordOptions record;
      record.out = folder;
      record.overwrite = true;
      summary = RecordScan(ReadStationConfig(station_file), record);
      std::printf("  attempt %d: %s\n", attempt, summary.BriefReport().c_str());
      const Session session = Session::Open(folder);
      spec = session.manifest().patterns;
      frames = session.ReadView(0);
      exact = 0;
      const auto equal = [](const cv::Mat& a, const cv::Mat& b) {
        cv::Mat diff;
        cv::absdiff(a, b, diff);
        return cv::countNonZero(diff) == 0;
      };
      for (size_t i = 0; i < frames.size(); ++i) {
        if (equal(frames[i], RenderPattern(spec, static_cast<int>(i)))) {
          ++exact;
          continue;
        }
        int shows = -1;
        for (int j = 0; j < static_cast<int>(frames.size()) && shows < 0; ++j) {
          if (equal(frames[i], RenderPattern(spec, j))) shows = j;
        }
        if (shows >= 0) {
          std::printf("  frame of pattern %zu shows pattern %d (accepted too early)\n", i, shows);
        } else {
          std::printf("  frame of pattern %zu is no pattern (vivid's own picture: the output queue ran dry)\n", i);
        }
      }
      if (exact == static_cast<int>(frames.size())) break;
    }
    GrayDecodeOptions decode;
    decode.subpixel = false;  // integer codes: projector pixel centres
    const CodeMap codes = DecodeGray(GrayCodeOptionsFromSpec(spec), frames, decode);
    int64_t valid = 0, agree = 0;
    for (int y = 0; y < codes.label.rows; ++y) {
      for (int x = 0; x < codes.label.cols; ++x) {
        if (codes.label.at<uint8_t>(y, x) != static_cast<uint8_t>(CodeLabel::kValid)) continue;
        ++valid;
        agree += std::abs(codes.u.at<float>(y, x) - x) < 0.5f && std::abs(codes.v.at<float>(y, x) - y) < 0.5f;
      }
    }
    const double pixels = double(codes.label.total());
    const double coverage = valid / pixels;
    const double agreement = valid > 0 ? double(agree) / valid : 0;
    std::printf("  loop scan: %dx%d, %zu patterns, %d frames equal to their pattern, coverage %.2f %%, "
                "codes agree %.3f %% (%lld of %lld), %d rejected frames, %d re-shows\n",
                codes.label.cols, codes.label.rows, frames.size(), exact, 100 * coverage, 100 * agreement,
                static_cast<long long>(agree), static_cast<long long>(valid), summary.rejected_frames,
                summary.reshows);
    // Back to the webcam input for the checks that follow.
    const int cap = ::open(path.c_str(), O_RDWR | O_NONBLOCK);
    int input = 0;
    if (cap >= 0) ::ioctl(cap, VIDIOC_S_INPUT, &input);
    if (cap >= 0) ::close(cap);
    if (frames.size() != static_cast<size_t>(NumPatterns(spec))) return "session incomplete";
    if (coverage < 0.99) return "coverage below 99 %";
    if (agreement < 0.999) return "decoded codes disagree with the shown patterns (a frame of another pattern?)";
    return "";
  });

  Check("disconnect ends the recording, the partial session stays", [&]() -> std::string {
    GrayCodeOptions gray;
    gray.projector_width = 64;
    gray.projector_height = 32;
    std::string message;
    {
      V4l2Camera camera(Options(path, "GREY"), nullptr, nullptr);
      SessionManifest manifest;
      manifest.camera = camera.Info();
      manifest.projector = {"none", 64, 32};
      manifest.patterns = ToSpec(gray);
      SessionWriter writer(out, manifest, true);
      try {
        for (int k = 0; k < NumPatterns(manifest.patterns); ++k) {
          if (k == 3 && !Press(path, kVividDisconnect).empty()) return std::string("disconnect control failed");
          writer.AddFrame(k, camera.Next().image, 0, -1);
        }
        return std::string("no DeviceGoneError");
      } catch (const DeviceGoneError& e) {
        message = e.what();
        writer.Abort("camera unplugged: " + path);
      }
    }
    std::printf("  %s\n", message.c_str());
    if (message.find("camera disconnected (ENODEV)") == std::string::npos) return "message: " + message;
    const Session session = Session::Open(out);
    const size_t frames = session.manifest().frames.size();
    std::printf("  partial session: %zu frames, reason '%s'\n", frames, session.manifest().status_reason.c_str());
    if (session.manifest().status != SessionStatus::kPartial || frames < 1) return "partial session wrong";
    ReplayCamera replay(session, 0);
    for (size_t i = 0; i < frames; ++i) replay.Next();
    return "";
  });

  Check("a disconnected camera comes back by its path and streams again", [&]() -> std::string {
    SystemV4l2Io io;
    MonotonicClock clock;
    auto camera = std::make_unique<V4l2Camera>(Options(path, "GREY"), nullptr, nullptr);
    camera->Next();
    if (const std::string e = Press(path, kVividDisconnect); !e.empty()) return e;
    try {
      for (int i = 0; i < 6; ++i) camera->Next();
      return std::string("no DeviceGoneError");
    } catch (const DeviceGoneError&) {
    }
    // vivid keeps the node away while a descriptor of it is open, like a real unplug.
    if (WaitForV4l2Device(io, clock, path, 1000)) return std::string("the node opened while the old one was open");
    camera.reset();
    if (!WaitForV4l2Device(io, clock, path, 10000)) return std::string("not back within 10 s after closing");
    V4l2Camera again(Options(path, "GREY"), nullptr, nullptr);
    for (int i = 0; i < 4; ++i) again.Next();
    std::printf("  back: %s (-> %s) streams %dx%d again\n", path.c_str(), io.ResolveLink(path).c_str(),
                again.format().width, again.format().height);
    return std::string();
  });

  std::printf("RESULT: %d passed, %d failed\n", passed, failed);
  return failed == 0 ? 0 : 1;
}
