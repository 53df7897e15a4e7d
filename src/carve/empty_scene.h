// Background pixels from an empty-scene capture (docs/carving.md, ../shared/notes/anchors-volumetric.md §1 "B"):
// the scene photographed without the object (the plate and the backdrop as they stand in every view) under some
// of the patterns. A pixel of a view that matches the empty scene, within the camera's noise, in EVERY captured
// pattern, while the empty scene is lit there by the projector, sees the background: nothing stands on its ray
// inside the working box, so the carve may empty its whole ray (CarveView::background). A pixel that differs in
// any pattern is "object or shadow" and proves nothing here. The more patterns the capture holds, the stronger
// the proof: under the Gray code an object point on the ray meets other stripes than the backdrop behind it, so
// some frame differs; with the white frame alone an object surface as bright as the background passes (measured
// in docs/carving.md).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace stria {

struct EmptySceneOptions {
  double noise_sigma = 0.01;  // the camera's noise per frame, fraction of full scale (the simulator's default)
  double match_sigmas = 4;    // a frame matches when |view - empty| <= match_sigmas * sqrt(2) * noise_sigma
                              // (the difference of two frames has sqrt(2) times a frame's noise)
  double min_contrast = 0.1;  // the empty scene is lit where its white - black (or white alone, without a black
                              // frame) is at least this, fraction of full scale; elsewhere nothing is proven

  std::string Check() const;
};

// The background mask of one view: CV_8UC1 of the frames' size, 255 where the pixel is proven background.
// `view_frames[i]` and `empty_frames[i]` show pattern i (an empty Mat where the empty scene lacks pattern i; the
// view must have every pattern the empty scene has); `white` and `black` index the all-white and all-black
// patterns (-1 when the sequence has none; without a white pattern nothing is proven). Frames are 8 or 16 bit,
// 1 or 3 channels, all of one size and type (InputError naming `where` otherwise).
cv::Mat EmptySceneBackground(const std::vector<cv::Mat>& view_frames, const std::vector<cv::Mat>& empty_frames,
                             int white, int black, const EmptySceneOptions& options, const std::string& where);

}  // namespace stria
