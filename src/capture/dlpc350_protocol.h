// The USB HID protocol of TI's DLPC350 controller (DLP LightCrafter 4500), as a pure encoder/decoder: no I/O.
//
// Sources: TI DLPC350 Programmer's Guide (DLPU010): its USB interface chapter for the report layout, its command
// tables for the commands; the byte layout and golden vectors of ../shared/notes/hardware-io.md §4.2–4.3.
// Written from those descriptions, not from TI's or SLStudio's code.
//
// A message is one or more 64-byte HID reports (raw interrupt transfers, no report-ID byte):
//
//   byte 0     flags: bit 7 read (1) / write (0), bit 6 reply wanted, bit 5 error (NACK, device to host),
//              bits 2:0 destination (0 = the projector controller)
//   byte 1     sequence number
//   bytes 2–3  length, little endian: the bytes that follow the header (2 command bytes + parameters)
//   byte 4     CMD3 (low byte of the 16-bit command CMD2 << 8 | CMD3)
//   byte 5     CMD2
//   bytes 6…   parameters, multi-byte values little endian; the report is zero-padded to 64 bytes
//
// A message longer than one report continues in further reports of 64 raw bytes with no header. A reply has the
// same 4-byte header (flags with the NACK bit, sequence, length) followed by `length` data bytes, without a
// command echo.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace stria {
namespace dlpc350 {

inline constexpr int kReportBytes = 64;
inline constexpr int kHeaderBytes = 4;
inline constexpr uint16_t kUsbVendorId = 0x0451;   // Texas Instruments
inline constexpr uint16_t kUsbProductId = 0x6401;  // DLPC350 (LightCrafter 4500), normal firmware

using Report = std::array<uint8_t, kReportBytes>;

// Flag bits of byte 0.
inline constexpr uint8_t kFlagRead = 0x80;
inline constexpr uint8_t kFlagReplyWanted = 0x40;
inline constexpr uint8_t kFlagNack = 0x20;

// The commands a scan needs, as CMD2 << 8 | CMD3 (DLPU010 command tables; hardware-io.md §4.3).
enum class Command : uint16_t {
  kPowerControl = 0x0200,           // 1 byte: 0 normal, 1 standby
  kGetVersion = 0x0205,             // read
  kSoftwareReset = 0x0802,          // no parameters
  kLedCurrent = 0x0B01,             // 3 bytes: red, green, blue PWM
  kLedEnable = 0x1A07,              // 1 byte: b0 red, b1 green, b2 blue, b3 sequencer-controlled
  kStatusHardware = 0x1A0A,         // read, 1 byte
  kStatusSystem = 0x1A0B,           // read, 1 byte
  kStatusMain = 0x1A0C,             // read, 1 byte
  kLutValidate = 0x1A1A,            // write: start validation; read: status (see ValidationStatus)
  kDisplayMode = 0x1A1B,            // 1 byte: 0 video, 1 pattern
  kTrigOut1 = 0x1A1D,               // 3 bytes: invert, rising delay, falling delay
  kTrigOut2 = 0x1A1E,               // 2 bytes: invert, rising delay
  kPatternDisplaySource = 0x1A22,   // 1 byte: 0 video port, 3 internal flash
  kPatternTriggerMode = 0x1A23,     // 1 byte, see TriggerMode
  kPatternStartStop = 0x1A24,       // 1 byte: 0 stop, 1 pause, 2 start
  kPatternExposurePeriod = 0x1A29,  // 8 bytes: exposure µs (u32), frame period µs (u32)
  kPatternConfig = 0x1A31,          // 4 bytes, see PatternConfigRequest
  kMailboxAddress = 0x1A32,         // 1 byte: LUT index to write next
  kMailboxControl = 0x1A33,         // 1 byte, see Mailbox
  kMailboxData = 0x1A34,            // n bytes: LUT payload
  kNumImagesInFlash = 0x1A42,       // read, 1 byte: how many 24-bit images the flash holds
};

// "PAT_START_STOP (0x1A24)" style name for messages; "0x1234" for commands not listed above.
std::string CommandName(uint16_t command);

// One command to send: a write (the device acknowledges it when a reply is wanted) or a read (the device replies
// with data).
struct Request {
  uint16_t command = 0;
  bool read = false;
  std::vector<uint8_t> params;
};

// The reports of `request` with `sequence` in byte 1. Writes set the reply-wanted bit when `reply_wanted` (flags
// 0x40, else 0x00); reads always want a reply (0xC0). InternalError when the message exceeds the 16-bit length.
std::vector<Report> EncodeRequest(const Request& request, uint8_t sequence, bool reply_wanted = true);

// A message taken apart: the header fields and the `length` bytes after the header, reassembled from all of its
// reports (for a request the payload starts with CMD3, CMD2; for a reply it is the data).
struct Message {
  uint8_t flags = 0;
  uint8_t sequence = 0;
  std::vector<uint8_t> payload;
};

// Reassembles messages from a stream of reports, in either direction. Zero-length reports (USB ZLPs, which the
// f_hid gadget sends after every 64-byte IN report) are ignored.
class MessageAssembler {
 public:
  // Takes one report of `size` bytes (at most 64; a shorter one is zero-padded). Returns true when it completed a
  // message, which message() then holds until the next Feed.
  bool Feed(const uint8_t* data, size_t size);
  bool Feed(const Report& report) { return Feed(report.data(), report.size()); }
  const Message& message() const { return message_; }
  // True between the first and the last report of a multi-report message.
  bool InProgress() const { return expected_ > 0; }
  void Reset();

