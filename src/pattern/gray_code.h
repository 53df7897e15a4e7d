// Gray-code pattern sequences: column and/or row codes, each bit with its inverse, white and black frames.
//
// Projector column x (row y) carries the reflected binary Gray code g = x ^ (x >> 1). Bit b of g is lit where it
// is 1. Bits run from num_bits − 1 (the widest stripes) down to lowest_bit; lower bits are not projected (some
// captures omit them; the decoder then resolves codes to blocks of 2^lowest_bit projector pixels).
#pragma once

#include <string>
#include <vector>

#include "pattern/pattern_sequence.h"

namespace stria {

enum class GrayAxis { kColumns, kRows };

struct GrayCodeOptions {
  int projector_width = 1024;   // pixels
  int projector_height = 768;   // pixels
  bool columns = true;          // project column codes (vertical stripes, code x)
  bool rows = true;             // project row codes (horizontal stripes, code y)
  bool inverses = true;         // each bit followed by its inverse
  bool msb_first = true;        // bit order within an axis
  int lowest_bit = 0;           // lowest projected bit, 0 = all
  enum class WhiteBlack { kFirst, kLast, kNone };
  WhiteBlack white_black = WhiteBlack::kFirst;  // where the all-white and all-black frames go
  bool columns_first = true;    // columns before rows

  std::string Check() const;
};

// One projector image of a Gray-code sequence.
struct GrayFrame {
  enum class Kind { kWhite, kBlack, kBit };
  Kind kind = Kind::kWhite;
  GrayAxis axis = GrayAxis::kColumns;  // for kBit
  int bit = 0;                         // for kBit
  bool inverse = false;                // for kBit
};

// Bits needed to code `size` projector pixels: ceil(log2(size)), at least 1.
int GrayBitsFor(int size);

inline unsigned GrayEncode(unsigned binary) { return binary ^ (binary >> 1); }
unsigned GrayDecode(unsigned gray);

// The frames in projection order. Order: [white, black] (if kFirst), then per axis (columns first unless
// columns_first is false) each projected bit in bit order as pattern, inverse (if inverses); [white, black]
// last if kLast. OpenCV's GrayCodePattern order is: columns, rows, msb first, inverses, white/black last.
std::vector<GrayFrame> GrayCodeFrames(const GrayCodeOptions& options);

// The spec a session stores ("gray" family) and back. FromSpec throws InputError naming the bad parameter.
PatternSequenceSpec ToSpec(const GrayCodeOptions& options);
GrayCodeOptions GrayCodeOptionsFromSpec(const PatternSequenceSpec& spec);

// The options that reproduce OpenCV's cv::structured_light::GrayCodePattern for a projector of this size
// (with white then black appended, as scan3d-capture-style tools do).
GrayCodeOptions OpenCvGrayCodeOrder(int projector_width, int projector_height);

// The projector image of one frame (CV_8UC1, 0 or 255).
cv::Mat RenderGrayFrame(const GrayCodeOptions& options, const GrayFrame& frame);

std::string GrayFrameName(const GrayFrame& frame);

}  // namespace stria
