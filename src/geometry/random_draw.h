// Random vectors from a seeded engine, drawn in a fixed order. A call's arguments are evaluated in an unspecified
// order, and GCC and Clang choose differently, so Eigen::Vector2d(d(rng), d(rng)) is another vector for the same
// seed under another compiler. These draw the last coordinate first (the order GCC gave such arguments, in which
// the project's seeded figures were measured) and return the coordinates in their usual order.
#pragma once

#include <Eigen/Core>

namespace stria {

template <typename Distribution, typename Engine>
Eigen::Matrix<typename Distribution::result_type, 2, 1> DrawVector2(Distribution& distribution, Engine& rng) {
  const auto y = distribution(rng);
  const auto x = distribution(rng);
  return {x, y};
}

template <typename Distribution, typename Engine>
Eigen::Matrix<typename Distribution::result_type, 3, 1> DrawVector3(Distribution& distribution, Engine& rng) {
  const auto z = distribution(rng);
  const auto y = distribution(rng);
  const auto x = distribution(rng);
  return {x, y, z};
}

}  // namespace stria
