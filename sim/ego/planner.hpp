#pragma once
// The ego's planner: IDM along its route's lanes towards the speed limit, the
// leader and red lights; each tick its planned path over the 8 s horizon is
// checked against every predicted mode of the agents near it, and a conflict
// makes it plan a stop short of the first one, with bounded deceleration and
// jerk. Pure functions of their inputs: SUMO stays in sim/ego/drive.cpp.
// The constants are scenario keys (`ego.planner`, scenarios/README.md).

#include <Eigen/Core>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "common/box.hpp"
#include "predictor/predictor.hpp"
#include "common/time_base.hpp"

namespace intentloop {

/// Which planner drives the ego: the proposal planner (sim/ego/pdm_planner.hpp)
/// or the conflict stop below, kept for comparison.
enum class PlannerKind : std::uint8_t { pdm, conflict_stop };
const char* to_string(PlannerKind k);

struct PlannerParams {
  PlannerKind kind = PlannerKind::pdm;  ///< `kind`: pdm or conflict-stop.
  // IDM (Treiber et al.).
  double max_accel_mps2 = 2.0;          ///< a: IDM's maximum acceleration (below nuPlan's 2.40 comfort bound; at 1.5 the ego lagged SUMO's driver, 2.6).
  double comfortable_decel_mps2 = 2.0;  ///< b: IDM's comfortable deceleration.
  double time_headway_s = 1.5;          ///< T: desired time gap to the leader.
  double min_gap_m = 2.0;               ///< s0: standstill gap, also kept to a stop line.
  double accel_exponent = 4.0;          ///< delta.
  double speed_limit_factor = 1.0;      ///< Desired speed = this × the lane's limit.
  double corner_lateral_accel_mps2 = 4.0;  ///< Corners ahead are taken at sqrt(this × radius), as SUMO's drivers are (sim/traffic/corner_speed.hpp); 0: not.
  // Conflict check.
  double horizon_s = 8.0;               ///< Planned path checked this far ahead (at most 8 s).
  double conflict_margin_m = 0.5;       ///< Added to each half-length and half-width of both boxes (pdm: half-lengths only).
  double lateral_margin_m = 0.2;        ///< pdm: added to each half-width of both boxes, so the ego passes a cyclist in the next lane.
  double p_min = 0.1;                   ///< Modes less likely than this are ignored.
  double near_radius_m = 50.0;          ///< Agents within this of the ego are predicted and checked.
  // Response.
  double max_decel_mps2 = 6.0;          ///< The hardest braking the planner commands.
  double max_jerk_mps3 = 8.0;           ///< Bound on the change of the commanded acceleration.
  double stop_buffer_m = 2.0;           ///< Stop the ego's centre this far before where it would be at the conflict (its first overlapping pose).
  // Proposal planner (pdm): PDM-Closed's proposals and scores.
  std::vector<double> speed_fractions = {0.2, 0.4, 0.6, 0.8, 1.0};  ///< IDM proposals at these fractions of the desired speed.
  double proposal_horizon_s = 4.0;      ///< Proposals are scored over this (and extended to 8 s).
  double risk_budget = 0.1;             ///< delta: a proposal may meet modes whose weighted probabilities sum to this.
  double yielding_mode_weight = 0.05;   ///< Weight of a mode of an agent that must yield to the ego and still can.
  double contingency_s = 2.5;           ///< This prefix meets no mode of a priority or committed agent ...
  double contingency_p_min = 0.05;      ///< ... of at least this probability.
  double agent_comfortable_decel_mps2 = 3.0;  ///< An agent that cannot stop before its junction at this is committed.
  double emergency_time_s = 2.0;        ///< The chosen proposal meeting a mode above the budget this soon: full brake.
  double ttc_bound_s = 0.95;            ///< nuPlan's TTC bound, on the proposals.
  double comfort_max_accel_mps2 = 2.40;   ///< nuPlan's comfort bounds, on the proposals.
  double comfort_max_decel_mps2 = 4.05;
  double comfort_max_jerk_mps3 = 4.13;
  double progress_weight = 5.0;         ///< PDM's weighted average: progress, TTC, comfort.
  double ttc_weight = 5.0;
  double comfort_weight = 2.0;
  double min_progress_m = 0.1;          ///< Below this best progress every proposal makes full progress.
  // Lateral offsets (pdm): each speed proposal also at these offsets from the route's centreline.
  std::vector<double> lateral_offsets_m = {-1.0, 1.0};  ///< m, left positive (PDM: ±1 m); empty: centreline only.
  double lateral_ramp_s = 3.0;          ///< An offset is reached over the distance covered in this long at the ego's speed ...
  double lateral_ramp_min_m = 10.0;     ///< ... or this far, whichever is longer (no sideways step at a crawl).
  double lateral_switch_gain = 0.1;     ///< A move to a new offset must beat keeping the course by this much score.
  /// Whether an offset may reach into a neighbour lane of the ego's direction
  /// (SUMO's drivers there plan on lane centres and make no room); else only
  /// within the ego's own lane, where the lane is wide enough.
  bool lateral_into_next_lane = false;
};

/// Where a lateral proposal has the ego's centre off the route's centreline
/// (left positive), and the move it is in: towards `target_m`, reached
/// `remaining_m` further along (0: held).
struct LateralState {
  double offset_m = 0.0;
  double slope = 0.0;  ///< d offset / d arc length.
  double target_m = 0.0;
  double remaining_m = 0.0;
  bool on_centreline() const { return offset_m == 0.0 && slope == 0.0 && target_m == 0.0; }
};

/// The ego now: its box, its acceleration, its lateral state.
struct EgoKinematics : BoxState {
  double accel_mps2 = 0.0;
  LateralState lateral;
};

/// The lanes ahead of the ego as one polyline with arc lengths (s = 0 at the
/// ego's centre), the speed limit along it and the room on each side.
class EgoPath {
 public:
  struct Point {
    Eigen::Vector2d xy;
    double s_m = 0.0;
    double speed_limit_mps = 0.0;
    /// From the centreline to the far edge of what the ego may drive on, on
    /// each side: its lane's half width, plus (where asked) a neighbour lane
    /// of its direction that admits its vClass. Until the next point.
    double left_room_m = 0.0, right_room_m = 0.0;
  };
  /// Throws std::invalid_argument for fewer than two points or arc lengths that do not increase.
  explicit EgoPath(std::vector<Point> points);
  const std::vector<Point>& points() const { return points_; }
  double length_m() const { return points_.back().s_m; }
  /// Position and heading at arc length s (clamped to the path; beyond its
  /// end it goes straight on).
  std::pair<Eigen::Vector2d, double> pose_at(double s_m) const;
  double speed_limit_at(double s_m) const;
  /// The room on the side of `offset_m` (left when positive) at arc length s.
  double room_at(double s_m, double offset_m) const;

