// Image files: lossless PNG frames (8 or 16 bit, grey or colour) and float32 TIFF maps.
#pragma once

#include <string>

#include <opencv2/core/mat.hpp>

namespace stria {

// What a caller requires of an image read from disk; a zero or negative field means "any".
struct ImageExpectation {
  int width = 0;       // in pixels
  int height = 0;      // in pixels
  int bit_depth = 0;   // 8 or 16
  int channels = 0;    // 1 (grey) or 3 (BGR)
};

// Reads an image unchanged (no colour conversion, no depth change) and checks it against `expected`.
// Throws InputError naming `path` when the file is missing, unreadable, truncated or does not match
// ("is 640x480, expected 1280x1024").
cv::Mat ReadImage(const std::string& path, const ImageExpectation& expected = {});

// Writes a PNG (CV_8U or CV_16U, 1 or 3 channels) atomically (util/file_util.h). Throws InputError on failure.
void WritePng(const std::string& path, const cv::Mat& image);

// Writes a CV_32FC1 or CV_32FC3 image as a float32 TIFF, LZW-compressed and lossless (OpenCV's default for
// 3-channel float TIFFs is lossy SGILOG); NaN stays NaN. Atomic. Throws InputError on failure.
void WriteFloatTiff(const std::string& path, const cv::Mat& image);

}  // namespace stria
