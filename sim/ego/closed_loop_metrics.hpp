#pragma once
// Closed-loop scores of a driven ego, modelled on nuPlan's closed-loop score
// (shared/reference/closed-loop-metrics.md; ours: sim/ego/EGO.md). One small
// function per metric; every threshold is in ClosedLoopThresholds.

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

#include "predictor/agent_class.hpp"
#include "sim/ego/planner.hpp"

namespace intentloop {

/// nuPlan's defaults, in one place.
struct ClosedLoopThresholds {
  double stopped_speed_mps = 0.05;    ///< Below this an agent counts as stopped (collisions, TTC).
  double ttc_bound_s = 0.95;          ///< TTC within bound: min TTC at least this.
  double ttc_horizon_s = 5.0;         ///< Constant-velocity projection this far, in 0.1 s steps.
  double hard_brake_mps2 = 4.0;       ///< A deceleration beyond this is a hard brake.
  double drivable_margin_m = 0.3;     ///< A corner this far outside the drivable area fails compliance.
  double wrong_way_half_m = 2.0;      ///< Backwards along the lane over the window: score 0.5 ...
  double wrong_way_zero_m = 6.0;      ///< ... and 0 beyond this.
  double wrong_way_window_s = 1.0;
  double over_speed_reference_mps = 2.23;  ///< Over-speed that costs the whole speed-limit score.
  double min_progress_ratio = 0.2;    ///< Progress multiplier 0 below this ratio to the reference.
  double min_reference_progress_m = 0.1;  ///< A reference that moved less makes progress 1.
  // Comfort (nuPlan's bounds).
  double min_lon_accel_mps2 = -4.05, max_lon_accel_mps2 = 2.40;
  double max_lat_accel_mps2 = 4.89;
  double max_yaw_rate_rps = 0.95;
  double max_yaw_accel_rps2 = 1.93;
  double max_lon_jerk_mps3 = 4.13;
  double max_jerk_mps3 = 8.37;
  // nuPlan's Savitzky-Golay windows (samples at 0.1 s) and polynomial orders (nuplan state_extractors).
  // Liveness.
  double standing_speed_mps = 0.1;    ///< Below this the ego stands.
  double deadlock_s = 10.0;           ///< The ego and the agent it brakes for both standing this long: a deadlock ...
  double deadlock_gap_s = 1.0;        ///< ... ticks without the brake between count, up to this long.
  double arrival_time_factor = 1.5;   ///< Arrived in time: within this × the expert's driving time.
  int accel_window = 8, accel_poly = 2;     ///< Smoothing of the state's acceleration.
  int jerk_window = 15, jerk_poly = 2;      ///< Its first derivative.
  int yaw_rate_window = 15, yaw_rate_poly = 2;  ///< First derivative of the unwrapped heading.
  int yaw_accel_window = 15, yaw_accel_poly = 3;  ///< Its second derivative.
};

/// A Savitzky-Golay filter as scipy.signal.savgol_filter(y, window, poly,
/// deriv, delta, mode="interp"): a least-squares polynomial of order `poly`
/// over each window, its `deriv`-th derivative at the window's centre (half a
/// sample late for an even window); the first and last window//2 samples
/// from the polynomial of the first or last window. The window is cut to
/// y's length; throws std::invalid_argument when poly is not below it.
std::vector<double> savitzky_golay(const std::vector<double>& y, int window, int poly, int deriv, double delta);

/// The ego at one 0.1 s step, as driven.
struct EgoStep : BoxState {
  double time_s = 0.0;
  double speed_limit_mps = 13.89;  ///< Of its lane.
  bool changing_lane = false;      ///< Not wholly inside one lane.
  double lane_heading_rad = 0.0;   ///< The lane's direction where it is.
  bool corners_on_road = true;     ///< Every corner, moved drivable_margin_m inwards, is on a lane it may use.
};

/// Another agent at one step.
struct OtherStep : BoxState {
  std::string id;
  AgentClass agent_class = AgentClass::vehicle;
  bool yields_to_ego = false;  ///< It must yield to the ego at the junction both are at (sim/ego/right_of_way.hpp).
};

enum class CollisionKind : std::uint8_t { ego_stopped, stopped_track, active_front, active_lateral, active_rear };
const char* to_string(CollisionKind kind);

struct Collision {
  double time_s = 0.0;
  std::string agent;
  AgentClass agent_class = AgentClass::vehicle;
  CollisionKind kind = CollisionKind::active_front;
  /// Ego hit a stopped track, hit with its front, or hit sideways while changing lanes; not when the other,
  /// moving, had to yield to the ego by the junction's right of way.
  bool at_fault = false;
  bool other_had_to_yield = false;  ///< The other moved into the ego where it had to yield.
  double ego_speed_mps = 0.0;
};

/// One collision per agent (its first frame of overlap), classified as nuPlan does.
std::vector<Collision> find_collisions(const std::vector<EgoStep>& ego, const std::vector<std::vector<OtherStep>>& others,
                                       const ClosedLoopThresholds& t = {});

/// nuPlan's TTC at one step: ego and every track ahead of it (and beside it
/// while it changes lanes) projected at constant speed and heading; the
/// first time their boxes meet, or nullopt within the horizon (or when the ego stands).
std::optional<double> time_to_collision_s(const EgoStep& ego, const std::vector<OtherStep>& others,
                                          const ClosedLoopThresholds& t = {});

struct ComfortResult {
  bool comfortable = true;
  std::string worst;  ///< The bound that failed ("lon_jerk 6.1 > 4.13"), "" when none.
  double min_lon_accel_mps2 = 0, max_lon_accel_mps2 = 0, max_abs_lat_accel_mps2 = 0, max_abs_yaw_rate_rps = 0,
         max_abs_yaw_accel_rps2 = 0, max_abs_lon_jerk_mps3 = 0, max_abs_jerk_mps3 = 0;
};
/// nuPlan's comfort: the state's longitudinal acceleration (from the speeds)
/// smoothed, its jerk, the yaw rate and yaw acceleration of the unwrapped
/// heading, each by Savitzky-Golay with nuPlan's windows; lateral acceleration
/// speed x yaw rate; the jerk's magnitude from both accelerations; against nuPlan's bounds.
ComfortResult comfort_of(const std::vector<EgoStep>& ego, const ClosedLoopThresholds& t = {});

/// Decelerations beyond hard_brake_mps2 (from the speeds), one per contiguous stretch.
int count_hard_brakes(const std::vector<EgoStep>& ego, const ClosedLoopThresholds& t = {});

/// 1 − mean over-speed / over_speed_reference, clamped to [0, 1].
double speed_limit_compliance(const std::vector<EgoStep>& ego, const ClosedLoopThresholds& t = {});

/// 1, 0.5 or 0: the worst distance moved against the lane's direction over any window.
double driving_direction_compliance(const std::vector<EgoStep>& ego, const ClosedLoopThresholds& t = {});

/// A brake for a predicted conflict: the ego's plan then and the agent it braked for.
struct ConflictBrake {
  double time_s = 0.0;
  std::string agent;
  std::vector<PlannedPose> plan;  ///< The plan that met the conflict (IDM's, before braking).
  EgoKinematics ego;              ///< The ego then (its box).
};
/// Whether the agent's simulated future (its states at plan's steps, missing
/// where it left) meets the plan with the planner's margin: if not, the brake
/// was a false alarm.
bool conflict_happened(const ConflictBrake& brake, const std::vector<std::optional<OtherStep>>& future, const PlannerParams& p);

/// What liveness needs of one tick of the ego.
struct LivenessTick {
  double time_s = 0.0;
  double speed_mps = 0.0;
  std::string junction;        ///< The junction whose internal lane the ego is on; "" on a normal lane.
  bool way_free = true;        ///< No red light and no leader within IDM's standstill gap ahead.
  std::string braking_for;     ///< The agent its planner brakes for; "".
  double braking_for_speed_mps = 0.0;  ///< That agent's speed.
};

/// The ego and the agent it brakes for, both standing this long.
struct Deadlock {
  double start_s = 0.0, end_s = 0.0;
  std::string agent, junction;  ///< junction: where the ego stood ("" outside one).
};

struct Liveness {
  double standing_free_s = 0.0;          ///< Standing while the way is free.
  double longest_junction_standstill_s = 0.0;  ///< Longest standstill on a junction's internal lanes ...
  std::string longest_standstill_junction;     ///< ... and that junction.
  std::vector<Deadlock> deadlocks;
};

/// Liveness of a run (issue 37): standing is below `standing_speed_mps`; a
/// deadlock is a stretch of at least `deadlock_s` in which the ego stands and
/// brakes for one agent that stands too.
Liveness liveness_of(const std::vector<LivenessTick>& ticks, const ClosedLoopThresholds& t = {});

/// The closed-loop score of one run, and its parts.
struct ClosedLoopScore {
  double no_at_fault_collisions = 1.0;  ///< 1, 0.5 (objects only: never here) or 0.
  double drivable_area = 1.0, driving_direction = 1.0, making_progress = 1.0;
  double ttc_within_bound = 1.0, progress = 1.0, speed_limit = 1.0, comfort = 1.0;
  double score = 1.0;
};
/// nuPlan's combination: multipliers × (5 TTC + 5 progress + 4 speed + 2 comfort) / 16.
ClosedLoopScore combine_score(const ClosedLoopScore& parts);

/// nuPlan's ego progress: the ego's distance over the reference's, saturated
/// at 1; 1 when the reference moved less than min_reference_progress_m.
double ego_progress(double ego_m, double reference_m, const ClosedLoopThresholds& t = {});
/// The parts with progress set from `ego_progress` and the making-progress
/// multiplier from min_progress_ratio, combined.
ClosedLoopScore with_progress(ClosedLoopScore parts, double progress, const ClosedLoopThresholds& t = {});

}  // namespace intentloop
