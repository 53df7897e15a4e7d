// False-colour error pictures of a model (issue 6, item 4): every vertex of the model coloured by its exact
// distance to the true surface, written as a PLY with vertex colours (any mesh viewer shows it: MeshLab,
// CloudCompare, Open3D) and as PNG views rendered along the turntable frame's axes.
//
// The colour scale runs blue (0) -> cyan -> green (half the full scale) -> yellow -> red (the full scale and
// beyond), piecewise linear in the distance, so equal colours mean equal distances and a redder colour always
// means a larger one.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geometry/mesh.h"

namespace stria {

struct ErrorMapOptions {
  double full_scale_mm = 1.0;     // red from this distance up
  double max_distance_mm = 20;    // distances are searched this far (farther vertices get it, and red)
  int view_size_px = 800;         // the rendered views are square, this many pixels
  std::string Check() const;
};

// The colour (red, green, blue) of a distance on the scale above; NaN or negative is a caller bug.
std::array<uint8_t, 3> ErrorColour(double distance_mm, double full_scale_mm);

struct ErrorMap {
  std::vector<double> vertex_distance_mm;          // per model vertex, exact distance to the truth (capped)
  std::vector<std::array<uint8_t, 3>> vertex_colour;  // ErrorColour of each
  double full_scale_mm = 0;
};

// The distance of every model vertex to the truth's surface and its colour. The truth must have faces.
ErrorMap ComputeErrorMap(const TriangleMesh& model, const TriangleMesh& truth, const ErrorMapOptions& options);

// Writes the model with vertex colours as a binary little-endian PLY (x y z float, red green blue uchar, and
// a float property "error_mm" with the distance), atomically; the header's comments give the scale.
void WriteErrorMapPly(const std::string& path, const TriangleMesh& model, const ErrorMap& map);

// An orthographic view of the coloured model looking along `view_direction` (turntable frame; the image's up is
// the component of `up` orthogonal to it): a z-buffer of its triangles with colours interpolated and a Lambert
// shade, on a white background, with a colour bar of the scale along the bottom. CV_8UC3 (BGR), size x size.
cv::Mat RenderErrorView(const TriangleMesh& model, const ErrorMap& map, const Eigen::Vector3d& view_direction,
                        const Eigen::Vector3d& up, int size_px);

// Writes <prefix>.ply and five views: <prefix>_view<k>.png for k = 0..3 looking horizontally at the model from
// four sides 90 degrees apart about `up` (the turntable axis), and <prefix>_top.png looking down along -up.
// Returns the paths written. Throws InputError when a file cannot be written.
std::vector<std::string> WriteErrorPictures(const std::string& prefix, const TriangleMesh& model,
                                            const ErrorMap& map, const Eigen::Vector3d& up,
                                            const ErrorMapOptions& options);

}  // namespace stria
