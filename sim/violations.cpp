#include "sim/violations.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "sim/maneuver.hpp"

namespace intentloop {

ViolationSpec default_violation_spec(ViolationType type) {
  ViolationSpec v;
  v.type = type;
  switch (type) {
    case ViolationType::illegal_uturn:
      v.fraction = 0.03;
      break;
    case ViolationType::lane_cut:
      v.fraction = 0.03;
      v.min_speed_mps = 5.0;
      // Aggressive on purpose: the cut is meant to surprise.
      v.limits.max_lateral_accel_mps2 = 5.0;
      v.limits.max_yaw_rate_rad_s = 0.6;
      break;
    case ViolationType::offroad:
      v.per_hour = 30.0;
      v.limits.max_decel_mps2 = 3.0;
      break;
    case ViolationType::speeding:
      v.fraction = 0.05;
      v.min_speed_mps = 5.0;
      v.limits.max_accel_mps2 = 3.5;
      break;
    case ViolationType::red_light:
      v.fraction = 0.05;
      v.min_speed_mps = 5.0;
      break;
    case ViolationType::none:
      break;
  }
  return v;
}

namespace {

constexpr int kDefaultSpeedMode = 31;
// Bits 0-2 only: keep to the leader and the vehicle's acceleration limits, but
// ignore right of way and red lights.
constexpr int kIgnoreSignalsSpeedMode = 7;

// A per-vehicle draw that depends only on the seed, the type and the id, so it
// does not change when other vehicles come and go.
double uniform_of(std::uint64_t seed, ViolationType type, const std::string& id, std::uint64_t salt = 0) {
  std::uint64_t h = 1469598103934665603ULL;  // FNV-1a
  for (unsigned char c : id) h = (h ^ c) * 1099511628211ULL;
  h = splitmix64(h ^ splitmix64(seed * 8 + static_cast<std::uint64_t>(type)) ^ splitmix64(salt + 0x51ed));
  return static_cast<double>(h >> 11) * 0x1.0p-53;
}

// The types driven along a scripted path rather than by SUMO's own driver.
bool is_scripted(ViolationType type) {
  return type == ViolationType::illegal_uturn || type == ViolationType::lane_cut || type == ViolationType::offroad;
}

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(3);
  s << std::fixed << v;
  return s.str();
}

}  // namespace

struct ViolationInjector::Impl {
  // A violation in progress.
  struct Active {
    ViolationType type = ViolationType::none;
    std::size_t record = 0;
    std::vector<Pose> poses;  // scripted types: the pose for each coming step
    std::size_t next_pose = 0;
    bool parked = false;
    double park_until_s = std::numeric_limits<double>::infinity();
    std::string destination;  // illegal_uturn: where to route afterwards
    double end_at_s = 0.0;    // speeding
    double saved_speed_factor = 1.0, saved_accel_mps2 = 0.0;
    std::string traffic_light, start_edge;  // red_light
    int link_index = -1;
    bool entered = false;
    bool restored = false;  // speeding: settings back, still labelled while above the threshold
    double label_over_limit_mps = 0.0;  // speeding: the labelling threshold above the limit
  };

  struct Where {
    LaneId lane = kNoId;
    NodeId node = kNoId;
    Eigen::Vector2d forward, left;
    double lateral_m = 0.0;    // the vehicle's centre left of the lane centreline
    double remaining_m = 0.0;  // along the lane to its end
  };

  const ViolationsSpec& spec;
  const SumoNet& net;
  std::uint64_t seed;
  double step_s;
  std::unordered_map<std::string, std::vector<LaneId>> edge_vehicle_lanes;  // by index, normal lanes only
  std::set<std::pair<std::string, std::string>> connected_edges;
  std::map<std::string, Active> active;  // ordered: commands go out in a fixed order
  std::unordered_set<std::string> done;   // at most one violation per vehicle
  std::vector<ViolationRecord> records;
  std::unordered_map<std::string, std::vector<std::size_t>> records_of;
  std::vector<double> next_event_s;  // per spec; per_hour types only
  std::vector<std::uint64_t> events_drawn;
  std::size_t red_light_misses = 0;
  const Frame* current_frame = nullptr;  // the frame being acted on

