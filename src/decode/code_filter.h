// Removing decoded pixels that disagree with their neighbours: the mixed pixels where a camera pixel straddles an
// occlusion edge or a shadow boundary and its bits decode to neither surface (errors of tens to hundreds of
// projector pixels in a thin line), and isolated noise. Works on any CodeMap, whichever decoder made it.
//
// Along each camera axis, a valid pixel with value c (u, then v) is checked against each side: a side with two
// valid neighbours n1 (adjacent) and n2 predicts the linear extrapolation 2 n1 − n2; a side with fewer predicts
// nothing. The pixel agrees with a side whose prediction lies within max_deviation_px of c. A pixel that, along
// some axis, has predictions from both sides and agrees with neither is relabelled kInconsistent; a pixel at the
// border of the decoded area (one side without two valid neighbours) is not judged along that axis, so a spike
// never condemns the pixels beside it. Linear extrapolation keeps steep but smooth surfaces (codes that change by many projector
// pixels per camera pixel) and the last pixel on each side of a true depth step, which agrees with its own side.
#pragma once

#include <string>

#include "decode/code_map.h"

namespace stria {

struct CodeFilterOptions {
  double max_deviation_px = 1.0;  // projector px; smaller rejects more
  std::string Check() const;
};

// Relabels disagreeing pixels of `codes` as kInconsistent, sets their u, v to NaN and confidence to 0; returns
// how many. Decisions use the input values only, so the result does not depend on the scan order.
int FilterInconsistentCodes(const CodeFilterOptions& options, CodeMap* codes);

}  // namespace stria
