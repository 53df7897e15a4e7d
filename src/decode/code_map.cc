#include "decode/code_map.h"

#include <opencv2/core.hpp>

namespace stria {

int CodeMap::NumValid() const {
  if (label.empty()) return 0;
  return static_cast<int>(label.total()) - cv::countNonZero(label);
}

}  // namespace stria