  Impl(const ViolationsSpec& s, const SumoNet& n, std::uint64_t sd, double dt) : spec(s), net(n), seed(sd), step_s(dt) {
    const LaneGraph& g = net.graph;
    for (LaneId id = 0; id < g.lanes().size(); ++id) {
      const Lane& lane = g.lane(id);
      if (lane.function == LaneFunction::normal && lane.permitted.contains(AgentClass::vehicle)) {
        edge_vehicle_lanes[lane.edge_id].push_back(id);
      }
    }
    for (auto& [edge, lanes] : edge_vehicle_lanes) {
      std::sort(lanes.begin(), lanes.end(), [&](LaneId a, LaneId b) { return g.lane(a).index < g.lane(b).index; });
    }
    for (const SumoConnection& c : net.connections) {
      connected_edges.insert({g.lane(c.from).edge_id, g.lane(c.to).edge_id});
    }
    next_event_s.assign(spec.types.size(), std::numeric_limits<double>::infinity());
    events_drawn.assign(spec.types.size(), 0);
    for (std::size_t i = 0; i < spec.types.size(); ++i) {
      if (spec.types[i].per_hour > 0.0) next_event_s[i] = spec.types[i].after_s + exponential_gap_s(i);
    }
  }

  // Gaps of a Poisson process, from the seed alone.
  double exponential_gap_s(std::size_t i) {
    const double u = uniform_of(seed, spec.types[i].type, "#poisson", events_drawn[i]++);
    return -std::log1p(-u) * 3600.0 / spec.types[i].per_hour;
  }

  std::optional<Where> where_is(const AgentState& a) const {
    const LaneGraph& g = net.graph;
    if (a.lane_id.empty() || a.lane_id.front() == ':') return std::nullopt;
    const auto lane = g.find_lane(a.lane_id);
    if (!lane) return std::nullopt;
    const Lane& l = g.lane(*lane);
    if (l.function != LaneFunction::normal || !l.permitted.contains(AgentClass::vehicle)) return std::nullopt;
    Where w;
    w.lane = *lane;
    w.node = g.nearest_node_on_lane(*lane, a.centre_m);
    const LaneNode& n = g.node(w.node);
    w.forward = Eigen::Vector2d(std::cos(n.heading_rad), std::sin(n.heading_rad));
    w.left = Eigen::Vector2d(-w.forward.y(), w.forward.x());
    w.lateral_m = w.left.dot(a.centre_m - n.position);
    w.remaining_m = g.node(l.last_node()).arc_length_m - n.arc_length_m;
    return w;
  }

  // The lane centreline from level with the vehicle to the lane's end, so a
  // path along it starts where the vehicle is.
  std::vector<Eigen::Vector2d> centreline_ahead(const Where& w, const Eigen::Vector2d& centre_m) const {
    const LaneGraph& g = net.graph;
    const Eigen::Vector2d at = g.node(w.node).position;
    const double along = w.forward.dot(centre_m - at);
    std::vector<Eigen::Vector2d> out = {at + along * w.forward};
    for (NodeId n = w.node; n <= g.lane(w.lane).last_node(); ++n) {
      if (w.forward.dot(g.node(n).position - out.front()) > 0.05) out.push_back(g.node(n).position);
    }
    return out;
  }

  // Whether the lane keeps its heading for `length_m` ahead: the scripted paths
  // assume a straight road.
  bool straight_ahead(const Where& w, double length_m) const {
    const LaneGraph& g = net.graph;
    const double h0 = g.node(w.node).heading_rad, s0 = g.node(w.node).arc_length_m;
    for (NodeId n = w.node; n <= g.lane(w.lane).last_node() && g.node(n).arc_length_m <= s0 + length_m; ++n) {
      if (std::abs(angle_difference_rad(g.node(n).heading_rad, h0)) > 8.0 * std::numbers::pi / 180.0) return false;
    }
    return true;
  }

