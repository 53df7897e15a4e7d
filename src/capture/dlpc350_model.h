// A small state model of a DLPC350, for tests and for the USB gadget responder: it answers requests as the
// controller does for the commands Stria uses, with the rules that matter to a scan:
//  - settings are refused (NACK) while a pattern sequence runs; only PAT_START_STOP and reads are taken;
//  - MBOX_DATA is refused while no mailbox is open; it fills the pattern LUT (3 bytes an entry) or the image LUT
//    (1 byte an entry) from the mailbox address on;
//  - LUT_VALID (write) checks exposure/period and the LUT's pattern numbers and stays busy (bit 7) for
//    `busy_polls` status reads;
//  - PAT_START_STOP start is refused unless the display is in pattern mode and the last validation passed;
//  - reads of LED_CURRENT, DISP_MODE, PAT_START_STOP, PAT_EXPO_PRD, PAT_CONFIG (the parameters as written) and
//    NUM_IMAGE_IN_FLASH (`flash_images`) answer with the state;
//  - commands it does not know are refused.
#pragma once

#include <cstdint>
#include <vector>

#include "capture/dlpc350_protocol.h"
#include "capture/hid_transport.h"

namespace stria {

class Dlpc350Model {
 public:
  explicit Dlpc350Model(int busy_polls = 3) : busy_polls_(busy_polls) {}

  // Answers one request and updates the state.
  FakeHidResponse Handle(const dlpc350::ParsedRequest& request);

  // The state, for tests.
  bool standby = false;
  dlpc350::DisplayMode display_mode = dlpc350::DisplayMode::kVideo;
  dlpc350::PatternSource source = dlpc350::PatternSource::kFlash;
  dlpc350::TriggerMode trigger_mode = dlpc350::TriggerMode::kInternalOrExternal;
  uint32_t exposure_us = 0;
  uint32_t period_us = 0;
  int num_lut_entries = 0;  // from PAT_CONFIG
  bool repeat = false;
  int patterns_per_trig_out2 = 0;
  int num_images = 0;
  std::vector<uint32_t> pattern_lut = std::vector<uint32_t>(128, 0);
  std::vector<uint8_t> image_lut = std::vector<uint8_t>(64, 0);
  int flash_images = 64;  // 24-bit images stored in the flash (NUM_IMAGE_IN_FLASH), 0–255
  uint8_t led_current[3] = {0, 0, 0};
  uint8_t led_enable = 0;
  uint8_t trig_out1[3] = {0, 0, 0};
  uint8_t trig_out2[2] = {0, 0};
  bool running = false;
  bool validated = false;  // the last validation passed and nothing changed since
  uint8_t validation_bits = 0;
  int validations = 0;  // LUT_VALID writes taken
  int nacks = 0;        // requests refused

 private:
  FakeHidResponse Refuse();
  int busy_polls_;
  int busy_left_ = 0;
  dlpc350::Mailbox mailbox_ = dlpc350::Mailbox::kClose;
  int mailbox_address_ = 0;
};

}  // namespace stria
