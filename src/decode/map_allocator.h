// Private to the decoder: where its output maps live.
#pragma once

#include <opencv2/core/mat.hpp>

namespace stria {
namespace internal {

// A cv::MatAllocator whose buffers are anonymous mappings aligned to 2 MiB and offered transparent huge pages
// (Linux), so that the first write of a fresh map costs a few page faults instead of one per 4 KiB (measured on
// the project's VM: 26 ms to first-touch a 9 MB map in 4 KiB pages, 0.4 ms in huge pages). Falls back to
// OpenCV's allocator where mappings are unavailable. Freed mappings, up to 64 MiB, are kept and handed out again
// (already faulted in: decoding view after view into fresh CodeMaps costs no page faults after the first), as
// malloc keeps freed heap memory. The returned allocator lives until the process ends.
cv::MatAllocator* HugePageMatAllocator();

}  // namespace internal
}  // namespace stria