  // Opposite-direction vehicle lanes of other edges level with `point`, as
  // (lane, offset to the left of `forward`), nearest first.
  std::vector<std::pair<LaneId, double>> oncoming_lanes(const Eigen::Vector2d& point, const Eigen::Vector2d& forward,
                                                        const std::string& own_edge) const {
    const LaneGraph& g = net.graph;
    const Eigen::Vector2d left(-forward.y(), forward.x());
    const double heading = std::atan2(forward.y(), forward.x());
    std::map<LaneId, std::pair<double, double>> best;  // lane -> (|longitudinal|, lateral)
    for (const NodeHit& hit : g.nearest_nodes(point + 8.0 * left, 300, AgentClass::vehicle)) {
      if (hit.distance_m > 14.0) break;
      const LaneNode& n = g.node(hit.node);
      const Lane& lane = g.lane(n.lane);
      if (lane.function != LaneFunction::normal || lane.edge_id == own_edge) continue;
      if (std::abs(angle_difference_rad(n.heading_rad, heading)) < 165.0 * std::numbers::pi / 180.0) continue;
      const Eigen::Vector2d d = n.position - point;
      const double along = std::abs(forward.dot(d)), lateral = left.dot(d);
      if (along > 1.0 || lateral <= 0.0) continue;
      auto [it, inserted] = best.try_emplace(n.lane, along, lateral);
      if (!inserted && along < it->second.first) it->second = {along, lateral};
    }
    std::vector<std::pair<LaneId, double>> out;
    for (const auto& [lane, v] : best) out.push_back({lane, v.second});
    std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
    return out;
  }

  // Whether the scripted drive meets nobody: every other agent moved on at its
  // current velocity must stay clear of the path, up to 2 s past its end. An
  // illegal manoeuvre here is reckless, not suicidal.
  bool path_is_free(const std::vector<Pose>& poses, const Frame& frame, const std::string& self) const {
    constexpr double kClearance_m = 4.0;
    const std::size_t every = 3;
    const Pose& last = poses.back();
    const Eigen::Vector2d last_forward(std::cos(last.heading_rad), std::sin(last.heading_rad));
    const std::size_t beyond = static_cast<std::size_t>(std::llround(2.0 / step_s));
    for (std::size_t k = 0; k < poses.size() + beyond; k += every) {
      const double tau = static_cast<double>(k + 1) * step_s;
      const Eigen::Vector2d p = k < poses.size() ? poses[k].centre_m
                                                 : Eigen::Vector2d(last.centre_m + last.speed_mps * static_cast<double>(k + 1 - poses.size()) * step_s * last_forward);
      for (const AgentState& a : frame.agents) {
        if (a.id == self) continue;
        if ((a.centre_m + tau * a.velocity_mps - p).squaredNorm() < kClearance_m * kClearance_m) return false;
      }
    }
    return true;
  }

  // Opens a phase of a record at t; a phase of the same kind that ended less
  // than `merge_s` ago is reopened instead.
  void open_phase(std::size_t record, ViolationPhase phase, double t, double merge_s = 0.0) {
    auto& phases = records[record].phases;
    if (!phases.empty() && phases.back().phase == phase && t - phases.back().end_s <= merge_s + 1e-9) {
      phases.back().end_s = std::numeric_limits<double>::infinity();
      return;
    }
    phases.push_back({phase, t, std::numeric_limits<double>::infinity()});
  }
  void close_phase(std::size_t record, double t) {
    auto& phases = records[record].phases;
    if (!phases.empty() && !std::isfinite(phases.back().end_s)) phases.back().end_s = t;
  }
  bool phase_open(std::size_t record) const {
    const auto& phases = records[record].phases;
    return !phases.empty() && !std::isfinite(phases.back().end_s);
  }

  // Records a violation of `a` starting now and returns its running state.
  Active& begin(const AgentState& a, ViolationType type, double time_s, std::string detail) {
    records.push_back({a.id, type, time_s, std::numeric_limits<double>::infinity(), std::move(detail)});
    records_of[a.id].push_back(records.size() - 1);
    done.insert(a.id);
    Active& act = active[a.id];
    act.type = type;
    act.record = records.size() - 1;
    return act;
  }

