#include "sim/traffic/maneuver.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "predictor/map/lane_graph.hpp"

namespace intentloop {

namespace {

// A path's arc length, tangent heading and curvature at each point.
struct PathGeometry {
  std::vector<double> s, heading, curvature;
};

PathGeometry geometry_of(const std::vector<Eigen::Vector2d>& path) {
  const std::size_t n = path.size();
  PathGeometry g{std::vector<double>(n, 0.0), std::vector<double>(n, 0.0), std::vector<double>(n, 0.0)};
  for (std::size_t i = 1; i < n; ++i) g.s[i] = g.s[i - 1] + (path[i] - path[i - 1]).norm();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d d = path[std::min(i + 1, n - 1)] - path[i == 0 ? 0 : i - 1];
    g.heading[i] = std::atan2(d.y(), d.x());
  }
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t a = i == 0 ? 0 : i - 1, b = std::min(i + 1, n - 1);
    const double ds = g.s[b] - g.s[a];
    g.curvature[i] = ds > 0.0 ? std::abs(angle_difference_rad(g.heading[b], g.heading[a])) / ds : 0.0;
  }
  return g;
}

// The speed cap at each point: cruise, lateral acceleration, yaw rate and yaw
// acceleration (at constant speed, yaw acceleration = v^2 dkappa/ds), less
// `margin_mps` where they bind (never below a crawl).
std::vector<double> speed_caps(const PathGeometry& g, double cruise_mps, const KinematicLimits& k, double margin_mps) {
  const std::size_t n = g.s.size();
  std::vector<double> cap(n, cruise_mps);
  for (std::size_t i = 0; i < n; ++i) {
    const double kappa = g.curvature[i];
    double v = cruise_mps;
    if (kappa > 1e-9) v = std::min({v, std::sqrt(k.max_lateral_accel_mps2 / kappa), k.max_yaw_rate_rad_s / kappa});
    const std::size_t a = i == 0 ? 0 : i - 1, b = std::min(i + 1, n - 1);
    const double ds = g.s[b] - g.s[a];
    const double dkappa = ds > 0.0 ? std::abs(g.curvature[b] - g.curvature[a]) / ds : 0.0;
    if (dkappa > 1e-9) v = std::min(v, std::sqrt(k.max_yaw_accel_rad_s2 / dkappa));
    cap[i] = v < cruise_mps ? std::max(0.3 * v, v - margin_mps) : v;
  }
  return cap;
}

// Speeds at the path's points: the caps, then acceleration forwards and
// deceleration backwards. nullopt when the start speed cannot be kept.
std::optional<std::vector<double>> point_speeds(const PathGeometry& g, std::vector<double> v, double start_mps, double end_mps,
                                                const KinematicLimits& k) {
  const std::size_t n = v.size();
  if (start_mps > v[0] + 1e-6) return std::nullopt;
  v[0] = start_mps;
  for (std::size_t i = 1; i < n; ++i) v[i] = std::min(v[i], std::sqrt(v[i - 1] * v[i - 1] + 2.0 * k.max_accel_mps2 * (g.s[i] - g.s[i - 1])));
  v[n - 1] = std::min(v[n - 1], std::max(0.0, end_mps));
  for (std::size_t i = n - 1; i-- > 0;) v[i] = std::min(v[i], std::sqrt(v[i + 1] * v[i + 1] + 2.0 * k.max_decel_mps2 * (g.s[i + 1] - g.s[i])));
  if (v[0] < start_mps - 1e-6) return std::nullopt;  // not enough room to slow down
  return v;
}

// The speed at each step of the point speeds (constant acceleration between
// points, v^2 linear in s), until the path's end.
std::optional<std::vector<double>> step_speeds(const PathGeometry& g, const std::vector<double>& v, double step_s) {
  const std::size_t n = v.size();
  std::vector<double> t(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) {
    const double mean = 0.5 * (v[i - 1] + v[i]);
    if (mean <= 1e-9) return std::nullopt;  // stopped before the end
    t[i] = t[i - 1] + (g.s[i] - g.s[i - 1]) / mean;
  }
  std::vector<double> out = {v[0]};
  std::size_t i = 0;
  for (int k = 1;; ++k) {
    const double tk = std::min(k * step_s, t[n - 1]);
    while (i + 2 < n && t[i + 1] < tk) ++i;
    const double ds = g.s[i + 1] - g.s[i];
    const double accel = ds > 0.0 ? (v[i + 1] * v[i + 1] - v[i] * v[i]) / (2.0 * ds) : 0.0;
    out.push_back(std::max(0.0, v[i] + accel * (tk - t[i])));
    if (tk >= t[n - 1]) break;
  }
  return out;
}

