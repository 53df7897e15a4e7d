// The evaluation's exact distance queries against brute force, and the false-colour error map against known
// distances (error_map.h).
#include "carve/evaluate_model.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "carve/box_tree.h"
#include "carve/error_map.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/test_util.h"

namespace stria {
namespace {

// Random triangles (sizes from slivers to 8 mm) and queries on, near and far from them: the tree's nearest
// triangle and distance equal the brute-force minimum over all triangles, and queries beyond the cap find none.
TEST(TriangleIndex, MatchesBruteForce) {
  std::uniform_real_distribution<double> uniform(-20, 20), size(0.01, 8);
  TriangleMesh mesh;
  for (int f = 0; f < 600; ++f) {
    const Eigen::Vector3d centre(uniform(TestRng()), uniform(TestRng()), uniform(TestRng()));
    const double s = size(TestRng());
    for (int k = 0; k < 3; ++k) {
      mesh.vertices.push_back(centre + s / 20 * Eigen::Vector3d(uniform(TestRng()), uniform(TestRng()),
                                                                uniform(TestRng())));
    }
    mesh.faces.emplace_back(3 * f, 3 * f + 1, 3 * f + 2);
  }
  // One degenerate (collinear) triangle too.
  mesh.vertices.insert(mesh.vertices.end(), {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(2, 2, 2)});
  mesh.faces.emplace_back(1800, 1801, 1802);
  const TriangleIndex index(mesh);
  int found = 0, none = 0;
  for (int q = 0; q < 2000; ++q) {
    const Eigen::Vector3d query = Eigen::Vector3d(uniform(TestRng()), uniform(TestRng()), uniform(TestRng())) * 1.6;
    double best = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3i& f : mesh.faces) {
      const Eigen::Vector3d& a = mesh.vertices[static_cast<size_t>(f[0])];
      const Eigen::Vector3d& b = mesh.vertices[static_cast<size_t>(f[1])];
      const Eigen::Vector3d& c = mesh.vertices[static_cast<size_t>(f[2])];
      best = std::min(best, (ClosestPointOnTriangle(query, a, b, c) - query).norm());
    }
    const double cap = 3.0;
    Eigen::Vector3d closest;
    double distance = -1;
    const int triangle = index.Nearest(query, cap, &closest, &distance);
    if (best <= cap) {
      ASSERT_GE(triangle, 0);
      EXPECT_DOUBLE_EQ(distance, best);
      EXPECT_NEAR((closest - query).norm(), best, 1e-12);
      EXPECT_DOUBLE_EQ(index.Distance(query, cap), best);
      ++found;
    } else {
      EXPECT_EQ(triangle, -1);
      EXPECT_EQ(index.Distance(query, cap), -1.0);
      ++none;
    }
    // Without a meaningful cap every query finds the true nearest triangle.
    EXPECT_DOUBLE_EQ(index.Distance(query, 1e6), best);
  }
  // Both branches were exercised.
  EXPECT_GT(found, 200);
  EXPECT_GT(none, 200);
}

// The closest point of a triangle in each of its seven Voronoi regions (three corners, three edges, the face).
// The observed / unobserved split follows the flags given for TruthSamples: truth is two parallel 20 mm squares
// (z = 0 and z = 10), the model has the first exactly and the second 1 mm off; with the z = 0 samples flagged
// observed, the observed figures are 0 and the unobserved 1 mm (flags in another sample order would mix them).
TEST(EvaluateModel, SplitsByTheFlagsOfTruthSamples) {
  auto squares = [](double second_z) {
    TriangleMesh mesh;
    for (const double z : {0.0, second_z}) {
      const int base = static_cast<int>(mesh.vertices.size());
      for (const auto& [x, y] : {std::pair{0.0, 0.0}, {20.0, 0.0}, {20.0, 20.0}, {0.0, 20.0}}) {
        mesh.vertices.emplace_back(x, y, z);
      }
      mesh.faces.emplace_back(base, base + 1, base + 2);
      mesh.faces.emplace_back(base, base + 2, base + 3);
    }
    return mesh;
  };
  const TriangleMesh truth = squares(10), model = squares(11);
  ModelEvaluationOptions options;
  options.sample_spacing_mm = 0.5;
  std::vector<uint8_t> observed;
  for (const Eigen::Vector3d& sample : TruthSamples(truth, options)) observed.push_back(sample.z() < 5);
  const ModelMetrics m = EvaluateModel(model, truth, observed, options);
  EXPECT_NEAR(m.completeness_observed.mean_mm, 0.0, 1e-9);
  EXPECT_NEAR(m.completeness_unobserved.mean_mm, 1.0, 1e-9);
  EXPECT_NEAR(m.accuracy_observed.mean_mm, 0.0, 1e-9);
  EXPECT_NEAR(m.accuracy_unobserved.mean_mm, 1.0, 1e-9);
  EXPECT_NEAR(static_cast<double>(m.truth_observed_samples), 1600.0, 80.0);  // half of 2 x 400 mm² / 0.25 mm²
}

TEST(ClosestPointOnTriangle, EachRegion) {
  const Eigen::Vector3d a(0, 0, 0), b(4, 0, 0), c(0, 4, 0);
  const auto closest = [&](double x, double y, double z) { return ClosestPointOnTriangle({x, y, z}, a, b, c); };
  EXPECT_TRUE(closest(-1, -1, 2).isApprox(a));
  EXPECT_TRUE(closest(6, -1, -2).isApprox(b));
  EXPECT_TRUE(closest(-1, 6, 1).isApprox(c));
  EXPECT_TRUE(closest(2, -3, 1).isApprox(Eigen::Vector3d(2, 0, 0)));
  EXPECT_TRUE(closest(-3, 2, 1).isApprox(Eigen::Vector3d(0, 2, 0)));
  EXPECT_TRUE(closest(3, 3, 5).isApprox(Eigen::Vector3d(2, 2, 0)));
  EXPECT_TRUE(closest(1, 1, -7).isApprox(Eigen::Vector3d(1, 1, 0)));
  // A degenerate triangle gives its nearest corner.
  EXPECT_TRUE(ClosestPointOnTriangle({5, 5, 5}, a, a, a).isApprox(a));
}

// The scale's anchors, and that a larger distance never looks bluer: along the scale, red - blue never falls and
// distances 1/400 of the full scale apart never share a colour.
TEST(ErrorColour, AnchorsAndOrder) {
  using Rgb = std::array<uint8_t, 3>;
  EXPECT_EQ(ErrorColour(0.0, 1.0), (Rgb{0, 0, 255}));
  EXPECT_EQ(ErrorColour(0.25, 1.0), (Rgb{0, 255, 255}));
  EXPECT_EQ(ErrorColour(0.5, 1.0), (Rgb{0, 255, 0}));
  EXPECT_EQ(ErrorColour(0.75, 1.0), (Rgb{255, 255, 0}));
  EXPECT_EQ(ErrorColour(1.0, 1.0), (Rgb{255, 0, 0}));
  EXPECT_EQ(ErrorColour(7.0, 1.0), (Rgb{255, 0, 0}));
  EXPECT_EQ(ErrorColour(0.1, 0.4), ErrorColour(0.25, 1.0));  // the scale follows full_scale_mm
  int previous_order = -1000;
  Rgb previous{};
  for (int n = 0; n <= 400; ++n) {
    const Rgb colour = ErrorColour(n / 400.0, 1.0);
    const int order = colour[0] - colour[2] + (colour[2] == 255 ? colour[1] - 255 : 0) +
                      (colour[0] == 255 ? 255 - colour[1] : 0);
    EXPECT_GT(order, previous_order) << n;
    if (n > 0) {
      EXPECT_NE(colour, previous) << n;
    }
    previous_order = order;
    previous = colour;
  }
}

// A model whose every vertex has a known distance to the truth: a 40 mm square at z = 0 as the truth, the model a
// grid over its middle raised to z = h(x, y) in [0, 1.2] mm, so each vertex's distance is its height. The map's
// distances, colours, the PLY's bytes and the rendered top view all follow those heights.
TEST(ErrorMap, ColoursFollowTheDistances) {
  TriangleMesh truth;
  truth.vertices = {{-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0}};
  truth.faces = {{0, 1, 2}, {0, 2, 3}};
  TriangleMesh model;
  const int n = 41;
  const auto height = [](double x, double y) { return 0.6 + 0.6 * std::sin(x / 3) * std::cos(y / 5); };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const double x = -10 + 20.0 * i / (n - 1), y = -10 + 20.0 * j / (n - 1);
      model.vertices.emplace_back(x, y, height(x, y));
    }
  }
  for (int j = 0; j + 1 < n; ++j) {
    for (int i = 0; i + 1 < n; ++i) {
      const int a = j * n + i;
      model.faces.emplace_back(a, a + 1, a + n + 1);
      model.faces.emplace_back(a, a + n + 1, a + n);
    }
  }
  ErrorMapOptions options;
  options.full_scale_mm = 1.0;
  options.view_size_px = 200;
  const ErrorMap map = ComputeErrorMap(model, truth, options);
  ASSERT_EQ(map.vertex_distance_mm.size(), model.vertices.size());
  for (size_t v = 0; v < model.vertices.size(); ++v) {
    EXPECT_NEAR(map.vertex_distance_mm[v], model.vertices[v].z(), 1e-12);
    EXPECT_EQ(map.vertex_colour[v], ErrorColour(model.vertices[v].z(), 1.0));
  }
  // The PLY holds, per vertex, x y z (float), red green blue, error_mm (float), in that order.
  const std::string folder = MakeTestFolder();
  const std::vector<std::string> written = WriteErrorPictures(folder + "/error", model, map, {0, 0, 1}, options);
  ASSERT_EQ(written.size(), 6u);
  const std::string bytes = ReadFile(folder + "/error.ply");
  const size_t body = bytes.find("end_header\n");
  ASSERT_NE(body, std::string::npos);
  EXPECT_NE(bytes.find("property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float error_mm"),
            std::string::npos);
  EXPECT_EQ(ReadMesh(folder + "/error.ply").faces.size(), model.faces.size());
  for (size_t v = 0; v < model.vertices.size(); ++v) {
    const char* record = bytes.data() + body + 11 + 19 * v;
    float z = 0, error = 0;
    std::memcpy(&z, record + 8, 4);
    std::memcpy(&error, record + 15, 4);
    EXPECT_FLOAT_EQ(z, static_cast<float>(model.vertices[v].z()));
    EXPECT_FLOAT_EQ(error, static_cast<float>(map.vertex_distance_mm[v]));
    for (int k = 0; k < 3; ++k) EXPECT_EQ(static_cast<uint8_t>(record[12 + k]), map.vertex_colour[v][static_cast<size_t>(k)]);
  }
  // The top view (looking down -z, image up = +y): a pixel over a point of the grid shows that point's colour,
  // shaded (the surface is nearly flat, so the shade is near 1: compare hue by the ratio of red to blue).
  const cv::Mat top = RenderErrorView(model, map, {0, 0, -1}, {0, 1, 0}, 200);
  const int bar = std::max(24, 200 / 16), draw = 200 - bar;
  const double scale = 0.92 * draw / 20.0;
  int checked = 0;
  for (double x = -8; x <= 8; x += 2) {
    for (double y = -8; y <= 8; y += 2) {
      // Looking down -z with up +y, right is (-z) x y = +x.
      const int px = static_cast<int>(x * scale + 100), py = static_cast<int>(draw / 2.0 - y * scale);
      const cv::Vec3b pixel = top.at<cv::Vec3b>(py, px);
      const std::array<uint8_t, 3> expected = ErrorColour(height(x, y), 1.0);
      // Within the colour change across the pixel (the slope is at most 0.2 mm/mm, a pixel 0.11 mm) and the shade.
      const double brightest = std::max({pixel[0], pixel[1], pixel[2]});
      ASSERT_GT(brightest, 0) << x << " " << y;
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(pixel[2 - k] / brightest * 255,
                    expected[static_cast<size_t>(k)] / static_cast<double>(std::max({expected[0], expected[1], expected[2]})) * 255,
                    30) << x << " " << y << " channel " << k;
      }
      ++checked;
    }
  }
  EXPECT_EQ(checked, 81);
  // Outside the model the view is white.
  EXPECT_EQ(top.at<cv::Vec3b>(2, 2), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(InputErrorText([&] {
              ErrorMapOptions bad;
              bad.full_scale_mm = 0;
              ComputeErrorMap(model, truth, bad);
            }).rfind("ErrorMapOptions", 0),
            0u);
}

}  // namespace
}  // namespace stria
