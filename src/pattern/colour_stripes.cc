#include "pattern/colour_stripes.h"

#include <algorithm>
#include <optional>
#include <set>

#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/options.h"
#include "util/parse.h"

namespace stria {
namespace {

constexpr const char* kWhere = "colour-stripes pattern sequence";
constexpr int kMaxSymbols = 7;                 // 3-bit XOR values 1..7
constexpr long long kMaxSequenceLength = 1 << 16;  // k^n bound: far beyond any projector's stripes

const char* const kFrameNames[] = {"stripes", "white", "black", "red", "green", "blue"};
// Colours of the calibration frames (3-bit, bit 0 red).
const int kFrameColours[] = {0, 7, 0, 1, 2, 4};

// Fredricksen-Kessler-Maiorana: the concatenation of the Lyndon words over 0..k-1 whose length divides n, in
// lexicographic order.
void Fkm(int t, int p, int k, int n, std::vector<int>* a, std::vector<int>* out) {
  if (t > n) {
    if (n % p == 0) out->insert(out->end(), a->begin() + 1, a->begin() + 1 + p);
    return;
  }
  (*a)[t] = (*a)[t - p];
  Fkm(t + 1, p, k, n, a, out);
  for (int j = (*a)[t - p] + 1; j < k; ++j) {
    (*a)[t] = j;
    Fkm(t + 1, t, k, n, a, out);
  }
}

std::optional<std::string> FindParam(const PatternSequenceSpec& spec, const std::string& key) {
  const auto it = spec.params.find(key);
  if (it == spec.params.end()) return std::nullopt;
  return it->second;
}

int IntParam(const PatternSequenceSpec& spec, const std::string& key, std::optional<int> fallback) {
  const std::optional<std::string> text = FindParam(spec, key);
  if (!text) {
    if (fallback) return *fallback;
    ThrowInputError(kWhere, "parameter '" + key + "' is missing", "Give it in the manifest's patterns section");
  }
  const std::optional<int> value = ParseInt(*text);
  if (!value) ThrowInputError(kWhere, "parameter '" + key + "' = '" + *text + "' is not an integer");
  return *value;
}

// The shortest window length whose sign sequences are all unique among the boundaries' windows (0 = none).
int UniqueWindow(const std::vector<ColourStripeBoundary>& boundaries) {
  const int count = static_cast<int>(boundaries.size());
  std::vector<int> code(static_cast<size_t>(count));
  for (int b = 0; b < count; ++b) {
    const int* s = boundaries[static_cast<size_t>(b)].signs;
    code[static_cast<size_t>(b)] = (s[0] + 1) + 3 * (s[1] + 1) + 9 * (s[2] + 1);
  }
  for (int length = 1; length <= count; ++length) {
    std::set<std::vector<int>> windows;
    bool unique = true;
    for (int b = 0; b + length <= count && unique; ++b) {
      unique = windows.emplace(code.begin() + b, code.begin() + b + length).second;
    }
    if (unique) return length;
  }
  return 0;
}

cv::Vec3b Bgr(int colour) {
  return cv::Vec3b((colour & 4) ? 255 : 0, (colour & 2) ? 255 : 0, (colour & 1) ? 255 : 0);
}

}  // namespace

std::string ColourStripeOptions::Check() const {
  STRIA_CHECK_OPTION_GE(projector_width, 1);
  STRIA_CHECK_OPTION_GE(projector_height, 1);
  STRIA_CHECK_OPTION_GE(k, 2);
  STRIA_CHECK_OPTION_LE(k, kMaxSymbols);
  STRIA_CHECK_OPTION_GE(n, 1);
  long long length = 1;
  for (int i = 0; i < n && length <= kMaxSequenceLength; ++i) length *= k;
  STRIA_CHECK_OPTION(length <= kMaxSequenceLength,
                     "k^n = " + std::to_string(k) + "^" + std::to_string(n) + " exceeds " +
                         std::to_string(kMaxSequenceLength) + " transitions");
  STRIA_CHECK_OPTION_GE(stripe_width_px, 1);
  STRIA_CHECK_OPTION_GE(spacing_px, 0);
  STRIA_CHECK_OPTION_GE(first_column, -1);
  STRIA_CHECK_OPTION_LT(first_column, projector_width);
  STRIA_CHECK_OPTION_GE(first_colour, 0);
  STRIA_CHECK_OPTION_LE(first_colour, 7);
  return {};
}

std::vector<int> DeBruijnSequence(int k, int n) {
  STRIA_CHECK_GE(k, 1);
  STRIA_CHECK_GE(n, 1);
  std::vector<int> a(static_cast<size_t>(n) + 1, 0);
  std::vector<int> out;
  Fkm(1, 1, k, n, &a, &out);
  return out;
}

ColourStripeLayout MakeColourStripeLayout(const ColourStripeOptions& options) {
  ThrowIfInvalid(options, "ColourStripeOptions");
  std::vector<int> symbols = DeBruijnSequence(options.k, options.n);
  for (int i = 0; i + 1 < options.n; ++i) symbols.push_back(symbols[static_cast<size_t>(i)]);  // linearise
  const int w = options.stripe_width_px;
  const int pitch = w + options.spacing_px;
  const int full_width = static_cast<int>(symbols.size() + 1) * pitch - options.spacing_px;
  ColourStripeLayout layout;
  layout.stripe_width_px = w;
  layout.spacing_px = options.spacing_px;
  layout.first_column =
      options.first_column >= 0 ? options.first_column : std::max(0, (options.projector_width - full_width) / 2);
  // Stripes that begin inside the projector.
  const int num_stripes = std::min(static_cast<int>(symbols.size()) + 1,
                                   (options.projector_width - layout.first_column + pitch - 1) / pitch);
  layout.colours.push_back(options.first_colour);
  for (int s = 1; s < num_stripes; ++s) {
    const int d = symbols[static_cast<size_t>(s - 1)] + 1;
    layout.transitions.push_back(d);
    layout.colours.push_back(layout.colours.back() ^ d);
  }
  const auto add_boundary = [&](double column, int before, int after) {
    ColourStripeBoundary boundary;
    boundary.column = column;
    for (int c = 0; c < 3; ++c) boundary.signs[c] = ((after >> c) & 1) - ((before >> c) & 1);
    layout.boundaries.push_back(boundary);
  };
  if (options.spacing_px == 0) {
    for (int j = 0; j < layout.NumTransitions(); ++j) {
      add_boundary(layout.TransitionColumn(j), layout.colours[static_cast<size_t>(j)],
                   layout.colours[static_cast<size_t>(j) + 1]);
    }
  } else {
    for (int s = 0; s < num_stripes; ++s) {
      const int colour = layout.colours[static_cast<size_t>(s)];
      if (colour == 0) continue;
      const double left = layout.first_column + static_cast<double>(s) * pitch - 0.5;
      add_boundary(left, 0, colour);
      add_boundary(left + w, colour, 0);
    }
  }
  layout.unique_window = UniqueWindow(layout.boundaries);
  return layout;
}

void TransitionSigns(const ColourStripeLayout& layout, int j, int signs[3]) {
  STRIA_CHECK(j >= 0 && j < layout.NumTransitions()) << "transition " << j;
  const int before = layout.colours[static_cast<size_t>(j)];
  const int after = layout.colours[static_cast<size_t>(j) + 1];
  for (int c = 0; c < 3; ++c) signs[c] = ((after >> c) & 1) - ((before >> c) & 1);
}

int NumColourStripeFrames(const ColourStripeOptions& options) { return options.calibration_frames ? 6 : 1; }

std::string ColourStripeFrameName(const ColourStripeOptions& options, int index) {
  if (index < 0 || index >= NumColourStripeFrames(options)) {
    ThrowInputError(kWhere, "pattern " + std::to_string(index) + " does not exist; the sequence has " +
                                std::to_string(NumColourStripeFrames(options)) + " patterns");
  }
  return kFrameNames[index];
}

cv::Mat RenderColourStripeFrame(const ColourStripeOptions& options, int index) {
  ColourStripeFrameName(options, index);  // range check
  cv::Mat image(options.projector_height, options.projector_width, CV_8UC3);
  if (index > 0) {
    image.setTo(Bgr(kFrameColours[index]));
    return image;
  }
  const ColourStripeLayout layout = MakeColourStripeLayout(options);
  std::vector<cv::Vec3b> row(static_cast<size_t>(options.projector_width), cv::Vec3b(0, 0, 0));
  const int pitch = layout.stripe_width_px + layout.spacing_px;
  for (int x = layout.first_column; x < options.projector_width; ++x) {
    const int s = (x - layout.first_column) / pitch;
    const bool in_stripe = (x - layout.first_column) % pitch < layout.stripe_width_px;
    if (in_stripe && s < static_cast<int>(layout.colours.size())) {
      row[static_cast<size_t>(x)] = Bgr(layout.colours[static_cast<size_t>(s)]);
    }
  }
  for (int y = 0; y < image.rows; ++y) std::copy(row.begin(), row.end(), image.ptr<cv::Vec3b>(y));
  return image;
}

PatternSequenceSpec ToSpec(const ColourStripeOptions& options) {
  ThrowIfInvalid(options, "ColourStripeOptions");
  PatternSequenceSpec spec;
  spec.family = kColourStripesFamily;
  spec.params["projector_width"] = std::to_string(options.projector_width);
  spec.params["projector_height"] = std::to_string(options.projector_height);
  spec.params["k"] = std::to_string(options.k);
  spec.params["n"] = std::to_string(options.n);
  spec.params["stripe_width_px"] = std::to_string(options.stripe_width_px);
  if (options.spacing_px > 0) spec.params["spacing_px"] = std::to_string(options.spacing_px);
  spec.params["first_column"] = std::to_string(options.first_column);
  spec.params["first_colour"] = std::to_string(options.first_colour);
  spec.params["calibration_frames"] = options.calibration_frames ? "true" : "false";
  return spec;
}

ColourStripeOptions ColourStripeOptionsFromSpec(const PatternSequenceSpec& spec) {
  if (spec.family != kColourStripesFamily) {
    ThrowInputError("pattern sequence", "family '" + spec.family + "' is not " + kColourStripesFamily);
  }
  const ColourStripeOptions defaults;
  ColourStripeOptions options;
  options.projector_width = IntParam(spec, "projector_width", std::nullopt);
  options.projector_height = IntParam(spec, "projector_height", std::nullopt);
  options.k = IntParam(spec, "k", defaults.k);
  options.n = IntParam(spec, "n", defaults.n);
  options.stripe_width_px = IntParam(spec, "stripe_width_px", defaults.stripe_width_px);
  options.spacing_px = IntParam(spec, "spacing_px", defaults.spacing_px);
  options.first_column = IntParam(spec, "first_column", defaults.first_column);
  options.first_colour = IntParam(spec, "first_colour", defaults.first_colour);
  const std::string calibration = FindParam(spec, "calibration_frames").value_or("false");
  if (calibration == "true" || calibration == "1" || calibration == "yes") {
    options.calibration_frames = true;
  } else if (calibration == "false" || calibration == "0" || calibration == "no") {
    options.calibration_frames = false;
  } else {
    ThrowInputError(kWhere, "parameter 'calibration_frames' = '" + calibration + "' is not true or false");
  }
  const std::string violation = options.Check();
  if (!violation.empty()) ThrowInputError(kWhere, violation, "Fix the manifest's patterns section");
  return options;
}

}  // namespace stria
