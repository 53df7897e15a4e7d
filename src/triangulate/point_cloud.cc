#include "triangulate/triangulate.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/file_util.h"

namespace stria {
namespace {

constexpr size_t kVertexBytes = 3 * sizeof(float) + 3 + sizeof(float);  // x y z, red green blue, confidence
constexpr int kSixteenToEightBitShift = 8;

using Rgb = std::array<uint8_t, 3>;

std::string PlyHeader(size_t num_vertices) {
  return "ply\n"
         "format binary_little_endian 1.0\n"
         "comment frame camera, units mm\n"
         "element vertex " + std::to_string(num_vertices) + "\n"
         "property float x\n"
         "property float y\n"
         "property float z\n"
         "property uchar red\n"
         "property uchar green\n"
         "property uchar blue\n"
         "property float confidence\n"
         "end_header\n";
}

// Writes `value` little-endian at `out` whatever the host's byte order; returns the next position.
char* PutFloat(char* out, float value) {
  uint32_t bits = 0;
  std::memcpy(&bits, &value, sizeof(bits));
  for (int byte = 0; byte < 4; ++byte) out[byte] = static_cast<char>((bits >> (8 * byte)) & 0xFF);
  return out + 4;
}

uint8_t ToEightBit(uint16_t value) { return static_cast<uint8_t>(value >> kSixteenToEightBitShift); }

Rgb ColourAt(const cv::Mat& colour, int row, int col) {
  switch (colour.type()) {
    case CV_8UC1: {
      const uint8_t grey = colour.at<uint8_t>(row, col);
      return {grey, grey, grey};
    }
    case CV_8UC3: {
      const cv::Vec3b bgr = colour.at<cv::Vec3b>(row, col);
      return {bgr[2], bgr[1], bgr[0]};
    }
    case CV_16UC1: {
      const uint8_t grey = ToEightBit(colour.at<uint16_t>(row, col));
      return {grey, grey, grey};
    }
    case CV_16UC3: {
      const cv::Vec3w bgr = colour.at<cv::Vec3w>(row, col);
      return {ToEightBit(bgr[2]), ToEightBit(bgr[1]), ToEightBit(bgr[0])};
    }
    default: return {255, 255, 255};
  }
}

bool IsPoint(const cv::Vec3f& point) {
  return std::isfinite(point[0]) && std::isfinite(point[1]) && std::isfinite(point[2]);
}

}  // namespace

void WriteCloudPly(const std::string& path, const DepthResult& result, const cv::Mat& colour) {
  STRIA_CHECK(result.points.type() == CV_32FC3) << "result.points must be CV_32FC3";
  STRIA_CHECK(result.confidence.empty() ||
              (result.confidence.type() == CV_32FC1 && result.confidence.size() == result.points.size()));
  if (!colour.empty()) {
    STRIA_CHECK(colour.size() == result.points.size()) << "the colour image must have the camera's size";
    STRIA_CHECK(colour.type() == CV_8UC1 || colour.type() == CV_8UC3 || colour.type() == CV_16UC1 ||
                colour.type() == CV_16UC3)
        << "unsupported colour image type " << colour.type();
  }
  size_t num_vertices = 0;
  for (int row = 0; row < result.points.rows; ++row) {
    const cv::Vec3f* points = result.points.ptr<cv::Vec3f>(row);
    for (int col = 0; col < result.points.cols; ++col) num_vertices += IsPoint(points[col]) ? 1 : 0;
  }
  const std::string header = PlyHeader(num_vertices);
  std::string bytes(header.size() + num_vertices * kVertexBytes, '\0');
  std::memcpy(bytes.data(), header.data(), header.size());
  char* out = bytes.data() + header.size();
  for (int row = 0; row < result.points.rows; ++row) {
    const cv::Vec3f* points = result.points.ptr<cv::Vec3f>(row);
    const float* confidence = result.confidence.empty() ? nullptr : result.confidence.ptr<float>(row);
    for (int col = 0; col < result.points.cols; ++col) {
      if (!IsPoint(points[col])) continue;
      for (int axis = 0; axis < 3; ++axis) out = PutFloat(out, points[col][axis]);
      const Rgb rgb = colour.empty() ? Rgb{255, 255, 255} : ColourAt(colour, row, col);
      for (const uint8_t channel : rgb) *out++ = static_cast<char>(channel);
      out = PutFloat(out, confidence != nullptr ? confidence[col] : 1.0f);
    }
  }
  WriteFileAtomic(path, bytes);
}

}  // namespace stria