  bool eligible_road(const ViolationSpec& v, const AgentState& a, const Where& w) const {
    const Lane& lane = net.graph.lane(w.lane);
    const auto lanes = edge_vehicle_lanes.find(lane.edge_id);
    const int count = lanes == edge_vehicle_lanes.end() ? 0 : static_cast<int>(lanes->second.size());
    return count >= v.min_lanes && lane.speed_limit_mps >= v.min_speed_limit_mps &&
           lane.speed_limit_mps <= v.max_speed_limit_mps && a.speed_mps >= v.min_speed_mps;
  }

  bool try_uturn(const ViolationSpec& v, const AgentState& a, const Where& w, SumoSession& session, double t) {
    const LaneGraph& g = net.graph;
    const Lane& lane = g.lane(w.lane);
    if (g.node(w.node).arc_length_m < 15.0) return false;  // mid-block, not at the junction
    const KinematicLimits& k = v.limits;
    const double slowest_turn = std::min(std::sqrt(k.max_lateral_accel_mps2 * k.min_turn_radius_m),
                                         k.max_yaw_rate_rad_s * k.min_turn_radius_m);
    const double lead_in = std::max(3.0, (a.speed_mps * a.speed_mps - slowest_turn * slowest_turn) / (1.2 * k.max_decel_mps2)) + 2.0;
    const Eigen::Vector2d turn_point = a.centre_m + lead_in * w.forward;
    std::optional<std::pair<LaneId, double>> target;
    for (const auto& candidate : oncoming_lanes(turn_point, w.forward, lane.edge_id)) {
      if (candidate.second >= 2.0 * k.min_turn_radius_m) {
        target = candidate;
        break;
      }
    }
    if (!target) return false;
    const double radius = 0.5 * target->second;
    // Clothoid transitions long enough for the yaw-acceleration limit at the turn's speed.
    const double turn_speed = std::min(std::sqrt(k.max_lateral_accel_mps2 * radius), k.max_yaw_rate_rad_s * radius);
    const double transition_m = std::max(2.0, 1.2 * turn_speed * turn_speed / (radius * k.max_yaw_accel_rad_s2));
    const Lane& opposite = g.lane(target->first);
    // Illegal means no turnaround connection could take the vehicle there.
    if (connected_edges.contains({lane.edge_id, opposite.edge_id})) return false;
    const double lead_out = 6.0;
    const Eigen::Vector2d end_point = turn_point + target->second * w.left;
    const LaneNode& end_node = g.node(g.nearest_node_on_lane(target->first, end_point));
    const double opposite_remaining = g.node(opposite.last_node()).arc_length_m - end_node.arc_length_m;
    // Room on the opposite lane for SUMO to take over before the next junction.
    if (end_node.arc_length_m < 2.0 || opposite_remaining < lead_out + 30.0) return false;
    const double heading = std::atan2(w.forward.y(), w.forward.x());
    const auto path = uturn_path(a.centre_m, heading, lead_in, target->second, lead_out, transition_m);
    if (path.empty()) return false;
    double reach_m = 0.0;  // how far ahead the turn goes
    for (const Eigen::Vector2d& p : path) reach_m = std::max(reach_m, w.forward.dot(p - a.centre_m));
    if (w.remaining_m < reach_m + 5.0 || !straight_ahead(w, reach_m + 5.0)) return false;
    auto poses = drive_path(path, a.speed_mps, a.speed_mps, 1.8 * turn_speed, k, step_s, a.accel_mps2);
    if (!poses || !path_is_free(*poses, *current_frame, a.id)) return false;
    const std::vector<std::string> route = session.route(a.id);
    Active& act = begin(a, ViolationType::illegal_uturn, t, lane.id + " -> " + opposite.id + " (radius " + fmt(radius) + " m)");
    act.poses = std::move(*poses);
    act.destination = route.empty() ? std::string() : route.back();
    return true;
  }