// Steps a stop may take to brake off the speed its smoothing left over.
constexpr int kMaxStopSteps = 100;
constexpr double kStoppedSpeed_mps = 1e-3;

// The step speeds with their accelerations averaged over a window long enough
// that a change from full deceleration to full acceleration keeps to the jerk
// limit; the acceleration before the start is `start_accel_mps2`.
std::vector<double> jerk_limited(const std::vector<double>& v, double start_accel_mps2, const KinematicLimits& k, double step_s) {
  const double span = std::max(k.max_accel_mps2 + k.max_decel_mps2, std::abs(start_accel_mps2) + k.max_decel_mps2);
  const int window = std::max(1, static_cast<int>(std::ceil(span / (k.max_jerk_mps3 * step_s))));
  const int steps = static_cast<int>(v.size()) - 1;
  auto accel_at = [&](int j) {
    if (j < 1) return start_accel_mps2;
    if (j > steps) return 0.0;  // after the path: as it ends
    return (v[static_cast<std::size_t>(j)] - v[static_cast<std::size_t>(j - 1)]) / step_s;
  };
  // Centred, so the speed changes when the profile's does, with rounded
  // corners; then rate-limited from the acceleration before the start, which
  // the average alone would not join without a jolt.
  const int half = window / 2;
  std::vector<double> out = {v[0]};
  double accel = start_accel_mps2;
  const double max_change = k.max_jerk_mps3 * step_s;
  for (int j = 1; j <= steps + half + 1; ++j) {
    double sum = 0.0;
    for (int w = -half; w < window - half; ++w) sum += accel_at(j + w);
    accel += std::clamp(sum / window - accel, -max_change, max_change);
    out.push_back(std::max(0.0, out.back() + accel * step_s));
  }
  // A stop whose rate-limited braking left speed over: brake on so that
  // speed and deceleration reach zero together, the speed after the step
  // being the one that braking ramped off at the jerk limit stops from
  // (v + a dt = a^2 / 2j).
  if (v.back() <= 1e-9) {
    const double ramp = k.max_jerk_mps3 * step_s;
    for (int j = 0; j < kMaxStopSteps && out.back() > kStoppedSpeed_mps; ++j) {
      const double wanted = ramp - std::sqrt(ramp * ramp + 2.0 * k.max_jerk_mps3 * out.back());
      accel += std::clamp(wanted - accel, -max_change, max_change);
      out.push_back(std::max(0.0, out.back() + accel * step_s));
    }
    if (out.back() > 0.0) out.push_back(0.0);
  }
  return out;
}

// How far a stop may roll past its path's end while the smoothed braking ends.
constexpr double kStopOverrun_m = 1.0;

