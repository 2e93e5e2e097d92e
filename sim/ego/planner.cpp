#include "sim/ego/planner.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "bridge/metrics/motion_metrics.hpp"
#include "common/math_util.hpp"
#include "sim/traffic/corner_speed.hpp"

namespace intentloop {

EgoPath::EgoPath(std::vector<Point> points) : points_(std::move(points)) {
  if (points_.size() < 2) throw std::invalid_argument("ego path: needs at least two points, got " + std::to_string(points_.size()));
  for (std::size_t i = 1; i < points_.size(); ++i) {
    if (!(points_[i].s_m > points_[i - 1].s_m)) {
      throw std::invalid_argument("ego path: arc length does not increase at point " + std::to_string(i));
    }
  }
}

std::pair<Eigen::Vector2d, double> EgoPath::pose_at(double s_m) const {
  const auto after = std::upper_bound(points_.begin(), points_.end(), s_m, [](double s, const Point& p) { return s < p.s_m; });
  const std::size_t i = std::clamp<std::size_t>(static_cast<std::size_t>(after - points_.begin()), 1, points_.size() - 1);
  const Point& a = points_[i - 1];
  const Point& b = points_[i];
  const Eigen::Vector2d d = b.xy - a.xy;
  const double u = (s_m - a.s_m) / (b.s_m - a.s_m);  // beyond either end: extrapolated along the end segment
  return {a.xy + u * d, std::atan2(d.y(), d.x())};
}

const EgoPath::Point& EgoPath::point_at(double s_m) const {
  const auto after = std::upper_bound(points_.begin(), points_.end(), s_m, [](double s, const Point& p) { return s < p.s_m; });
  return after == points_.begin() ? points_.front() : *std::prev(after);
}

double EgoPath::room_at(double s_m, double offset_m) const {
  const Point& at = point_at(s_m);
  return offset_m > 0.0 ? at.left_room_m : at.right_room_m;
}

double EgoPath::speed_limit_at(double s_m) const { return point_at(s_m).speed_limit_mps; }

double idm_accel_mps2(const PlannerParams& p, double speed_mps, double desired_mps, const std::optional<Obstacle>& obstacle) {
  const double v = std::max(0.0, speed_mps);
  const double free = desired_mps > 0.0 ? 1.0 - std::pow(v / desired_mps, p.accel_exponent) : -1.0;
  double interaction = 0.0;
  if (obstacle) {
    const double dv = v - obstacle->speed_mps;
    const double wanted_gap_m =
        p.min_gap_m + std::max(0.0, v * p.time_headway_s + v * dv / (2.0 * std::sqrt(p.max_accel_mps2 * p.comfortable_decel_mps2)));
    const double gap_m = std::max(obstacle->gap_m, 0.01);  // at or past the obstacle: brake as hard as IDM says
    interaction = (wanted_gap_m / gap_m) * (wanted_gap_m / gap_m);
  }
  return p.max_accel_mps2 * (free - interaction);
}

double stop_accel_mps2(const PlannerParams& p, double speed_mps, double distance_m) {
  if (speed_mps <= 0.0) return 0.0;
  if (distance_m <= 0.0) return -p.max_decel_mps2;
  return std::max(-p.max_decel_mps2, -speed_mps * speed_mps / (2.0 * distance_m));
}

std::vector<PlannedPose> plan_poses(const EgoPath& path, const EgoKinematics& ego, double accel_mps2, const PlannerParams& p) {
  const int steps = std::clamp(static_cast<int>(std::lround(p.horizon_s / kStepLength_s)), 1, kFutureSteps);
  std::vector<PlannedPose> plan;
  plan.reserve(static_cast<std::size_t>(steps));
  double s = 0.0, v = ego.speed_mps;
  for (int k = 0; k < steps; ++k) {
    double v_next = std::max(0.0, v + accel_mps2 * kStepLength_s);
    if (accel_mps2 > 0.0) v_next = std::min(v_next, std::max(v, p.speed_limit_factor * path.speed_limit_at(s)));
    s += 0.5 * (v + v_next) * kStepLength_s;
    v = v_next;
    const auto [xy, heading] = path.pose_at(s);
    plan.push_back({xy, heading, s, v});
  }
  return plan;
}

const char* to_string(PlannerKind k) { return k == PlannerKind::pdm ? "pdm" : "conflict-stop"; }

double mode_heading_rad(const Trajectory& mode, int k, double standing) {
  const auto i = static_cast<std::size_t>(k);
  const Eigen::Vector2d d = i + 1 < mode.xy.size() ? mode.xy[i + 1] - mode.xy[i] : mode.xy[i] - mode.xy[i - 1];
  return d.norm() > 0.005 ? std::atan2(d.y(), d.x()) : standing;
}

BoxSize margined(double length_m, double width_m, const PlannerParams& p) {
  const double lateral_m = p.kind == PlannerKind::pdm ? p.lateral_margin_m : p.conflict_margin_m;
  return {length_m + 2.0 * p.conflict_margin_m, width_m + 2.0 * lateral_m};
}

int first_box_meeting(const std::vector<PlannedPose>& plan, int last_step, BoxSize ego, double agent_heading_rad,
                      const Trajectory& mode, BoxSize agent, MeetingRule rule) {
  const double reach_m = 0.5 * (std::hypot(ego.length_m, ego.width_m) + std::hypot(agent.length_m, agent.width_m));
  double heading = agent_heading_rad;
  for (int k = 0; k <= last_step && k < static_cast<int>(plan.size()); ++k) {
    const Eigen::Vector2d& xy = mode.xy[static_cast<std::size_t>(k)];
    heading = mode_heading_rad(mode, k, heading);
    const PlannedPose& e = plan[static_cast<std::size_t>(k)];
    if (rule.skip_standing_ego && e.speed_mps < kStandingEgoSpeed_mps) continue;
    if ((xy - e.centre_m).norm() > reach_m) continue;
    if ((xy - e.centre_m).dot(Eigen::Vector2d(std::cos(e.heading_rad), std::sin(e.heading_rad))) <= rule.min_ahead_m) continue;
    if (boxes_overlap(e.centre_m, e.heading_rad, ego.length_m, ego.width_m, xy, heading, agent.length_m, agent.width_m)) return k;
  }
  return -1;
}

std::optional<Conflict> first_conflict(const std::vector<PlannedPose>& plan, const EgoKinematics& ego,
                                       const std::vector<PredictedAgent>& agents, const PlannerParams& p) {
  const BoxSize ego_box = margined(ego.length_m, ego.width_m, p);
  std::optional<Conflict> first;
  for (const PredictedAgent& a : agents) {
    const BoxSize box = margined(a.length_m, a.width_m, p);
    for (const Trajectory& mode : a.prediction.modes) {
      if (mode.score < p.p_min) continue;
      const int last = first ? first->step : static_cast<int>(plan.size()) - 1;  // only an earlier one can win
      const int k = first_box_meeting(plan, last, ego_box, a.heading_rad, mode, box, MeetingRule{});
      if (k >= 0 && (!first || k < first->step)) {
        first = Conflict{a.id, k, plan[static_cast<std::size_t>(k)].s_m, mode.score};
      }
    }
  }
  return first;
}

namespace {

// The speed now that still slows at the comfortable deceleration to the
// speed of every corner of the path ahead, and keeps to the one the ego's
// body is in (SUMO moves the ego along lanes at the speed it is given, so it
// would take a junction's bend at the limit).
double corner_capped_speed_mps(const EgoPath& path, double desired_mps, const PlannerParams& p) {
  std::vector<Eigen::Vector2d> shape;
  shape.reserve(path.points().size());
  for (const EgoPath::Point& q : path.points()) shape.push_back(q.xy);
  CornerSpeedOptions corners;
  corners.max_lateral_accel_mps2 = p.corner_lateral_accel_mps2;
  double cap = desired_mps;
  for (const Corner& c : slow_corners(shape, desired_mps, corners)) {
    const double s_m = path.points().front().s_m + c.arc_length_m;
    if (s_m <= -corners.body_length_m) continue;  // behind the whole body
    cap = std::min(cap, s_m <= 0.0 ? c.speed_mps : std::sqrt(c.speed_mps * c.speed_mps + 2.0 * p.comfortable_decel_mps2 * s_m));
  }
  return cap;
}

}  // namespace

double desired_speed_mps(const EgoPath& path, const PlannerParams& p) {
  // A lower limit ahead (a turn's internal lane) caps the speed now at what
  // still slows to it with the comfortable deceleration.
  double desired = p.speed_limit_factor * path.speed_limit_at(0.0);
  for (const EgoPath::Point& q : path.points()) {
    if (q.s_m <= 0.0) continue;
    const double limit = p.speed_limit_factor * q.speed_limit_mps;
    desired = std::min(desired, std::sqrt(limit * limit + 2.0 * p.comfortable_decel_mps2 * q.s_m));
  }
  if (p.corner_lateral_accel_mps2 > 0.0) desired = corner_capped_speed_mps(path, desired, p);
  return desired;
}

EgoCommand plan_tick(const EgoPath& path, const EgoKinematics& ego, const std::optional<Obstacle>& obstacle,
                     const std::vector<PredictedAgent>& agents, const PlannerParams& p) {
  EgoCommand c;
  const double desired_mps = desired_speed_mps(path, p);
  c.idm_accel_mps2 = idm_accel_mps2(p, ego.speed_mps, desired_mps, obstacle);
  double target = c.idm_accel_mps2;
  // The leader IDM follows is IDM's to handle: its modes would only repeat that, with the plan's constant acceleration.
  std::vector<PredictedAgent> others;
  for (const PredictedAgent& a : agents) {
    if (!obstacle || obstacle->agent != a.id) others.push_back(a);
  }
  c.conflict = first_conflict(plan_poses(path, ego, c.idm_accel_mps2, p), ego, others, p);
  if (c.conflict) {
    // Stop the centre stop_buffer short of where it would meet the conflict;
    // standing, stay stood.
    const double stop = ego.speed_mps > 0.0 ? stop_accel_mps2(p, ego.speed_mps, c.conflict->ego_s_m - p.stop_buffer_m)
                                            : -p.max_decel_mps2;
    if (stop < target) {
      target = stop;
      c.braking_for_conflict = true;
    }
  }
  const double jerk_step = p.max_jerk_mps3 * kStepLength_s;
  c.accel_mps2 = std::clamp(std::clamp(target, ego.accel_mps2 - jerk_step, ego.accel_mps2 + jerk_step), -p.max_decel_mps2,
                            p.max_accel_mps2);
  c.speed_mps = std::max(0.0, ego.speed_mps + c.accel_mps2 * kStepLength_s);
  return c;
}

}  // namespace intentloop