  bool try_lane_cut(const ViolationSpec& v, const AgentState& a, const Where& w, double t) {
    const LaneGraph& g = net.graph;
    const Lane& lane = g.lane(w.lane);
    const LaneNode& here = g.node(w.node);
    std::optional<LaneId> target;
    bool oncoming = false;
    if (v.target != LaneCutTarget::oncoming) {
      const auto& lanes = edge_vehicle_lanes.at(lane.edge_id);
      const auto pos = static_cast<int>(std::find(lanes.begin(), lanes.end(), w.lane) - lanes.begin());
      for (int to : {pos + v.lanes, pos - v.lanes}) {
        if (to >= 0 && to < static_cast<int>(lanes.size())) {
          target = lanes[static_cast<std::size_t>(to)];
          break;
        }
      }
    }
    if (!target && v.target != LaneCutTarget::same_direction) {
      const auto lanes = oncoming_lanes(here.position, w.forward, lane.edge_id);
      if (!lanes.empty()) {
        target = lanes.front().first;
        oncoming = true;
      }
    }
    if (!target) return false;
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
    if (w.remaining_m < total + 3.0 || !straight_ahead(w, total)) return false;
    const auto path = offset_path(centreline_ahead(w, a.centre_m), w.lateral_m, stretches);
    if (path.empty()) return false;
    auto poses = drive_path(path, a.speed_mps, a.speed_mps, a.speed_mps, v.limits, step_s, a.accel_mps2);
    if (!poses || !path_is_free(*poses, *current_frame, a.id)) return false;
    begin(a, ViolationType::lane_cut, t, lane.id + " -> " + g.lane(*target).id + (oncoming ? " (oncoming) and back" : "")).poses =
        std::move(*poses);
    return true;
  }

  bool try_offroad(const ViolationSpec& v, const AgentState& a, const Where& w, double t) {
    const LaneGraph& g = net.graph;
    const Lane& lane = g.lane(w.lane);
    // Only from the rightmost vehicle lane: the vehicle pulls off to its own side.
    if (edge_vehicle_lanes.at(lane.edge_id).front() != w.lane) return false;
    const KinematicLimits& k = v.limits;
    const double braking = a.speed_mps * a.speed_mps / (2.0 * 0.6 * k.max_decel_mps2) + 5.0;
    const auto reference = centreline_ahead(w, a.centre_m);
    for (double offset = -4.0; offset >= -30.0; offset -= 1.0) {
      const double pull = std::max(offset_stretch_length_m(offset - w.lateral_m, a.speed_mps, k.max_lateral_accel_mps2), braking);
      const std::vector<OffsetStretch> stretches = {{pull, offset}, {6.0, offset}};
      if (w.remaining_m < pull + 9.0) return false;
      if (!straight_ahead(w, pull + 6.0)) return false;
      const auto path = offset_path(reference, w.lateral_m, stretches);
      if (path.empty()) return false;
      // The stop must be clear of every vehicle lane, and the way there must not
      // cross another road.
      const Eigen::Vector2d stop = path.back();
      const auto nearest = g.nearest_nodes(stop, 1, AgentClass::vehicle);
      if (nearest.empty()) return false;
      const double half_width = 0.5 * g.lane(g.node(nearest.front().node).lane).width_m;
      const auto centreline = g.distance_to_vehicle_centreline_m(stop, v.clearance_m + half_width + 1.0);
      if (centreline && *centreline - half_width < v.clearance_m) continue;
      bool left_road = false, crosses = false;
      for (const auto& p : path) {
        const bool drivable = g.is_drivable(p);
        if (!drivable) left_road = true;
        else if (left_road) crosses = true;
      }
      if (crosses) return false;
      auto poses = drive_path(path, a.speed_mps, a.speed_mps, 0.0, k, step_s, a.accel_mps2);
      if (!poses || !path_is_free(*poses, *current_frame, a.id)) return false;
      Active& act = begin(a, ViolationType::offroad, t, lane.id + ", stops " + fmt(-offset) + " m to its right");
      act.poses = std::move(*poses);
      if (v.park_s > 0.0) act.park_until_s = t + static_cast<double>(act.poses.size()) * step_s + v.park_s;
      return true;
    }
    return false;
  }

