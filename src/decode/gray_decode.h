// Decoding Gray-code captures (pattern/gray_code.h) into a CodeMap.
//
// Per pixel and bit the decision is pattern > inverse (or, without inverses, pattern > (white + black) / 2).
// A pixel is valid when white − black ≥ min_contrast, every bit's margin |pattern − inverse| ≥ min_bit_margin,
// and the code lies inside the projector. With `subpixel`, coordinates are refined from the stripe edges: where
// neighbouring camera pixels hold consecutive codes c and c + 1, the edge between them (projector coordinate
// c + 0.5) lies at the zero crossing of (pattern − inverse) of the one bit that differs; a pixel's coordinate is
// interpolated linearly between the edges around it along the camera scanline that crosses the stripes.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "decode/code_map.h"
#include "pattern/gray_code.h"

namespace stria {

struct GrayDecodeOptions {
  double min_contrast = 0.04;    // white − black, as a fraction of full scale (255 or 65535)
  double min_bit_margin = 0.01;  // |pattern − inverse|, as a fraction of full scale
  bool subpixel = true;          // refine from stripe edges (else integer codes: projector pixel centres)
  double saturation = 1.0;       // white ≥ this fraction of full scale is labelled kSaturated (1.0 = off)

  // Robust bit classification under global (indirect) light, after Xu & Aliaga 2007: the direct and global
  // components of each pixel are estimated from the `robust_high_frequency_bits` finest projected bits, and
  // a bit is only decided when the direct part separates it from the global part.
  bool robust_bits = false;
  int robust_high_frequency_bits = 3;  // how many of the finest bits estimate L_direct, L_global
  double projector_black_level = 0.0;  // b: light a black projector pixel still emits, fraction of white
  double min_direct = 0.02;            // L_direct below this (fraction of full scale) makes the bit uncertain

  int threads = 0;  // 0 = all cores (OpenMP)

  std::string Check() const;
};

// Decodes `frames` (one per pattern of the sequence, in sequence order: frames[i] shows GrayCodeFrames(code)[i]),
// all of one size and type, CV_8UC1 or CV_16UC1. Throws InternalError on a count, size or type mismatch (the
// session reader has already checked files). The result has u when the sequence has columns, v when it has rows.
CodeMap DecodeGray(const GrayCodeOptions& code, const std::vector<cv::Mat>& frames,
                   const GrayDecodeOptions& options = {});

}  // namespace stria
