#pragma once
// Corner speeds for SUMO's drivers.
//
// SUMO drives a lane at its speed limit whatever the lane's shape: on the real
// nets, drivers take polyline corners at 13-16 m/s, and in one 0.1 s step the
// vehicle moves more than a metre sideways of its own heading, which no car
// can. netconvert slows a junction's internal lane by the angle between its
// ends (--junctions.limit-turn-speed), which misses the S-bends inside
// clustered junctions and every corner of the normal lanes; and a driver with
// a speed factor above 1 takes even a slowed turn faster than that. So each
// vehicle's own top speed (TraCI setMaxSpeed, which leaves the lanes' legal
// limits alone) is lowered as it approaches a corner on its route, so that it
// brakes comfortably to the corner's speed, and given back once the corner is
// behind it. Vehicles away from corners cost no TraCI call.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "bridge/sumo/sumo_session.hpp"
#include "predictor/map/lane_graph.hpp"

namespace intentloop {

class ViolationInjector;

struct CornerSpeedOptions {
  double max_lateral_accel_mps2 = 4.0;  ///< Through a corner (netconvert's turn-speed limit on our nets); 0 governs nothing.
  double braking_mps2 = 2.0;            ///< Towards a corner: comfortable, well below SUMO's 4.5 m/s2.
  double lookahead_m = 100.0;           ///< Corners this far ahead along the route count (braking from 20 m/s to 0 at 2 m/s2).
  double min_angle_deg = 2.0;           ///< Less turn within `body_length_m` is no corner.
  double body_length_m = 2.5;           ///< Over which a turn is spread: the reported centre trails the front by half a car (bridge/sumo/body_follower.hpp).
  double max_speed_factor = 2.0;        ///< SUMO's largest speed factor: corners slower than this times the limit count.
};

/// One corner of a lane's polyline: where it is and how fast it can be taken.
struct Corner {
  double arc_length_m = 0.0;  ///< Along the lane's shape.
  double speed_mps = 0.0;     ///< sqrt(max lateral accel x radius).
  double radius_m = 0.0;      ///< Body length / the polyline's turn within one body length from here.
};

/// Corners of a lane's polyline slower than `top_speed_mps`.
std::vector<Corner> slow_corners(const std::vector<Eigen::Vector2d>& shape, double top_speed_mps, const CornerSpeedOptions& options = {});

class CornerSpeedGovernor {
 public:
  /// Finds the slow corners of the vehicle lanes of `graph` (kept by
  /// reference: it must outlive the governor). With a lateral acceleration of
  /// 0 there are none, and act() sends nothing.
  explicit CornerSpeedGovernor(const LaneGraph& graph, CornerSpeedOptions options = {});

  /// Call with each frame as it comes from the session, after the injector
  /// acted: sets or gives back the top speed of every vehicle SUMO's driver
  /// drives. Vehicles that `injector` scripts and the `spared` one (the ego)
  /// are someone else's, and get their own top speed back. The commands take
  /// effect in the next step.
  void act(const Frame& frame, SumoSession& session, const ViolationInjector* injector = nullptr, const std::string& spared = {});

  /// Lanes with at least one slow corner.
  std::size_t lanes_with_corners() const;
  /// Top-speed commands sent so far (caps and give-backs).
  std::size_t commands() const { return commands_; }

 private:
  struct Governed {
    double own_max_speed_mps = 0.0;  ///< Its type's, read before the first cap.
    double cap_mps = -1.0;           ///< The cap in force; negative: none.
    std::vector<std::string> route;  ///< Its route's edges, read when first needed.
    std::size_t route_index = 0;     ///< Where it was last seen on the route.
    std::string rerouted_at_edge;    ///< The edge missing from its route when it was last read again.
    LaneId lane = kNoId;             ///< Its lane last step,
    NodeId node = kNoId;             ///< the node level with its front there,
    std::vector<LaneId> ahead;       ///< and the lanes after it on its route, within the look-ahead.
  };

  void govern(const AgentState& a, SumoSession& session, bool skipped);
  /// The speed from which the vehicle can still brake to every corner ahead.
  double allowed_speed_mps(const AgentState& a, LaneId lane, Governed& g, SumoSession& session);
  /// The lanes after `lane` on the vehicle's route, up to the look-ahead beyond its end.
  std::vector<LaneId> lanes_ahead(LaneId lane, const std::string& id, Governed& g, SumoSession& session) const;
  /// The lane after `lane` on the way to the route's next edge (through a
  /// junction's internal lanes); kNoId when the route does not say.
  LaneId next_lane(LaneId lane, const std::string& id, Governed& g, SumoSession& session) const;
  /// The edge after `edge` on the vehicle's route; nullptr at its end or off it.
  const std::string* next_route_edge(const std::string& edge, const std::string& id, Governed& g, SumoSession& session) const;
  void set_cap(const std::string& id, Governed& g, double cap_mps, SumoSession& session);
  /// The corner where `from`'s polyline meets `to`'s, if it is slow.
  std::optional<Corner> slow_joint(LaneId from, LaneId to) const;
  /// Marks the lanes from whose end a corner on `lane_with_corner` lies within the look-ahead.
  void mark_lanes_before(LaneId lane_with_corner, double corner_arc_m);
  static std::uint64_t joint_key(LaneId from, LaneId to) { return (std::uint64_t{from} << 32) | to; }
  void forget_departed(const Frame& frame);

  const LaneGraph& graph_;
  CornerSpeedOptions options_;
  std::vector<std::vector<Corner>> corners_;  ///< Per lane.
  std::unordered_map<std::uint64_t, Corner> joints_;  ///< Slow joints between a lane and a successor, by joint_key.
  std::vector<char> corner_near_;             ///< Per lane: a slow corner or joint on it or within the look-ahead after it.
  std::unordered_map<std::string, Governed> governed_;
  std::size_t commands_ = 0;
};

}  // namespace intentloop
