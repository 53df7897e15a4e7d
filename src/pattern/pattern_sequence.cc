#include "pattern/pattern_sequence.h"

#include "pattern/colour_stripes.h"
#include "pattern/gray_code.h"
#include "util/error.h"

namespace stria {
namespace {

void CheckFamily(const PatternSequenceSpec& spec) {
  if (spec.family != "gray" && spec.family != kColourStripesFamily) {
    ThrowInputError("pattern sequence", "unknown pattern family '" + spec.family + "'",
                    "Stria knows the families: gray, colour-stripes");
  }
}

bool IsColourStripes(const PatternSequenceSpec& spec) { return spec.family == kColourStripesFamily; }

GrayFrame GrayFrameAt(const PatternSequenceSpec& spec, int index) {
  const std::vector<GrayFrame> frames = GrayCodeFrames(GrayCodeOptionsFromSpec(spec));
  if (index < 0 || index >= static_cast<int>(frames.size())) {
    ThrowInputError("pattern sequence", "pattern " + std::to_string(index) + " does not exist; the sequence has " +
                                            std::to_string(frames.size()) + " patterns (0.." +
                                            std::to_string(frames.size() - 1) + ")");
  }
  return frames[static_cast<size_t>(index)];
}

}  // namespace

int NumPatterns(const PatternSequenceSpec& spec) {
  CheckFamily(spec);
  if (IsColourStripes(spec)) return NumColourStripeFrames(ColourStripeOptionsFromSpec(spec));
  return static_cast<int>(GrayCodeFrames(GrayCodeOptionsFromSpec(spec)).size());
}

std::string PatternName(const PatternSequenceSpec& spec, int index) {
  CheckFamily(spec);
  if (IsColourStripes(spec)) return ColourStripeFrameName(ColourStripeOptionsFromSpec(spec), index);
  return GrayFrameName(GrayFrameAt(spec, index));
}

cv::Mat RenderPattern(const PatternSequenceSpec& spec, int index) {
  CheckFamily(spec);
  if (IsColourStripes(spec)) return RenderColourStripeFrame(ColourStripeOptionsFromSpec(spec), index);
  return RenderGrayFrame(GrayCodeOptionsFromSpec(spec), GrayFrameAt(spec, index));
}

}  // namespace stria
