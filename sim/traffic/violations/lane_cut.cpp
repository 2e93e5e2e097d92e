// Lane cut: an abrupt sideways move across a lane line, onto a same-direction
// lane (any lane count away) or onto an oncoming lane and back.

#include <algorithm>

#include "sim/traffic/violations/kind.hpp"

namespace intentloop::violations {
namespace {

class LaneCutRun final : public ScriptedRun {
 public:
  using ScriptedRun::ScriptedRun;

 private:
  bool after_path(const AgentState& agent, const Frame& frame, SumoSession& session, RecordBook& book) override {
    hand_back(agent.id, frame.time_s, session, book);
    return false;
  }
};

class LaneCut final : public Kind {
 public:
  explicit LaneCut(const Road& road) : road_(road) {}
  bool scripted() const override { return true; }

  std::unique_ptr<Running> try_start(const ViolationSpec& v, const AgentState& a, const Where& w, const Frame& frame,
                                     SumoSession& session, RecordBook& book) const override {
    const LaneGraph& g = road_.graph();
    const Lane& lane = g.lane(w.lane);
    const LaneNode& here = g.node(w.node);
    bool oncoming = false;
    std::optional<LaneId> target;
    if (v.target != LaneCutTarget::oncoming) target = same_direction_target(v, w, lane);
    if (!target && v.target != LaneCutTarget::same_direction) {
      const auto lanes = road_.oncoming_lanes(here.position, w.forward, lane.edge_id);
      if (!lanes.empty()) {
        target = lanes.front().first;
        oncoming = true;
      }
    }
    if (!target) return nullptr;
    const double offset = w.left.dot(g.node(g.nearest_node_on_lane(*target, here.position)).position - here.position);
    const double cut = offset_stretch_length_m(offset - w.lateral_m, a.speed_mps, v.limits.max_lateral_accel_mps2);
    std::vector<OffsetStretch> stretches = {{cut, offset}};
    if (oncoming) {
      stretches.push_back({v.hold_s * a.speed_mps, offset});
      stretches.push_back({offset_stretch_length_m(offset, a.speed_mps, v.limits.max_lateral_accel_mps2), 0.0});
    }
    stretches.push_back({4.0, stretches.back().offset_m});  // settle before SUMO drives again
    double total = 0.0;
    for (const auto& st : stretches) total += st.length_m;
    if (w.remaining_m < total + 3.0 || !road_.straight_ahead(w, total)) return nullptr;
    const auto path = offset_path(road_.centreline_ahead(w, a.centre_m), w.lateral_m, stretches);
    if (path.empty()) return nullptr;
    auto poses = drive_path(path, a.speed_mps, a.speed_mps, a.speed_mps, v.limits, road_.step_s(), a.accel_mps2);
    if (!poses || !road_.path_is_free(*poses, frame, a.id)) return nullptr;
    const std::size_t record = book.add(a.id, ViolationType::lane_cut, frame.time_s,
                                        lane.id + " -> " + g.lane(*target).id + (oncoming ? " (oncoming) and back" : ""));
    auto run = std::make_unique<LaneCutRun>(record, std::move(*poses));
    run->start(a.id, ViolationPhase::manoeuvre, frame.time_s, session, book);
    return run;
  }

 private:
  // The same-direction lane `v.lanes` to the left, else to the right.
  std::optional<LaneId> same_direction_target(const ViolationSpec& v, const Where& w, const Lane& lane) const {
    const std::vector<LaneId>& lanes = *road_.edge_lanes(lane.edge_id);
    const auto pos = static_cast<int>(std::find(lanes.begin(), lanes.end(), w.lane) - lanes.begin());
    for (int to : {pos + v.lanes, pos - v.lanes}) {
      if (to >= 0 && to < static_cast<int>(lanes.size())) return lanes[static_cast<std::size_t>(to)];
    }
    return std::nullopt;
  }
  const Road& road_;
};

}  // namespace

std::unique_ptr<Kind> make_lane_cut(const Road& road) { return std::make_unique<LaneCut>(road); }

}  // namespace intentloop::violations
