#pragma once
// The proposal planner (`ego.planner.kind: pdm`), after PDM-Closed (Dauner
// et al., 2023; shared/reference/closed-loop-planning.md): IDM proposals at
// several fractions of the desired speed, each simulated over a short horizon
// and scored against every predicted mode with its probability, weighed by
// the junction's right of way. Pure functions of their inputs; the right of
// way comes from SUMO through sim/ego/right_of_way.hpp.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "sim/ego/planner.hpp"

namespace intentloop {

/// How an agent stands to the ego at the junction both are about to cross,
/// by SUMO's right of way (the net's <request> bits and the signals).
enum class RightOfWay : std::uint8_t {
  unrelated,     ///< Not at the same junction, or neither link yields to the other.
  agent_yields,  ///< The agent's link must yield to the ego's (or it has red).
  ego_yields,    ///< The ego's link must yield to the agent's.
};
const char* to_string(RightOfWay r);

/// A predicted agent with its standing at the ego's junction.
struct RatedAgent {
  PredictedAgent agent;
  RightOfWay right_of_way = RightOfWay::unrelated;
  /// Inside the junction already, or unable to stop before it at the planner's
  /// `agent_comfortable_decel`: a yielding agent that is committed counts in full.
  bool committed = false;
};

/// The weight of an agent's modes in a proposal's collision risk: modes of an
/// agent that must yield and can still do so are violation modes.
double mode_weight(const RatedAgent& a, const PlannerParams& p);

/// One proposal: IDM towards a fraction of the desired speed (or a
/// comfortable stop), on the centreline or at a lateral offset from it,
/// simulated to 8 s; scored over the proposal horizon.
struct Proposal {
  std::string name;                    ///< "idm 0.6", "stop", "idm 0.6 left 1".
  double lateral_offset_m = 0.0;       ///< The offset it moves to (left positive); 0: the centreline.
  bool moves_sideways = false;         ///< Off the centreline at some step: at fault beside itself too.
  LateralState lateral_after_step;     ///< The ego's lateral state after its first step, if it is taken.
  std::vector<PlannedPose> poses;      ///< 0.1 s … 8 s ahead.
  std::vector<double> accel_mps2;      ///< The acceleration of each step.
  double risk = 0.0;                   ///< Σ weight × p over the modes it meets at fault, within the proposal horizon.
  bool contingency_clear = true;       ///< No mode of a priority or committed agent met within the contingency prefix.
  bool ttc_within_bound = true;
  bool comfortable = true;
  double progress_m = 0.0;             ///< Along the path at the proposal horizon.
  double score = 0.0;                  ///< PDM's: multipliers × weighted average.
  std::string risk_agent;              ///< The agent that adds the most risk; "" without any.
  int first_meeting_step = -1;         ///< Earliest step at which it meets a mode above the budget on its own; -1 never.
  double first_meeting_s_m = 0.0;      ///< Where the ego's centre is then, along the path.
  double first_meeting_p = 0.0;        ///< That mode's weighted probability.
};

/// What the proposal planner decided in one tick.
struct PdmDecision {
  EgoCommand command;               ///< As plan_tick's: accel after the jerk bound, the conflict braked for.
  std::vector<Proposal> proposals;  ///< The last one is the full-speed proposal.
  std::size_t chosen = 0;
  bool emergency_brake = false;     ///< The chosen proposal meets a mode within `emergency_time`.
};

/// The proposals of one tick, unscored: a comfortable stop, IDM at each speed
/// fraction at each lateral offset that stays within the path's room over the
/// proposal horizon, then IDM at each speed fraction on the centreline (the
/// last: full speed); every one from the ego's speed, acceleration and
/// lateral state, jerk-bounded; an offset is changed along a cubic from the
/// ego's offset and slope (a move under way goes on as planned).
std::vector<Proposal> make_proposals(const EgoPath& path, const EgoKinematics& ego, const std::optional<Obstacle>& obstacle,
                                     const PlannerParams& p);

/// The full-speed proposal alone (make_proposals' last): the plan the oracle's look-ahead drives.
Proposal full_speed_proposal(const EgoPath& path, const EgoKinematics& ego, const std::optional<Obstacle>& obstacle, const PlannerParams& p);

/// Scores each proposal against the agents (PDM's multipliers and weights).
void score_proposals(std::vector<Proposal>& proposals, const EgoKinematics& ego, const std::vector<RatedAgent>& agents,
                     const PlannerParams& p);

/// One tick of the proposal planner: proposals, scores, the best one, the
/// emergency brake, the jerk and deceleration bounds.
PdmDecision pdm_tick(const EgoPath& path, const EgoKinematics& ego, const std::optional<Obstacle>& obstacle,
                     const std::vector<RatedAgent>& agents, const PlannerParams& p);

}  // namespace intentloop
