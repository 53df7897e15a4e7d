// Dlpc350Projector against the DLPC350 state model through the fake transport. Ground truth: the pattern images
// of a Gray-code sequence (pattern module) must come back bit for bit out of the packed 24-bit images through the
// LUT the device holds.
#include "capture/dlpc350_projector.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "capture/dlpc350_model.h"
#include "pattern/gray_code.h"
#include "util/test_util.h"

namespace stria {
namespace {

using ::testing::HasSubstr;

struct Rig {
  explicit Rig(Dlpc350ProjectorOptions options = Small(), int busy_polls = 3) : model(busy_polls) {
    projector = std::make_unique<Dlpc350Projector>(&transport, &clock, options);
  }
  static Dlpc350ProjectorOptions Small() {
    Dlpc350ProjectorOptions options;
    options.width = 64;
    options.height = 32;
    return options;
  }
  Dlpc350Model model;
  FakeHidTransport transport{[this](const dlpc350::ParsedRequest& r) { return model.Handle(r); }};
  VirtualClock clock;
  std::unique_ptr<Dlpc350Projector> projector;
};

std::vector<cv::Mat> GrayPatterns(int width, int height, bool rows) {
  GrayCodeOptions gray;
  gray.projector_width = width;
  gray.projector_height = height;
  gray.rows = rows;
  const PatternSequenceSpec spec = ToSpec(gray);
  std::vector<cv::Mat> patterns;
  for (int k = 0; k < NumPatterns(spec); ++k) patterns.push_back(RenderPattern(spec, k));
  return patterns;
}

TEST(Dlpc350Projector, ProgramsAGrayCodeSequenceTheDeviceCanPlayBack) {
  Rig rig;
  rig.transport.set_zero_length_after_each_report(true);
  const std::vector<cv::Mat> patterns = GrayPatterns(64, 32, true);  // white, black, 2 x 6 column + 2 x 5 row bits
  const int n = static_cast<int>(patterns.size());
  rig.projector->Load(patterns);
  EXPECT_EQ(rig.projector->NumLoaded(), n);
  const Dlpc350Model& m = rig.model;
  EXPECT_EQ(m.display_mode, dlpc350::DisplayMode::kPattern);
  EXPECT_EQ(m.source, dlpc350::PatternSource::kFlash);
  EXPECT_EQ(m.trigger_mode, dlpc350::TriggerMode::kInternalOrExternal);
  EXPECT_EQ(m.num_lut_entries, n);
  EXPECT_EQ(m.patterns_per_trig_out2, n);
  EXPECT_EQ(m.num_images, (n + 23) / 24);
  EXPECT_EQ(m.exposure_us, 16667u);
  EXPECT_EQ(m.period_us, 16667u);
  EXPECT_EQ(m.led_enable, 0x0F);
  EXPECT_EQ(m.led_current[0], 100);
  EXPECT_TRUE(m.validated);
  EXPECT_EQ(m.validations, 1);
  EXPECT_FALSE(m.running);

  // The device's LUT, applied to the packed images, reproduces every pattern.
  const std::vector<cv::Mat>& packed = rig.projector->PackedImages();
  ASSERT_EQ(static_cast<int>(packed.size()), m.num_images);
  int image = -1;
  for (int k = 0; k < n; ++k) {
    const dlpc350::PatternLutEntry entry = dlpc350::UnpackLutEntry(m.pattern_lut[static_cast<size_t>(k)]);
    if (entry.buffer_swap) ++image;
    ASSERT_GE(image, 0);
    EXPECT_EQ(entry.bit_depth, 1);
    EXPECT_EQ(entry.leds, dlpc350::kLedWhite);
    EXPECT_EQ(entry.trigger, dlpc350::PatternTrigger::kInternal);
    const int flash_index = m.image_lut[static_cast<size_t>(image)];
    EXPECT_EQ(flash_index, image);  // first_flash_image = 0
    const cv::Mat shown = dlpc350::UnpackBitPlane(packed[static_cast<size_t>(flash_index)], entry.pattern_number);
    EXPECT_EQ(cv::countNonZero(shown != patterns[static_cast<size_t>(k)]), 0) << "pattern " << k;
  }

  // Show(0) starts the sequence; later patterns follow on the controller's timer.
  const int64_t t0 = rig.clock.NowNs();
  const ShowResult first = rig.projector->Show(0);
  EXPECT_TRUE(rig.model.running);
  EXPECT_EQ(first.shown_at_ns, t0);
  EXPECT_EQ(rig.projector->Show(5).shown_at_ns, t0 + 5 * 16667 * 1000);
  // Settings are refused while it runs; loading again stops it first and succeeds.
  const int nacks = rig.model.nacks;
  rig.projector->Load(patterns);
  EXPECT_EQ(rig.model.nacks, nacks);
  EXPECT_FALSE(rig.model.running);
  EXPECT_EQ(rig.model.validations, 2);
}

TEST(Dlpc350Projector, MoreThan24PatternsUseSeveralImages) {
  Dlpc350ProjectorOptions options = Rig::Small();
  options.first_flash_image = 10;
  Rig rig(options);
  const std::vector<cv::Mat> patterns = GrayPatterns(64, 32, true);
  std::vector<cv::Mat> doubled = patterns;
  doubled.insert(doubled.end(), patterns.begin(), patterns.end());  // 48 patterns: 2 images
  rig.projector->Load(doubled);
  EXPECT_EQ(rig.model.num_images, 2);
  EXPECT_EQ(rig.model.image_lut[0], 10);
  EXPECT_EQ(rig.model.image_lut[1], 11);
  EXPECT_TRUE(dlpc350::UnpackLutEntry(rig.model.pattern_lut[24]).buffer_swap);
  EXPECT_EQ(dlpc350::UnpackLutEntry(rig.model.pattern_lut[25]).pattern_number, 1);
}

TEST(Dlpc350Projector, VideoPortSource) {
  Dlpc350ProjectorOptions options = Rig::Small();
  options.source = dlpc350::PatternSource::kVideoPort;
  Rig rig(options);
  rig.projector->Load(GrayPatterns(64, 32, false));
  EXPECT_EQ(rig.model.source, dlpc350::PatternSource::kVideoPort);
  EXPECT_EQ(rig.model.trigger_mode, dlpc350::TriggerMode::kVsync);
  EXPECT_TRUE(rig.model.validated);
  std::vector<cv::Mat> many(25, cv::Mat(32, 64, CV_8UC1, cv::Scalar(0)));
  EXPECT_THAT(InputErrorText([&] { rig.projector->Load(many); }), HasSubstr("25 patterns do not fit"));
}

TEST(Dlpc350Projector, BusyValidationIsPolledUntilDone) {
  Rig rig(Rig::Small(), 20);
  const int64_t t0 = rig.clock.NowNs();
  rig.projector->Load(GrayPatterns(64, 32, false));
  EXPECT_TRUE(rig.model.validated);
  EXPECT_EQ(rig.clock.NowNs() - t0, 20 * 10 * 1'000'000);  // 20 busy polls, 10 ms apart (virtual clock)
  // A controller that never finishes validating.
  Rig stuck(Rig::Small(), 1'000'000);
  EXPECT_EQ(InputErrorText([&] { stuck.projector->Load(GrayPatterns(64, 32, false)); }),
            "fake usb 0451:6401: pattern sequence validation still busy after 5000 ms. Power-cycle the projector "
            "and load again");
}

TEST(Dlpc350Projector, ErrorsNameTheDevice) {
  Rig rig;
  std::vector<cv::Mat> grey = {cv::Mat(32, 64, CV_8UC1, cv::Scalar(128))};
  EXPECT_EQ(InputErrorText([&] { rig.projector->Load(grey); }),
            "fake usb 0451:6401: pattern 0 has grey levels; Stria drives the DLPC350 with 1-bit patterns only. Use "
            "a binary pattern family (gray)");
  // A NACK to the first command of the programming (the stop).
  rig.transport.InjectFault(FakeHidTransport::Fault::kNack);
  EXPECT_THAT(InputErrorText([&] { rig.projector->Load(GrayPatterns(64, 32, false)); }),
              HasSubstr("fake usb 0451:6401: the projector refused PAT_START_STOP (0x1A24) (NACK)"));
  EXPECT_EQ(rig.projector->NumLoaded(), 0);
  Dlpc350ProjectorOptions bad = Rig::Small();
  bad.exposure_us = 16500;
  EXPECT_EQ(InputErrorText([&] { Rig r(bad); }),
            "Dlpc350ProjectorOptions: exposure 16500 us with frame period 16667 us; the exposure must equal the "
            "period or be at most period - 230 us. Fix the option and run again");
}

TEST(Dlpc350Projector, FailedValidationReportsTheStatusBits) {
  // A device whose validation reports "exposure or frame period invalid" (bit 0) and a warning (bit 3).
  Dlpc350Model model;
  FakeHidTransport transport([&model](const dlpc350::ParsedRequest& r) {
    FakeHidResponse response = model.Handle(r);
    if (r.read && r.command == static_cast<uint16_t>(dlpc350::Command::kLutValidate)) response.data = {0x09};
    return response;
  });
  VirtualClock clock;
  Dlpc350Projector projector(&transport, &clock, Rig::Small());
  EXPECT_EQ(InputErrorText([&] { projector.Load(GrayPatterns(64, 32, false)); }),
            "fake usb 0451:6401: the pattern sequence failed validation: exposure or frame period invalid; warning: "
            "no post vector before an externally triggered pattern. Check exposure_us and period_us and the "
            "number of patterns");
  EXPECT_EQ(projector.LastValidation().bits, 0x09);
  EXPECT_EQ(projector.NumLoaded(), 0);
}

// The show times follow the period the controller reports back, not the one asked for: a device that holds
// 20000 us (a firmware that adjusted the request) makes pattern 5 start 5 x 20 ms after the start.
TEST(Dlpc350Projector, ShowTimesUseThePeriodReadBack) {
  Dlpc350Model model;
  FakeHidTransport transport([&model](const dlpc350::ParsedRequest& r) {
    FakeHidResponse response = model.Handle(r);
    if (r.read && r.command == static_cast<uint16_t>(dlpc350::Command::kPatternExposurePeriod)) {
      response.data = {0x20, 0x4E, 0, 0, 0x20, 0x4E, 0, 0};  // 20000 us = 0x4E20, both
    }
    return response;
  });
  VirtualClock clock;
  Dlpc350Projector projector(&transport, &clock, Rig::Small());
  projector.Load(GrayPatterns(64, 32, false));
  EXPECT_EQ(model.period_us, 16667u);  // what was written
  EXPECT_EQ(projector.Timing().exposure_us, 20000u);
  EXPECT_EQ(projector.Timing().period_us, 20000u);
  const int64_t t0 = clock.NowNs();
  EXPECT_EQ(projector.Show(0).shown_at_ns, t0);
  EXPECT_EQ(projector.Show(5).shown_at_ns, t0 + 5 * int64_t{20000} * 1000);

  // Timing the controller could not play (exposure neither the period nor 230 us shorter) is refused.
  Dlpc350Model model2;
  FakeHidTransport transport2([&model2](const dlpc350::ParsedRequest& r) {
    FakeHidResponse response = model2.Handle(r);
    if (r.read && r.command == static_cast<uint16_t>(dlpc350::Command::kPatternExposurePeriod)) {
      response.data = {0xD8, 0x40, 0, 0, 0x1B, 0x41, 0, 0};  // 16600 and 16667 us
    }
    return response;
  });
  Dlpc350Projector refused(&transport2, &clock, Rig::Small());
  EXPECT_EQ(InputErrorText([&] { refused.Load(GrayPatterns(64, 32, false)); }),
            "fake usb 0451:6401: the controller reports exposure 16600 us and period 16667 us, which it cannot play. "
            "Power-cycle the projector and load again");

  // The model answers with what it was given: Timing() is the request.
  Rig rig;
  rig.projector->Load(GrayPatterns(64, 32, false));
  EXPECT_EQ(rig.projector->Timing().exposure_us, 16667u);
  EXPECT_EQ(rig.projector->Timing().period_us, 16667u);
  // Load read PAT_CONFIG and PAT_EXPO_PRD back after the validation.
  int config_reads = 0, timing_reads = 0;
  for (const dlpc350::ParsedRequest& r : rig.transport.requests()) {
    if (!r.read) continue;
    config_reads += r.command == static_cast<uint16_t>(dlpc350::Command::kPatternConfig);
    timing_reads += r.command == static_cast<uint16_t>(dlpc350::Command::kPatternExposurePeriod);
  }
  EXPECT_EQ(config_reads, 1);
  EXPECT_EQ(timing_reads, 1);
}

TEST(Dlpc350Projector, AConfigTheControllerDidNotTakeIsRefused) {
  Dlpc350Model model;
  FakeHidTransport transport([&model](const dlpc350::ParsedRequest& r) {
    FakeHidResponse response = model.Handle(r);
    if (r.read && r.command == static_cast<uint16_t>(dlpc350::Command::kPatternConfig)) response.data = {0, 0, 0, 0};
    return response;
  });
  VirtualClock clock;
  Dlpc350Projector projector(&transport, &clock, Rig::Small());
  EXPECT_EQ(InputErrorText([&] { projector.Load(GrayPatterns(64, 32, false)); }),
            "fake usb 0451:6401: the controller holds a sequence of 1 patterns in 1 images after Stria programmed 14 "
            "in 1. Power-cycle the projector and load again");
}

// source: flash needs the packed images in the flash: 38 patterns are 2 images, so a flash with 2 images takes
// them at index 0 and refuses them at index 1.
TEST(Dlpc350Projector, FlashImagesMustBeInTheFlash) {
  std::vector<cv::Mat> patterns = GrayPatterns(64, 32, true);  // 24
  for (const cv::Mat& p : GrayPatterns(64, 32, false)) patterns.push_back(p);  // + 14
  ASSERT_EQ(patterns.size(), 38u);
  Rig fits;
  fits.model.flash_images = 2;
  fits.projector->Load(patterns);
  EXPECT_EQ(fits.model.image_lut[0], 0);
  EXPECT_EQ(fits.model.image_lut[1], 1);

  Dlpc350ProjectorOptions options = Rig::Small();
  options.first_flash_image = 1;
  Rig beyond(options);
  beyond.model.flash_images = 2;
  EXPECT_EQ(InputErrorText([&] { beyond.projector->Load(patterns); }),
            "fake usb 0451:6401: the sequence needs flash images 1-2 (" + std::to_string(patterns.size()) +
                " patterns in 2 24-bit images), but the flash holds 2 images. Store the sequence's packed images in "
                "the flash with TI's LightCrafter 4500 GUI, set projector.first_flash_image to where they are, or "
                "use source: video_port");
  EXPECT_EQ(beyond.model.validations, 0);  // refused before anything was programmed

  // The video port needs no flash: no NUM_IMAGE_IN_FLASH read.
  options.source = dlpc350::PatternSource::kVideoPort;
  options.first_flash_image = 0;
  Rig video(options);
  video.model.flash_images = 0;
  video.projector->Load(GrayPatterns(64, 32, false));
  for (const dlpc350::ParsedRequest& r : video.transport.requests()) {
    EXPECT_NE(r.command, static_cast<uint16_t>(dlpc350::Command::kNumImagesInFlash));
  }
}

TEST(Dlpc350Projector, UnplugDuringShow) {
  Rig rig;
  rig.projector->Load(GrayPatterns(64, 32, false));
  rig.transport.InjectFault(FakeHidTransport::Fault::kUnplug);
  EXPECT_EQ(InputErrorText([&] { rig.projector->Show(0); }),
            "fake usb 0451:6401: the device was unplugged. Reconnect the projector and start again");
}

}  // namespace
}  // namespace stria
