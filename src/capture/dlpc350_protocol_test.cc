// Golden vectors worked out by hand from the report layout (DLPU010's USB chapter, hardware-io.md §4.2) and the
// LUT entry fields (hardware-io.md §4.3); each expectation below states how its bytes follow from the layout.
#include "capture/dlpc350_protocol.h"

#include <algorithm>
#include <vector>

#include <iterator>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "util/error.h"

namespace stria {
namespace dlpc350 {
namespace {

using ::testing::ElementsAre;
using ::testing::ElementsAreArray;

// The first `n` bytes of a report.
std::vector<uint8_t> Prefix(const Report& report, size_t n) {
  return std::vector<uint8_t>(report.begin(), report.begin() + static_cast<std::ptrdiff_t>(n));
}

// The first `n` bytes of a report, and a check that the rest is zero padding.
std::vector<uint8_t> Head(const Report& report, size_t n) {
  for (size_t i = n; i < report.size(); ++i) EXPECT_EQ(report[i], 0) << "padding byte " << i;
  return Prefix(report, n);
}

TEST(Dlpc350Protocol, GoldenVectorsOfSingleReportCommands) {
  // LED_CURRENT 0x0B01: write+ack 0x40, seq 1, length 2 + 3 = 5, CMD3 0x01, CMD2 0x0B, R G B.
  auto reports = EncodeRequest(LedCurrentRequest(0x10, 0x20, 0x30), 1);
  ASSERT_EQ(reports.size(), 1u);
  EXPECT_THAT(Head(reports[0], 9), ElementsAre(0x40, 0x01, 0x05, 0x00, 0x01, 0x0B, 0x10, 0x20, 0x30));
  // PAT_START_STOP 0x1A24 start = 2.
  EXPECT_THAT(Head(EncodeRequest(StartStopRequest(StartStop::kStart), 2)[0], 7),
              ElementsAre(0x40, 0x02, 0x03, 0x00, 0x24, 0x1A, 0x02));
  // DISP_MODE 0x1A1B pattern = 1.
  EXPECT_THAT(Head(EncodeRequest(DisplayModeRequest(DisplayMode::kPattern), 3)[0], 7),
              ElementsAre(0x40, 0x03, 0x03, 0x00, 0x1B, 0x1A, 0x01));
  // GET_VERSION 0x0205 read: flags 0xC0 (read + reply), no parameters, length 2.
  EXPECT_THAT(Head(EncodeRequest(GetVersionRequest(), 0)[0], 6), ElementsAre(0xC0, 0x00, 0x02, 0x00, 0x05, 0x02));
  // PAT_EXPO_PRD 0x1A29: 10000 us = 0x2710 as u32 LE twice, length 10.
  EXPECT_THAT(Head(EncodeRequest(ExposurePeriodRequest(10000, 10000), 4)[0], 14),
              ElementsAre(0x40, 0x04, 0x0A, 0x00, 0x29, 0x1A, 0x10, 0x27, 0x00, 0x00, 0x10, 0x27, 0x00, 0x00));
  // PAT_CONFIG 0x1A31: 24 entries -> 23, repeat 1, 24 per TRIG_OUT2 -> 23, 1 image -> 0.
  EXPECT_THAT(Head(EncodeRequest(PatternConfigRequest(24, true, 24, 1), 5)[0], 10),
              ElementsAre(0x40, 0x05, 0x06, 0x00, 0x31, 0x1A, 0x17, 0x01, 0x17, 0x00));
  // POWER_CONTROL 0x0200 standby = 1, write without ack: flags 0x00.
  EXPECT_THAT(Head(EncodeRequest(PowerControlRequest(true), 6, false)[0], 7),
              ElementsAre(0x00, 0x06, 0x03, 0x00, 0x00, 0x02, 0x01));
  // LED_ENABLE 0x1A07: red | blue | sequencer = 0b1101.
  EXPECT_THAT(Head(EncodeRequest(LedEnableRequest(true, false, true, true), 7)[0], 7),
              ElementsAre(0x40, 0x07, 0x03, 0x00, 0x07, 0x1A, 0x0D));
  // TRIG_OUT1_CTL 0x1A1D: invert 0, rising 0xBB, falling 0xCC.
  EXPECT_THAT(Head(EncodeRequest(TrigOut1Request(false, 0xBB, 0xCC), 8)[0], 9),
              ElementsAre(0x40, 0x08, 0x05, 0x00, 0x1D, 0x1A, 0x00, 0xBB, 0xCC));
  // LUT_VALID 0x1A1A read.
  EXPECT_THAT(Head(EncodeRequest(ValidationStatusRequest(), 9)[0], 6), ElementsAre(0xC0, 0x09, 0x02, 0x00, 0x1A, 0x1A));
}

TEST(Dlpc350Protocol, LutEntryPacking) {
  // SLStudio's entry: internal trigger, pattern 0, 8 bits (0x8 << 8), white (7 << 12), insert black (bit 17),
  // buffer swap (bit 18) = 0x067800, bytes LE 00 78 06.
  PatternLutEntry slstudio;
  slstudio.bit_depth = 8;
  slstudio.insert_black = true;
  slstudio.buffer_swap = true;
  EXPECT_EQ(PackLutEntry(slstudio), 0x067800u);
  EXPECT_THAT(LutBytes({slstudio}), ElementsAre(0x00, 0x78, 0x06));
  // External positive (1), pattern 5 (5 << 2 = 0x14), 1 bit (0x100), green (2 << 12), invert (bit 16), buffer
  // swap (bit 18): 0x01 + 0x14 + 0x100 + 0x2000 + 0x10000 + 0x40000 = 0x052115.
  PatternLutEntry entry;
  entry.trigger = PatternTrigger::kExternalPositive;
  entry.pattern_number = 5;
  entry.leds = kLedGreen;
  entry.invert = true;
  entry.buffer_swap = true;
  EXPECT_EQ(PackLutEntry(entry), 0x052115u);
  EXPECT_THAT(LutBytes({entry}), ElementsAre(0x15, 0x21, 0x05));
  // Round trip of every field.
  entry.trig_out_prev = true;
  entry.insert_black = true;
  const PatternLutEntry back = UnpackLutEntry(PackLutEntry(entry));
  EXPECT_EQ(back.trigger, entry.trigger);
  EXPECT_EQ(back.pattern_number, 5);
  EXPECT_EQ(back.bit_depth, 1);
  EXPECT_EQ(back.leds, kLedGreen);
  EXPECT_TRUE(back.invert && back.insert_black && back.buffer_swap && back.trig_out_prev);
}

TEST(Dlpc350Protocol, RangeChecks) {
  PatternLutEntry entry;
  entry.pattern_number = 25;  // TI's API rejects 25 although its documentation calls it the white fill
  EXPECT_EQ(entry.Check(), "pattern_number = 25; must be in [0, 24]");
  EXPECT_THROW(PackLutEntry(entry), InternalError);
  entry.pattern_number = 0;
  entry.bit_depth = 9;
  EXPECT_EQ(entry.Check(), "bit_depth = 9; must be in [1, 8]");
  entry.bit_depth = 8;
  entry.leds = 8;
  EXPECT_EQ(entry.Check(), "leds = 8; must be in [0, 7]");
  // Exposure equal to the period, or at least 230 us shorter.
  EXPECT_EQ(ExposurePeriodProblem(16667, 16667), "");
  EXPECT_EQ(ExposurePeriodProblem(16000, 16230), "");
  EXPECT_EQ(ExposurePeriodProblem(16001, 16230),
            "exposure 16001 us with frame period 16230 us; the exposure must equal the period or be at most "
            "period - 230 us");
  EXPECT_NE(ExposurePeriodProblem(20000, 10000), "");
  EXPECT_THROW(ExposurePeriodRequest(16001, 16230), InternalError);
  EXPECT_THROW(PatternConfigRequest(129, false, 1, 1), InternalError);
  EXPECT_THROW(PatternConfigRequest(1, false, 1, 65), InternalError);
}

TEST(Dlpc350Protocol, LongMessagesSpanReportsAndReassemble) {
  // 24 LUT entries = 72 parameter bytes; payload 2 + 72 = 74 = 0x4A. Report 1: header + CMD3 CMD2 + 58
  // parameters; report 2: the remaining 14 parameters, then zeros.
  std::vector<PatternLutEntry> entries(24);
  for (int k = 0; k < 24; ++k) entries[static_cast<size_t>(k)].pattern_number = k;
  const std::vector<uint8_t> lut = LutBytes(entries);
  ASSERT_EQ(lut.size(), 72u);
  const auto reports = EncodeRequest(MailboxDataRequest(lut), 0x21);
  ASSERT_EQ(reports.size(), 2u);
  EXPECT_THAT(Prefix(reports[0], 6), ElementsAre(0x40, 0x21, 0x4A, 0x00, 0x34, 0x1A));
  EXPECT_TRUE(std::equal(lut.begin(), lut.begin() + 58, reports[0].begin() + 6));
  EXPECT_TRUE(std::equal(lut.begin() + 58, lut.end(), reports[1].begin()));
  for (size_t i = 14; i < 64; ++i) EXPECT_EQ(reports[1][i], 0);
  // Entry 20 (pattern 20 << 2 = 0x50, depth 1 = 0x100, white 0x7000): bytes 50 71 00 at parameter 60.
  EXPECT_THAT(std::vector<uint8_t>(lut.begin() + 60, lut.begin() + 63), ElementsAre(0x50, 0x71, 0x00));

  // The assembler puts them back together; zero-length reports between them change nothing.
  MessageAssembler assembler;
  EXPECT_FALSE(assembler.Feed(reports[0]));
  EXPECT_TRUE(assembler.InProgress());
  EXPECT_FALSE(assembler.Feed(nullptr, 0));
  ASSERT_TRUE(assembler.Feed(reports[1]));
  ParsedRequest parsed;
  ASSERT_TRUE(ParseRequest(assembler.message(), &parsed));
  EXPECT_FALSE(parsed.read);
  EXPECT_TRUE(parsed.reply_wanted);
  EXPECT_EQ(parsed.sequence, 0x21);
  EXPECT_EQ(parsed.command, static_cast<uint16_t>(Command::kMailboxData));
  EXPECT_THAT(parsed.params, ElementsAreArray(lut));

  // An exact fit: 60 payload bytes (58 parameters) is one report; 59 parameters need two.
  EXPECT_EQ(EncodeRequest(MailboxDataRequest(std::vector<uint8_t>(58, 1)), 0).size(), 1u);
  EXPECT_EQ(EncodeRequest(MailboxDataRequest(std::vector<uint8_t>(59, 1)), 0).size(), 2u);
  EXPECT_EQ(EncodeRequest(MailboxDataRequest(std::vector<uint8_t>(58 + 64 + 1, 1)), 0).size(), 3u);
}

TEST(Dlpc350Protocol, Replies) {
  // A device's reply to GET_VERSION: flags 0x80, seq 7, length 4, data.
  Report raw{};
  raw[0] = 0x80;
  raw[1] = 0x07;
  raw[2] = 0x04;
  raw[4] = 0x11;
  raw[5] = 0x22;
  raw[6] = 0x33;
  raw[7] = 0x44;
  MessageAssembler assembler;
  ASSERT_TRUE(assembler.Feed(raw));
  Reply reply = ParseReply(assembler.message());
  EXPECT_FALSE(reply.nack);
  EXPECT_EQ(reply.sequence, 7);
  EXPECT_THAT(reply.data, ElementsAre(0x11, 0x22, 0x33, 0x44));
  // A NACK: bit 5 of the flags.
  raw[0] = 0x20;
  raw[2] = 0x00;
  ASSERT_TRUE(assembler.Feed(raw));
  reply = ParseReply(assembler.message());
  EXPECT_TRUE(reply.nack);
  EXPECT_TRUE(reply.data.empty());
  // EncodeReply produces what the assembler reads, also over several reports.
  std::vector<uint8_t> data(100);
  for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<uint8_t>(i);
  const auto reports = EncodeReply(9, true, false, data);
  ASSERT_EQ(reports.size(), 2u);
  EXPECT_THAT(Prefix(reports[0], 4), ElementsAre(0x80, 0x09, 100, 0x00));
  EXPECT_FALSE(assembler.Feed(reports[0]));
  ASSERT_TRUE(assembler.Feed(reports[1]));
  EXPECT_THAT(ParseReply(assembler.message()).data, ElementsAreArray(data));
  // Short reads are padded: a 6-byte report with length 2 is complete.
  const uint8_t short_report[] = {0x00, 0x01, 0x02, 0x00, 0xAA, 0xBB};
  ASSERT_TRUE(assembler.Feed(short_report, sizeof(short_report)));
  EXPECT_THAT(assembler.message().payload, ElementsAre(0xAA, 0xBB));
}

// The read-backs, by hand from the layout: a read sets flags 0xC0, length 2 (the command bytes only), CMD3 CMD2.
// The controller answers PAT_EXPO_PRD with the 8 parameter bytes of the write: 16667 us = 0x0000411B, LE 1B 41 00
// 00; 16000 us = 0x00003E80, LE 80 3E 00 00. PAT_CONFIG answers with its 4 bytes as written (counts - 1).
TEST(Dlpc350Protocol, ReadBacksOfTheSequenceTimingConfigAndFlash) {
  EXPECT_THAT(Head(EncodeRequest(ExposurePeriodReadRequest(), 7)[0], 7),
              ElementsAre(0xC0, 0x07, 0x02, 0x00, 0x29, 0x1A, 0x00));
  EXPECT_THAT(Head(EncodeRequest(PatternConfigReadRequest(), 8)[0], 7),
              ElementsAre(0xC0, 0x08, 0x02, 0x00, 0x31, 0x1A, 0x00));
  EXPECT_THAT(Head(EncodeRequest(NumImagesInFlashRequest(), 9)[0], 7),
              ElementsAre(0xC0, 0x09, 0x02, 0x00, 0x42, 0x1A, 0x00));
  EXPECT_EQ(CommandName(0x1A42), "NUM_IMAGE_IN_FLASH (0x1A42)");

  // A reply report as the device sends it: flags (read), sequence, length 8, data, zero padding.
  Report reply{};
  const uint8_t head[] = {0x80, 0x07, 0x08, 0x00, 0x80, 0x3E, 0x00, 0x00, 0x1B, 0x41, 0x00, 0x00};
  std::copy(std::begin(head), std::end(head), reply.begin());
  MessageAssembler assembler;
  ASSERT_TRUE(assembler.Feed(reply));
  const Reply parsed = ParseReply(assembler.message());
  EXPECT_FALSE(parsed.nack);
  EXPECT_EQ(parsed.sequence, 7);
  ExposurePeriod timing;
  ASSERT_TRUE(ParseExposurePeriod(parsed.data, &timing));
  EXPECT_EQ(timing.exposure_us, 16000u);
  EXPECT_EQ(timing.period_us, 16667u);
  EXPECT_FALSE(ParseExposurePeriod({0x80, 0x3E, 0x00}, &timing));

  // PAT_CONFIG of 42 entries (0x29), repeat, 42 per TRIG_OUT2 (0x29), 2 images (0x01): the write and its answer.
  EXPECT_THAT(Head(EncodeRequest(PatternConfigRequest(42, true, 42, 2), 3)[0], 10),
              ElementsAre(0x40, 0x03, 0x06, 0x00, 0x31, 0x1A, 0x29, 0x01, 0x29, 0x01));
  PatternConfig config;
  ASSERT_TRUE(ParsePatternConfig({0x29, 0x01, 0x29, 0x01}, &config));
  EXPECT_EQ(config.num_lut_entries, 42);
  EXPECT_TRUE(config.repeat);
  EXPECT_EQ(config.patterns_per_trig_out2, 42);
  EXPECT_EQ(config.num_images, 2);
  EXPECT_FALSE(ParsePatternConfig({0x29}, &config));
}

TEST(Dlpc350Protocol, ValidationStatusBits) {
  EXPECT_TRUE(ValidationStatus{0x00}.Ok());
  EXPECT_EQ(ValidationStatus{0x00}.Describe(), "");
  EXPECT_TRUE(ValidationStatus{0x08}.Ok());  // a warning only
  EXPECT_EQ(ValidationStatus{0x08}.Describe(), "warning: no post vector before an externally triggered pattern");
  EXPECT_FALSE(ValidationStatus{0x80}.Ok());
  EXPECT_TRUE(ValidationStatus{0x80}.Busy());
  EXPECT_FALSE(ValidationStatus{0x01}.Ok());
  EXPECT_FALSE(ValidationStatus{0x02}.Ok());
  EXPECT_EQ(ValidationStatus{0x03}.Describe(), "exposure or frame period invalid; pattern numbers in the LUT invalid");
  EXPECT_EQ(ValidationStatus{0x14}.Describe(),
            "warning: continuous TRIG_OUT1 request or overlapping black sectors; warning: frame period minus "
            "exposure under 230 us");
}

TEST(Dlpc350Protocol, CommandNames) {
  EXPECT_EQ(CommandName(0x1A24), "PAT_START_STOP (0x1A24)");
  EXPECT_EQ(CommandName(0x1234), "0x1234");
}

TEST(Dlpc350Protocol, BitPlaneMapping) {
  // Patterns 0-7 -> green bits 0-7, 8-15 -> red, 16-23 -> blue; pattern 24 starts image 1 at green bit 0.
  EXPECT_EQ(BitPlaneOfPattern(0).channel, 1);
  EXPECT_EQ(BitPlaneOfPattern(7).bit, 7);
  EXPECT_EQ(BitPlaneOfPattern(8).channel, 2);
  EXPECT_EQ(BitPlaneOfPattern(8).bit, 0);
  EXPECT_EQ(BitPlaneOfPattern(23).channel, 0);
  EXPECT_EQ(BitPlaneOfPattern(23).bit, 7);
  EXPECT_EQ(BitPlaneOfPattern(24).image, 1);
  EXPECT_EQ(BitPlaneOfPattern(24).pattern_number, 0);
  EXPECT_EQ(BitPlaneOfPattern(30).pattern_number, 6);

  // 26 patterns: pattern k lights pixel (k, 0) only; the packed images carry each on its own plane.
  std::vector<cv::Mat> patterns;
  for (int k = 0; k < 26; ++k) {
    cv::Mat p(2, 32, CV_8UC1, cv::Scalar(0));
    p.at<uint8_t>(0, k) = 255;
    patterns.push_back(p);
  }
  const std::vector<cv::Mat> packed = PackBinaryPatterns(patterns);
  ASSERT_EQ(packed.size(), 2u);
  // Pixel (9, 0) of image 0: pattern 9 = red bit 1 -> BGR (0, 0, 2).
  EXPECT_EQ(packed[0].at<cv::Vec3b>(0, 9), cv::Vec3b(0, 0, 2));
  // Pixel (17, 0): pattern 17 = blue bit 1; pixel (3, 0): green bit 3.
  EXPECT_EQ(packed[0].at<cv::Vec3b>(0, 17), cv::Vec3b(2, 0, 0));
  EXPECT_EQ(packed[0].at<cv::Vec3b>(0, 3), cv::Vec3b(0, 8, 0));
  // Pattern 25 is image 1, plane 1 = green bit 1.
  EXPECT_EQ(packed[1].at<cv::Vec3b>(0, 25), cv::Vec3b(0, 2, 0));
  for (int k = 0; k < 26; ++k) {
    const BitPlane plane = BitPlaneOfPattern(k);
    const cv::Mat back = UnpackBitPlane(packed[static_cast<size_t>(plane.image)], plane.pattern_number);
    EXPECT_EQ(cv::countNonZero(back != patterns[static_cast<size_t>(k)]), 0) << "pattern " << k;
  }
}

}  // namespace
}  // namespace dlpc350
}  // namespace stria