  bool try_speeding(const ViolationSpec& v, const AgentState& a, const Where& w, SumoSession& session, double t) {
    const Lane& lane = net.graph.lane(w.lane);
    if (a.speed_mps < 0.6 * lane.speed_limit_mps || lane.speed_limit_mps <= 0.0) return false;
    if (session.leader(a.id, 80.0)) return false;  // speeding needs an open road
    const double saved_speed_factor = session.speed_factor(a.id), saved_accel_mps2 = session.max_accel(a.id);
    Active& act = begin(a, ViolationType::speeding, t, lane.id + ", aims for " + fmt(lane.speed_limit_mps + v.over_limit_mps) + " m/s");
    act.saved_speed_factor = saved_speed_factor;
    act.saved_accel_mps2 = saved_accel_mps2;
    act.end_at_s = t + v.duration_s;
    act.label_over_limit_mps = v.label_over_limit_mps;
    // SUMO caps setSpeed at the limit; the speed factor is how its drivers speed.
    const double factor = (lane.speed_limit_mps + v.over_limit_mps) / lane.speed_limit_mps;
    session.set_speed_factor(a.id, factor);
    session.set_max_accel(a.id, std::max(act.saved_accel_mps2, v.limits.max_accel_mps2));
    return true;
  }

  bool try_red_light(const ViolationSpec& v, const AgentState& a, const Where& w, SumoSession& session, double t) {
    const auto signals = session.next_signals(a.id);
    if (signals.empty()) return false;
    const NextSignal& next = signals.front();
    if (next.state != 'r' || next.distance_m > v.max_distance_m || next.distance_m < std::max(3.0, 0.5 * a.speed_mps)) return false;
    // The first in line: a queue ahead would stop it anyway.
    if (const auto leader = session.leader(a.id, next.distance_m + 5.0); leader && leader->gap_m < next.distance_m) return false;
    // Still red when it gets there.
    const double arrival_s = next.distance_m / std::max(a.speed_mps, 1.0);
    if (session.next_switch_s(next.traffic_light) - t < arrival_s + 1.0) return false;
    session.set_speed_mode(a.id, kIgnoreSignalsSpeedMode);
    Active& act = begin(a, ViolationType::red_light, t, next.traffic_light + " link " + std::to_string(next.link_index) +
                                                          ", red, " + fmt(next.distance_m) + " m ahead");
    act.traffic_light = next.traffic_light;
    act.link_index = next.link_index;
    act.start_edge = net.graph.lane(w.lane).edge_id;
    act.end_at_s = t + 30.0;
    return true;
  }

  bool try_start(const ViolationSpec& v, const AgentState& a, SumoSession& session, double t) {
    const auto w = where_is(a);
    if (!w || !eligible_road(v, a, *w)) return false;
    // A scripted path starts along the lane, within 1 degree of it (the path's
    // heading is the lane's, so a larger step would jolt the yaw rate): not while
    // the vehicle still turns out of a junction or changes lanes its own way.
    if (is_scripted(v.type) && (std::abs(angle_difference_rad(a.heading_rad, net.graph.node(w->node).heading_rad)) > 1.0 * std::numbers::pi / 180.0 ||
                     std::abs(w->lateral_m) > 0.5)) {
      return false;
    }
    // Nor in the middle of one of SUMO's continuous lane changes: moving a
    // vehicle whose manoeuvre is under way leaves SUMO's lane changer holding
    // the lanes it left (MSLaneChanger::continueChange).
    if (is_scripted(v.type) && std::abs(session.lateral_lane_offset_m(a.id)) > 0.05) return false;
    bool started = false;
    switch (v.type) {
      case ViolationType::illegal_uturn: started = try_uturn(v, a, *w, session, t); break;
      case ViolationType::lane_cut: started = try_lane_cut(v, a, *w, t); break;
      case ViolationType::offroad: started = try_offroad(v, a, *w, t); break;
      case ViolationType::speeding: started = try_speeding(v, a, *w, session, t); break;
      case ViolationType::red_light: started = try_red_light(v, a, *w, session, t); break;
      case ViolationType::none: break;
    }
    // While the script drives, SUMO must start no lane change of its own.
    if (started && is_scripted(v.type)) {
      session.set_lane_change_mode(a.id, 0);
      Active& act = active.at(a.id);
      open_phase(act.record, v.type == ViolationType::offroad ? ViolationPhase::leave_road : ViolationPhase::manoeuvre, t);
      // The first pose is one step after this frame's state: it must be the next frame's.
      const Pose& first = act.poses[act.next_pose++];
      session.place_vehicle(a.id, first.centre_m, first.heading_rad, first.speed_mps);
    }
    return started;
  }

