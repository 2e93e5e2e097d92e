#include "sim/ego/right_of_way.hpp"

#include <algorithm>

namespace intentloop {

std::string junction_of_internal_lane(const std::string& lane_id) {
  // ":<junction>_<edge index>_<lane index>"; junction ids may hold '_' themselves.
  if (lane_id.empty() || lane_id.front() != ':') return "";
  const std::size_t lane_sep = lane_id.rfind('_');
  if (lane_sep == std::string::npos || lane_sep == 0) return "";
  const std::size_t edge_sep = lane_id.rfind('_', lane_sep - 1);
  if (edge_sep == std::string::npos || edge_sep == 0) return "";
  return lane_id.substr(1, edge_sep - 1);
}

RightOfWay right_of_way(const JunctionLink& ego, const std::vector<std::string>& ego_yields_to, const JunctionLink& agent,
                        const std::vector<std::string>& agent_yields_to) {
  if (ego.junction.empty() || ego.junction != agent.junction || ego.from_lane == agent.from_lane) return RightOfWay::unrelated;
  const auto red = [](char s) { return s == 'r' || s == 'u'; };
  if (red(agent.state) && !red(ego.state)) return RightOfWay::agent_yields;
  if (red(ego.state) && !red(agent.state)) return RightOfWay::ego_yields;
  const auto names = [](const std::vector<std::string>& lanes, const std::string& lane) {
    return std::find(lanes.begin(), lanes.end(), lane) != lanes.end();
  };
  const bool ego_yields = names(ego_yields_to, agent.from_lane), agent_yields = names(agent_yields_to, ego.from_lane);
  if (ego_yields && !agent_yields) return RightOfWay::ego_yields;
  if (agent_yields && !ego_yields) return RightOfWay::agent_yields;
  return RightOfWay::unrelated;
}

bool committed_to(const JunctionLink& link, double speed_mps, double comfortable_decel_mps2) {
  if (speed_mps < kWaitingSpeed_mps) return false;  // standing, even inside the junction, it waits: it yields
  if (link.inside) return true;
  return speed_mps * speed_mps > 2.0 * comfortable_decel_mps2 * std::max(0.0, link.distance_m);
}

JunctionRules::JunctionRules(const SumoNet& net, SumoSession& session) : net_(net), session_(session) {
  const LaneGraph& g = net.graph;
  std::map<LaneId, std::vector<const SumoConnection*>> from_internal;
  for (const SumoConnection& c : net.connections) {
    if (g.lane(c.from).function == LaneFunction::internal) from_internal[c.from].push_back(&c);
  }
  // Each internal lane belongs to the normal connection whose chain of via lanes passes it.
  for (const SumoConnection& c : net.connections) {
    if (g.lane(c.from).function == LaneFunction::internal || c.via == kNoId) continue;
    const std::pair<std::string, std::string> link{g.lane(c.from).id, g.lane(c.to).id};
    LaneId lane = c.via;
    for (int guard = 0; guard < 8 && lane != kNoId && g.lane(lane).function == LaneFunction::internal; ++guard) {
      through_.emplace(g.lane(lane).id, link);
      const auto it = from_internal.find(lane);
      lane = it == from_internal.end() || it->second.empty() ? kNoId
             : it->second.front()->via != kNoId        ? it->second.front()->via
                                                       : it->second.front()->to;
    }
  }
}

std::optional<JunctionLink> JunctionRules::link_of(const AgentState& a) {
  if (a.agent_class == AgentClass::pedestrian || a.lane_id.empty()) return std::nullopt;
  if (const auto it = through_.find(a.lane_id); it != through_.end()) {
    return JunctionLink{junction_of_internal_lane(a.lane_id), it->second.first, it->second.second, 'O', true, 0.0};
  }
  const auto lane = net_.graph.find_lane(a.lane_id);
  if (!lane || net_.graph.lane(*lane).function != LaneFunction::normal) return std::nullopt;
  const std::vector<NextLink> next = session_.next_links(a.id);
  if (next.empty() || next.front().via_lane.empty()) return std::nullopt;
  const Lane& on = net_.graph.lane(*lane);
  const double s_m = net_.graph.node(net_.graph.nearest_node_on_lane(*lane, a.centre_m)).arc_length_m;
  const double end_m = net_.graph.node(on.last_node()).arc_length_m;
  return JunctionLink{junction_of_internal_lane(next.front().via_lane), a.lane_id, next.front().to_lane, next.front().state, false,
                      std::max(0.0, end_m - s_m - 0.5 * a.length_m)};
}

const std::vector<std::string>& JunctionRules::yields_to(const JunctionLink& link) {
  const auto key = std::make_pair(link.from_lane, link.to_lane);
  auto it = yields_to_.find(key);
  if (it == yields_to_.end()) it = yields_to_.emplace(key, session_.lane_foes(link.from_lane, link.to_lane)).first;
  return it->second;
}

bool JunctionRules::waits_off_the_carriageway(const AgentState& a) const {
  if (a.agent_class != AgentClass::pedestrian || a.speed_mps >= kWaitingSpeed_mps) return false;
  const auto lane = net_.graph.find_lane(a.lane_id);
  if (!lane) return false;
  const Lane& on = net_.graph.lane(*lane);
  if (on.function == LaneFunction::walkingarea) return true;
  return on.function == LaneFunction::normal && !on.permitted.contains(AgentClass::vehicle) && !on.permitted.contains(AgentClass::cyclist);
}

RatedAgent JunctionRules::rate(PredictedAgent agent, const AgentState& state, const std::optional<JunctionLink>& ego,
                               const PlannerParams& p) {
  RatedAgent r{std::move(agent), RightOfWay::unrelated, false};
  if (waits_off_the_carriageway(state)) {
    r.right_of_way = RightOfWay::agent_yields;
    return r;
  }
  if (!ego) return r;
  const std::optional<JunctionLink> theirs = link_of(state);
  if (!theirs || theirs->junction != ego->junction) return r;
  r.right_of_way = right_of_way(*ego, yields_to(*ego), *theirs, yields_to(*theirs));
  r.committed = committed_to(*theirs, state.speed_mps, p.agent_comfortable_decel_mps2);
  return r;
}

}  // namespace intentloop
