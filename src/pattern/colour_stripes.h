// One-shot colour stripes after Zhang, Curless & Seitz, "Rapid shape acquisition using color structured light
// and multi-pass dynamic programming" (3DPVT 2002): vertical stripes of 3-bit RGB colours (each channel 0 or
// 255) in which consecutive stripes differ by an XOR "transition" d_j in 1..k, and the transitions d_0, d_1, ...
// are a k-ary de Bruijn sequence of order n, so every n consecutive transitions occur once. The sequence is the
// cyclic de Bruijn sequence (k^n symbols, lexicographically least, by the FKM algorithm) followed by its first
// n - 1 symbols again, so that all k^n windows occur in the linear sequence: k^n + n - 1 transitions, one more
// stripe. With the defaults (k 5, n 3, 8 px) that is 128 stripes of 8 px = 1024 projector columns.
//
// Colour bit 0 is red, bit 1 green, bit 2 blue; images are BGR. Stripe s covers projector columns
// [first_column + s p, first_column + s p + w) (w = stripe_width_px, p = w + g the pitch, g = spacing_px black
// columns between neighbouring stripes), clipped to the projector; columns outside every stripe are black.
//
// Boundaries are the colour edges the decoder labels (decode/colour_stripe_decode.h), in projector order:
//  - without spacing (g = 0): boundary j is transition j, between stripes j and j + 1, at projector column
//    u_j = first_column + (j + 1) w - 0.5 (pixel-centre convention, docs/conventions.md);
//  - with spacing (g > 0): every stripe of a colour other than black has two, its left edge (black -> colour,
//    at first_column + s p - 0.5) and its right edge (colour -> black, at first_column + s p + w - 0.5); a black
//    stripe has none (it merges with its gaps). Each edge then tells one stripe colour instead of one transition,
//    so unique windows are longer (ColourStripeLayout::unique_window).
//
// Frames: 0 is the stripe pattern (the only frame by default). With calibration_frames, frames 1..5 are white,
// black, red, green and blue (for the camera's colour response, decode/colour_stripe_decode.h).
#pragma once

#include <algorithm>
#include <string>
#include <vector>

#include "pattern/pattern_sequence.h"

namespace stria {

inline constexpr const char* kColourStripesFamily = "colour-stripes";

struct ColourStripeOptions {
  int projector_width = 1024;   // pixels
  int projector_height = 768;   // pixels
  int k = 5;                    // transitions per symbol: XOR values 1..k, 2 <= k <= 7
  int n = 3;                    // de Bruijn order: windows of n transitions are unique, n >= 1
  int stripe_width_px = 8;      // projector pixels per stripe, >= 1
  int spacing_px = 0;           // black projector columns between neighbouring stripes, >= 0 (0 = none)
  int first_column = -1;        // left column of stripe 0; -1 = centre the stripes on the projector
  int first_colour = 1;         // 3-bit colour of stripe 0 (1 = red), 0..7
  bool calibration_frames = false;  // append white, black, red, green, blue frames

  std::string Check() const;
};

// The k-ary de Bruijn sequence of order n over symbols 0..k-1 (cyclic, length k^n, lexicographically least).
std::vector<int> DeBruijnSequence(int k, int n);

// The projected stripe layout of `options` (valid options): the stripes that begin inside the projector, so
// the sequence is cut on the right when it is wider than the projector (first_column -1 then means 0).
struct ColourStripeBoundary {
  double column = 0;         // projector column of the edge (between two pixel centres)
  int signs[3] = {0, 0, 0};  // per channel (red, green, blue): +1 turns on, -1 turns off, 0 stays
};

struct ColourStripeLayout {
  std::vector<int> transitions;  // d_j in 1..k, per transition between stripes j and j + 1
  std::vector<int> colours;      // 3-bit colour per stripe (transitions.size() + 1 entries)
  int first_column = 0;          // left column of stripe 0 (resolved from options.first_column)
  int stripe_width_px = 1;
  int spacing_px = 0;
  std::vector<ColourStripeBoundary> boundaries;  // the labelled edges, in projector order (see above)
  // The shortest length L such that every window of L consecutive boundaries has a sign sequence that occurs
  // nowhere else in `boundaries` (0 when no length is unique): the shortest run that locates itself.
  int unique_window = 0;
  // Projector column of the middle of transition j (between stripes j and j + 1; in the gap with spacing).
  double TransitionColumn(int j) const {
    return first_column + (j + 1.0) * (stripe_width_px + spacing_px) - 0.5 * spacing_px - 0.5;
  }
  int NumTransitions() const { return static_cast<int>(transitions.size()); }
  int NumBoundaries() const { return static_cast<int>(boundaries.size()); }
  // The smallest distance between neighbouring boundaries, projector pixels (min(w, g) with spacing, else w).
  int BoundaryPitch() const { return spacing_px > 0 ? std::min(stripe_width_px, spacing_px) : stripe_width_px; }
};
ColourStripeLayout MakeColourStripeLayout(const ColourStripeOptions& options);

// The signed per-channel change of transition j: for channel c (0 red, 1 green, 2 blue) +1 when the channel turns
// on, -1 when it turns off, 0 when it stays.
void TransitionSigns(const ColourStripeLayout& layout, int j, int signs[3]);

int NumColourStripeFrames(const ColourStripeOptions& options);
std::string ColourStripeFrameName(const ColourStripeOptions& options, int index);  // "stripes", "white", ...
// CV_8UC3 (BGR) of the projector's size. `index` must be < NumColourStripeFrames.
cv::Mat RenderColourStripeFrame(const ColourStripeOptions& options, int index);

// The spec a session stores ("colour-stripes" family) and back. FromSpec throws InputError naming the bad
// parameter; missing optional parameters (first_column, first_colour, spacing_px, calibration_frames) take their
// defaults.
PatternSequenceSpec ToSpec(const ColourStripeOptions& options);
ColourStripeOptions ColourStripeOptionsFromSpec(const PatternSequenceSpec& spec);

}  // namespace stria
