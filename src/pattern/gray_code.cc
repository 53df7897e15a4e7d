#include "pattern/gray_code.h"

#include <optional>

#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/options.h"
#include "util/parse.h"

namespace stria {
namespace {

constexpr const char* kFamily = "gray";

const char* WhiteBlackName(GrayCodeOptions::WhiteBlack position) {
  switch (position) {
    case GrayCodeOptions::WhiteBlack::kFirst: return "first";
    case GrayCodeOptions::WhiteBlack::kLast: return "last";
    case GrayCodeOptions::WhiteBlack::kNone: return "none";
  }
  return "first";
}

const std::string& Param(const PatternSequenceSpec& spec, const std::string& key) {
  const auto it = spec.params.find(key);
  if (it == spec.params.end()) {
    ThrowInputError("gray pattern sequence", "parameter '" + key + "' is missing",
                    "Give it in the manifest's patterns section");
  }
  return it->second;
}

int IntParam(const PatternSequenceSpec& spec, const std::string& key) {
  const std::string& text = Param(spec, key);
  const std::optional<int> value = ParseInt(text);
  if (!value) {
    ThrowInputError("gray pattern sequence", "parameter '" + key + "' = '" + text + "' is not an integer");
  }
  return *value;
}

bool BoolParam(const PatternSequenceSpec& spec, const std::string& key) {
  const std::string& text = Param(spec, key);
  if (text == "true" || text == "1" || text == "yes") return true;
  if (text == "false" || text == "0" || text == "no") return false;
  ThrowInputError("gray pattern sequence", "parameter '" + key + "' = '" + text + "' is not true or false");
}

void AppendAxis(const GrayCodeOptions& options, GrayAxis axis, std::vector<GrayFrame>* frames) {
  const int bits = GrayBitsFor(axis == GrayAxis::kColumns ? options.projector_width : options.projector_height);
  for (int i = 0; i < bits - options.lowest_bit; ++i) {
    const int bit = options.msb_first ? bits - 1 - i : options.lowest_bit + i;
    frames->push_back({GrayFrame::Kind::kBit, axis, bit, false});
    if (options.inverses) frames->push_back({GrayFrame::Kind::kBit, axis, bit, true});
  }
}

void AppendWhiteBlack(std::vector<GrayFrame>* frames) {
  frames->push_back({GrayFrame::Kind::kWhite, GrayAxis::kColumns, 0, false});
  frames->push_back({GrayFrame::Kind::kBlack, GrayAxis::kColumns, 0, false});
}

}  // namespace

std::string GrayCodeOptions::Check() const {
  STRIA_CHECK_OPTION_GT(projector_width, 1);
  STRIA_CHECK_OPTION_GT(projector_height, 1);
  STRIA_CHECK_OPTION_LE(projector_width, 65536);
  STRIA_CHECK_OPTION_LE(projector_height, 65536);
  STRIA_CHECK_OPTION(columns || rows, "columns and rows are both false; project at least one axis");
  STRIA_CHECK_OPTION_GE(lowest_bit, 0);
  if (columns) STRIA_CHECK_OPTION_LT(lowest_bit, GrayBitsFor(projector_width));
  if (rows) STRIA_CHECK_OPTION_LT(lowest_bit, GrayBitsFor(projector_height));
  STRIA_CHECK_OPTION(inverses || white_black != WhiteBlack::kNone,
                     "without inverses the decoder needs white and black frames; set white_black");
  return {};
}

int GrayBitsFor(int size) {
  int bits = 1;
  while ((1 << bits) < size) ++bits;
  return bits;
}

unsigned GrayDecode(unsigned gray) {
  for (unsigned shift = 1; shift < 32; shift <<= 1) gray ^= gray >> shift;
  return gray;
}

std::vector<GrayFrame> GrayCodeFrames(const GrayCodeOptions& options) {
  ThrowIfInvalid(options, "GrayCodeOptions");
  std::vector<GrayFrame> frames;
  if (options.white_black == GrayCodeOptions::WhiteBlack::kFirst) AppendWhiteBlack(&frames);
  const GrayAxis first = options.columns_first ? GrayAxis::kColumns : GrayAxis::kRows;
  const GrayAxis second = options.columns_first ? GrayAxis::kRows : GrayAxis::kColumns;
  for (const GrayAxis axis : {first, second}) {
    if (axis == GrayAxis::kColumns ? options.columns : options.rows) AppendAxis(options, axis, &frames);
  }
  if (options.white_black == GrayCodeOptions::WhiteBlack::kLast) AppendWhiteBlack(&frames);
  return frames;
}

PatternSequenceSpec ToSpec(const GrayCodeOptions& options) {
  ThrowIfInvalid(options, "GrayCodeOptions");
  PatternSequenceSpec spec;
  spec.family = kFamily;
  spec.params["projector_width"] = std::to_string(options.projector_width);
  spec.params["projector_height"] = std::to_string(options.projector_height);
  spec.params["columns"] = options.columns ? "true" : "false";
  spec.params["rows"] = options.rows ? "true" : "false";
  spec.params["inverses"] = options.inverses ? "true" : "false";
  spec.params["bit_order"] = options.msb_first ? "msb_first" : "lsb_first";
  spec.params["lowest_bit"] = std::to_string(options.lowest_bit);
  spec.params["white_black"] = WhiteBlackName(options.white_black);
  spec.params["axis_order"] = options.columns_first ? "columns_first" : "rows_first";
  return spec;
}

GrayCodeOptions GrayCodeOptionsFromSpec(const PatternSequenceSpec& spec) {
  if (spec.family != kFamily) {
    ThrowInputError("pattern sequence", "family '" + spec.family + "' is not a Gray code");
  }
  GrayCodeOptions options;
  options.projector_width = IntParam(spec, "projector_width");
  options.projector_height = IntParam(spec, "projector_height");
  options.columns = BoolParam(spec, "columns");
  options.rows = BoolParam(spec, "rows");
  options.inverses = BoolParam(spec, "inverses");
  const std::string& order = Param(spec, "bit_order");
  if (order != "msb_first" && order != "lsb_first") {
    ThrowInputError("gray pattern sequence", "bit_order = '" + order + "'; must be msb_first or lsb_first");
  }
  options.msb_first = order == "msb_first";
  options.lowest_bit = IntParam(spec, "lowest_bit");
  const std::string& white_black = Param(spec, "white_black");
  if (white_black == "first") {
    options.white_black = GrayCodeOptions::WhiteBlack::kFirst;
  } else if (white_black == "last") {
    options.white_black = GrayCodeOptions::WhiteBlack::kLast;
  } else if (white_black == "none") {
    options.white_black = GrayCodeOptions::WhiteBlack::kNone;
  } else {
    ThrowInputError("gray pattern sequence", "white_black = '" + white_black + "'; must be first, last or none");
  }
  const auto axis_order = spec.params.find("axis_order");
  if (axis_order != spec.params.end()) {
    if (axis_order->second != "columns_first" && axis_order->second != "rows_first") {
      ThrowInputError("gray pattern sequence",
                      "axis_order = '" + axis_order->second + "'; must be columns_first or rows_first");
    }
    options.columns_first = axis_order->second == "columns_first";
  }
  const std::string violation = options.Check();
  if (!violation.empty()) ThrowInputError("gray pattern sequence", violation);
  return options;
}

GrayCodeOptions OpenCvGrayCodeOrder(int projector_width, int projector_height) {
  GrayCodeOptions options;
  options.projector_width = projector_width;
  options.projector_height = projector_height;
  options.white_black = GrayCodeOptions::WhiteBlack::kLast;
  return options;
}

cv::Mat RenderGrayFrame(const GrayCodeOptions& options, const GrayFrame& frame) {
  cv::Mat image(options.projector_height, options.projector_width, CV_8UC1);
  switch (frame.kind) {
    case GrayFrame::Kind::kWhite: image.setTo(255); return image;
    case GrayFrame::Kind::kBlack: image.setTo(0); return image;
    case GrayFrame::Kind::kBit: break;
  }
  const uint8_t on = frame.inverse ? 0 : 255;
  const uint8_t off = frame.inverse ? 255 : 0;
  if (frame.axis == GrayAxis::kColumns) {
    std::vector<uint8_t> row(static_cast<size_t>(options.projector_width));
    for (int x = 0; x < options.projector_width; ++x) {
      row[static_cast<size_t>(x)] = ((GrayEncode(static_cast<unsigned>(x)) >> frame.bit) & 1u) ? on : off;
    }
    for (int y = 0; y < options.projector_height; ++y) {
      std::copy(row.begin(), row.end(), image.ptr<uint8_t>(y));
    }
  } else {
    for (int y = 0; y < options.projector_height; ++y) {
      const uint8_t value = ((GrayEncode(static_cast<unsigned>(y)) >> frame.bit) & 1u) ? on : off;
      image.row(y).setTo(value);
    }
  }
  return image;
}

std::string GrayFrameName(const GrayFrame& frame) {
  switch (frame.kind) {
    case GrayFrame::Kind::kWhite: return "white";
    case GrayFrame::Kind::kBlack: return "black";
    case GrayFrame::Kind::kBit: break;
  }
  return std::string(frame.axis == GrayAxis::kColumns ? "col" : "row") + "_b" + std::to_string(frame.bit) +
         (frame.inverse ? "_inv" : "");
}

}  // namespace stria
