#include "carve/box_tree.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <utility>

#include "util/error.h"

namespace stria {

BoxTree::BoxTree(const std::vector<Eigen::Vector3d>& lower, const std::vector<Eigen::Vector3d>& upper,
                 int leaf_size) {
  STRIA_CHECK_EQ(lower.size(), upper.size());
  STRIA_CHECK_GT(leaf_size, 0);
  order_.resize(lower.size());
  std::iota(order_.begin(), order_.end(), 0);
  if (order_.empty()) return;
  std::vector<Eigen::Vector3d> centres(lower.size());
  for (size_t i = 0; i < lower.size(); ++i) centres[i] = (lower[i] + upper[i]) / 2;
  nodes_.reserve(2 * (lower.size() / static_cast<size_t>(leaf_size) + 1));
  Build(lower, upper, centres, 0, static_cast<int>(order_.size()), leaf_size);
}

int BoxTree::Build(const std::vector<Eigen::Vector3d>& lower, const std::vector<Eigen::Vector3d>& upper,
                   std::vector<Eigen::Vector3d>& centres, int begin, int end, int leaf_size) {
  const int index = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  Eigen::Vector3d lo = lower[static_cast<size_t>(order_[static_cast<size_t>(begin)])];
  Eigen::Vector3d hi = upper[static_cast<size_t>(order_[static_cast<size_t>(begin)])];
  Eigen::Vector3d centre_lo = centres[static_cast<size_t>(order_[static_cast<size_t>(begin)])], centre_hi = centre_lo;
  for (int n = begin + 1; n < end; ++n) {
    const size_t i = static_cast<size_t>(order_[static_cast<size_t>(n)]);
    lo = lo.cwiseMin(lower[i]);
    hi = hi.cwiseMax(upper[i]);
    centre_lo = centre_lo.cwiseMin(centres[i]);
    centre_hi = centre_hi.cwiseMax(centres[i]);
  }
  nodes_[static_cast<size_t>(index)].lower = lo;
  nodes_[static_cast<size_t>(index)].upper = hi;
  if (end - begin <= leaf_size) {
    nodes_[static_cast<size_t>(index)].first = begin;
    nodes_[static_cast<size_t>(index)].count = end - begin;
    return index;
  }
  int axis = 0;
  (centre_hi - centre_lo).maxCoeff(&axis);
  const int middle = begin + (end - begin) / 2;
  std::nth_element(order_.begin() + begin, order_.begin() + middle, order_.begin() + end, [&](int a, int b) {
    return centres[static_cast<size_t>(a)][axis] < centres[static_cast<size_t>(b)][axis];
  });
  Build(lower, upper, centres, begin, middle, leaf_size);
  const int second = Build(lower, upper, centres, middle, end, leaf_size);
  nodes_[static_cast<size_t>(index)].first = second;
  nodes_[static_cast<size_t>(index)].count = 0;
  return index;
}

double BoxTree::BoxSquaredDistance(const Node& node, const Eigen::Vector3d& query) const {
  const Eigen::Vector3d outside =
      (node.lower - query).cwiseMax(Eigen::Vector3d::Zero()) + (query - node.upper).cwiseMax(Eigen::Vector3d::Zero());
  return outside.squaredNorm();
}

int BoxTree::Nearest(const Eigen::Vector3d& query, double max_distance_mm,
                     const std::function<double(int)>& squared_distance, double* distance) const {
  if (nodes_.empty()) return -1;
  double best2 = max_distance_mm * max_distance_mm;
  int best = -1;
  // Depth-first, nearer child first; the stack holds (node, its box's squared distance).
  std::pair<int, double> stack[128];
  int size = 0;
  const double root2 = BoxSquaredDistance(nodes_[0], query);
  if (root2 > best2) return -1;
  stack[size++] = {0, root2};
  while (size > 0) {
    const auto [index, box2] = stack[--size];
    if (box2 > best2) continue;
    const Node& node = nodes_[static_cast<size_t>(index)];
    if (node.count > 0) {
      for (int n = node.first; n < node.first + node.count; ++n) {
        const int primitive = order_[static_cast<size_t>(n)];
        const double d2 = squared_distance(primitive);
        if (d2 <= best2) {
          best2 = d2;
          best = primitive;
        }
      }
      continue;
    }
    const int left = index + 1, right = node.first;
    const double left2 = BoxSquaredDistance(nodes_[static_cast<size_t>(left)], query);
    const double right2 = BoxSquaredDistance(nodes_[static_cast<size_t>(right)], query);
    // A median split of n primitives is at most ceil(log2 n) + 1 deep: 128 entries hold any tree that fits in
    // memory (each level pushes at most one pending sibling).
    STRIA_CHECK_LT(size, 126);
    if (left2 <= right2) {
      if (right2 <= best2) stack[size++] = {right, right2};
      if (left2 <= best2) stack[size++] = {left, left2};
    } else {
      if (left2 <= best2) stack[size++] = {left, left2};
      if (right2 <= best2) stack[size++] = {right, right2};
    }
  }
  if (best >= 0 && distance) *distance = std::sqrt(best2);
  return best;
}

}  // namespace stria
