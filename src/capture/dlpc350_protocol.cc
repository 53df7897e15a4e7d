#include "capture/dlpc350_protocol.h"

#include <algorithm>
#include <cstdio>

#include "util/error.h"

namespace stria {
namespace dlpc350 {
namespace {

void PutU32(std::vector<uint8_t>* bytes, uint32_t value) {
  for (int i = 0; i < 4; ++i) bytes->push_back(static_cast<uint8_t>(value >> (8 * i)));
}

Request Write(Command command, std::vector<uint8_t> params) {
  return Request{static_cast<uint16_t>(command), false, std::move(params)};
}

Request Read(Command command) { return Request{static_cast<uint16_t>(command), true, {}}; }

// Splits header + payload over reports: the first carries the header and 60 payload bytes, the rest 64 each.
std::vector<Report> Packetize(uint8_t flags, uint8_t sequence, const std::vector<uint8_t>& payload) {
  STRIA_CHECK_LE(payload.size(), size_t{0xFFFF}) << "DLPC350 message too long";
  std::vector<uint8_t> bytes = {flags, sequence, static_cast<uint8_t>(payload.size() & 0xFF),
                                static_cast<uint8_t>(payload.size() >> 8)};
  bytes.insert(bytes.end(), payload.begin(), payload.end());
  std::vector<Report> reports;
  for (size_t start = 0; start < bytes.size(); start += kReportBytes) {
    Report report{};
    const size_t n = std::min(bytes.size() - start, size_t{kReportBytes});
    std::copy_n(bytes.begin() + static_cast<std::ptrdiff_t>(start), n, report.begin());
    reports.push_back(report);
  }
  return reports;
}

}  // namespace

std::string CommandName(uint16_t command) {
  static constexpr struct {
    Command command;
    const char* name;
  } kNames[] = {
      {Command::kPowerControl, "POWER_CONTROL"},
      {Command::kGetVersion, "GET_VERSION"},
      {Command::kSoftwareReset, "SW_RESET"},
      {Command::kLedCurrent, "LED_CURRENT"},
      {Command::kLedEnable, "LED_ENABLE"},
      {Command::kStatusHardware, "STATUS_HW"},
      {Command::kStatusSystem, "STATUS_SYS"},
      {Command::kStatusMain, "STATUS_MAIN"},
      {Command::kLutValidate, "LUT_VALID"},
      {Command::kDisplayMode, "DISP_MODE"},
      {Command::kTrigOut1, "TRIG_OUT1_CTL"},
      {Command::kTrigOut2, "TRIG_OUT2_CTL"},
      {Command::kPatternDisplaySource, "PAT_DISP_MODE"},
      {Command::kPatternTriggerMode, "PAT_TRIG_MODE"},
      {Command::kPatternStartStop, "PAT_START_STOP"},
      {Command::kPatternExposurePeriod, "PAT_EXPO_PRD"},
      {Command::kPatternConfig, "PAT_CONFIG"},
      {Command::kMailboxAddress, "MBOX_ADDRESS"},
      {Command::kMailboxControl, "MBOX_CONTROL"},
      {Command::kMailboxData, "MBOX_DATA"},
      {Command::kNumImagesInFlash, "NUM_IMAGE_IN_FLASH"},
  };
  char hex[8];
  std::snprintf(hex, sizeof(hex), "0x%04X", static_cast<unsigned>(command));
  for (const auto& entry : kNames) {
    if (static_cast<uint16_t>(entry.command) == command) return std::string(entry.name) + " (" + hex + ")";
  }
  return hex;
}

std::vector<Report> EncodeRequest(const Request& request, uint8_t sequence, bool reply_wanted) {
  uint8_t flags = 0;
  if (request.read)
    flags = kFlagRead | kFlagReplyWanted;
  else if (reply_wanted)
    flags = kFlagReplyWanted;
  std::vector<uint8_t> payload = {static_cast<uint8_t>(request.command & 0xFF),
                                  static_cast<uint8_t>(request.command >> 8)};
  payload.insert(payload.end(), request.params.begin(), request.params.end());
  return Packetize(flags, sequence, payload);
}

std::vector<Report> EncodeReply(uint8_t sequence, bool to_read, bool nack, const std::vector<uint8_t>& data) {
  const uint8_t flags = static_cast<uint8_t>((to_read ? kFlagRead : 0) | (nack ? kFlagNack : 0));
  return Packetize(flags, sequence, data);
}

bool MessageAssembler::Feed(const uint8_t* data, size_t size) {
  STRIA_CHECK_LE(size, size_t{kReportBytes});
  if (size == 0) return false;
  Report report{};
  std::copy_n(data, size, report.begin());
  if (expected_ == 0) {
    message_ = Message{report[0], report[1], {}};
    expected_ = static_cast<size_t>(report[2]) | static_cast<size_t>(report[3]) << 8;
    const size_t n = std::min(expected_, size_t{kReportBytes - kHeaderBytes});
    message_.payload.assign(report.begin() + kHeaderBytes, report.begin() + kHeaderBytes + n);
    expected_ -= n;
  } else {
    const size_t n = std::min(expected_, size_t{kReportBytes});
    message_.payload.insert(message_.payload.end(), report.begin(), report.begin() + n);
    expected_ -= n;
  }
  return expected_ == 0;
}

void MessageAssembler::Reset() {
  message_ = Message{};
  expected_ = 0;
}

bool ParseRequest(const Message& message, ParsedRequest* request) {
  if (message.payload.size() < 2) return false;
  request->read = (message.flags & kFlagRead) != 0;
  request->reply_wanted = (message.flags & kFlagReplyWanted) != 0;
  request->sequence = message.sequence;
  request->command = static_cast<uint16_t>(message.payload[0] | message.payload[1] << 8);
  request->params.assign(message.payload.begin() + 2, message.payload.end());
  return true;
}

Reply ParseReply(const Message& message) {
  return Reply{(message.flags & kFlagNack) != 0, message.sequence, message.payload};
}

Request PowerControlRequest(bool standby) { return Write(Command::kPowerControl, {standby ? uint8_t{1} : uint8_t{0}}); }
Request GetVersionRequest() { return Read(Command::kGetVersion); }
Request SoftwareResetRequest() { return Write(Command::kSoftwareReset, {}); }
Request LedCurrentRequest(uint8_t red, uint8_t green, uint8_t blue) {
  return Write(Command::kLedCurrent, {red, green, blue});
}
Request LedEnableRequest(bool red, bool green, bool blue, bool sequencer_controlled) {
  const int bits = (red ? 1 : 0) | (green ? 2 : 0) | (blue ? 4 : 0) | (sequencer_controlled ? 8 : 0);
  return Write(Command::kLedEnable, {static_cast<uint8_t>(bits)});
}
Request DisplayModeRequest(DisplayMode mode) { return Write(Command::kDisplayMode, {static_cast<uint8_t>(mode)}); }
Request PatternSourceRequest(PatternSource source) {
  return Write(Command::kPatternDisplaySource, {static_cast<uint8_t>(source)});
}
Request TriggerModeRequest(TriggerMode mode) {
  return Write(Command::kPatternTriggerMode, {static_cast<uint8_t>(mode)});
}
Request StartStopRequest(StartStop action) { return Write(Command::kPatternStartStop, {static_cast<uint8_t>(action)}); }

std::string ExposurePeriodProblem(uint32_t exposure_us, uint32_t period_us) {
  if (exposure_us == 0) return "exposure 0 us; must be > 0";
  if (exposure_us == period_us) return {};
  if (exposure_us > period_us || period_us - exposure_us < kMinExposureGapUs) {
    return "exposure " + std::to_string(exposure_us) + " us with frame period " + std::to_string(period_us) +
           " us; the exposure must equal the period or be at most period - " + std::to_string(kMinExposureGapUs) +
           " us";
  }
  return {};
}

Request ExposurePeriodRequest(uint32_t exposure_us, uint32_t period_us) {
  const std::string problem = ExposurePeriodProblem(exposure_us, period_us);
  STRIA_CHECK(problem.empty()) << problem;
  std::vector<uint8_t> params;
  PutU32(&params, exposure_us);
  PutU32(&params, period_us);
  return Write(Command::kPatternExposurePeriod, std::move(params));
}

Request PatternConfigRequest(int num_lut_entries, bool repeat, int patterns_per_trig_out2, int num_images) {
  STRIA_CHECK(num_lut_entries >= 1 && num_lut_entries <= 128) << num_lut_entries;
  STRIA_CHECK(patterns_per_trig_out2 >= 1 && patterns_per_trig_out2 <= 256) << patterns_per_trig_out2;
  STRIA_CHECK(num_images >= 1 && num_images <= 64) << num_images;
  return Write(Command::kPatternConfig,
               {static_cast<uint8_t>(num_lut_entries - 1), repeat ? uint8_t{1} : uint8_t{0},
                static_cast<uint8_t>(patterns_per_trig_out2 - 1), static_cast<uint8_t>(num_images - 1)});
}

Request MailboxControlRequest(Mailbox mailbox) {
  return Write(Command::kMailboxControl, {static_cast<uint8_t>(mailbox)});
}
Request MailboxAddressRequest(uint8_t address) { return Write(Command::kMailboxAddress, {address}); }
Request MailboxDataRequest(const std::vector<uint8_t>& bytes) { return Write(Command::kMailboxData, bytes); }
Request ValidateRequest() { return Write(Command::kLutValidate, {}); }
Request ValidationStatusRequest() { return Read(Command::kLutValidate); }
Request TrigOut1Request(bool invert, uint8_t rising_delay, uint8_t falling_delay) {
  return Write(Command::kTrigOut1, {invert ? uint8_t{1} : uint8_t{0}, rising_delay, falling_delay});
}
Request TrigOut2Request(bool invert, uint8_t rising_delay) {
  return Write(Command::kTrigOut2, {invert ? uint8_t{1} : uint8_t{0}, rising_delay});
}
Request StatusRequest(Command which) {
  STRIA_CHECK(which == Command::kStatusHardware || which == Command::kStatusSystem || which == Command::kStatusMain);
  return Read(which);
}

Request ExposurePeriodReadRequest() { return Read(Command::kPatternExposurePeriod); }
Request PatternConfigReadRequest() { return Read(Command::kPatternConfig); }
Request NumImagesInFlashRequest() { return Read(Command::kNumImagesInFlash); }

bool ParseExposurePeriod(const std::vector<uint8_t>& data, ExposurePeriod* out) {
  if (data.size() < 8) return false;
  const auto u32 = [&data](size_t at) {
    return static_cast<uint32_t>(data[at]) | static_cast<uint32_t>(data[at + 1]) << 8 |
           static_cast<uint32_t>(data[at + 2]) << 16 | static_cast<uint32_t>(data[at + 3]) << 24;
  };
  out->exposure_us = u32(0);
  out->period_us = u32(4);
  return true;
}

bool ParsePatternConfig(const std::vector<uint8_t>& data, PatternConfig* out) {
  if (data.size() < 4) return false;
  out->num_lut_entries = data[0] + 1;
  out->repeat = data[1] != 0;
  out->patterns_per_trig_out2 = data[2] + 1;
  out->num_images = data[3] + 1;
  return true;
}

std::string PatternLutEntry::Check() const {
  if (pattern_number < 0 || pattern_number > 24) {
    return "pattern_number = " + std::to_string(pattern_number) + "; must be in [0, 24]";
  }
  if (bit_depth < 1 || bit_depth > 8) return "bit_depth = " + std::to_string(bit_depth) + "; must be in [1, 8]";
  if (leds < 0 || leds > 7) return "leds = " + std::to_string(leds) + "; must be in [0, 7]";
  return {};
}

uint32_t PackLutEntry(const PatternLutEntry& entry) {
  const std::string problem = entry.Check();
  STRIA_CHECK(problem.empty()) << problem;
  uint32_t bits = static_cast<uint32_t>(entry.trigger) & 0x3u;
  bits |= static_cast<uint32_t>(entry.pattern_number) << 2;
  bits |= static_cast<uint32_t>(entry.bit_depth) << 8;
  bits |= static_cast<uint32_t>(entry.leds) << 12;
  if (entry.invert) bits |= 1u << 16;
  if (entry.insert_black) bits |= 1u << 17;
  if (entry.buffer_swap) bits |= 1u << 18;
  if (entry.trig_out_prev) bits |= 1u << 19;
  return bits;
}

PatternLutEntry UnpackLutEntry(uint32_t bits) {
  PatternLutEntry entry;
  entry.trigger = static_cast<PatternTrigger>(bits & 0x3u);
  entry.pattern_number = static_cast<int>((bits >> 2) & 0x3Fu);
  entry.bit_depth = static_cast<int>((bits >> 8) & 0xFu);
  entry.leds = static_cast<int>((bits >> 12) & 0x7u);
  entry.invert = (bits >> 16) & 1u;
  entry.insert_black = (bits >> 17) & 1u;
  entry.buffer_swap = (bits >> 18) & 1u;
  entry.trig_out_prev = (bits >> 19) & 1u;
  return entry;
}

std::vector<uint8_t> LutBytes(const std::vector<PatternLutEntry>& entries) {
  std::vector<uint8_t> bytes;
  for (const PatternLutEntry& entry : entries) {
    const uint32_t bits = PackLutEntry(entry);
    for (int i = 0; i < 3; ++i) bytes.push_back(static_cast<uint8_t>(bits >> (8 * i)));
  }
  return bytes;
}

std::string ValidationStatus::Describe() const {
  std::string text;
  auto add = [&text](bool on, const char* what) {
    if (!on) return;
    if (!text.empty()) text += "; ";
    text += what;
  };
  add(Busy(), "still validating");
  add(ExposureOrPeriodInvalid(), "exposure or frame period invalid");
  add(PatternNumberInvalid(), "pattern numbers in the LUT invalid");
  add(TrigOut1Overlap(), "warning: continuous TRIG_OUT1 request or overlapping black sectors");
  add(PostVectorMissing(), "warning: no post vector before an externally triggered pattern");
  add(PeriodGapUnder230us(), "warning: frame period minus exposure under 230 us");
  return text;
}

BitPlane BitPlaneOfPattern(int pattern_index) {
  STRIA_CHECK_GE(pattern_index, 0);
  BitPlane plane;
  plane.image = pattern_index / 24;
  plane.pattern_number = pattern_index % 24;
  const int group = plane.pattern_number / 8;           // 0 green, 1 red, 2 blue
  plane.channel = group == 0 ? 1 : group == 1 ? 2 : 0;  // BGR order
  plane.bit = plane.pattern_number % 8;
  return plane;
}

std::vector<cv::Mat> PackBinaryPatterns(const std::vector<cv::Mat>& patterns) {
  std::vector<cv::Mat> images;
  for (size_t k = 0; k < patterns.size(); ++k) {
    const cv::Mat& pattern = patterns[k];
    STRIA_CHECK_EQ(pattern.type(), CV_8UC1);
    STRIA_CHECK(pattern.size() == patterns[0].size()) << "pattern " << k << " differs in size";
    const BitPlane plane = BitPlaneOfPattern(static_cast<int>(k));
    if (plane.image >= static_cast<int>(images.size()))
      images.emplace_back(pattern.size(), CV_8UC3, cv::Scalar::all(0));
    cv::Mat& image = images[static_cast<size_t>(plane.image)];
    const uint8_t mask = static_cast<uint8_t>(1u << plane.bit);
    for (int y = 0; y < pattern.rows; ++y) {
      const uint8_t* in = pattern.ptr<uint8_t>(y);
      uint8_t* out = image.ptr<uint8_t>(y);
      for (int x = 0; x < pattern.cols; ++x) {
        if (in[x] != 0) out[3 * x + plane.channel] |= mask;
      }
    }
  }
  return images;
}

cv::Mat UnpackBitPlane(const cv::Mat& packed, int pattern_number) {
  STRIA_CHECK_EQ(packed.type(), CV_8UC3);
  STRIA_CHECK(pattern_number >= 0 && pattern_number < 24) << pattern_number;
  const BitPlane plane = BitPlaneOfPattern(pattern_number);
  cv::Mat out(packed.size(), CV_8UC1);
  for (int y = 0; y < packed.rows; ++y) {
    const uint8_t* in = packed.ptr<uint8_t>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < packed.cols; ++x) o[x] = (in[3 * x + plane.channel] >> plane.bit & 1) ? 255 : 0;
  }
  return out;
}

}  // namespace dlpc350
}  // namespace stria
