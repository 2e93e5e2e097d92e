#pragma once
// Small geometric and hashing helpers used across intentloop, kept in one place.

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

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

/// Resamples a polyline (at least two points) at uniform arc length so that
/// consecutive samples are at most `max_spacing_m` apart, both ends kept: calls
/// emit(arc_length_m, segment, point) for each sample in order, `segment` being
/// the index of the shape segment it lies on. `cumulative` is scratch space
/// (cumulative arc length per shape point), passed in so hot callers can reuse it.
template <class Emit>
void resample_uniform(const std::vector<Eigen::Vector2d>& shape, double max_spacing_m, std::vector<double>& cumulative, Emit&& emit) {
  cumulative.assign(shape.size(), 0.0);
  for (std::size_t i = 1; i < shape.size(); ++i) cumulative[i] = cumulative[i - 1] + (shape[i] - shape[i - 1]).norm();
  const double total = cumulative.back();
  const auto segments = static_cast<std::size_t>(std::max(1.0, std::ceil(total / max_spacing_m - 1e-9)));
  std::size_t seg = 0;
  for (std::size_t i = 0; i <= segments; ++i) {
    const double s = total * static_cast<double>(i) / static_cast<double>(segments);
    while (seg + 2 < shape.size() && cumulative[seg + 1] < s) ++seg;
    const double seg_len = cumulative[seg + 1] - cumulative[seg];
    const double t = seg_len > 0.0 ? std::clamp((s - cumulative[seg]) / seg_len, 0.0, 1.0) : 0.0;
    emit(s, seg, Eigen::Vector2d(shape[seg] + t * (shape[seg + 1] - shape[seg])));
  }
}

/// splitmix64's finaliser: a well-mixed 64-bit hash of `x`.
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

}  // namespace intentloop
