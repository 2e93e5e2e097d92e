#include "sim/ego/pdm_planner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "bridge/metrics/motion_metrics.hpp"

namespace intentloop {

const char* to_string(RightOfWay r) {
  switch (r) {
    case RightOfWay::unrelated: return "unrelated";
    case RightOfWay::agent_yields: return "agent_yields";
    case RightOfWay::ego_yields: return "ego_yields";
  }
  return "unrelated";
}

double mode_weight(const RatedAgent& a, const PlannerParams& p) {
  return a.right_of_way == RightOfWay::agent_yields && !a.committed ? p.yielding_mode_weight : 1.0;
}

namespace {


int steps_of(double seconds) { return std::clamp(static_cast<int>(std::lround(seconds / kStepLength_s)), 1, kFutureSteps); }

// The lateral offset along a proposal: a cubic (Hermite) from the ego's
// offset and slope to the target, level there, over the ramp's distance. A
// replan of the same move with the distance left is the same cubic, so a move
// goes on from tick to tick; one from rest starts without a sideways kink.
struct OffsetRamp {
  double from_m = 0.0, from_slope = 0.0, to_m = 0.0, length_m = 1.0;
  double at(double s_m) const {
    if (s_m >= length_m) return to_m;
    const double u = std::max(0.0, s_m) / length_m, u2 = u * u, u3 = u2 * u;
    return (2 * u3 - 3 * u2 + 1) * from_m + (u3 - 2 * u2 + u) * length_m * from_slope + (3 * u2 - 2 * u3) * to_m;
  }
  double slope(double s_m) const {  // d offset / d s
    if (s_m >= length_m) return 0.0;
    const double u = std::max(0.0, s_m) / length_m, u2 = u * u;
    return ((6 * u2 - 6 * u) * from_m + (6 * u - 6 * u2) * to_m) / length_m + (3 * u2 - 4 * u + 1) * from_slope;
  }
  bool moves() const { return from_m != 0.0 || from_slope != 0.0 || to_m != 0.0; }
};

// The distance a move started now takes.
double new_ramp_m(const EgoKinematics& ego, const PlannerParams& p) { return std::max(p.lateral_ramp_min_m, ego.speed_mps * p.lateral_ramp_s); }

// The room the ego's box needs at an offset (the rounding of the sums forgiven).
double room_needed_m(double offset_m, const EgoKinematics& ego) { return std::abs(offset_m) + 0.5 * ego.width_m - 1e-9; }

OffsetRamp ramp_to(double target_m, const EgoKinematics& ego, const PlannerParams& p) {
  const LateralState& l = ego.lateral;
  const bool goes_on = target_m == l.target_m && l.remaining_m > 0.0;
  const double length_m = goes_on ? l.remaining_m : new_ramp_m(ego, p);
  return {l.offset_m, l.slope, target_m, length_m};
}

// IDM towards `desired_mps` behind the obstacle (moving on at its speed), from
// the ego's state, jerk-bounded, for 8 s, along the path shifted by the ramp.
Proposal simulate(const std::string& name, const EgoPath& path, const EgoKinematics& ego, const std::optional<Obstacle>& obstacle,
                  double desired_mps, bool stop, const OffsetRamp& ramp, const PlannerParams& p) {
  Proposal out;
  out.name = name;
  out.lateral_offset_m = ramp.to_m;
  out.moves_sideways = ramp.moves();
  const double jerk_step = p.max_jerk_mps3 * kStepLength_s;
  double s = 0.0, v = ego.speed_mps, a = ego.accel_mps2;
  for (int k = 0; k < kFutureSteps; ++k) {
    std::optional<Obstacle> ahead = obstacle;
    if (ahead) ahead->gap_m += ahead->speed_mps * k * kStepLength_s - s;
    double target = idm_accel_mps2(p, v, desired_mps, ahead);
    if (stop) target = std::min(target, -p.comfortable_decel_mps2);  // and never gentler than IDM behind the obstacle
    a = std::clamp(std::clamp(target, a - jerk_step, a + jerk_step), -p.max_decel_mps2, p.max_accel_mps2);
    const double v_next = std::max(0.0, v + a * kStepLength_s);
    s += 0.5 * (v + v_next) * kStepLength_s;
    v = v_next;
    auto [xy, heading] = path.pose_at(s);
    const double offset_m = out.moves_sideways ? ramp.at(s) : 0.0;
    if (out.moves_sideways) {
      xy += offset_m * Eigen::Vector2d(-std::sin(heading), std::cos(heading));
      heading += std::atan(ramp.slope(s));
    }
    out.poses.push_back({xy, heading, s, v, offset_m});
    out.accel_mps2.push_back(a);
    if (k == 0 && out.moves_sideways) {
      out.lateral_after_step = {offset_m, ramp.slope(s), ramp.to_m, std::max(0.0, ramp.length_m - s)};
      if (out.lateral_after_step.remaining_m == 0.0) out.lateral_after_step.slope = 0.0;
    }
  }
  return out;
}

// Whether the ego's box at the proposal's offset stays within the path's room
// (PDM's drivable area, on the lanes the ego may use) for as far as the
// proposal horizon or the ramp reaches, and a move back to the centreline
// after that: an offset is offered where it can be held and left again
// before the room ends (a junction: the ego is never placed inside one).
bool within_room(const Proposal& q, const EgoPath& path, const OffsetRamp& ramp, const EgoKinematics& ego, int steps,
                 const PlannerParams& p) {
  const double until_m = std::max(q.poses[static_cast<std::size_t>(steps - 1)].s_m, ramp.length_m) + new_ramp_m(ego, p);
  const double need_m = room_needed_m(q.lateral_offset_m, ego);
  if (path.room_at(0.0, q.lateral_offset_m) < need_m) return false;  // the segment the ego is on
  for (const EgoPath::Point& point : path.points()) {
    if (point.s_m > until_m) break;
    if (point.s_m >= 0.0 && (q.lateral_offset_m > 0.0 ? point.left_room_m : point.right_room_m) < need_m) return false;
  }
  return true;
}

std::string proposal_name(double fraction, double offset_m) {
  char name[48];
  if (offset_m == 0.0) std::snprintf(name, sizeof name, "idm %.2g", fraction);
  else std::snprintf(name, sizeof name, "idm %.2g %s %.2g", fraction, offset_m > 0.0 ? "left" : "right", std::abs(offset_m));
  return name;
}

// nuPlan's TTC test on a proposal: from each 0.2 s step the ego moves on at
// its speed and heading for the bound; does it meet the mode (plain boxes)?
bool meets_within_ttc(const std::vector<PlannedPose>& plan, int steps, const EgoKinematics& ego, const PredictedAgent& a,
                      const Trajectory& mode, const PlannerParams& p) {
  const int ahead = steps_of(p.ttc_bound_s);
  const double reach_m = 0.5 * (std::hypot(ego.length_m, ego.width_m) + std::hypot(a.length_m, a.width_m));
  for (int k = 0; k < steps; k += 2) {
    const PlannedPose& e = plan[static_cast<std::size_t>(k)];
    if (e.speed_mps < kStandingEgoSpeed_mps) continue;
    const Eigen::Vector2d f(std::cos(e.heading_rad), std::sin(e.heading_rad));
    double heading = a.heading_rad;
    for (int j = 1; j <= ahead && k + j < kFutureSteps; ++j) {
      const Eigen::Vector2d& xy = mode.xy[static_cast<std::size_t>(k + j)];
      heading = mode_heading_rad(mode, k + j, heading);
      const Eigen::Vector2d centre = e.centre_m + f * e.speed_mps * j * kStepLength_s;
      if ((xy - centre).norm() > reach_m || (xy - centre).dot(f) <= 0.0) continue;
      if (boxes_overlap(centre, e.heading_rad, ego.length_m, ego.width_m, xy, heading, a.length_m, a.width_m)) return true;
    }
  }
  return false;
}

bool comfortable(const Proposal& q, double accel_now_mps2, int steps, const PlannerParams& p) {
  double before = accel_now_mps2;
  for (int k = 0; k < steps; ++k) {
    const double a = q.accel_mps2[static_cast<std::size_t>(k)];
    if (a > p.comfort_max_accel_mps2 || a < -p.comfort_max_decel_mps2) return false;
    if (std::abs(a - before) / kStepLength_s > p.comfort_max_jerk_mps3 + 1e-9) return false;
    before = a;
  }
  return true;
}

// Whether the agent, where it is now (its likeliest mode's first step), stands
// in the way of the proposal (plain boxes, no margin): then it is there, and
// no right of way makes its modes violation modes.
bool in_the_way(const Proposal& q, int steps, const EgoKinematics& ego, const PredictedAgent& a) {
  if (a.prediction.modes.empty()) return false;
  const auto likeliest = std::max_element(a.prediction.modes.begin(), a.prediction.modes.end(),
                                          [](const Trajectory& x, const Trajectory& y) { return x.score < y.score; });
  const Eigen::Vector2d& now = likeliest->xy.front();
  const double reach_m = 0.5 * (std::hypot(ego.length_m, ego.width_m) + std::hypot(a.length_m, a.width_m));
  for (int k = 0; k < steps; ++k) {
    const PlannedPose& e = q.poses[static_cast<std::size_t>(k)];
    if ((now - e.centre_m).norm() > reach_m) continue;
    if (boxes_overlap(e.centre_m, e.heading_rad, ego.length_m, ego.width_m, now, a.heading_rad, a.length_m, a.width_m)) return true;
  }
  return false;
}

// Risk, the contingency prefix and the TTC bound of one proposal against every agent.
void rate_against_agents(Proposal& q, const EgoKinematics& ego, const std::vector<RatedAgent>& agents, const PlannerParams& p) {
  const int steps = steps_of(p.proposal_horizon_s), prefix = steps_of(p.contingency_s);
  const BoxSize ego_box = margined(ego.length_m, ego.width_m, p);
  const MeetingRule rule{.skip_standing_ego = true, .min_ahead_m = q.moves_sideways ? -0.5 * ego.length_m : 0.0};
  double most = 0.0;
  for (const RatedAgent& r : agents) {
    const PredictedAgent& a = r.agent;
    const BoxSize box = margined(a.length_m, a.width_m, p);
    const double w = in_the_way(q, steps, ego, a) ? 1.0 : mode_weight(r, p);
    const bool binding = r.right_of_way == RightOfWay::ego_yields || r.committed;  // the contingency prefix holds against it
    double agent_risk = 0.0;
    for (const Trajectory& mode : a.prediction.modes) {
      const int k = first_box_meeting(q.poses, steps - 1, ego_box, a.heading_rad, mode, box, rule);
      const double weighted = w * mode.score;
      if (k >= 0) {
        agent_risk += weighted;
        if (binding && k < prefix && mode.score >= p.contingency_p_min) q.contingency_clear = false;
        if (weighted > p.risk_budget && (q.first_meeting_step < 0 || k < q.first_meeting_step)) {
          q.first_meeting_step = k;
          q.first_meeting_s_m = q.poses[static_cast<std::size_t>(k)].s_m;
          q.first_meeting_p = weighted;
        }
      }
      if (q.ttc_within_bound && weighted > p.risk_budget && meets_within_ttc(q.poses, steps, ego, a, mode, p)) {
        q.ttc_within_bound = false;
      }
    }
    q.risk += agent_risk;
    if (agent_risk > most) {
      most = agent_risk;
      q.risk_agent = a.id;
    }
  }
}

// The best proposal by `better`; one that moves off the centreline towards a
// new offset must beat the best that keeps the ego's course by `gain` in score
// (else a flicker of the predictions swerves the ego for a tick, and back).
template <class Better>
std::size_t best_proposal(const std::vector<Proposal>& proposals, const Better& better, double course_m, double gain) {
  std::size_t best = 0, keeps = proposals.size();
  for (std::size_t i = 0; i < proposals.size(); ++i) {
    if (i > 0 && better(proposals[i], proposals[best])) best = i;
    if (proposals[i].lateral_offset_m == course_m && (keeps == proposals.size() || better(proposals[i], proposals[keeps]))) keeps = i;
  }
  const Proposal& b = proposals[best];
  const bool swerves = b.lateral_offset_m != course_m && b.lateral_offset_m != 0.0;
  if (swerves && keeps < proposals.size() && b.score < proposals[keeps].score + gain) return keeps;
  return best;
}

}  // namespace

std::vector<Proposal> make_proposals(const EgoPath& path, const EgoKinematics& ego, const std::optional<Obstacle>& obstacle,
                                     const PlannerParams& p) {
  const double desired_mps = desired_speed_mps(path, p);
  const OffsetRamp to_centre = ramp_to(0.0, ego, p);
  std::vector<double> fractions = p.speed_fractions;
  std::sort(fractions.begin(), fractions.end());
  std::vector<Proposal> out;
  out.push_back(simulate("stop", path, ego, obstacle, desired_mps, true, to_centre, p));
  const int steps = steps_of(p.proposal_horizon_s);
  for (const double offset_m : p.lateral_offsets_m) {
    if (path.room_at(0.0, offset_m) < room_needed_m(offset_m, ego)) continue;  // no room here: nothing to simulate
    const OffsetRamp ramp = ramp_to(offset_m, ego, p);
    for (const double f : fractions) {
      Proposal q = simulate(proposal_name(f, offset_m), path, ego, obstacle, f * desired_mps, false, ramp, p);
      if (within_room(q, path, ramp, ego, steps, p)) out.push_back(std::move(q));
    }
  }
  for (const double f : fractions) out.push_back(simulate(proposal_name(f, 0.0), path, ego, obstacle, f * desired_mps, false, to_centre, p));
  return out;
}

Proposal full_speed_proposal(const EgoPath& path, const EgoKinematics& ego, const std::optional<Obstacle>& obstacle, const PlannerParams& p) {
  const double top = *std::max_element(p.speed_fractions.begin(), p.speed_fractions.end());
  return simulate(proposal_name(top, 0.0), path, ego, obstacle, top * desired_speed_mps(path, p), false, ramp_to(0.0, ego, p), p);
}

void score_proposals(std::vector<Proposal>& proposals, const EgoKinematics& ego, const std::vector<RatedAgent>& agents,
                     const PlannerParams& p) {
  const int steps = steps_of(p.proposal_horizon_s);
  double best_progress = 0.0;
  for (Proposal& q : proposals) {
    rate_against_agents(q, ego, agents, p);
    q.comfortable = comfortable(q, ego.accel_mps2, steps, p);
    q.progress_m = q.poses[static_cast<std::size_t>(steps - 1)].s_m;
    best_progress = std::max(best_progress, q.progress_m);
  }
  const double weights = p.progress_weight + p.ttc_weight + p.comfort_weight;
  for (Proposal& q : proposals) {
    const bool safe = q.risk <= p.risk_budget && q.contingency_clear;
    // PDM: progress against the best proposal; all of them standing, all make full progress.
    const double progress = best_progress < p.min_progress_m ? 1.0 : q.progress_m / best_progress;
    const double weighted = p.progress_weight * progress + p.ttc_weight * (q.ttc_within_bound ? 1.0 : 0.0) +
                            p.comfort_weight * (q.comfortable ? 1.0 : 0.0);
    q.score = safe ? weighted / weights : 0.0;
  }
}

PdmDecision pdm_tick(const EgoPath& path, const EgoKinematics& ego, const std::optional<Obstacle>& obstacle,
                     const std::vector<RatedAgent>& agents, const PlannerParams& p) {
  PdmDecision d;
  std::vector<RatedAgent> others;  // the leader IDM follows is IDM's to handle
  for (const RatedAgent& a : agents) {
    if (!obstacle || obstacle->agent != a.agent.id) others.push_back(a);
  }
  d.proposals = make_proposals(path, ego, obstacle, p);
  score_proposals(d.proposals, ego, others, p);
  // The best score; on a tie, the nearer the centreline, then the faster; with
  // none safe, the least risk (then the same).
  const auto better = [&](const Proposal& x, const Proposal& y) {
    if (x.score != y.score) return x.score > y.score;
    if (x.score == 0.0 && x.risk != y.risk) return x.risk < y.risk;
    if (std::abs(x.lateral_offset_m) != std::abs(y.lateral_offset_m)) return std::abs(x.lateral_offset_m) < std::abs(y.lateral_offset_m);
    return x.progress_m > y.progress_m;
  };
  d.chosen = best_proposal(d.proposals, better, ego.lateral.target_m, p.lateral_switch_gain);
  const Proposal& full = d.proposals.back();
  const Proposal& chosen = d.proposals[d.chosen];
  EgoCommand& c = d.command;
  c.idm_accel_mps2 = full.accel_mps2.front();
  c.accel_mps2 = chosen.accel_mps2.front();
  const int emergency_steps = steps_of(p.emergency_time_s);
  if (chosen.first_meeting_step >= 0 && chosen.first_meeting_step < emergency_steps) {
    d.emergency_brake = true;
    const double jerk_step = p.max_jerk_mps3 * kStepLength_s;
    c.accel_mps2 = std::max(-p.max_decel_mps2, ego.accel_mps2 - jerk_step);
  }
  // A brake for a conflict: slower than the full proposal because of the agents.
  const bool full_rejected = full.score == 0.0 || full.score < chosen.score;
  if ((full_rejected || d.emergency_brake) && c.accel_mps2 < c.idm_accel_mps2 - 1e-6 && !full.risk_agent.empty()) {
    c.braking_for_conflict = true;
    const int k = std::max(full.first_meeting_step, 0);
    c.conflict = Conflict{full.risk_agent, k, full.poses[static_cast<std::size_t>(k)].s_m, full.risk};
  }
  c.speed_mps = std::max(0.0, ego.speed_mps + c.accel_mps2 * kStepLength_s);
  return d;
}

}  // namespace intentloop
