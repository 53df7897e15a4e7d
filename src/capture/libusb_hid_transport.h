// HidTransport over libusb-1.0 (libusb stays inside the .cc): opens the first USB device with the given vendor and
// product id (the DLPC350's 0451:6401 by default), detaches the kernel's usbhid driver if it is bound, claims the
// HID interface, finds its interrupt IN and OUT endpoints in the configuration descriptor (never hard-coded: the
// QEMU gadget has OUT 0x02, pyCrafter4500 assumes 0x01) and falls back to SET_REPORT control transfers when the
// interface has no OUT endpoint. The destructor releases the interface and lets usbhid re-attach.
//
// Errors are InputErrors naming the device: not found (connect and power it), permission denied (install
// config/99-stria.rules, see docs/devices.md), unplugged, other transfer failures with libusb's error name.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "capture/hid_transport.h"

namespace stria {

struct LibusbHidOptions {
  uint16_t vendor_id = dlpc350::kUsbVendorId;
  uint16_t product_id = dlpc350::kUsbProductId;
  int interface_number = 0;     // the HID interface
  int write_timeout_ms = 1000;  // ms per OUT transfer

  std::string Check() const;
};

// A USB device seen on the bus, for `stria devices`.
struct UsbDeviceInfo {
  uint16_t vendor_id = 0;
  uint16_t product_id = 0;
  int bus = 0;
  int address = 0;
};

// The attached devices with this vendor/product id; empty when there are none or USB is not available here.
std::vector<UsbDeviceInfo> ListUsbDevices(uint16_t vendor_id, uint16_t product_id);

class LibusbHidTransport final : public HidTransport {
 public:
  explicit LibusbHidTransport(const LibusbHidOptions& options = {});
  ~LibusbHidTransport() override;
  LibusbHidTransport(const LibusbHidTransport&) = delete;
  LibusbHidTransport& operator=(const LibusbHidTransport&) = delete;

  std::string Name() const override;
  void Write(const dlpc350::Report& report) override;
  int Read(dlpc350::Report* report, int timeout_ms) override;

  // The endpoints found (0 when there is none: OUT then goes through SET_REPORT).
  int in_endpoint() const;
  int out_endpoint() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stria
