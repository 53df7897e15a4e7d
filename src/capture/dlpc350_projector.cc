#include "capture/dlpc350_projector.h"

#include <algorithm>

#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {

std::string Dlpc350ProjectorOptions::Check() const {
  STRIA_CHECK_OPTION_GT(width, 0);
  STRIA_CHECK_OPTION_GT(height, 0);
  STRIA_CHECK_OPTION_GE(first_flash_image, 0);
  STRIA_CHECK_OPTION_LT(first_flash_image, 256);
  const std::string timing = dlpc350::ExposurePeriodProblem(exposure_us, period_us);
  if (!timing.empty()) return timing;
  STRIA_CHECK_OPTION_GT(validation_timeout_ms, 0);
  STRIA_CHECK_OPTION_GT(validation_poll_ms, 0);
  return {};
}

Dlpc350Projector::Dlpc350Projector(HidTransport* transport, Clock* clock, const Dlpc350ProjectorOptions& options,
                                   const Dlpc350ClientOptions& client_options)
    : client_(transport, client_options), clock_(clock), options_(options) {
  STRIA_CHECK(clock_ != nullptr);
  ThrowIfInvalid(options_, "Dlpc350ProjectorOptions");
}

ProjectorInfo Dlpc350Projector::Info() const {
  return ProjectorInfo{"dlpc350 " + client_.name(), options_.width, options_.height};
}

void Dlpc350Projector::Stop() {
  client_.Write(dlpc350::StartStopRequest(dlpc350::StartStop::kStop));
  started_ns_ = -1;
}

void Dlpc350Projector::Load(const std::vector<cv::Mat>& patterns) {
  using namespace dlpc350;
  STRIA_CHECK(!patterns.empty());
  for (size_t k = 0; k < patterns.size(); ++k) {
    const cv::Mat& p = patterns[k];
    STRIA_CHECK(p.cols == options_.width && p.rows == options_.height)
        << "pattern " << k << " is " << p.cols << "x" << p.rows;
    STRIA_CHECK_EQ(p.type(), CV_8UC1);
    if (cv::countNonZero((p != 0) & (p != 255)) > 0) {
      ThrowInputError(client_.name(),
                      "pattern " + std::to_string(k) +
                          " has grey levels; Stria drives the DLPC350 "
                          "with 1-bit patterns only",
                      "Use a binary pattern family (gray)");
    }
  }
  const int n = static_cast<int>(patterns.size());
  const int num_images = (n + 23) / 24;
  const bool video = options_.source == PatternSource::kVideoPort;
  if (n > 128 || num_images > 64 || (video && n > 24) || (!video && options_.first_flash_image + num_images > 256)) {
    ThrowInputError(client_.name(),
                    std::to_string(n) + " patterns do not fit one DLPC350 sequence (at most 128 patterns in " +
                        "64 flash images, or 24 in one video-port frame)",
                    "Project fewer patterns (raise lowest_bit, or one axis at a time)");
  }

  std::vector<PatternLutEntry> lut(static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) {
    PatternLutEntry& entry = lut[static_cast<size_t>(k)];
    entry.trigger = video ? PatternTrigger::kContinue : PatternTrigger::kInternal;
    if (video && k == 0) entry.trigger = PatternTrigger::kInternal;
    entry.pattern_number = BitPlaneOfPattern(k).pattern_number;
    entry.bit_depth = 1;
    entry.leds = kLedWhite;
    entry.insert_black = options_.insert_black;
    entry.buffer_swap = k % 24 == 0;
  }

  Stop();
  if (!video) {
    // The images must already be in the flash (Stria does not write it): check that the flash holds them.
    const std::vector<uint8_t> count = client_.Read(NumImagesInFlashRequest());
    if (count.empty()) ThrowInputError(client_.name(), "empty reply to NUM_IMAGE_IN_FLASH", "Power-cycle it");
    const int in_flash = count[0];
    if (options_.first_flash_image + num_images > in_flash) {
      ThrowInputError(client_.name(),
                      "the sequence needs flash images " + std::to_string(options_.first_flash_image) + "-" +
                          std::to_string(options_.first_flash_image + num_images - 1) + " (" + std::to_string(n) +
                          " patterns in " + std::to_string(num_images) + " 24-bit images), but the flash holds " +
                          std::to_string(in_flash) + " images",
                      "Store the sequence's packed images in the flash with TI's LightCrafter 4500 GUI, set "
                      "projector.first_flash_image to where they are, or use source: video_port");
    }
  }
  client_.Write(DisplayModeRequest(DisplayMode::kPattern));
  client_.Write(PatternSourceRequest(options_.source));
  client_.Write(PatternConfigRequest(n, options_.repeat, n, num_images));
  client_.Write(ExposurePeriodRequest(options_.exposure_us, options_.period_us));
  client_.Write(TriggerModeRequest(video ? TriggerMode::kVsync : TriggerMode::kInternalOrExternal));
  client_.Write(
      TrigOut1Request(options_.trig_out1_invert, options_.trig_out1_rising_delay, options_.trig_out1_falling_delay));
  client_.Write(TrigOut2Request(options_.trig_out2_invert, options_.trig_out2_rising_delay));
  client_.Write(LedCurrentRequest(options_.led_red, options_.led_green, options_.led_blue));
  client_.Write(LedEnableRequest(true, true, true, true));
  client_.Write(MailboxControlRequest(Mailbox::kPatternLut));
  client_.Write(MailboxAddressRequest(0));
  client_.Write(MailboxDataRequest(LutBytes(lut)));
  client_.Write(MailboxControlRequest(Mailbox::kClose));
  if (!video) {
    std::vector<uint8_t> images;
    for (int i = 0; i < num_images; ++i) images.push_back(static_cast<uint8_t>(options_.first_flash_image + i));
    client_.Write(MailboxControlRequest(Mailbox::kImageLut));
    client_.Write(MailboxAddressRequest(0));
    client_.Write(MailboxDataRequest(images));
    client_.Write(MailboxControlRequest(Mailbox::kClose));
  }
  Validate();
  ReadBack(n, num_images);
  lut_ = std::move(lut);
  packed_ = PackBinaryPatterns(patterns);
}

