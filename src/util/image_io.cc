#include "util/image_io.h"

#include <filesystem>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "util/error.h"
#include "util/file_util.h"

namespace stria {
namespace {

int BitDepth(const cv::Mat& image) {
  switch (image.depth()) {
    case CV_8U: return 8;
    case CV_16U: return 16;
    case CV_32F: return 32;
    default: return -1;
  }
}

constexpr int kTiffLzw = 5;  // libtiff's COMPRESSION_LZW

std::vector<unsigned char> Encode(const std::string& path, const std::string& extension, const cv::Mat& image,
                                  const std::vector<int>& parameters = {}) {
  std::vector<unsigned char> bytes;
  bool ok = false;
  try {
    ok = cv::imencode(extension, image, bytes, parameters);
  } catch (const cv::Exception& e) {
    ThrowInputError(path, std::string("cannot encode image: ") + e.what());
  }
  if (!ok) ThrowInputError(path, "cannot encode image");
  return bytes;
}

}  // namespace

cv::Mat ReadImage(const std::string& path, const ImageExpectation& expected) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) {
    ThrowInputError(path, "image file is missing", "Check the path, or re-record the frame");
  }
  const std::string bytes = ReadFile(path);
  cv::Mat image;
  try {
    image = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data())),
                         cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    ThrowInputError(path, std::string("image cannot be decoded: ") + e.what());
  }
  if (image.empty()) {
    ThrowInputError(path, "image is unreadable or truncated (" + std::to_string(bytes.size()) + " bytes)",
                    "Re-record the frame or restore the file");
  }
  if ((expected.width > 0 && image.cols != expected.width) ||
      (expected.height > 0 && image.rows != expected.height)) {
    ThrowInputError(path,
                    "image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) + ", expected " +
                        std::to_string(expected.width) + "x" + std::to_string(expected.height),
                    "Every frame of a session must have the camera's size");
  }
  if (expected.bit_depth > 0 && BitDepth(image) != expected.bit_depth) {
    ThrowInputError(path,
                    "image has " + std::to_string(BitDepth(image)) + "-bit samples, expected " +
                        std::to_string(expected.bit_depth) + "-bit");
  }
  if (expected.channels > 0 && image.channels() != expected.channels) {
    ThrowInputError(path, "image has " + std::to_string(image.channels()) + " channels, expected " +
                              std::to_string(expected.channels));
  }
  return image;
}

void WritePng(const std::string& path, const cv::Mat& image) {
  STRIA_CHECK(!image.empty());
  STRIA_CHECK(image.depth() == CV_8U || image.depth() == CV_16U) << "PNG takes 8- or 16-bit images";
  const std::vector<unsigned char> bytes = Encode(path, ".png", image);
  WriteFileAtomic(path, std::string(bytes.begin(), bytes.end()));
}

void WriteFloatTiff(const std::string& path, const cv::Mat& image) {
  STRIA_CHECK(!image.empty());
  STRIA_CHECK(image.type() == CV_32FC1 || image.type() == CV_32FC3) << "type " << image.type();
  const std::vector<unsigned char> bytes = Encode(path, ".tiff", image, {cv::IMWRITE_TIFF_COMPRESSION, kTiffLzw});
  WriteFileAtomic(path, std::string(bytes.begin(), bytes.end()));
}

}  // namespace stria
