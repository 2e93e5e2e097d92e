#include "sim/maneuver.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "predictor/lane_graph.hpp"

namespace intentloop {

std::optional<std::vector<Pose>> drive_path(const std::vector<Eigen::Vector2d>& path, double start_speed_mps,
                                            double cruise_speed_mps, double end_speed_mps, const KinematicLimits& limits,
                                            double step_s) {
  const std::size_t n = path.size();
  if (n < 3 || !(step_s > 0.0)) return std::nullopt;
  std::vector<double> s(n, 0.0), heading(n, 0.0), cap(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) s[i] = s[i - 1] + (path[i] - path[i - 1]).norm();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d d = path[std::min(i + 1, n - 1)] - path[i == 0 ? 0 : i - 1];
    heading[i] = std::atan2(d.y(), d.x());
  }
  const double cruise = std::min(cruise_speed_mps, limits.max_speed_mps);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t a = i == 0 ? 0 : i - 1, b = std::min(i + 1, n - 1);
    const double ds = s[b] - s[a];
    const double curvature = ds > 0.0 ? std::abs(angle_difference_rad(heading[b], heading[a])) / ds : 0.0;
    if (curvature > 1.0 / limits.min_turn_radius_m + 1e-6) return std::nullopt;
    double v = cruise;
    if (curvature > 1e-9) {
      v = std::min({v, std::sqrt(limits.max_lateral_accel_mps2 / curvature), limits.max_yaw_rate_rad_s / curvature});
    }
    cap[i] = v;
  }
  // The start speed is given; the path must let the vehicle keep it at first.
  if (start_speed_mps > cap[0] + 1e-6) return std::nullopt;
  std::vector<double> v(cap);
  v[0] = start_speed_mps;
  for (std::size_t i = 1; i < n; ++i) {
    v[i] = std::min(v[i], std::sqrt(v[i - 1] * v[i - 1] + 2.0 * limits.max_accel_mps2 * (s[i] - s[i - 1])));
  }
  v[n - 1] = std::min(v[n - 1], std::max(0.0, end_speed_mps));
  for (std::size_t i = n - 1; i-- > 0;) {
    v[i] = std::min(v[i], std::sqrt(v[i + 1] * v[i + 1] + 2.0 * limits.max_decel_mps2 * (s[i + 1] - s[i])));
  }
  if (v[0] < start_speed_mps - 1e-6) return std::nullopt;  // not enough room to slow down
  // Constant acceleration between path points (v^2 linear in s): the time at
  // each point, then the pose at each multiple of the step.
  std::vector<double> t(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) {
    const double mean = 0.5 * (v[i - 1] + v[i]);
    if (mean <= 1e-9) return std::nullopt;  // stopped before the end
    t[i] = t[i - 1] + (s[i] - s[i - 1]) / mean;
  }
  std::vector<Pose> poses;
  std::size_t i = 0;
  for (int k = 1;; ++k) {
    const double tk = std::min(k * step_s, t[n - 1]);
    while (i + 2 < n && t[i + 1] < tk) ++i;
    const double dt = tk - t[i], ds = s[i + 1] - s[i];
    const double accel = ds > 0.0 ? (v[i + 1] * v[i + 1] - v[i] * v[i]) / (2.0 * ds) : 0.0;
    const double along = std::clamp(v[i] * dt + 0.5 * accel * dt * dt, 0.0, ds);
    const double f = ds > 0.0 ? along / ds : 0.0;
    Pose p;
    p.centre_m = path[i] + f * (path[i + 1] - path[i]);
    // Interpolated between the points' tangents, so the heading turns smoothly
    // rather than in steps of whole path segments.
    p.heading_rad = wrap_angle_rad(heading[i] + f * angle_difference_rad(heading[i + 1], heading[i]));
    p.speed_mps = std::max(0.0, v[i] + accel * dt);
    poses.push_back(p);
    if (tk >= t[n - 1]) break;
  }
  return poses;
}

std::vector<Eigen::Vector2d> uturn_path(const Eigen::Vector2d& start_m, double heading_rad, double lead_in_m,
                                        double lateral_offset_m, double lead_out_m) {
  const Eigen::Vector2d forward(std::cos(heading_rad), std::sin(heading_rad));
  const Eigen::Vector2d left(-forward.y(), forward.x());
  std::vector<Eigen::Vector2d> points;
  for (double x = 0.0; x < lead_in_m; x += kPathSpacing_m) points.push_back(start_m + x * forward);
  const double radius = 0.5 * lateral_offset_m;
  const Eigen::Vector2d turn_start = start_m + lead_in_m * forward;
  const Eigen::Vector2d centre = turn_start + radius * left;
  const int arc_points = std::max(8, static_cast<int>(std::ceil(std::numbers::pi * radius / kPathSpacing_m)));
  for (int k = 0; k < arc_points; ++k) {
    const double a = std::numbers::pi * k / arc_points;  // swept angle
    points.push_back(centre - radius * (std::cos(a) * left) + radius * std::sin(a) * forward);
  }
  const Eigen::Vector2d turn_end = turn_start + lateral_offset_m * left;
  for (double x = 0.0; x <= lead_out_m + 1e-9; x += kPathSpacing_m) points.push_back(turn_end - x * forward);
  return points;
}

std::vector<Eigen::Vector2d> offset_path(const std::vector<Eigen::Vector2d>& reference, double start_offset_m,
                                         const std::vector<OffsetStretch>& stretches) {
  double total = 0.0;
  for (const auto& st : stretches) total += st.length_m;
  std::vector<Eigen::Vector2d> points;
  // Walk the reference once, emitting a point every kPathSpacing_m.
  double seg_start_s = 0.0, stretch_start_s = 0.0, from_offset = start_offset_m;
  std::size_t seg = 0, stretch = 0;
  for (double s = 0.0; s <= total + 1e-9; s += kPathSpacing_m) {
    while (seg + 1 < reference.size() && seg_start_s + (reference[seg + 1] - reference[seg]).norm() < s) {
      seg_start_s += (reference[seg + 1] - reference[seg]).norm();
      ++seg;
    }
    if (seg + 1 >= reference.size()) return {};
    while (stretch + 1 < stretches.size() && s > stretch_start_s + stretches[stretch].length_m) {
      from_offset = stretches[stretch].offset_m;
      stretch_start_s += stretches[stretch].length_m;
      ++stretch;
    }
    const OffsetStretch& st = stretches[stretch];
    const double u = st.length_m > 0.0 ? std::clamp((s - stretch_start_s) / st.length_m, 0.0, 1.0) : 1.0;
    // Smootherstep: slope and curvature are zero at both ends of a stretch, so
    // the yaw rate rises and falls without jumps.
    const double blend = u * u * u * (u * (6.0 * u - 15.0) + 10.0);
    const double offset = from_offset + (st.offset_m - from_offset) * blend;
    const Eigen::Vector2d d = reference[seg + 1] - reference[seg];
    const double len = d.norm();
    const Eigen::Vector2d dir = d / len;
    const Eigen::Vector2d left(-dir.y(), dir.x());
    points.push_back(reference[seg] + (s - seg_start_s) * dir + offset * left);
  }
  return points;
}

double offset_stretch_length_m(double offset_m, double speed_mps, double max_lateral_accel_mps2) {
  // Smootherstep's largest second derivative is 10 / sqrt(3) * d / L^2.
  const double bare = speed_mps * std::sqrt(10.0 / std::sqrt(3.0) * std::abs(offset_m) / max_lateral_accel_mps2);
  return std::max(8.0, 1.15 * bare);
}

}  // namespace intentloop