void Dlpc350Projector::ReadBack(int num_patterns, int num_images) {
  using namespace dlpc350;
  PatternConfig config;
  if (!ParsePatternConfig(client_.Read(PatternConfigReadRequest()), &config)) {
    ThrowInputError(client_.name(), "short reply to the PAT_CONFIG read", "Power-cycle it");
  }
  if (config.num_lut_entries != num_patterns || config.num_images != num_images || config.repeat != options_.repeat) {
    ThrowInputError(client_.name(),
                    "the controller holds a sequence of " + std::to_string(config.num_lut_entries) + " patterns in " +
                        std::to_string(config.num_images) + " images" + (config.repeat ? " (repeating)" : "") +
                        " after Stria programmed " + std::to_string(num_patterns) + " in " +
                        std::to_string(num_images) + (options_.repeat ? " (repeating)" : ""),
                    "Power-cycle the projector and load again");
  }
  ExposurePeriod timing;
  if (!ParseExposurePeriod(client_.Read(ExposurePeriodReadRequest()), &timing)) {
    ThrowInputError(client_.name(), "short reply to the PAT_EXPO_PRD read", "Power-cycle it");
  }
  if (!ExposurePeriodProblem(timing.exposure_us, timing.period_us).empty() || timing.period_us == 0) {
    ThrowInputError(client_.name(),
                    "the controller reports exposure " + std::to_string(timing.exposure_us) + " us and period " +
                        std::to_string(timing.period_us) + " us, which it cannot play",
                    "Power-cycle the projector and load again");
  }
  if (timing.exposure_us != options_.exposure_us || timing.period_us != options_.period_us) {
    STRIA_LOG(Warning) << client_.name() << ": asked for exposure " << options_.exposure_us << " us and period "
                       << options_.period_us << " us, the controller holds " << timing.exposure_us << " us and "
                       << timing.period_us << " us; the show times use the controller's";
  }
  timing_ = timing;
}

void Dlpc350Projector::Validate() {
  client_.Write(dlpc350::ValidateRequest());
  const int64_t deadline = clock_->NowNs() + int64_t{options_.validation_timeout_ms} * 1'000'000;
  while (true) {
    const std::vector<uint8_t> data = client_.Read(dlpc350::ValidationStatusRequest());
    if (data.empty()) ThrowInputError(client_.name(), "empty reply to the LUT validation status", "Power-cycle it");
    validation_ = dlpc350::ValidationStatus{data[0]};
    if (!validation_.Busy()) break;
    if (clock_->NowNs() >= deadline) {
      ThrowInputError(
          client_.name(),
          "pattern sequence validation still busy after " + std::to_string(options_.validation_timeout_ms) + " ms",
          "Power-cycle the projector and load again");
    }
    clock_->SleepNs(int64_t{options_.validation_poll_ms} * 1'000'000);
  }
  if (!validation_.Ok()) {
    ThrowInputError(client_.name(), "the pattern sequence failed validation: " + validation_.Describe(),
                    "Check exposure_us and period_us and the number of patterns");
  }
  if (validation_.bits != 0) STRIA_LOG(Warning) << client_.name() << ": " << validation_.Describe();
}

ShowResult Dlpc350Projector::Show(int index) {
  STRIA_CHECK(index >= 0 && index < NumLoaded()) << index << " of " << NumLoaded();
  ShowResult result;
  result.pattern = index;
  result.source = ShowTimeSource::kAfterSubmit;
  if (index == 0 || started_ns_ < 0) {
    if (started_ns_ >= 0) Stop();
    client_.Write(dlpc350::StartStopRequest(dlpc350::StartStop::kStart));
    started_ns_ = clock_->NowNs();
  }
  result.shown_at_ns = started_ns_ + int64_t{index} * int64_t{timing_.period_us} * 1000;
  return result;
}

}  // namespace stria