 private:
  Message message_;
  size_t expected_ = 0;  // payload bytes still to come
};

// A request as the device sees it (for the fake device model and the gadget responder).
struct ParsedRequest {
  bool read = false;
  bool reply_wanted = false;
  uint8_t sequence = 0;
  uint16_t command = 0;
  std::vector<uint8_t> params;
};
// False when the payload is shorter than the two command bytes.
bool ParseRequest(const Message& message, ParsedRequest* request);

// A reply as the host sees it.
struct Reply {
  bool nack = false;
  uint8_t sequence = 0;
  std::vector<uint8_t> data;
};
Reply ParseReply(const Message& message);

// The reports of a reply (flags: kFlagRead for replies to reads, kFlagNack when refused), for fake devices.
std::vector<Report> EncodeReply(uint8_t sequence, bool to_read, bool nack, const std::vector<uint8_t>& data);

// ---------------------------------------------------------------------------------------------------------------
// Commands. Values are in the controller's units; ranges the controller documents are checked with STRIA_CHECK
// (the projector layer validates operator input before it gets here).

enum class DisplayMode : uint8_t { kVideo = 0, kPattern = 1 };
enum class PatternSource : uint8_t { kVideoPort = 0, kFlash = 3 };
// PAT_TRIG_MODE (DLPU010, the pattern trigger mode command): how the sequence advances.
enum class TriggerMode : uint8_t {
  kVsync = 0,               // mode 0: patterns locked to the video port's VSYNC
  kInternalOrExternal = 1,  // mode 1: internal timer or TRIG_IN per LUT entry
  kExternalAlternating = 2,
  kVariableExposureInternal = 3,
  kVariableExposureVsync = 4,
};
enum class StartStop : uint8_t { kStop = 0, kPause = 1, kStart = 2 };
enum class Mailbox : uint8_t { kClose = 0, kImageLut = 1, kPatternLut = 2 };

Request PowerControlRequest(bool standby);
Request GetVersionRequest();
Request SoftwareResetRequest();
// Raw 8-bit PWM values as the controller takes them (SLStudio writes 255 − current; check on the station).
Request LedCurrentRequest(uint8_t red, uint8_t green, uint8_t blue);
Request LedEnableRequest(bool red, bool green, bool blue, bool sequencer_controlled);
Request DisplayModeRequest(DisplayMode mode);
Request PatternSourceRequest(PatternSource source);
Request TriggerModeRequest(TriggerMode mode);
Request StartStopRequest(StartStop action);
// Exposure and frame period in µs: exposure == period or exposure <= period − 230 µs (InternalError otherwise;
// use ExposurePeriodProblem to check operator input first).
Request ExposurePeriodRequest(uint32_t exposure_us, uint32_t period_us);
// Empty when valid, else a sentence naming the values and the rule.
std::string ExposurePeriodProblem(uint32_t exposure_us, uint32_t period_us);
inline constexpr uint32_t kMinExposureGapUs = 230;
// PAT_CONFIG: numbers of pattern-LUT entries (1–128) and image-LUT entries (1–64), whether the sequence
// repeats, and patterns per TRIG_OUT2 pulse (1–256). Sent as count − 1 each.
Request PatternConfigRequest(int num_lut_entries, bool repeat, int patterns_per_trig_out2, int num_images);
Request MailboxControlRequest(Mailbox mailbox);
Request MailboxAddressRequest(uint8_t address);
Request MailboxDataRequest(const std::vector<uint8_t>& bytes);
Request ValidateRequest();          // write: starts validation
Request ValidationStatusRequest();  // read: one status byte
// TRIG_OUT1: polarity and edge delays (controller units, see DLPU010); TRIG_OUT2: polarity and rising delay.
Request TrigOut1Request(bool invert, uint8_t rising_delay, uint8_t falling_delay);
Request TrigOut2Request(bool invert, uint8_t rising_delay);
Request StatusRequest(Command which);  // kStatusHardware, kStatusSystem or kStatusMain

// Read-backs of what the controller holds (the reads of the same commands; replies carry the parameters in the
// layout the write takes). What a pattern is shown for, and when, follows from the exposure and period the
// controller took, so the projector reads them back instead of trusting what it sent.
Request ExposurePeriodReadRequest();  // PAT_EXPO_PRD read: 8 bytes, exposure µs (u32 LE), period µs (u32 LE)
Request PatternConfigReadRequest();   // PAT_CONFIG read: 4 bytes as written (counts − 1)
Request NumImagesInFlashRequest();    // NUM_IMAGE_IN_FLASH read: 1 byte
struct ExposurePeriod {
  uint32_t exposure_us = 0;
  uint32_t period_us = 0;
};
// False when `data` is shorter than the layout (a reply too short to be the answer).
bool ParseExposurePeriod(const std::vector<uint8_t>& data, ExposurePeriod* out);
struct PatternConfig {
  int num_lut_entries = 0;         // 1–128
  bool repeat = false;
  int patterns_per_trig_out2 = 0;  // 1–256
  int num_images = 0;              // 1–64
};
bool ParsePatternConfig(const std::vector<uint8_t>& data, PatternConfig* out);

// ---------------------------------------------------------------------------------------------------------------
// Pattern LUT entries (24 bits, sent little endian as 3 bytes through MBOX_DATA; the fields as DLPU010
// defines them, tabled in hardware-io.md §4.3).

enum class PatternTrigger : uint8_t {
  kInternal = 0,
  kExternalPositive = 1,
  kExternalNegative = 2,
  kContinue = 3,  // no trigger: continue from the previous pattern
};
// LED bits of an entry.
inline constexpr int kLedRed = 1, kLedGreen = 2, kLedBlue = 4, kLedWhite = 7;

struct PatternLutEntry {
  PatternTrigger trigger = PatternTrigger::kInternal;  // bits 1:0
  int pattern_number = 0;      // bits 7:2: bit-plane group within the 24-bit image, 0–24 (see BitPlane below)
  int bit_depth = 1;           // bits 11:8: 1–8
  int leds = kLedWhite;        // bits 14:12: kLedRed | kLedGreen | kLedBlue
  bool invert = false;         // bit 16
  bool insert_black = false;   // bit 17: black after the pattern (needed between externally triggered ones)
  bool buffer_swap = false;    // bit 18: move on to the next 24-bit image before this pattern
  bool trig_out_prev = false;  // bit 19: TRIG_OUT1 continues from the previous pattern

