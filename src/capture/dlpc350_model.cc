#include "capture/dlpc350_model.h"

namespace stria {
namespace {

uint32_t U32(const std::vector<uint8_t>& p, size_t at) {
  return static_cast<uint32_t>(p[at]) | static_cast<uint32_t>(p[at + 1]) << 8 | static_cast<uint32_t>(p[at + 2]) << 16 |
         static_cast<uint32_t>(p[at + 3]) << 24;
}

}  // namespace

FakeHidResponse Dlpc350Model::Refuse() {
  ++nacks;
  return {true, {}};
}

FakeHidResponse Dlpc350Model::Handle(const dlpc350::ParsedRequest& request) {
  using dlpc350::Command;
  const Command command = static_cast<Command>(request.command);
  const std::vector<uint8_t>& p = request.params;

  if (request.read) {
    switch (command) {
      case Command::kGetVersion:
        return {false, {0x01, 0x00, 0x04, 0x03}};
      case Command::kLutValidate:
        if (busy_left_ > 0) {
          --busy_left_;
          return {false, {static_cast<uint8_t>(validation_bits | 0x80)}};
        }
        return {false, {validation_bits}};
      case Command::kStatusHardware:
        return {false, {0x01}};  // init done, no errors
      case Command::kStatusSystem:
        return {false, {0x01}};
      case Command::kStatusMain:
        return {false, {static_cast<uint8_t>(running ? 0x02 : 0x00)}};
      case Command::kDisplayMode:
        return {false, {static_cast<uint8_t>(display_mode)}};
      case Command::kPatternStartStop:
        return {false, {static_cast<uint8_t>(running ? 2 : 0)}};
      case Command::kLedCurrent:
        return {false, {led_current[0], led_current[1], led_current[2]}};
      case Command::kPatternExposurePeriod: {
        std::vector<uint8_t> data;
        for (const uint32_t value : {exposure_us, period_us}) {
          for (int shift = 0; shift < 32; shift += 8) data.push_back(static_cast<uint8_t>(value >> shift));
        }
        return {false, data};
      }
      case Command::kPatternConfig:
        if (num_lut_entries == 0) return {false, {0, 0, 0, 0}};
        return {false,
                {static_cast<uint8_t>(num_lut_entries - 1), static_cast<uint8_t>(repeat ? 1 : 0),
                 static_cast<uint8_t>(patterns_per_trig_out2 - 1), static_cast<uint8_t>(num_images - 1)}};
      case Command::kNumImagesInFlash:
        return {false, {static_cast<uint8_t>(flash_images)}};
      default:
        return Refuse();
    }
  }

  if (command == Command::kPatternStartStop) {
    if (p.size() != 1 || p[0] > 2) return Refuse();
    if (p[0] == 2) {
      if (display_mode != dlpc350::DisplayMode::kPattern || !validated) return Refuse();
      running = true;
    } else {
      running = false;
    }
    return {};
  }
  if (running) return Refuse();

  auto expect = [&p](size_t n) { return p.size() == n; };
  switch (command) {
    case Command::kPowerControl:
      if (!expect(1)) return Refuse();
      standby = p[0] == 1;
      return {};
    case Command::kSoftwareReset:
      *this = Dlpc350Model(busy_polls_);
      return {};
    case Command::kLedCurrent:
      if (!expect(3)) return Refuse();
      for (int i = 0; i < 3; ++i) led_current[i] = p[static_cast<size_t>(i)];
      return {};
    case Command::kLedEnable:
      if (!expect(1)) return Refuse();
      led_enable = p[0];
      return {};
    case Command::kDisplayMode:
      if (!expect(1) || p[0] > 1) return Refuse();
      display_mode = static_cast<dlpc350::DisplayMode>(p[0]);
      return {};
    case Command::kPatternDisplaySource:
      if (!expect(1) || (p[0] != 0 && p[0] != 3)) return Refuse();
      source = static_cast<dlpc350::PatternSource>(p[0]);
      validated = false;
      return {};
    case Command::kPatternTriggerMode:
      if (!expect(1) || p[0] > 4) return Refuse();
      trigger_mode = static_cast<dlpc350::TriggerMode>(p[0]);
      validated = false;
      return {};
    case Command::kPatternExposurePeriod:
      if (!expect(8)) return Refuse();
      exposure_us = U32(p, 0);
      period_us = U32(p, 4);
      validated = false;
      return {};
    case Command::kPatternConfig:
      if (!expect(4) || p[3] > 63) return Refuse();
      num_lut_entries = p[0] + 1;
      repeat = p[1] != 0;
      patterns_per_trig_out2 = p[2] + 1;
      num_images = p[3] + 1;
      validated = false;
      return {};
    case Command::kMailboxControl:
      if (!expect(1) || p[0] > 2) return Refuse();
      mailbox_ = static_cast<dlpc350::Mailbox>(p[0]);
      mailbox_address_ = 0;
      return {};
    case Command::kMailboxAddress:
      if (!expect(1) || mailbox_ == dlpc350::Mailbox::kClose) return Refuse();
      mailbox_address_ = p[0];
      return {};
    case Command::kMailboxData: {
      if (mailbox_ == dlpc350::Mailbox::kPatternLut) {
        if (p.size() % 3 != 0 || mailbox_address_ + static_cast<int>(p.size() / 3) > 128) return Refuse();
        for (size_t i = 0; i < p.size(); i += 3) {
          pattern_lut[static_cast<size_t>(mailbox_address_++)] = static_cast<uint32_t>(p[i]) |
                                                                 static_cast<uint32_t>(p[i + 1]) << 8 |
                                                                 static_cast<uint32_t>(p[i + 2]) << 16;
        }
      } else if (mailbox_ == dlpc350::Mailbox::kImageLut) {
        if (mailbox_address_ + static_cast<int>(p.size()) > 64) return Refuse();
        for (uint8_t index : p) image_lut[static_cast<size_t>(mailbox_address_++)] = index;
      } else {
        return Refuse();
      }
      validated = false;
      return {};
    }
    case Command::kTrigOut1:
      if (!expect(3)) return Refuse();
      for (int i = 0; i < 3; ++i) trig_out1[i] = p[static_cast<size_t>(i)];
      return {};
    case Command::kTrigOut2:
      if (!expect(2)) return Refuse();
      trig_out2[0] = p[0];
      trig_out2[1] = p[1];
      return {};
    case Command::kLutValidate: {
      ++validations;
      uint8_t bits = 0;
      if (!dlpc350::ExposurePeriodProblem(exposure_us, period_us).empty()) bits |= 0x01;
      if (num_lut_entries == 0) bits |= 0x02;
      for (int i = 0; i < num_lut_entries; ++i) {
        const dlpc350::PatternLutEntry entry = dlpc350::UnpackLutEntry(pattern_lut[static_cast<size_t>(i)]);
        const int planes_per_image = 24 / entry.bit_depth;  // 1-bit: 24 groups, 8-bit: 3
        if (entry.bit_depth < 1 || entry.pattern_number >= planes_per_image) bits |= 0x02;
      }
      validation_bits = bits;
      busy_left_ = busy_polls_;
      validated = (bits & 0x03) == 0;
      return {};
    }
    default:
      return Refuse();
  }
}

}  // namespace stria
