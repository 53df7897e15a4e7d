// The real libusb transport on a machine without the projector: the errors an operator meets first. The
// transport's exchanges with a device run against the QEMU USB gadget (capture/usb_gadget_qemu, docs/devices.md).
#include "capture/libusb_hid_transport.h"

#include <cctype>
#include <fstream>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "util/test_util.h"

namespace stria {
namespace {

using ::testing::AnyOf;
using ::testing::StartsWith;

// One udev key-value pair: KEY or KEY{attribute}, an operator (==, !=, =, +=), a double-quoted value; spaces
// around. (Hand-written: GCC 12's std::regex trips -Wmaybe-uninitialized under the sanitizers.)
bool IsUdevPair(const std::string& field) {
  size_t i = field.find_first_not_of(' ');
  const size_t key_start = i;
  while (i < field.size() && (std::isupper(static_cast<unsigned char>(field[i])) || field[i] == '_')) ++i;
  if (i == key_start || i == std::string::npos) return false;
  if (i < field.size() && field[i] == '{') {
    const size_t close = field.find('}', i);
    if (close == std::string::npos || close == i + 1) return false;
    i = close + 1;
  }
  const std::string rest = field.substr(i);
  size_t op = 0;
  for (const char* candidate : {"==", "!=", "+=", "="}) {
    if (rest.rfind(candidate, 0) == 0) {
      op = std::string(candidate).size();
      break;
    }
  }
  if (op == 0) return false;
  const std::string value = rest.substr(op);
  const size_t end = value.find_last_not_of(' ');
  return value.size() >= 2 && value[0] == '"' && end != std::string::npos && end > 0 && value[end] == '"' &&
         value.find('"', 1) == end;
}

TEST(LibusbHidTransport, AbsentDeviceIsAClearInputError) {
  // An id no device has, so that the test means the same on the station.
  LibusbHidOptions options;
  options.vendor_id = 0xFFFF;
  options.product_id = 0xFFFE;
  EXPECT_TRUE(ListUsbDevices(options.vendor_id, options.product_id).empty());
  const std::string text = InputErrorText([&] { LibusbHidTransport transport(options); });
  EXPECT_THAT(text, AnyOf(StartsWith("usb ffff:fffe: no DLP LightCrafter 4500 (DLPC350) found. Connect its USB "
                                     "cable and power it; `stria devices` lists what is attached"),
                          StartsWith("usb ffff:fffe: USB is not available here (libusb_init: ")))
      << text;
}

TEST(LibusbHidTransport, OptionsAreChecked) {
  LibusbHidOptions options;
  options.write_timeout_ms = 0;
  EXPECT_EQ(InputErrorText([&] { LibusbHidTransport transport(options); }),
            "LibusbHidOptions: write_timeout_ms = 0; must be > 0. Fix the option and run again");
}

// config/99-stria.rules: every rule line is a list of well-formed udev key-value pairs, and the projector's
// rules name the ids the transport opens.
TEST(UdevRules, WellFormedAndMatchTheProjectorIds) {
  const std::string path = SourceDir() + "/config/99-stria.rules";
  std::ifstream file(path);
  ASSERT_TRUE(file.good()) << path;
  std::string line;
  int usb_rules = 0, hidraw_rules = 0, video_rules = 0;
  while (std::getline(file, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::stringstream fields(line);
    std::string field;
    while (std::getline(fields, field, ',')) EXPECT_TRUE(IsUdevPair(field)) << "'" << field << "' in: " << line;
    const bool projector = line.find("\"0451\"") != std::string::npos && line.find("\"6401\"") != std::string::npos;
    if (projector && line.find("SUBSYSTEM==\"usb\"") != std::string::npos) ++usb_rules;
    if (projector && line.find("KERNEL==\"hidraw*\"") != std::string::npos) ++hidraw_rules;
    if (line.find("video4linux") != std::string::npos) ++video_rules;
    if (projector) {
      EXPECT_NE(line.find("GROUP=\"plugdev\""), std::string::npos) << line;
    }
  }
  EXPECT_FALSE(IsUdevPair(" MODE=0660"));
  EXPECT_FALSE(IsUdevPair(" ATTR{}==\"x\""));
  EXPECT_TRUE(IsUdevPair(" ATTRS{idVendor}==\"0451\""));
  EXPECT_EQ(usb_rules, 1);
  EXPECT_EQ(hidraw_rules, 1);
  EXPECT_EQ(video_rules, 1);
  EXPECT_EQ(dlpc350::kUsbVendorId, 0x0451);
  EXPECT_EQ(dlpc350::kUsbProductId, 0x6401);
}

}  // namespace
}  // namespace stria