  // Advances one running violation; false when it is over.
  bool advance(const std::string& id, Active& act, const AgentState* agent, const Frame& frame, SumoSession& session) {
    const double t = frame.time_s;
    ViolationRecord& record = records[act.record];
    if (agent == nullptr) {  // the vehicle left the simulation
      close_phase(act.record, t);
      if (!std::isfinite(record.end_s)) record.end_s = t;
      return false;
    }
    switch (act.type) {
      case ViolationType::illegal_uturn:
      case ViolationType::lane_cut:
      case ViolationType::offroad: {
        if (act.next_pose < act.poses.size()) {
          const Pose& p = act.poses[act.next_pose++];
          session.place_vehicle(id, p.centre_m, p.heading_rad, p.speed_mps);
          return true;
        }
        if (act.type == ViolationType::offroad) {
          if (t >= act.park_until_s) {  // it leaves, rather than lingering off the map
            session.remove_vehicle(id);
            close_phase(act.record, t);
            record.end_s = t;
            return false;
          }
          if (!act.parked) {  // the stop: leaving the road ends, parking begins
            close_phase(act.record, t);
            open_phase(act.record, ViolationPhase::parked, t);
          }
          act.parked = true;
          session.place_vehicle(id, act.poses.back().centre_m, act.poses.back().heading_rad, 0.0);
          return true;
        }
        // Back to SUMO, which now has the vehicle on the lane it was put on.
        session.release_vehicle(id);
        session.set_lane_change_mode(id, kDefaultLaneChangeMode);
        close_phase(act.record, t);
        if (act.type == ViolationType::illegal_uturn && !act.destination.empty()) {
          const std::string edge = agent->lane_id.substr(0, agent->lane_id.rfind('_'));
          if (edge != act.destination) session.change_target(id, act.destination);
        }
        record.end_s = t;
        return false;
      }
      case ViolationType::speeding: {
        // Labelled only while it actually speeds: above the limit by the threshold.
        const auto lane = net.graph.find_lane(agent->lane_id);
        const double limit = lane ? net.graph.lane(*lane).speed_limit_mps : std::numeric_limits<double>::infinity();
        const bool above = agent->speed_mps > limit + act.label_over_limit_mps;
        if (above && !phase_open(act.record)) open_phase(act.record, ViolationPhase::over_limit, t, 1.0);
        if (!above && phase_open(act.record)) close_phase(act.record, t);
        if (!act.restored && t >= act.end_at_s) {
          session.set_speed_factor(id, act.saved_speed_factor);
          session.set_max_accel(id, act.saved_accel_mps2);
          act.restored = true;
          record.end_s = t;
        }
        // After the settings are back it slows down; the label follows until it is no longer above.
        return !act.restored || (phase_open(act.record) && t < act.end_at_s + 20.0);
      }
      case ViolationType::red_light: {
        const bool internal = !agent->lane_id.empty() && agent->lane_id.front() == ':';
        if (internal && !act.entered) {
          act.entered = true;
          const auto light = std::find_if(frame.signals.begin(), frame.signals.end(),
                                          [&](const SignalState& s) { return s.id == act.traffic_light; });
          const bool red = light != frame.signals.end() && act.link_index >= 0 &&
                           static_cast<std::size_t>(act.link_index) < light->state.size() &&
                           (light->state[static_cast<std::size_t>(act.link_index)] == 'r');
          if (!red) ++red_light_misses;
          else open_phase(act.record, ViolationPhase::red_entry, t);
        }
        const std::string edge = agent->lane_id.substr(0, agent->lane_id.rfind('_'));
        const bool past = !internal && !agent->lane_id.empty() && edge != act.start_edge;
        if (!past && t < act.end_at_s) return true;
        close_phase(act.record, t);
        if (!act.entered) ++red_light_misses;
        session.set_speed_mode(id, kDefaultSpeedMode);
        record.end_s = t;
        return false;
      }
      case ViolationType::none:
        break;
    }
    return false;
  }

