// The projector interface of the capture layer. Backends: a borderless window on a display output, the
// LightCrafter 4500 (DLPC350 over USB) and, in tests and with `kind: sim` stations, a simulated projector.
//
// A scan uses a projector in two steps: Load() the pattern images once (a display uploads textures, a DLPC350
// may program its pattern sequence), then Show(k) for each pattern k. Show returns when pattern k is (or is
// about to be) on the output and says from when it is: the sync policies (capture/sync.h) accept only frames
// whose exposure started at least the measured latency after `shown_at_ns`.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "capture/session.h"

namespace stria {

// Where a "shown at" time comes from, best first.
enum class ShowTimeSource {
  kScanout,      // the output reported the flip to this image (DRM page-flip event)
  kAfterSubmit,  // the clock read after the image was handed over (swap + glFinish; a USB command's ACK)
  kVirtual,      // a simulated projector on a virtual clock
};

struct ShowResult {
  int pattern = 0;            // the index shown
  int64_t shown_at_ns = -1;   // CLOCK_MONOTONIC (the injected Clock's time base)
  ShowTimeSource source = ShowTimeSource::kAfterSubmit;
};

class Projector {
 public:
  virtual ~Projector() = default;

  // Identity and geometry: `width` x `height` is the size of every image Load() accepts, pixel for pixel.
  virtual ProjectorInfo Info() const = 0;

  // Takes the images of a sequence (each Info().width x Info().height, CV_8UC1 or CV_8UC3). Replaces any
  // previous set. Throws InputError naming the device when it cannot take them (for example too many patterns
  // for a DLPC350's flash) and InternalError on images of the wrong size or type.
  virtual void Load(const std::vector<cv::Mat>& patterns) = 0;

  // Shows pattern `index` of the loaded set (InternalError when out of range) and returns when it was shown.
  // Throws InputError naming the device when the output is gone.
  virtual ShowResult Show(int index) = 0;

  // Number of images Load() took (0 before Load()).
  virtual int NumLoaded() const = 0;
};

}  // namespace stria
