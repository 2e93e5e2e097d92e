#include "sim/ego/closed_loop_metrics.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <stdexcept>

#include "bridge/metrics/motion_metrics.hpp"
#include "common/math_util.hpp"

namespace intentloop {

const char* to_string(CollisionKind kind) {
  switch (kind) {
    case CollisionKind::ego_stopped: return "ego_stopped";
    case CollisionKind::stopped_track: return "stopped_track";
    case CollisionKind::active_front: return "active_front";
    case CollisionKind::active_lateral: return "active_lateral";
    case CollisionKind::active_rear: return "active_rear";
  }
  return "?";
}

namespace {

bool overlap(const EgoStep& e, const OtherStep& o) {
  return boxes_overlap(e, o);
}

// The other's centre in the ego's frame: x forward, y left.
Eigen::Vector2d in_ego_frame(const EgoStep& e, const Eigen::Vector2d& p) {
  const Eigen::Vector2d d = p - e.centre_m;
  const double c = std::cos(e.heading_rad), s = std::sin(e.heading_rad);
  return {c * d.x() + s * d.y(), -s * d.x() + c * d.y()};
}

Collision classify(const EgoStep& e, const OtherStep& o, const ClosedLoopThresholds& t) {
  Collision c;
  c.time_s = e.time_s;
  c.agent = o.id;
  c.agent_class = o.agent_class;
  c.ego_speed_mps = e.speed_mps;
  const Eigen::Vector2d rel = in_ego_frame(e, o.centre_m);
  if (e.speed_mps < t.stopped_speed_mps) c.kind = CollisionKind::ego_stopped;
  else if (o.speed_mps < t.stopped_speed_mps) c.kind = CollisionKind::stopped_track;
  else if (rel.x() >= 0.5 * e.length_m) c.kind = CollisionKind::active_front;
  else if (rel.x() <= -0.5 * e.length_m) c.kind = CollisionKind::active_rear;
  else c.kind = CollisionKind::active_lateral;
  c.at_fault = c.kind == CollisionKind::stopped_track || c.kind == CollisionKind::active_front ||
               (c.kind == CollisionKind::active_lateral && e.changing_lane);
  // A moving agent that had to yield to the ego and came into it is at fault itself.
  if (o.yields_to_ego && (c.kind == CollisionKind::active_front || c.kind == CollisionKind::active_lateral)) {
    c.at_fault = false;
    c.other_had_to_yield = true;
  }
  return c;
}

}  // namespace

std::vector<Collision> find_collisions(const std::vector<EgoStep>& ego, const std::vector<std::vector<OtherStep>>& others,
                                       const ClosedLoopThresholds& t) {
  std::vector<Collision> out;
  std::map<std::string, bool> seen;
  for (std::size_t i = 0; i < ego.size() && i < others.size(); ++i) {
    for (const OtherStep& o : others[i]) {
      if (seen.contains(o.id) || !overlap(ego[i], o)) continue;
      seen[o.id] = true;
      out.push_back(classify(ego[i], o, t));
    }
  }
  return out;
}

std::optional<double> time_to_collision_s(const EgoStep& ego, const std::vector<OtherStep>& others, const ClosedLoopThresholds& t) {
  if (ego.speed_mps < t.stopped_speed_mps) return std::nullopt;
  const Eigen::Vector2d ego_dir(std::cos(ego.heading_rad), std::sin(ego.heading_rad));
  const int steps = static_cast<int>(std::lround(t.ttc_horizon_s / kStepLength_s));
  std::optional<double> first;
  for (const OtherStep& o : others) {
    const Eigen::Vector2d rel = in_ego_frame(ego, o.centre_m);
    const bool ahead = rel.x() > 0.5 * ego.length_m, beside = std::abs(rel.x()) <= 0.5 * ego.length_m;
    if (!ahead && !(beside && ego.changing_lane)) continue;
    if (overlap(ego, o)) continue;  // already a collision, not a time to one
    const Eigen::Vector2d o_vel = o.speed_mps * Eigen::Vector2d(std::cos(o.heading_rad), std::sin(o.heading_rad));
    for (int k = 1; k <= steps; ++k) {
      const double dt = k * kStepLength_s;
      if (first && dt >= *first) break;
      EgoStep e = ego;
      e.centre_m += ego.speed_mps * dt * ego_dir;
      OtherStep moved = o;
      moved.centre_m += dt * o_vel;
      if (overlap(e, moved)) {
        first = dt;
        break;
      }
    }
  }
  return first;
}

namespace {

// The least-squares polynomial (order `poly`) through y[first .. first+window)
// at sample offsets 0 .. window-1; returns its `deriv`-th derivative at offset `at`.
double fit_derivative(const std::vector<double>& y, std::size_t first, int window, int poly, int deriv, double at) {
  Eigen::MatrixXd a(window, poly + 1);
  Eigen::VectorXd b(window);
  for (int i = 0; i < window; ++i) {
    for (int j = 0; j <= poly; ++j) a(i, j) = std::pow(static_cast<double>(i), j);
    b(i) = y[first + static_cast<std::size_t>(i)];
  }
  const Eigen::VectorXd c = a.colPivHouseholderQr().solve(b);
  double value = 0.0;
  for (int j = deriv; j <= poly; ++j) {
    double factor = 1.0;
    for (int m = 0; m < deriv; ++m) factor *= j - m;
    value += c(j) * factor * std::pow(at, j - deriv);
  }
  return value;
}

}  // namespace

std::vector<double> savitzky_golay(const std::vector<double>& y, int window, int poly, int deriv, double delta) {
  const int n = static_cast<int>(y.size());
  window = std::min(window, n);
  if (poly >= window) {
    throw std::invalid_argument("savitzky_golay: polynomial order " + std::to_string(poly) + " needs a window above it, got " +
                                std::to_string(window));
  }
  const int half = window / 2;
  // scipy's even window starts one sample later and is read between its middle two samples.
  const bool even = window % 2 == 0;
  const double centre = even ? half - 0.5 : half;
  const double scale = std::pow(delta, -deriv);
  std::vector<double> out(y.size());
  for (int i = 0; i < n; ++i) {
    double v = 0.0;
    if (i < half) v = fit_derivative(y, 0, window, poly, deriv, i);
    else if (i >= n - half) v = fit_derivative(y, static_cast<std::size_t>(n - window), window, poly, deriv, i - (n - window));
    else v = fit_derivative(y, static_cast<std::size_t>(i - half + (even ? 1 : 0)), window, poly, deriv, centre);
    out[static_cast<std::size_t>(i)] = v * scale;
  }
  return out;
}

ComfortResult comfort_of(const std::vector<EgoStep>& ego, const ClosedLoopThresholds& t) {
  ComfortResult r;
  const std::size_t n = ego.size();
  if (n < 5) return r;
  const double dt = kStepLength_s;
  // The state's acceleration: the speed change that led to each step (SUMO sets the commanded speed exactly).
  std::vector<double> accel(n, 0.0), heading(n, ego.front().heading_rad);
  for (std::size_t i = 1; i < n; ++i) {
    accel[i] = (ego[i].speed_mps - ego[i - 1].speed_mps) / dt;
    heading[i] = heading[i - 1] + angle_difference_rad(ego[i].heading_rad, ego[i - 1].heading_rad);  // unwrapped
  }
  accel[0] = accel[1];
  const std::vector<double> lon = savitzky_golay(accel, t.accel_window, t.accel_poly, 0, dt);
  const std::vector<double> lon_jerk = savitzky_golay(lon, t.jerk_window, t.jerk_poly, 1, dt);
  const std::vector<double> yaw_rate = savitzky_golay(heading, t.yaw_rate_window, t.yaw_rate_poly, 1, dt);
  const std::vector<double> yaw_accel = savitzky_golay(heading, t.yaw_accel_window, t.yaw_accel_poly, 2, dt);
  std::vector<double> lat(n), magnitude(n);
  for (std::size_t i = 0; i < n; ++i) {
    lat[i] = ego[i].speed_mps * yaw_rate[i];
    magnitude[i] = std::hypot(lon[i], lat[i]);
  }
  const std::vector<double> jerk = savitzky_golay(magnitude, t.jerk_window, t.jerk_poly, 1, dt);
  r.min_lon_accel_mps2 = *std::min_element(lon.begin(), lon.end());
  r.max_lon_accel_mps2 = *std::max_element(lon.begin(), lon.end());
  for (std::size_t i = 0; i < n; ++i) {
    r.max_abs_lat_accel_mps2 = std::max(r.max_abs_lat_accel_mps2, std::abs(lat[i]));
    r.max_abs_yaw_rate_rps = std::max(r.max_abs_yaw_rate_rps, std::abs(yaw_rate[i]));
    r.max_abs_yaw_accel_rps2 = std::max(r.max_abs_yaw_accel_rps2, std::abs(yaw_accel[i]));
    r.max_abs_lon_jerk_mps3 = std::max(r.max_abs_lon_jerk_mps3, std::abs(lon_jerk[i]));
    r.max_abs_jerk_mps3 = std::max(r.max_abs_jerk_mps3, std::abs(jerk[i]));
  }
  auto check = [&](const char* name, double value, double bound, bool below) {
    if (!r.comfortable || (below ? value >= bound : value <= bound)) return;
    std::ostringstream s;
    s << name << ' ' << value << (below ? " < " : " > ") << bound;
    r.comfortable = false;
    r.worst = s.str();
  };
  check("lon_accel", r.min_lon_accel_mps2, t.min_lon_accel_mps2, true);
  check("lon_accel", r.max_lon_accel_mps2, t.max_lon_accel_mps2, false);
  check("lat_accel", r.max_abs_lat_accel_mps2, t.max_lat_accel_mps2, false);
  check("yaw_rate", r.max_abs_yaw_rate_rps, t.max_yaw_rate_rps, false);
  check("yaw_accel", r.max_abs_yaw_accel_rps2, t.max_yaw_accel_rps2, false);
  check("lon_jerk", r.max_abs_lon_jerk_mps3, t.max_lon_jerk_mps3, false);
  check("jerk", r.max_abs_jerk_mps3, t.max_jerk_mps3, false);
  return r;
}

Liveness liveness_of(const std::vector<LivenessTick>& ticks, const ClosedLoopThresholds& t) {
  Liveness out;
  double junction_since = -1.0, pair_since = -1.0, last_seen_s = -1.0;
  std::string pair_agent;
  for (std::size_t i = 0; i < ticks.size(); ++i) {
    const LivenessTick& k = ticks[i];
    const double dt = i + 1 < ticks.size() ? ticks[i + 1].time_s - k.time_s : kStepLength_s;
    const bool standing = k.speed_mps < t.standing_speed_mps;
    if (standing && k.way_free) out.standing_free_s += dt;
    // A standstill inside one junction.
    const bool in_junction = standing && !k.junction.empty();
    if (in_junction && (junction_since < 0.0 || ticks[i - 1].junction != k.junction)) junction_since = k.time_s;
    if (!in_junction) junction_since = -1.0;
    if (in_junction && k.time_s + dt - junction_since > out.longest_junction_standstill_s) {
      out.longest_junction_standstill_s = k.time_s + dt - junction_since;
      out.longest_standstill_junction = k.junction;
    }
    // The ego and the agent it brakes for, both standing; a planner that
    // flickers between braking for it and not (within deadlock_gap_s) still waits for it.
    const bool seen = standing && !k.braking_for.empty() && k.braking_for_speed_mps < t.standing_speed_mps;
    if (seen && k.braking_for == pair_agent) last_seen_s = k.time_s;
    const bool waiting = standing && k.braking_for.empty() && pair_since >= 0.0 && k.time_s - last_seen_s <= t.deadlock_gap_s + 1e-9;
    const bool pair = seen || waiting;
    if (seen && (pair_since < 0.0 || k.braking_for != pair_agent)) {
      pair_since = last_seen_s = k.time_s;
      pair_agent = k.braking_for;
    }
    if (!pair) pair_since = -1.0;
    // Its length runs to the last tick that braked for the agent (a trailing gap does not count).
    if (seen && k.time_s + dt - pair_since >= t.deadlock_s - 1e-9) {
      if (out.deadlocks.empty() || out.deadlocks.back().start_s != pair_since) out.deadlocks.push_back({pair_since, 0.0, pair_agent, k.junction});
      out.deadlocks.back().end_s = k.time_s + dt;
    }
  }
  return out;
}

int count_hard_brakes(const std::vector<EgoStep>& ego, const ClosedLoopThresholds& t) {
  int count = 0;
  bool braking = false;
  for (std::size_t i = 1; i < ego.size(); ++i) {
    const double accel = (ego[i].speed_mps - ego[i - 1].speed_mps) / kStepLength_s;
    const bool hard = accel < -t.hard_brake_mps2;
    if (hard && !braking) ++count;
    braking = hard;
  }
  return count;
}

double speed_limit_compliance(const std::vector<EgoStep>& ego, const ClosedLoopThresholds& t) {
  if (ego.empty()) return 1.0;
  double over = 0.0;
  for (const EgoStep& e : ego) over += std::max(0.0, e.speed_mps - e.speed_limit_mps);
  return std::clamp(1.0 - over / static_cast<double>(ego.size()) / t.over_speed_reference_mps, 0.0, 1.0);
}

double driving_direction_compliance(const std::vector<EgoStep>& ego, const ClosedLoopThresholds& t) {
  const auto window = static_cast<std::size_t>(std::lround(t.wrong_way_window_s / kStepLength_s));
  // Progress along the lane's direction, step by step; the worst backwards sum over a window.
  std::vector<double> along(ego.size(), 0.0);
  for (std::size_t i = 1; i < ego.size(); ++i) {
    const Eigen::Vector2d lane_dir(std::cos(ego[i].lane_heading_rad), std::sin(ego[i].lane_heading_rad));
    along[i] = along[i - 1] + (ego[i].centre_m - ego[i - 1].centre_m).dot(lane_dir);
  }
  double worst_back_m = 0.0;
  for (std::size_t i = window; i < ego.size(); ++i) worst_back_m = std::max(worst_back_m, along[i - window] - along[i]);
  return worst_back_m > t.wrong_way_zero_m ? 0.0 : worst_back_m > t.wrong_way_half_m ? 0.5 : 1.0;
}

bool conflict_happened(const ConflictBrake& brake, const std::vector<std::optional<OtherStep>>& future, const PlannerParams& p) {
  const BoxSize ego = margined(brake.ego.length_m, brake.ego.width_m, p);
  for (std::size_t k = 0; k < brake.plan.size() && k < future.size(); ++k) {
    if (!future[k]) continue;
    const OtherStep& o = *future[k];
    const PlannedPose& e = brake.plan[k];
    const BoxSize other = margined(o.length_m, o.width_m, p);
    if (boxes_overlap(e.centre_m, e.heading_rad, ego.length_m, ego.width_m, o.centre_m, o.heading_rad, other.length_m, other.width_m)) {
      return true;
    }
  }
  return false;
}

ClosedLoopScore combine_score(const ClosedLoopScore& parts) {
  ClosedLoopScore s = parts;
  const double multipliers = s.no_at_fault_collisions * s.drivable_area * s.driving_direction * s.making_progress;
  s.score = multipliers * (5.0 * s.ttc_within_bound + 5.0 * s.progress + 4.0 * s.speed_limit + 2.0 * s.comfort) / 16.0;
  return s;
}

double ego_progress(double ego_m, double reference_m, const ClosedLoopThresholds& t) {
  if (reference_m < t.min_reference_progress_m) return 1.0;
  return std::clamp(ego_m / reference_m, 0.0, 1.0);
}

ClosedLoopScore with_progress(ClosedLoopScore parts, double progress, const ClosedLoopThresholds& t) {
  parts.progress = progress;
  parts.making_progress = progress >= t.min_progress_ratio ? 1.0 : 0.0;
  return combine_score(parts);
}

}  // namespace intentloop
