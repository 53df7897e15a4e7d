// Runs inside the QEMU guest of capture/usb_gadget_qemu, on the USB host side: the real LibusbHidTransport and
// Dlpc350Projector against the gadget posing as the DLPC350 (usbhid bound to it first, so the transport must
// detach it; f_hid sends a zero-length packet after every IN report). Prints one line per check and a closing
// "RESULT: N passed, M failed" that the host script looks for. Never checks timing (the guest is emulated).
#include <dirent.h>
#include <unistd.h>

#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "capture/clock.h"
#include "capture/dlpc350_client.h"
#include "capture/dlpc350_projector.h"
#include "capture/libusb_hid_transport.h"
#include "pattern/gray_code.h"
#include "util/error.h"

namespace {

int passed = 0, failed = 0;

template <typename F>
std::string InputErrorTextOf(F&& f) {
  try {
    f();
  } catch (const stria::InputError& e) {
    return e.what();
  }
  return "(no InputError thrown)";
}

void Check(const char* name, const std::function<bool(std::string*)>& body) {
  std::string detail;
  bool ok = false;
  try {
    ok = body(&detail);
  } catch (const std::exception& e) {
    detail = std::string("exception: ") + e.what();
  }
  std::printf("%s: %s%s%s\n", ok ? "PASS" : "FAIL", name, detail.empty() ? "" : " -- ", detail.c_str());
  std::fflush(stdout);
  (ok ? passed : failed)++;
}

int CountHidraw() {
  int n = 0;
  if (DIR* dir = opendir("/sys/class/hidraw")) {
    while (dirent* entry = readdir(dir)) n += std::string(entry->d_name).rfind("hidraw", 0) == 0 ? 1 : 0;
    closedir(dir);
  }
  return n;
}

}  // namespace

int main() {
  using namespace stria;
  Check("usbhid is bound before we open (a hidraw node exists)", [](std::string* d) {
    *d = std::to_string(CountHidraw()) + " hidraw nodes";
    return CountHidraw() >= 1;
  });
  std::unique_ptr<LibusbHidTransport> transport;
  Check("open 0451:6401, detach usbhid, claim interface 0, discover endpoints", [&](std::string* d) {
    transport = std::make_unique<LibusbHidTransport>();
    char text[96];
    std::snprintf(text, sizeof(text), "%s: IN 0x%02x OUT 0x%02x", transport->Name().c_str(), transport->in_endpoint(),
                  transport->out_endpoint());
    *d = text;
    return (transport->in_endpoint() & 0x80) != 0 && transport->out_endpoint() != 0;
  });
  if (!transport) {
    std::printf("RESULT: %d passed, %d failed\n", passed, failed + 1);
    return 1;
  }
  Check("the gadget sends a zero-length packet after a reply report (what the client must skip)", [&](std::string* d) {
    for (const dlpc350::Report& report : dlpc350::EncodeRequest(dlpc350::GetVersionRequest(), 1)) {
      transport->Write(report);
    }
    dlpc350::Report reply{};
    const int first = transport->Read(&reply, 2000);
    const int second = transport->Read(&reply, 2000);
    *d = "reads of " + std::to_string(first) + " and " + std::to_string(second) + " bytes";
    return first == 64 && second == 0;
  });
  Dlpc350Client client(transport.get());
  Check("GET_VERSION reply through real ZLPs", [&](std::string* d) {
    const std::vector<uint8_t> version = client.Read(dlpc350::GetVersionRequest());
    *d = std::to_string(version.size()) + " bytes";
    return version == std::vector<uint8_t>{0x01, 0x00, 0x04, 0x03};
  });
  Check("LED currents set and read back", [&](std::string*) {
    client.Write(dlpc350::LedCurrentRequest(0x10, 0x20, 0x30));
    return client.Read(dlpc350::Request{static_cast<uint16_t>(dlpc350::Command::kLedCurrent), true, {}}) ==
           std::vector<uint8_t>{0x10, 0x20, 0x30};
  });
  Check("an unknown command gets a NACK, reported as an InputError", [&](std::string* d) {
    *d = InputErrorTextOf([&] { client.Write(dlpc350::Request{0x7777, false, {}}); });
    return d->find("refused 0x7777 (NACK)") != std::string::npos;
  });
  Check("200 read round trips", [&](std::string* d) {
    int good = 0;
    for (int i = 0; i < 200; ++i) good += client.Read(dlpc350::GetVersionRequest()).size() == 4 ? 1 : 0;
    *d = std::to_string(good) + " of 200";
    return good == 200;
  });
  Check("Dlpc350Projector programs, validates and starts a Gray-code sequence", [&](std::string* d) {
    MonotonicClock clock;
    Dlpc350ProjectorOptions options;
    options.width = 64;
    options.height = 32;
    Dlpc350Projector projector(transport.get(), &clock, options);
    GrayCodeOptions gray;
    gray.projector_width = 64;
    gray.projector_height = 32;
    const PatternSequenceSpec spec = ToSpec(gray);
    std::vector<cv::Mat> patterns;
    for (int k = 0; k < NumPatterns(spec); ++k) patterns.push_back(RenderPattern(spec, k));
    projector.Load(patterns);
    projector.Show(0);
    const auto mode = client.Read(dlpc350::Request{static_cast<uint16_t>(dlpc350::Command::kDisplayMode), true, {}});
    const auto run =
        client.Read(dlpc350::Request{static_cast<uint16_t>(dlpc350::Command::kPatternStartStop), true, {}});
    *d = std::to_string(patterns.size()) + " patterns, validation status " +
         std::to_string(projector.LastValidation().bits) + ", exposure/period read back " +
         std::to_string(projector.Timing().exposure_us) + "/" + std::to_string(projector.Timing().period_us) + " us";
    const bool ok = mode == std::vector<uint8_t>{1} && run == std::vector<uint8_t>{2} &&
                    projector.Timing().exposure_us == options.exposure_us &&
                    projector.Timing().period_us == options.period_us;
    projector.Stop();
    return ok;
  });
  Check("a sequence whose images lie beyond the flash is refused (NUM_IMAGE_IN_FLASH read)", [&](std::string* d) {
    MonotonicClock clock;
    Dlpc350ProjectorOptions options;
    options.width = 64;
    options.height = 32;
    options.first_flash_image = 64;  // the responder's model holds 64 images: 0-63
    Dlpc350Projector projector(transport.get(), &clock, options);
    std::vector<cv::Mat> patterns(4, cv::Mat(32, 64, CV_8UC1, cv::Scalar(255)));
    *d = InputErrorTextOf([&] { projector.Load(patterns); });
    return d->find("but the flash holds 64 images") != std::string::npos;
  });
  Check("settings are refused while the sequence runs (NACK from the device)", [&](std::string* d) {
    client.Write(dlpc350::StartStopRequest(dlpc350::StartStop::kStart));
    *d = InputErrorTextOf([&] { client.Write(dlpc350::DisplayModeRequest(dlpc350::DisplayMode::kVideo)); });
    client.Write(dlpc350::StartStopRequest(dlpc350::StartStop::kStop));
    return d->find("refused DISP_MODE") != std::string::npos;
  });
  transport.reset();
  Check("closing releases the interface and usbhid re-attaches", [](std::string* d) {
    for (int i = 0; i < 50 && CountHidraw() == 0; ++i) usleep(100000);
    *d = std::to_string(CountHidraw()) + " hidraw nodes";
    return CountHidraw() >= 1;
  });
  std::printf("RESULT: %d passed, %d failed\n", passed, failed);
  return failed == 0 ? 0 : 1;
}
