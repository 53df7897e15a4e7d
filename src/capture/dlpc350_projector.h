// The DLP LightCrafter 4500 as a Stria projector: a binary pattern sequence becomes a DLPC350 pattern-mode
// sequence of 1-bit patterns, played by the controller's own timer (or the video port's VSYNC) while TRIG_OUT1
// pulses once per pattern for the camera's trigger input and TRIG_OUT2 once per sequence (the resync).
//
// Images: pattern k of the sequence is bit plane k % 24 of 24-bit image k / 24 (capture/dlpc350_protocol.h,
// BitPlaneOfPattern: patterns 0–7 green bits 0–7, 8–15 red, 16–23 blue). PackedImages() gives those images. With
// `source: flash` they must be in the projector's flash at indices first_flash_image… (written there once with
// TI's LightCrafter 4500 GUI, which Stria does not replace); with `source: video_port` the host shows them on
// the HDMI input. Load() programs the sequence: stop, pattern mode, source, PAT_CONFIG, exposure and period,
// trigger mode, TRIG_OUT1/2, LED currents and enables, pattern LUT and image LUT through the mailbox, then
// validation, polled until the controller is no longer busy (errors are an InputError, warnings are logged).
//
// After validation Load() reads back PAT_CONFIG (it must hold the sequence programmed) and PAT_EXPO_PRD: the
// exposure and period the controller took are the ones the show times use (a difference is logged). With
// `source: flash` Load() first reads NUM_IMAGE_IN_FLASH and refuses (InputError naming the images needed and
// held) a sequence whose images lie beyond what the flash holds.
//
// Show(0) (re)starts the sequence and returns the time of the start ACK (so does the first Show after Load,
// whatever its index); a later Show(k > 0) does not talk to the device: the controller's timer shows pattern k at
// start + k × period, which is what it returns. With a
// hardware-trigger sync the camera's trigger makes the frame/pattern mapping; the times are for the record.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "capture/clock.h"
#include "capture/dlpc350_client.h"
#include "capture/dlpc350_protocol.h"
#include "capture/projector.h"

namespace stria {

struct Dlpc350ProjectorOptions {
  int width = 912;    // pixels: the DMD of the LightCrafter 4500 (912 x 1140, diamond pixels)
  int height = 1140;  // pixels
  dlpc350::PatternSource source = dlpc350::PatternSource::kFlash;
  int first_flash_image = 0;     // flash index of packed image 0 (source flash)
  uint32_t exposure_us = 16667;  // per pattern, µs: equal to the period or at most period − 230
  uint32_t period_us = 16667;    // per pattern, µs
  bool repeat = false;           // play the sequence in a loop
  bool insert_black = false;     // black after every pattern (needed when exposure < period and TRIG_IN is used)
  uint8_t led_red = 100, led_green = 100, led_blue = 100;           // LED_CURRENT register values (raw PWM, 0–255)
  bool trig_out1_invert = false;                                    // TRIG_OUT1: one pulse per pattern
  uint8_t trig_out1_rising_delay = 0, trig_out1_falling_delay = 0;  // controller units (DLPU010)
  bool trig_out2_invert = false;                                    // TRIG_OUT2: one pulse per sequence
  uint8_t trig_out2_rising_delay = 0;
  int validation_timeout_ms = 5000;  // ms to wait for LUT validation
  int validation_poll_ms = 10;       // ms between status reads

  std::string Check() const;
};

class Dlpc350Projector final : public Projector {
 public:
  // `transport` and `clock` must outlive the projector. Throws InputError when the options are invalid.
  Dlpc350Projector(HidTransport* transport, Clock* clock, const Dlpc350ProjectorOptions& options,
                   const Dlpc350ClientOptions& client_options = {});

  ProjectorInfo Info() const override;
  // Takes binary patterns (CV_8UC1, values 0 and 255) and programs the sequence (see the top of this file).
  // InputError naming the device for grey-level patterns, more patterns than the controller holds (128 LUT
  // entries, 64 images; 24 on the video port), NACKs, a failed validation or a validation timeout.
  void Load(const std::vector<cv::Mat>& patterns) override;
  ShowResult Show(int index) override;
  int NumLoaded() const override { return static_cast<int>(lut_.size()); }

  // Stops the sequence (PAT_START_STOP stop); safe to call when nothing runs.
  void Stop();
  // The 24-bit images of the loaded sequence (CV_8UC3, OpenCV BGR order).
  const std::vector<cv::Mat>& PackedImages() const { return packed_; }
  // The pattern LUT Load() programmed.
  const std::vector<dlpc350::PatternLutEntry>& Lut() const { return lut_; }
  // The last validation status read.
  dlpc350::ValidationStatus LastValidation() const { return validation_; }
  // The exposure and period per pattern the controller reported after Load() (µs; zeros before).
  dlpc350::ExposurePeriod Timing() const { return timing_; }

 private:
  void Validate();
  void ReadBack(int num_patterns, int num_images);  // PAT_CONFIG and PAT_EXPO_PRD read back into timing_

  Dlpc350Client client_;
  Clock* clock_;
  Dlpc350ProjectorOptions options_;
  std::vector<dlpc350::PatternLutEntry> lut_;
  std::vector<cv::Mat> packed_;
  dlpc350::ValidationStatus validation_;
  dlpc350::ExposurePeriod timing_;
  int64_t started_ns_ = -1;
};

}  // namespace stria
