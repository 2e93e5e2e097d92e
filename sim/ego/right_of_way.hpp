#pragma once
// Right of way at junctions from SUMO's own rules (SUMO 1.15 has no
// vehicle.getJunctionFoes): each vehicle's next link (TraCI getNextLinks, or
// the internal lane it is on), the links that link must yield to (TraCI
// lane.getFoes: the incoming lanes of the links its <request> response bits
// name) and the signal state of the link. The proposal planner weighs the
// modes of an agent that must yield to the ego as violation modes.

#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "sim/ego/pdm_planner.hpp"

namespace intentloop {

/// A vehicle's link through the junction ahead, or the one it is in.
struct JunctionLink {
  std::string junction;            ///< The junction's id.
  std::string from_lane, to_lane;  ///< The normal lanes before and after it.
  char state = 'O';                ///< SUMO's link state: G g (green), r u (red), y, s (stop), m M, =, O (off).
  bool inside = false;             ///< On the link's internal lanes.
  double distance_m = 0.0;         ///< From the front to the stop line; 0 inside.
};

/// The right of way between the ego's link and an agent's. `ego_yields_to` and
/// `agent_yields_to` are the incoming lanes each link must yield to.
/// Red (or red-amber) yields to everyone; then the <request> bits decide;
/// links at different junctions, or that yield to neither, are unrelated.
RightOfWay right_of_way(const JunctionLink& ego, const std::vector<std::string>& ego_yields_to, const JunctionLink& agent,
                        const std::vector<std::string>& agent_yields_to);

/// Below this an agent waits at (or in) its junction.
inline constexpr double kWaitingSpeed_mps = 0.5;

/// Whether an agent is committed to its link: moving (kWaitingSpeed_mps or
/// faster) and inside it, or too close to stop before it at
/// `comfortable_decel_mps2` from `speed_mps`. One that waits is not.
bool committed_to(const JunctionLink& link, double speed_mps, double comfortable_decel_mps2);

/// The junction links of the vehicles in a running simulation, and their right of way.
class JunctionRules {
 public:
  JunctionRules(const SumoNet& net, SumoSession& session);

  /// The vehicle's link ahead (within its next links) or the one it is in; nullopt off the lanes or with none ahead.
  std::optional<JunctionLink> link_of(const AgentState& a);

  /// `agent` rated against the ego's link (agents without a link are
  /// unrelated). A pedestrian standing off the carriageway (on a walking area
  /// or a lane no vehicle or bicycle may use) waits to cross: it yields to the
  /// ego until it steps onto a crossing or a road, where it is unrelated.
  RatedAgent rate(PredictedAgent agent, const AgentState& state, const std::optional<JunctionLink>& ego, const PlannerParams& p);

  /// Whether `a` is a pedestrian standing (below kWaitingSpeed_mps) on a walking area or a footway.
  bool waits_off_the_carriageway(const AgentState& a) const;

 private:
  const std::vector<std::string>& yields_to(const JunctionLink& link);

  const SumoNet& net_;
  SumoSession& session_;
  std::map<std::string, std::pair<std::string, std::string>> through_;  // internal lane -> (from, to) normal lanes
  std::map<std::pair<std::string, std::string>, std::vector<std::string>> yields_to_;  // cached lane.getFoes
};

/// The junction an internal lane (":J_3_0") belongs to: "J".
std::string junction_of_internal_lane(const std::string& lane_id);

}  // namespace intentloop
