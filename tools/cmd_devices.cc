#include <cstdio>
#include <sstream>

#include "capture/display_projector.h"
#include "capture/dlpc350_protocol.h"
#include "capture/libusb_hid_transport.h"
#include "capture/v4l2_camera.h"
#include "commands.h"
#include "flags.h"
#include "pipeline/record.h"
#include "util/error.h"

namespace stria {
namespace {

void PrintCameras() {
  SystemV4l2Io io;
  const std::vector<V4l2DeviceDescription> devices = ListV4l2Devices(io);
  std::printf("Cameras (V4L2):\n");
  if (devices.empty()) std::printf("  none: no /dev/video* device on this machine\n");
  for (const V4l2DeviceDescription& d : devices) {
    std::printf("  %s%s%s\n", d.path.c_str(), d.by_id.empty() ? "" : "  ", d.by_id.c_str());
    if (!d.error.empty()) {
      std::printf("    %s\n", d.error.c_str());
      continue;
    }
    std::printf("    %s (driver %s, %s)%s\n", d.card.c_str(), d.driver.c_str(), d.bus_info.c_str(),
                d.is_capture ? "" : "  not a capture node (metadata or output): skip it");
    for (const auto& format : d.formats) {
      std::string sizes;
      for (const std::string& size : format.sizes) sizes += (sizes.empty() ? "" : " ") + size;
      std::printf("    %-5s %s\n", format.fourcc.c_str(), sizes.c_str());
    }
    for (const auto& c : d.controls) {
      std::printf("    control %-32s %d..%d step %d default %d value %d%s\n", c.name.c_str(), c.minimum, c.maximum,
                  c.step, c.default_value, c.value, c.inactive ? " (inactive)" : "");
    }
  }
}

void PrintDisplays() {
  std::printf("Display outputs (XRandR):\n");
  try {
    const std::vector<DisplayOutput> outputs = ListDisplayOutputs();
    if (outputs.empty()) std::printf("  none\n");
    for (const DisplayOutput& o : outputs) {
      std::printf("  %-10s %s%s geometry %dx%d+%d+%d\n", o.name.c_str(), o.connected ? "connected" : "disconnected",
                  o.active ? ", active," : ", inactive,", o.width, o.height, o.x, o.y);
    }
  } catch (const InputError& e) {
    std::printf("  none: %s\n", e.what());
  }
}

void PrintUsbProjectors() {
  std::printf("USB projectors (DLP LightCrafter 4500, %04x:%04x):\n", dlpc350::kUsbVendorId, dlpc350::kUsbProductId);
  const std::vector<UsbDeviceInfo> devices = ListUsbDevices(dlpc350::kUsbVendorId, dlpc350::kUsbProductId);
  if (devices.empty()) std::printf("  none\n");
  for (const UsbDeviceInfo& d : devices) std::printf("  bus %d address %d\n", d.bus, d.address);
}

}  // namespace

int RunDevices(int argc, char** argv) {
  bool measure_latency = false;
  std::string rig;
  LatencyOptions latency;
  FlagParser flags("devices",
                   "stria devices: list the cameras, display outputs and USB projectors attached, or measure the\n"
                   "station's projector-to-camera latency for sync.latency_ms.\n\n"
                   "Example:\n"
                   "  stria devices\n"
                   "  stria devices --measure-latency --rig config/station.sim.yaml\n");
  flags.AddBool("measure-latency", &measure_latency, "time black-to-white changes with the station's devices");
  flags.AddString("rig", &rig, "station file (for --measure-latency)");
  flags.AddInt("trials", &latency.trials, "black-to-white changes timed");
  if (!flags.Parse(argc, argv, 2)) return 0;
  if (measure_latency) {
    if (rig.empty()) ThrowInputError("stria devices --measure-latency", "needs the station", "Add --rig station.yaml");
    const MeasureLatencySummary summary = MeasureStationLatency(ReadStationConfig(rig), latency);
    std::printf("camera %s, projector %s\n", summary.camera.c_str(), summary.projector.c_str());
    std::string values;
    for (double ms : summary.result.latencies_ms) {
      std::ostringstream text;
      text.precision(1);
      text << std::fixed << ms;
      values += (values.empty() ? "" : " ") + text.str();
    }
    std::printf("latency per trial (ms): %s\n", values.c_str());
    std::printf("median %.1f ms, max %.1f ms\n", summary.result.median_ms, summary.result.max_ms);
    std::printf("recommended sync.latency_ms: %.0f\n", summary.result.recommended_ms);
    return 0;
  }
  PrintCameras();
  PrintDisplays();
  PrintUsbProjectors();
  return 0;
}

}  // namespace stria
