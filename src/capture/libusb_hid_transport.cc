#include "capture/libusb_hid_transport.h"

#include <libusb.h>

#include <algorithm>
#include <cstdio>

#include "util/error.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr const char* kRulesHint =
    "Install config/99-stria.rules into /etc/udev/rules.d, add the user to group plugdev, reload the rules "
    "(udevadm control --reload) and replug the projector (docs/devices.md)";

std::string IdText(uint16_t vendor_id, uint16_t product_id) {
  char text[32];
  std::snprintf(text, sizeof(text), "usb %04x:%04x", vendor_id, product_id);
  return text;
}

}  // namespace

std::string LibusbHidOptions::Check() const {
  STRIA_CHECK_OPTION_GE(interface_number, 0);
  STRIA_CHECK_OPTION_GT(write_timeout_ms, 0);
  return {};
}

struct LibusbHidTransport::Impl {
  libusb_context* context = nullptr;
  libusb_device_handle* handle = nullptr;
  std::string name;
  int interface_number = 0;
  int in_endpoint = 0;
  int out_endpoint = 0;
  int write_timeout_ms = 1000;
  bool claimed = false;

  [[noreturn]] void Fail(const std::string& what, int error) const {
    if (error == LIBUSB_ERROR_NO_DEVICE) {
      ThrowInputError(name, "the device was unplugged (" + what + ")", "Reconnect the projector and start again");
    }
    if (error == LIBUSB_ERROR_ACCESS) ThrowInputError(name, "permission denied (" + what + ")", kRulesHint);
    ThrowInputError(name, what + " failed: " + libusb_error_name(error),
                    "Replug the projector; if it persists, power-cycle it");
  }

  ~Impl() {
    if (handle != nullptr) {
      if (claimed) libusb_release_interface(handle, interface_number);  // usbhid re-attaches (auto detach)
      libusb_close(handle);
    }
    if (context != nullptr) libusb_exit(context);
  }
};

std::vector<UsbDeviceInfo> ListUsbDevices(uint16_t vendor_id, uint16_t product_id) {
  std::vector<UsbDeviceInfo> found;
  libusb_context* context = nullptr;
  if (libusb_init(&context) != 0) return found;
  libusb_device** devices = nullptr;
  const ssize_t count = libusb_get_device_list(context, &devices);
  for (ssize_t i = 0; i < count; ++i) {
    libusb_device_descriptor descriptor{};
    if (libusb_get_device_descriptor(devices[i], &descriptor) != 0) continue;
    if (descriptor.idVendor != vendor_id || descriptor.idProduct != product_id) continue;
    found.push_back({vendor_id, product_id, libusb_get_bus_number(devices[i]), libusb_get_device_address(devices[i])});
  }
  if (count >= 0) libusb_free_device_list(devices, 1);
  libusb_exit(context);
  return found;
}