  // Empty when valid, else the violated range.
  std::string Check() const;
};
uint32_t PackLutEntry(const PatternLutEntry& entry);  // InternalError when Check() fails
PatternLutEntry UnpackLutEntry(uint32_t bits);
// 3 bytes per entry, little endian, for MBOX_DATA.
std::vector<uint8_t> LutBytes(const std::vector<PatternLutEntry>& entries);

// ---------------------------------------------------------------------------------------------------------------
// LUT validation status (the read of LUT_VALID 0x1A1A, as DLPU010 describes it: bits 0–1 are errors,
// bits 2–4 warnings, bit 7 busy).

struct ValidationStatus {
  uint8_t bits = 0;
  bool Busy() const { return (bits & 0x80) != 0; }                     // bit 7: still validating
  bool ExposureOrPeriodInvalid() const { return (bits & 0x01) != 0; }  // bit 0 (error)
  bool PatternNumberInvalid() const { return (bits & 0x02) != 0; }     // bit 1 (error)
  bool TrigOut1Overlap() const { return (bits & 0x04) != 0; }          // bit 2 (warning)
  bool PostVectorMissing() const { return (bits & 0x08) != 0; }        // bit 3 (warning)
  bool PeriodGapUnder230us() const { return (bits & 0x10) != 0; }      // bit 4 (warning)
  // Not busy and neither error bit set (the controller plays a sequence with warnings).
  bool Ok() const { return !Busy() && (bits & 0x03) == 0; }
  // "exposure or frame period invalid; pattern numbers invalid" (errors, then warnings), "" when none.
  std::string Describe() const;
};

// ---------------------------------------------------------------------------------------------------------------
// The 24-bit image / bit-plane mapping (DLPU011 Figure 4-1; DLPU010's pattern number mapping table). A 24-bit image
// (from flash or one video-port frame) carries 24 one-bit planes: pattern number 0–7 are green bits 0–7, 8–15
// red bits 0–7, 16–23 blue bits 0–7. (8-bit patterns: 0 = green, 1 = red, 2 = blue.) Stria packs binary pattern
// k of a sequence into image k / 24, pattern number k % 24.

struct BitPlane {
  int image = 0;           // index of the 24-bit image
  int pattern_number = 0;  // 0–23 within it
  int channel = 0;         // OpenCV BGR channel index: 0 blue, 1 green, 2 red
  int bit = 0;             // bit within that channel's byte
};
BitPlane BitPlaneOfPattern(int pattern_index);

// Packs binary patterns (CV_8UC1, 0 = dark, anything else = lit, all one size) into ceil(n / 24) CV_8UC3 images
// (OpenCV BGR order) by the mapping above; unused planes are 0.
std::vector<cv::Mat> PackBinaryPatterns(const std::vector<cv::Mat>& patterns);
// The binary pattern (0 or 255) that plane `pattern_number` of a packed image carries.
cv::Mat UnpackBitPlane(const cv::Mat& packed, int pattern_number);

}  // namespace dlpc350
}  // namespace stria