  void act(const Frame& frame, SumoSession& session) {
    current_frame = &frame;
    const double t = frame.time_s;
    std::unordered_map<std::string_view, const AgentState*> present;
    present.reserve(frame.agents.size());
    for (const AgentState& a : frame.agents) present.emplace(a.id, &a);
    for (auto it = active.begin(); it != active.end();) {
      const auto found = present.find(it->first);
      if (advance(it->first, it->second, found == present.end() ? nullptr : found->second, frame, session)) ++it;
      else it = active.erase(it);
    }
    for (std::size_t i = 0; i < spec.types.size(); ++i) {
      const ViolationSpec& v = spec.types[i];
      if (t < v.after_s) continue;
      if (v.fraction > 0.0) {
        for (const AgentState& a : frame.agents) {
          if (a.agent_class != AgentClass::vehicle || done.contains(a.id)) continue;
          if (uniform_of(seed, v.type, a.id) >= v.fraction) continue;
          try_start(v, a, session, t);
        }
      } else if (v.per_hour > 0.0 && t >= next_event_s[i]) {
        // The event goes to the first eligible vehicle in a seeded order.
        std::vector<std::pair<double, const AgentState*>> order;
        for (const AgentState& a : frame.agents) {
          if (a.agent_class == AgentClass::vehicle && !done.contains(a.id)) {
            order.push_back({uniform_of(seed, v.type, a.id, events_drawn[i]), &a});
          }
        }
        std::sort(order.begin(), order.end(), [](const auto& x, const auto& y) { return x.first < y.first || (x.first == y.first && x.second->id < y.second->id); });
        for (const auto& [u, a] : order) {
          if (try_start(v, *a, session, t)) {
            next_event_s[i] = t + exponential_gap_s(i);
            break;
          }
        }
      }
    }
  }
};

ViolationInjector::ViolationInjector(const ViolationsSpec& spec, const SumoNet& net, std::uint64_t seed, double step_length_s)
    : impl_(std::make_unique<Impl>(spec, net, seed, step_length_s)) {}
ViolationInjector::~ViolationInjector() = default;

void ViolationInjector::act(const Frame& frame, SumoSession& session) { impl_->act(frame, session); }

void ViolationInjector::finish(double time_s) {
  for (auto& [id, act] : impl_->active) {
    ViolationRecord& r = impl_->records[act.record];
    impl_->close_phase(act.record, time_s);
    if (!std::isfinite(r.end_s)) r.end_s = time_s;
  }
  impl_->active.clear();
}

const std::vector<ViolationRecord>& ViolationInjector::records() const { return impl_->records; }

ViolationLabel ViolationInjector::label(const std::string& agent, double time_s, double horizon_s) const {
  const auto it = impl_->records_of.find(agent);
  if (it == impl_->records_of.end()) return {};
  ViolationLabel best;
  for (std::size_t i : it->second) {
    const ViolationRecord& r = impl_->records[i];
    for (const PhaseSpan& p : r.phases) {
      // Phases span [start_s, end_s): end_s is the first step after the behaviour,
      // so the window must hold a step before it.
      const bool overlaps = p.start_s <= time_s + horizon_s + 1e-9 && p.end_s > time_s + impl_->step_s + 1e-9;
      if (overlaps && (best.type == ViolationType::none || p.start_s < best.start_s)) best = {r.type, p.phase, p.start_s};
    }
  }
  return best;
}

std::size_t ViolationInjector::red_light_misses() const { return impl_->red_light_misses; }

}  // namespace intentloop