LibusbHidTransport::LibusbHidTransport(const LibusbHidOptions& options) : impl_(std::make_unique<Impl>()) {
  ThrowIfInvalid(options, "LibusbHidOptions");
  Impl& d = *impl_;
  d.name = IdText(options.vendor_id, options.product_id);
  d.interface_number = options.interface_number;
  d.write_timeout_ms = options.write_timeout_ms;
  if (const int error = libusb_init(&d.context); error != 0) {
    d.context = nullptr;
    ThrowInputError(d.name, std::string("USB is not available here (libusb_init: ") + libusb_error_name(error) + ")",
                    "Run on the station, with /dev/bus/usb present");
  }
  libusb_device** devices = nullptr;
  const ssize_t count = libusb_get_device_list(d.context, &devices);
  libusb_device* device = nullptr;
  for (ssize_t i = 0; i < count && device == nullptr; ++i) {
    libusb_device_descriptor descriptor{};
    if (libusb_get_device_descriptor(devices[i], &descriptor) != 0) continue;
    if (descriptor.idVendor == options.vendor_id && descriptor.idProduct == options.product_id) {
      device = libusb_ref_device(devices[i]);
    }
  }
  if (count >= 0) libusb_free_device_list(devices, 1);
  if (device == nullptr) {
    ThrowInputError(d.name, "no DLP LightCrafter 4500 (DLPC350) found",
                    "Connect its USB cable and power it; `stria devices` lists what is attached");
  }
  char where[64];
  std::snprintf(where, sizeof(where), " (bus %d, device %d)", libusb_get_bus_number(device),
                libusb_get_device_address(device));
  d.name += where;
  const int open_error = libusb_open(device, &d.handle);
  libusb_config_descriptor* config = nullptr;
  const int config_error = open_error == 0 ? libusb_get_active_config_descriptor(device, &config) : 0;
  libusb_unref_device(device);
  if (open_error != 0) {
    d.handle = nullptr;
    d.Fail("opening it", open_error);
  }
  if (config_error != 0) d.Fail("reading its configuration descriptor", config_error);
  bool found_interface = false;
  for (int i = 0; i < config->bNumInterfaces; ++i) {
    const libusb_interface& interface = config->interface[i];
    for (int a = 0; a < interface.num_altsetting; ++a) {
      const libusb_interface_descriptor& alt = interface.altsetting[a];
      if (alt.bInterfaceNumber != options.interface_number) continue;
      found_interface = true;
      for (int e = 0; e < alt.bNumEndpoints; ++e) {
        const libusb_endpoint_descriptor& endpoint = alt.endpoint[e];
        if ((endpoint.bmAttributes & LIBUSB_TRANSFER_TYPE_MASK) != LIBUSB_TRANSFER_TYPE_INTERRUPT) continue;
        if ((endpoint.bEndpointAddress & LIBUSB_ENDPOINT_DIR_MASK) == LIBUSB_ENDPOINT_IN) {
          if (d.in_endpoint == 0) d.in_endpoint = endpoint.bEndpointAddress;
        } else if (d.out_endpoint == 0) {
          d.out_endpoint = endpoint.bEndpointAddress;
        }
      }
    }
  }
  libusb_free_config_descriptor(config);
  if (!found_interface || d.in_endpoint == 0) {
    ThrowInputError(
        d.name, "has no HID interface " + std::to_string(options.interface_number) + " with an interrupt IN endpoint",
        "Is it in bootloader (programming) mode? Power-cycle it");
  }
  // Detach usbhid while we hold the interface, re-attach on release.
  libusb_set_auto_detach_kernel_driver(d.handle, 1);
  if (const int error = libusb_claim_interface(d.handle, options.interface_number); error != 0) {
    if (error == LIBUSB_ERROR_BUSY) {
      ThrowInputError(d.name, "is in use by another program", "Close the other program (TI's GUI, another stria)");
    }
    d.Fail("claiming its HID interface", error);
  }
  d.claimed = true;
  STRIA_LOG(Debug) << d.name << ": claimed interface " << options.interface_number << ", IN 0x" << std::hex
                   << d.in_endpoint << ", OUT 0x" << d.out_endpoint;
}

LibusbHidTransport::~LibusbHidTransport() = default;

std::string LibusbHidTransport::Name() const { return impl_->name; }
int LibusbHidTransport::in_endpoint() const { return impl_->in_endpoint; }
int LibusbHidTransport::out_endpoint() const { return impl_->out_endpoint; }

void LibusbHidTransport::Write(const dlpc350::Report& report) {
  Impl& d = *impl_;
  uint8_t buffer[dlpc350::kReportBytes];
  std::copy(report.begin(), report.end(), buffer);
  if (d.out_endpoint != 0) {
    int transferred = 0;
    const int error =
        libusb_interrupt_transfer(d.handle, static_cast<unsigned char>(d.out_endpoint), buffer, dlpc350::kReportBytes,
                                  &transferred, static_cast<unsigned>(d.write_timeout_ms));
    if (error != 0) d.Fail("sending a report", error);
    if (transferred != dlpc350::kReportBytes) {
      ThrowInputError(d.name, "sent " + std::to_string(transferred) + " of 64 bytes", "Replug the projector");
    }
    return;
  }
  // SET_REPORT (class request, output report 0) on the control endpoint.
  const int sent = libusb_control_transfer(d.handle, 0x21, 0x09, 0x0200, static_cast<uint16_t>(d.interface_number),
                                           buffer, dlpc350::kReportBytes, static_cast<unsigned>(d.write_timeout_ms));
  if (sent < 0) d.Fail("sending a report (SET_REPORT)", sent);
}

int LibusbHidTransport::Read(dlpc350::Report* report, int timeout_ms) {
  Impl& d = *impl_;
  report->fill(0);
  int transferred = 0;
  // libusb's timeout 0 means "wait for ever"; 1 ms is the shortest real wait.
  const unsigned timeout = static_cast<unsigned>(timeout_ms <= 0 ? 1 : timeout_ms);
  const int error = libusb_interrupt_transfer(d.handle, static_cast<unsigned char>(d.in_endpoint), report->data(),
                                              dlpc350::kReportBytes, &transferred, timeout);
  if (error == LIBUSB_ERROR_TIMEOUT) return transferred > 0 ? transferred : -1;
  if (error != 0) d.Fail("reading a report", error);
  return transferred;
}

}  // namespace stria
