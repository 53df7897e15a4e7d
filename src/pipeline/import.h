// Sessions made from other tools' captures, without copying their images.
#pragma once

#include <string>

namespace stria {

struct OpenCvGrayCodeImportOptions {
  std::string images;            // folder of the captured images (PNG, TIFF, BMP or PGM: lossless formats)
  int projector_width = 0;       // pixels
  int projector_height = 0;      // pixels
  std::string calibration;       // optional Stria calibration file to record with the session
  std::string camera_id = "imported";
  bool overwrite = false;
  std::string Check() const;
};

// Makes a session at `out_folder` whose frames are the images of `options.images` in sorted name order, read as
// OpenCV GrayCodePattern's sequence (columns then rows, most significant bit first, each pattern then its
// inverse, then white, then black). The images stay where they are: the manifest refers to them by relative
// path. Checks that the count matches the projector size, that every image reads and has one size and depth,
// and that the white frame is brighter than the black one; throws InputError naming the file otherwise.
// Returns the number of frames.
int ImportOpenCvGrayCode(const OpenCvGrayCodeImportOptions& options, const std::string& out_folder);

}  // namespace stria
