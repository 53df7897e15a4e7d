// A projector that is a display output of the X server: a borderless GLFW + OpenGL window placed at an exact,
// configured rectangle, drawing each pattern pixel for pixel (glDrawPixels, no texture filtering, no scaling).
//
// The station names the output by its RandR name ("HDMI-1", as `xrandr` prints it) and states its geometry
// (WxH+X+Y in the X screen). At start the projector checks through XRandR that the output exists, is active and
// has exactly that geometry, and fails with an InputError listing the outputs otherwise: monitor order is not
// stable across reboots and hotplug, so the geometry is never guessed. The window covers the whole output, or a
// configured region of it (for outputs that span several devices, and for the Xvfb test). The X server is
// $DISPLAY's. X11 only: under Wayland, clients cannot place their windows (docs/devices.md).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "capture/clock.h"
#include "capture/projector.h"

namespace stria {

// An output of the X server as XRandR reports it; the geometry is its CRTC's (0 x 0 when inactive).
struct DisplayOutput {
  std::string name;
  bool connected = false;
  bool active = false;                      // driven by a CRTC
  int x = 0, y = 0, width = 0, height = 0;  // pixels, in the X screen
};

// The outputs of the X server `display_name` (empty: $DISPLAY). InputError naming the display when it cannot be
// opened or has no RandR.
std::vector<DisplayOutput> ListDisplayOutputs(const std::string& display_name = "");

struct DisplayProjectorOptions {
  std::string output;                       // RandR output name, e.g. "HDMI-1" ("screen" under Xvfb)
  int output_x = 0, output_y = 0;           // pixels: where the output sits in the X screen
  int output_width = 0, output_height = 0;  // pixels: its mode
  // The window within the output (pixels, relative to its top-left); width/height 0 = the whole output.
  int region_x = 0, region_y = 0, region_width = 0, region_height = 0;

  std::string Check() const;
};

// Rectangle of the window in the X screen, pixels.
struct ScreenRect {
  int x = 0, y = 0, width = 0, height = 0;
};

// Checks `options` against `outputs` and returns the window's rectangle. InputError "display output <name>: ..."
// when the output is absent, inactive or has another geometry, listing what the server has.
ScreenRect ProjectorRect(const std::vector<DisplayOutput>& outputs, const DisplayProjectorOptions& options);

class DisplayProjector final : public Projector {
 public:
  // Verifies the output, then opens the window (InputError when no X display, no OpenGL, or the window does not
  // end up at the configured rectangle with a framebuffer of exactly its size). `clock` must outlive it.
  DisplayProjector(const DisplayProjectorOptions& options, Clock* clock);
  ~DisplayProjector() override;
  DisplayProjector(const DisplayProjector&) = delete;
  DisplayProjector& operator=(const DisplayProjector&) = delete;

  ProjectorInfo Info() const override;
  // CV_8UC1 (grey) or CV_8UC3 (OpenCV BGR) images of the window's size.
  void Load(const std::vector<cv::Mat>& patterns) override;
  // Draws the pattern, swaps and waits for the GL pipeline (glFinish); shown_at is the clock after that
  // (kAfterSubmit: the output's own latency comes on top and is measured by the latency calibration).
  ShowResult Show(int index) override;
  int NumLoaded() const override { return static_cast<int>(patterns_.size()); }

  ScreenRect rect() const { return rect_; }

 private:
  struct Window;
  DisplayProjectorOptions options_;
  Clock* clock_;
  ScreenRect rect_;
  std::unique_ptr<Window> window_;
  std::vector<cv::Mat> patterns_;  // flipped bottom-up, as glDrawPixels reads them
};

}  // namespace stria