// Poses along the path at the given step speeds, until the path's end (or a
// stop within 1 m of it); nullopt when a speed exceeds its cap, the end is
// reached faster than `end_mps`, or the vehicle stops short.
std::optional<std::vector<Pose>> poses_at(const std::vector<Eigen::Vector2d>& path, const PathGeometry& g,
                                          const std::vector<double>& cap, const std::vector<double>& v, double end_mps,
                                          double step_s) {
  const std::size_t n = path.size();
  std::vector<Pose> poses;
  double s = 0.0;
  std::size_t i = 0;
  for (std::size_t k = 1; k < v.size(); ++k) {
    // As SUMO integrates (Euler: a step moves by its new speed), so that the
    // motion joins SUMO's own without a jolt at the hand-over and hand-back.
    s += v[k] * step_s;
    while (i + 2 < n && g.s[i + 1] < s) ++i;
    const double ds = g.s[i + 1] - g.s[i];
    // The last step runs on past the end along the final segment rather than
    // stopping short, so the motion keeps its speed to the hand-back.
    const double f = ds > 0.0 ? std::max(0.0, (s - g.s[i]) / ds) : 0.0;
    if (v[k] > std::min(cap[i], cap[i + 1]) * 1.02 + 0.05) return std::nullopt;
    Pose p;
    p.centre_m = path[i] + f * (path[i + 1] - path[i]);
    // Interpolated between the points' tangents, so the heading turns smoothly
    // rather than in steps of whole path segments.
    p.heading_rad = wrap_angle_rad(g.heading[i] + std::min(f, 1.0) * angle_difference_rad(g.heading[i + 1], g.heading[i]));
    p.speed_mps = v[k];
    poses.push_back(p);
    if (s >= g.s[n - 1] - 1e-9) {
      // A stop: the smoothing spreads the last braking past the end, so the
      // vehicle rolls on along the final segment until it stands, rather than
      // being held at the end with speed left (a jolt of jerk).
      if (end_mps <= 0.0 && v[k] > 1e-6) {
        if (s - g.s[n - 1] > kStopOverrun_m) return std::nullopt;
        continue;
      }
      if (v[k] > end_mps + 0.3) return std::nullopt;
      return poses;
    }
    if (v[k] <= 1e-6 && g.s[n - 1] - s < 1.0) return poses;  // stopped at the end, near enough
  }
  return std::nullopt;  // stopped short of the end
}

}  // namespace

std::optional<std::vector<Pose>> drive_path(const std::vector<Eigen::Vector2d>& path, double start_speed_mps,
                                            double cruise_speed_mps, double end_speed_mps, const KinematicLimits& limits,
                                            double step_s, double start_accel_mps2) {
  if (path.size() < 3 || !(step_s > 0.0)) return std::nullopt;
  const PathGeometry g = geometry_of(path);
  for (double kappa : g.curvature) {
    if (kappa > 1.0 / limits.min_turn_radius_m + 1e-6) return std::nullopt;
  }
  const double cruise = std::min(cruise_speed_mps, limits.max_speed_mps);
  // Smoothing rounds the corners of the speed profile: where braking ends at a
  // cap, the smoothed speed stays above it by up to a * T / 8 (T the window).
  // Caps lowered by that much leave room.
  const double window_s = (limits.max_accel_mps2 + limits.max_decel_mps2) / limits.max_jerk_mps3;
  const double overshoot_mps = std::max(limits.max_accel_mps2, limits.max_decel_mps2) * window_s / 8.0;
  const std::vector<double> limit_caps = speed_caps(g, cruise, limits, 0.0);  // what the drive is judged by
  for (double margin : {0.0, overshoot_mps, 1.5 * overshoot_mps, 2.0 * overshoot_mps}) {
    const std::vector<double> cap = margin > 0.0 ? speed_caps(g, cruise, limits, margin) : limit_caps;
    const auto v = point_speeds(g, cap, start_speed_mps, end_speed_mps, limits);
    if (!v) continue;
    const auto steps = step_speeds(g, *v, step_s);
    if (!steps) return std::nullopt;
    const std::vector<double> smooth = jerk_limited(*steps, start_accel_mps2, limits, step_s);
    if (auto poses = poses_at(path, g, limit_caps, smooth, std::max(0.0, end_speed_mps), step_s)) {
      return poses;
    }
  }
  return std::nullopt;
}

double max_curvature_per_m(const std::vector<Eigen::Vector2d>& path) {
  if (path.size() < 3) return 0.0;
  const PathGeometry g = geometry_of(path);
  return *std::max_element(g.curvature.begin(), g.curvature.end());
}

namespace {

// The left turn of `turn_rad` with the clothoid-arc-clothoid curvature
// profile (peak `kappa`, transitions `transition_m`), integrated from the
// origin heading +x in steps of kPathSpacing_m.
std::vector<Eigen::Vector2d> clothoid_turn(double kappa, double transition_m, double turn_rad) {
  const double arc_m = turn_rad / kappa - transition_m;  // the transitions turn kappa * transition_m together
  const double total_m = 2.0 * transition_m + arc_m;
  const int n = std::max(8, static_cast<int>(std::ceil(total_m / kPathSpacing_m)));
  const double ds = total_m / n;
  auto curvature = [&](double s) {
    if (s < transition_m) return kappa * s / transition_m;
    if (s > transition_m + arc_m) return kappa * (total_m - s) / transition_m;
    return kappa;
  };
  std::vector<Eigen::Vector2d> points = {Eigen::Vector2d::Zero()};
  double heading = 0.0;
  for (int i = 0; i < n; ++i) {
    // Midpoint rule on each small step: heading at the step's middle.
    const double mid = heading + 0.5 * ds * curvature((i + 0.25) * ds);
    points.push_back(points.back() + ds * Eigen::Vector2d(std::cos(mid), std::sin(mid)));
    heading += ds * curvature((i + 0.5) * ds);
  }
  return points;
}

}  // namespace

