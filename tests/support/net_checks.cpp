#include "tests/support/net_checks.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "tests/support/nets.hpp"

namespace intentloop::test {

// Every count and every lane's successor list must match what the file says.
void expect_matches_independent_reading(const SumoNet& net) {
  const nlohmann::json facts = net_facts(net.path);
  const LaneGraphCounts c = net.graph.counts();
  EXPECT_EQ(c.lanes, facts["lanes"].get<std::size_t>());
  for (int f = 0; f < kLaneFunctionCount; ++f) {
    const char* name = to_string(static_cast<LaneFunction>(f));
    EXPECT_EQ(c.lanes_by_function[f], facts["lanes_by_function"][name].get<std::size_t>()) << name;
  }
  // Our "vehicle" class counts any motor lane; sumolib's facts call that any_motor_vehicle.
  EXPECT_EQ(c.lanes_by_class[0], facts["lanes_by_class"]["any_motor_vehicle"].get<std::size_t>());
  EXPECT_EQ(c.lanes_by_class[1], facts["lanes_by_class"]["cyclist"].get<std::size_t>());
  EXPECT_EQ(c.lanes_by_class[2], facts["lanes_by_class"]["pedestrian"].get<std::size_t>());
  for (const auto& [name, count] : facts["lanes_by_vclass"].items()) {
    const auto v = parse_vclass(name);
    ASSERT_TRUE(v.has_value()) << name;
    EXPECT_EQ(c.lanes_by_vclass[static_cast<std::size_t>(*v)], count.get<std::size_t>()) << name;
  }
  std::size_t mismatches = 0;
  for (const Lane& lane : net.graph.lanes()) {
    std::set<std::string> ours;
    for (LaneId s : lane.successors) ours.insert(net.graph.lane(s).id);
    const auto expected = facts["successors"][lane.id].get<std::set<std::string>>();
    if (ours != expected && ++mismatches <= 5) ADD_FAILURE() << "successors of " << lane.id << " differ from sumolib";
    const auto& opp = facts["opposites"];
    if (opp.contains(lane.id)) {
      ASSERT_EQ(lane.opposites.size(), 1u) << lane.id;
      EXPECT_EQ(net.graph.lane(lane.opposites[0]).id, opp[lane.id].get<std::string>());
    } else {
      EXPECT_TRUE(lane.opposites.empty()) << lane.id;
    }
  }
  EXPECT_EQ(mismatches, 0u);
}

// Node spacing is bounded, and headings agree with the chord between nodes and
// turn no faster than the lane's own shape does.
void expect_well_resampled(const LaneGraph& graph) {
  const double spacing = graph.options().max_node_spacing_m;
  for (const Lane& lane : graph.lanes()) {
    ASSERT_GE(lane.node_count, 2u) << lane.id;
    double shape_turn = 0.0;
    for (std::size_t i = 1; i + 1 < lane.shape.size(); ++i) {
      const Eigen::Vector2d a = lane.shape[i] - lane.shape[i - 1], b = lane.shape[i + 1] - lane.shape[i];
      shape_turn += std::abs(angle_difference_rad(std::atan2(b.y(), b.x()), std::atan2(a.y(), a.x())));
    }
    double node_turn = 0.0;
    for (NodeId n = lane.first_node; n < lane.last_node(); ++n) {
      const LaneNode& a = graph.node(n);
      const LaneNode& b = graph.node(n + 1);
      ASSERT_LE((b.position - a.position).norm(), spacing + 1e-6) << lane.id;
      const Eigen::Vector2d chord = b.position - a.position;
      if (chord.norm() > 1e-6) {
        ASSERT_NEAR(angle_difference_rad(a.heading_rad, std::atan2(chord.y(), chord.x())), 0.0, 1e-9) << lane.id;
      }
      node_turn += std::abs(angle_difference_rad(b.heading_rad, a.heading_rad));
    }
    // Chords cut corners, so the nodes never turn more than the shape in total.
    ASSERT_LE(node_turn, shape_turn + 1e-6) << lane.id;
  }
}

}  // namespace intentloop::test
