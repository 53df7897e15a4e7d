// Projector-shadow pixels for shadow carving (docs/carving.md, ../shared/notes/anchors-volumetric.md §5 "S"): a
// camera pixel that decoded nothing and stays dark under the all-white frame (white - black below a low threshold
// in every channel, the white frame not saturated) sees a surface point the projector does not light. The mask is
// eroded so that one pixel wrongly dark (noise, a mixed pixel at a shadow's border) never counts: a pixel is a
// shadow pixel only when every pixel within `erode_px` is one too. A dark albedo looks the same (a false shadow);
// the threshold must sit below what the darkest lit surface of the scene returns (CarveOptions::shadow_carving is
// off by default for that reason).
#pragma once

#include <string>

#include <opencv2/core/mat.hpp>

namespace stria {

struct ProjectorShadowOptions {
  double max_contrast = 0.03;  // dark: white - black below this, fraction of full scale (the simulator's noise is
                               // 0.01 per frame, so 0.014 on the difference)
  double max_white = 0.98;     // a white frame at or above this (fraction of full scale) is saturated: not dark
  int erode_px = 1;            // the mask is eroded by this many pixels (a (2 e + 1)^2 square)

  std::string Check() const;
};

// The shadow mask of one view: CV_8UC1 of the frames' size, 255 where the pixel is a projector-shadow pixel.
// `white` and `black` are the view's all-white and all-black frames (8 or 16 bit, 1 or 3 channels, one size and
// type; `black` may be empty: then white alone is compared), `depth` its depth map (CV_32FC1, NaN where nothing
// was decoded; a decoded pixel is lit, never a shadow). InputError naming `where` for frames of another size or
// type.
cv::Mat ProjectorShadowMask(const cv::Mat& white, const cv::Mat& black, const cv::Mat& depth,
                            const ProjectorShadowOptions& options, const std::string& where);

}  // namespace stria
