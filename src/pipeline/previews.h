// False-colour pictures of maps, for people: what was decoded, how sure, how deep.
#pragma once

#include <string>

#include <opencv2/core/mat.hpp>

namespace stria {

// Writes a single-channel float map as a false-colour PNG (turbo colour map): `low` maps to blue, `high` to
// red, NaN (and, when `zero_is_invalid`, 0) to black. When low >= high the finite range of the map is used.
void WriteFalseColourPng(const std::string& path, const cv::Mat& map, double low = 0, double high = 0,
                         bool zero_is_invalid = false);

}  // namespace stria
