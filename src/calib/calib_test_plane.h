// Test support for the plane checks (calibrate_plane_accuracy_test, calibrate_plane_render_test; not part of the
// library): the simulated rig's default `plane` scene (500 mm out, tilted 15 deg about y and 5 deg about x: it
// fills both images) rendered once with the Gray code, decoded (sub-pixel), and triangulated with any calibration.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Core>

#include "decode/gray_decode.h"
#include "geometry/fit.h"
#include "pattern/gray_code.h"
#include "sim/sim_rig.h"
#include "triangulate/triangulate.h"

namespace stria {

struct PlaneScan {
  RigCalibration truth;
  CodeMap codes;
  double decoder_error_px = 0;  // RMS per coordinate of the decoded (u, v) against the exact ones (within 1 px)
};

// The plane rendered on the simulated rig scaled by `scale` (1 % sensor noise, supersampling 2, noise seed 5).
inline PlaneScan ScanPlane(double scale) {
  PlaneScan scan;
  scan.truth = ScaledSimCalibration(scale);
  SimRigOptions options;
  options.rig = scan.truth;
  options.scene.name = "plane";
  options.seed = 5;
  const SimRig rig(options);
  GrayCodeOptions code;
  code.projector_width = scan.truth.projector.width;
  code.projector_height = scan.truth.projector.height;
  const std::vector<GrayFrame> frames = GrayCodeFrames(code);
  std::vector<cv::Mat> images;
  for (size_t i = 0; i < frames.size(); ++i) {
    images.push_back(rig.Render(RenderGrayFrame(code, frames[i]), static_cast<int>(i)));
  }
  scan.codes = DecodeGray(code, images);
  double sum2 = 0;
  int count = 0;
  for (int y = 0; y < scan.codes.u.rows; ++y) {
    for (int x = 0; x < scan.codes.u.cols; ++x) {
      const double du = static_cast<double>(scan.codes.u.at<float>(y, x) - rig.truth().u.at<float>(y, x));
      const double dv = static_cast<double>(scan.codes.v.at<float>(y, x) - rig.truth().v.at<float>(y, x));
      if (!std::isfinite(du) || !std::isfinite(dv) || std::abs(du) > 1 || std::abs(dv) > 1) continue;
      sum2 += du * du + dv * dv;
      count += 2;
    }
  }
  scan.decoder_error_px = std::sqrt(sum2 / std::max(count, 1));
  return scan;
}

// Triangulates `codes` with `calibration` (Triangulate, defaults) and fits one plane to every point (FitPlane).
inline PlaneFit FitScan(const RigCalibration& calibration, const CodeMap& codes) {
  const DepthResult depth = Triangulate(calibration, codes);
  std::vector<Eigen::Vector3d> points;
  for (int y = 0; y < depth.points.rows; ++y) {
    for (int x = 0; x < depth.points.cols; ++x) {
      const cv::Vec3f p = depth.points.at<cv::Vec3f>(y, x);
      if (std::isfinite(p[2])) points.emplace_back(p[0], p[1], p[2]);
    }
  }
  return FitPlane(points);
}

}  // namespace stria
