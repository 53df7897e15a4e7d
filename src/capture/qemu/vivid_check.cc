// capture/vivid_qemu, the guest side: the real V4l2Camera (SystemV4l2Io, real ioctls) against the kernel's vivid
// driver in a QEMU guest (run-vivid-test boots it). Prints "PASS <name>" / "FAIL <name>: <why>" and finally
// "RESULT: N passed, M failed", which the host checks. Asserts no timing (emulation is slow and uneven).
#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cstdio>
#include <functional>
#include <string>

#include <opencv2/core.hpp>

#include "capture/session.h"
#include "capture/v4l2_camera.h"
#include "pattern/gray_code.h"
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
  std::string why;
  try {
    why = body();
  } catch (const std::exception& e) {
    why = std::string("exception: ") + e.what();
  }
  if (why.empty()) {
    ++passed;
    std::printf("PASS %s\n", name.c_str());
  } else {
    ++failed;
    std::printf("FAIL %s: %s\n", name.c_str(), why.c_str());
  }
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

  Check("list devices", [&]() -> std::string {
    SystemV4l2Io io;
    for (const V4l2DeviceDescription& d : ListV4l2Devices(io)) {
      if (d.path != path) continue;
      std::printf("  %s: %s, driver %s, %zu formats, %zu controls\n", d.path.c_str(), d.card.c_str(), d.driver.c_str(),
                  d.formats.size(), d.controls.size());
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

  std::printf("RESULT: %d passed, %d failed\n", passed, failed);
  return failed == 0 ? 0 : 1;
}
