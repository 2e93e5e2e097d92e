// Off-road: from the rightmost lane, the vehicle pulls off to its right, stops
// clear of every road, parks, and leaves the simulation.

#include <algorithm>
#include <limits>

#include "sim/traffic/violations/kind.hpp"

namespace intentloop::violations {
namespace {

class OffroadRun final : public ScriptedRun {
 public:
  OffroadRun(std::size_t record, std::vector<Pose> poses, double park_until_s)
      : ScriptedRun(record, std::move(poses)), park_until_s_(park_until_s) {}

 private:
  bool after_path(const AgentState& agent, const Frame& frame, SumoSession& session, RecordBook& book) override {
    const double t = frame.time_s;
    if (t >= park_until_s_) {  // it leaves, rather than lingering off the map
      session.remove_vehicle(agent.id);
      book.close_phase(record(), t);
      book.at(record()).end_s = t;
      return false;
    }
    if (!parked_) {  // the stop: leaving the road ends, parking begins
      book.close_phase(record(), t);
      book.open_phase(record(), ViolationPhase::parked, t);
      parked_ = true;
    }
    session.place_vehicle(agent.id, poses().back().centre_m, poses().back().heading_rad, 0.0);
    return true;
  }
  double park_until_s_;
  bool parked_ = false;
};

class Offroad final : public Kind {
 public:
  explicit Offroad(const Road& road) : road_(road) {}
  bool scripted() const override { return true; }

  std::unique_ptr<Running> try_start(const ViolationSpec& v, const AgentState& a, const Where& w, const Frame& frame,
                                     SumoSession& session, RecordBook& book) const override {
    const Lane& lane = road_.graph().lane(w.lane);
    // Only from the rightmost vehicle lane: the vehicle pulls off to its own side.
    if (road_.edge_lanes(lane.edge_id)->front() != w.lane) return nullptr;
    const double braking = a.speed_mps * a.speed_mps / (2.0 * 0.6 * v.limits.max_decel_mps2) + 5.0;
    const auto reference = road_.centreline_ahead(w, a.centre_m);
    for (double offset = -4.0; offset >= -30.0; offset -= 1.0) {
      const double pull = std::max(offset_stretch_length_m(offset - w.lateral_m, a.speed_mps, v.limits.max_lateral_accel_mps2), braking);
      if (w.remaining_m < pull + 9.0 || !road_.straight_ahead(w, pull + 6.0)) return nullptr;
      const auto path = offset_path(reference, w.lateral_m, {{pull, offset}, {6.0, offset}});
      if (path.empty()) return nullptr;
      if (!clear_of_the_road(v, path.back())) continue;  // further out
      if (crosses_another_road(path)) return nullptr;
      auto poses = drive_path(path, a.speed_mps, a.speed_mps, 0.0, v.limits, road_.step_s(), a.accel_mps2);
      if (!poses || !road_.path_is_free(*poses, frame, a.id)) return nullptr;
      const double t = frame.time_s;
      const std::size_t record = book.add(a.id, ViolationType::offroad, t, lane.id + ", stops " + fmt3(-offset) + " m to its right");
      const double park_until_s = v.park_s > 0.0 ? t + static_cast<double>(poses->size()) * road_.step_s() + v.park_s
                                                 : std::numeric_limits<double>::infinity();
      auto run = std::make_unique<OffroadRun>(record, std::move(*poses), park_until_s);
      run->start(a.id, ViolationPhase::leave_road, t, session, book);
      return run;
    }
    return nullptr;
  }

 private:
  // The stop must be clear of every vehicle lane by the clearance.
  bool clear_of_the_road(const ViolationSpec& v, const Eigen::Vector2d& stop) const {
    const LaneGraph& g = road_.graph();
    const auto nearest = g.nearest_nodes(stop, 1, AgentClass::vehicle);
    if (nearest.empty()) return false;
    const double half_width = 0.5 * g.lane(g.node(nearest.front().node).lane).width_m;
    const auto centreline = g.distance_to_vehicle_centreline_m(stop, v.clearance_m + half_width + 1.0);
    return !(centreline && *centreline - half_width < v.clearance_m);
  }
  // Off the road and back on it again: the way to the stop crosses another road.
  bool crosses_another_road(const std::vector<Eigen::Vector2d>& path) const {
    bool left_road = false;
    for (const auto& p : path) {
      const bool drivable = road_.graph().is_drivable(p);
      if (!drivable) left_road = true;
      else if (left_road) return true;
    }
    return false;
  }
  const Road& road_;
};

}  // namespace

std::unique_ptr<Kind> make_offroad(const Road& road) { return std::make_unique<Offroad>(road); }

}  // namespace intentloop::violations