 private:
  // The point whose segment holds arc length s (the first before the path).
  const Point& point_at(double s_m) const;
  std::vector<Point> points_;
};

/// Something IDM keeps its gap to: a vehicle ahead or a stop line.
struct Obstacle {
  double gap_m = 0.0;         ///< From the ego's front to the obstacle's back (the stop line).
  double speed_mps = 0.0;     ///< 0 for a stop line.
  std::string what;           ///< "leader veh12", "red light J3", ...
  std::string agent;          ///< The leader's id (also behind a nearer stop line); "" without one.
};

/// IDM's acceleration towards `desired_mps`, behind `obstacle` if any.
double idm_accel_mps2(const PlannerParams& p, double speed_mps, double desired_mps, const std::optional<Obstacle>& obstacle);

/// The constant deceleration that stops within `distance_m` from `speed_mps`
/// (max_decel when the distance is gone), as a negative number; 0 at standstill.
double stop_accel_mps2(const PlannerParams& p, double speed_mps, double distance_m);

/// One pose of the ego's plan.
struct PlannedPose {
  Eigen::Vector2d centre_m;
  double heading_rad = 0.0;
  double s_m = 0.0;
  double speed_mps = 0.0;
  double lateral_offset_m = 0.0;  ///< Of the centre from the path's centreline, left positive.
};
/// The ego's planned poses 0.1 s … horizon ahead along the path, holding
/// `accel_mps2`; the speed stays within 0 and the desired speed (the limit
/// there × speed_limit_factor) when it accelerates.
std::vector<PlannedPose> plan_poses(const EgoPath& path, const EgoKinematics& ego, double accel_mps2, const PlannerParams& p);

/// A predicted agent the ego checks against: its box and its modes.
struct PredictedAgent {
  std::string id;
  double length_m = 4.5, width_m = 1.8;
  double heading_rad = 0.0;     ///< Now: the heading of a mode that stands still.
  TargetPrediction prediction;  ///< Modes in the map frame, probabilities summing to 1.
};

struct Conflict {
  std::string agent;
  int step = 0;               ///< 0-based 0.1 s step of the horizon where the boxes first meet.
  double ego_s_m = 0.0;       ///< Where the ego's centre would be then, along the path.
  double probability = 0.0;   ///< Of the mode that meets it.
};

/// A mode's heading at step k: its direction of travel, or `standing` while it barely moves.
double mode_heading_rad(const Trajectory& mode, int k, double standing);

/// Below this speed the ego stands: a standing ego is not at fault when it is hit.
inline constexpr double kStandingEgoSpeed_mps = 0.05;

/// A box's length and width as the planners test it (their margins added).
struct BoxSize {
  double length_m = 0.0, width_m = 0.0;
};
/// A box of this length and width grown by the planner's margins.
BoxSize margined(double length_m, double width_m, const PlannerParams& p);
/// Which meetings of a planned box count.
struct MeetingRule {
  bool skip_standing_ego = false;  ///< A standing ego is not at fault: steps where the plan stands are passed over.
  /// The agent's centre must be this far ahead of the ego's centre (0: braking
  /// cannot help against a hit from behind). A plan that moves sideways off
  /// the centreline is at fault beside itself too: -half the ego's length.
  double min_ahead_m = 0.0;
};
/// The first step, up to `last_step`, at which the ego's planned box meets the
/// mode's box by `rule`; -1 if none.
int first_box_meeting(const std::vector<PlannedPose>& plan, int last_step, BoxSize ego, double agent_heading_rad,
                      const Trajectory& mode, BoxSize agent, MeetingRule rule);

/// The earliest step at which the planned ego box, grown by the margin, meets
/// the box of any mode with probability ≥ p_min, ahead of the ego's centre (a
/// mode's heading is its direction of travel, or the agent's last heading
/// while it stands).
std::optional<Conflict> first_conflict(const std::vector<PlannedPose>& plan, const EgoKinematics& ego,
                                       const std::vector<PredictedAgent>& agents, const PlannerParams& p);

/// What the planner decided in one tick.
struct EgoCommand {
  double accel_mps2 = 0.0;      ///< Commanded, after the jerk and deceleration bounds.
  double speed_mps = 0.0;       ///< The speed it gives after one step.
  double idm_accel_mps2 = 0.0;  ///< What IDM alone asked for.
  std::optional<Conflict> conflict;  ///< The conflict that it brakes for, if any.
  bool braking_for_conflict = false; ///< The conflict's stop is what limits the acceleration.
};

/// The speed IDM aims for: the limit here × speed_limit_factor, lowered so
/// that every lower limit ahead, and every corner's speed at
/// corner_lateral_accel, is reached at comfortable_decel.
double desired_speed_mps(const EgoPath& path, const PlannerParams& p);

/// One planning tick: IDM, the conflict check on IDM's plan (every agent but
/// the leader IDM follows), the stop, the bounds.
EgoCommand plan_tick(const EgoPath& path, const EgoKinematics& ego, const std::optional<Obstacle>& obstacle,
                     const std::vector<PredictedAgent>& agents, const PlannerParams& p);

}  // namespace intentloop