std::vector<Eigen::Vector2d> uturn_path(const Eigen::Vector2d& start_m, double heading_rad, double lead_in_m,
                                        double lateral_offset_m, double lead_out_m, double transition_m) {
  const Eigen::Vector2d forward(std::cos(heading_rad), std::sin(heading_rad));
  const Eigen::Vector2d left(-forward.y(), forward.x());
  // The peak curvature that ends the turn `lateral_offset_m` to the left: the
  // offset shrinks as the curvature grows, so bisect.
  const double turn = std::numbers::pi;
  const double transition = std::max(transition_m, 1e-9);
  double kappa = 2.0 / lateral_offset_m;  // a half circle
  if (transition_m > 0.0) {
    // The turn ends further left the smaller its curvature: bisect for the
    // offset, up to the curvature at which the transitions alone turn 180 degrees.
    double lo = 1e-4, hi = turn / transition;
    for (int it = 0; it < 60 && hi - lo > 1e-10; ++it) {
      const double mid = 0.5 * (lo + hi);
      (clothoid_turn(mid, transition, turn).back().y() > lateral_offset_m ? lo : hi) = mid;
    }
    kappa = 0.5 * (lo + hi);
  }
  const std::vector<Eigen::Vector2d> turn_shape = clothoid_turn(kappa, transition, turn);
  if (std::abs(turn_shape.back().y() - lateral_offset_m) > 0.05) return {};
  std::vector<Eigen::Vector2d> points;
  for (double x = 0.0; x < lead_in_m; x += kPathSpacing_m) points.push_back(start_m + x * forward);
  const Eigen::Vector2d turn_start = start_m + lead_in_m * forward;
  for (const Eigen::Vector2d& q : turn_shape) points.push_back(turn_start + q.x() * forward + q.y() * left);
  const Eigen::Vector2d turn_end = points.back();
  for (double x = kPathSpacing_m; x <= lead_out_m + 1e-9; x += kPathSpacing_m) points.push_back(turn_end - x * forward);
  return points;
}

namespace {

// The polyline resampled every 0.5 m and averaged over 4 m: a lane's small
// vertex kinks become gentle arcs, so a path offset from it has no jumps of
// curvature (and of yaw rate) at them. The first point stays where it is.
std::vector<Eigen::Vector2d> rounded(const std::vector<Eigen::Vector2d>& line) {
  constexpr double kSpacing_m = 0.5;
  constexpr int kHalfWindow = 4;
  std::vector<Eigen::Vector2d> even = {line.front()};
  double carried = 0.0;
  for (std::size_t i = 1; i < line.size(); ++i) {
    const Eigen::Vector2d d = line[i] - line[i - 1];
    const double len = d.norm();
    double at = kSpacing_m - carried;
    for (; at <= len; at += kSpacing_m) even.push_back(line[i - 1] + (at / len) * d);
    carried = len - (at - kSpacing_m);
  }
  const int n = static_cast<int>(even.size());
  std::vector<Eigen::Vector2d> out(even.size());
  for (int i = 0; i < n; ++i) {
    const int half = std::min({kHalfWindow, i, n - 1 - i});  // shrinks at the ends, so they stay put
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    for (int j = i - half; j <= i + half; ++j) sum += even[static_cast<std::size_t>(j)];
    out[static_cast<std::size_t>(i)] = sum / (2 * half + 1);
  }
  return out;
}

}  // namespace

std::vector<Eigen::Vector2d> offset_path(const std::vector<Eigen::Vector2d>& reference_in, double start_offset_m,
                                         const std::vector<OffsetStretch>& stretches) {
  if (reference_in.size() < 2) return {};
  const std::vector<Eigen::Vector2d> reference = rounded(reference_in);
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
