// What every decoder produces: per camera pixel, the projector coordinates it sees and how sure that is.
#pragma once

#include <cstdint>

#include <opencv2/core/mat.hpp>

namespace stria {

// Why a camera pixel has (or lacks) a projector coordinate. Values are stable: they are written to files.
enum class CodeLabel : uint8_t {
  kValid = 0,          // decoded
  kLowContrast = 1,    // white − black below the threshold: shadow, background or a dark surface
  kUncertainBit = 2,   // some bit's pattern/inverse margin below the threshold (or uncertain under global light)
  kOutOfRange = 3,     // the decoded code lies outside the projector
  kSaturated = 4,      // the white frame is clipped
  kInconsistent = 5,   // disagrees with its neighbours (decode/code_filter.h): a mixed pixel at an edge, or noise
};

struct CodeMap {
  // Projector coordinates, CV_32FC1 of the camera's size, in projector pixels (pixel-centre convention,
  // docs/conventions.md); NaN where not decoded or where the sequence has no such axis.
  cv::Mat u;  // column coordinate (from column codes)
  cv::Mat v;  // row coordinate (from row codes)
  // CV_32FC1 in [0, 1]: the weakest bit's |pattern − inverse| divided by (white − black); 0 where invalid. A
  // weak bit the Gray decoder accepts on a stripe edge (gray_decode.h, tolerate_edge_bit) does not count.
  cv::Mat confidence;
  // CV_8UC1 CodeLabel per pixel.
  cv::Mat label;

  int projector_width = 0;
  int projector_height = 0;

  bool HasU() const { return !u.empty(); }
  bool HasV() const { return !v.empty(); }
  int NumValid() const;  // pixels labelled kValid
};

}  // namespace stria
