// What the projector shows, as data: a pattern family and its parameters. A session's manifest stores the
// spec; the sequence of projector images derives from it deterministically, so a frame names its pattern by
// index into that sequence.
#pragma once

#include <map>
#include <string>

#include <opencv2/core/mat.hpp>

namespace stria {

struct PatternSequenceSpec {
  std::string family;                         // "gray" (pattern/gray_code.h) or "colour-stripes" (pattern/colour_stripes.h)
  std::map<std::string, std::string> params;  // family-specific, written to the manifest as-is
};

// Number of projector images in the sequence. Throws InputError when the family is unknown or a parameter is
// malformed (the message names the parameter).
int NumPatterns(const PatternSequenceSpec& spec);

// A short, stable name of pattern `index` ("white", "col_b9", "col_b9_inv"), for file names and messages.
std::string PatternName(const PatternSequenceSpec& spec, int index);

// The projector image of pattern `index`, of the projector's size: CV_8UC1 for "gray" (0 dark, 255 lit), CV_8UC3
// (BGR, each channel 0 or 255) for "colour-stripes".
cv::Mat RenderPattern(const PatternSequenceSpec& spec, int index);

}  // namespace stria
