#pragma once
// Small geometric and hashing helpers used across intentloop, kept in one place.

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>

namespace intentloop {

/// An angle wrapped into (-pi, pi].
inline double wrap_angle_rad(double a) {
  const double d = std::remainder(a, 2.0 * std::numbers::pi);
  return d <= -std::numbers::pi ? d + 2.0 * std::numbers::pi : d;
}

/// The signed difference a - b, wrapped into (-pi, pi].
inline double angle_difference_rad(double a, double b) { return wrap_angle_rad(a - b); }

/// Distance from `p` to the segment from `a` to `b`.
inline double point_segment_distance_m(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double u = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + u * ab - p).norm();
}

/// splitmix64's finaliser: a well-mixed 64-bit hash of `x`.
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

}  // namespace intentloop
