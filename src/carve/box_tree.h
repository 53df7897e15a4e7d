// A bounding-box tree for exact nearest-primitive queries (points, triangles): the evaluation's point-to-mesh and
// point-to-point distances (src/carve/evaluate_model.h). No PCL: src/carve stays free of it.
//
// Built top-down: each node's primitives are split at the median of their box centres along the longest axis of
// the centres' bounds, down to leaves of at most `leaf_size` primitives. A query descends the nearer child first
// and prunes every node whose box lies farther than the best distance found so far, so its answer is exact (the
// primitive distance callback decides) and its cost grows with log(n) rather than with the search radius.
#pragma once

#include <functional>
#include <vector>

#include <Eigen/Core>

namespace stria {

class BoxTree {
 public:
  BoxTree() = default;
  // One axis-aligned box per primitive (lower[i] <= upper[i] componentwise); primitive i keeps index i.
  BoxTree(const std::vector<Eigen::Vector3d>& lower, const std::vector<Eigen::Vector3d>& upper, int leaf_size = 4);

  // The primitive nearest to `query` among those within `max_distance_mm`, or -1 when none is that near.
  // `squared_distance(i)` must return the exact squared distance from `query` to primitive i, which must lie
  // inside its box. On success *distance holds the distance (when not null). Thread-safe (const).
  int Nearest(const Eigen::Vector3d& query, double max_distance_mm,
              const std::function<double(int)>& squared_distance, double* distance = nullptr) const;

  int num_primitives() const { return static_cast<int>(order_.size()); }
  int num_nodes() const { return static_cast<int>(nodes_.size()); }

 private:
  struct Node {
    Eigen::Vector3d lower = Eigen::Vector3d::Zero(), upper = Eigen::Vector3d::Zero();
    int first = 0;  // leaf: first entry of order_; interior: index of the second child (the first is next)
    int count = 0;  // leaf: number of primitives (> 0); interior: 0
  };
  int Build(const std::vector<Eigen::Vector3d>& lower, const std::vector<Eigen::Vector3d>& upper,
            std::vector<Eigen::Vector3d>& centres, int begin, int end, int leaf_size);
  double BoxSquaredDistance(const Node& node, const Eigen::Vector3d& query) const;

  std::vector<Node> nodes_;
  std::vector<int> order_;  // primitive indices in leaf order
};

}  // namespace stria
