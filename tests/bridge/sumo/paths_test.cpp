// The SUMO bridge with real SUMO: scenarios, both backends, sampling, datasets
// and failures. Each test simulates a few seconds.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <signal.h>
#include <sys/types.h>

#include <atomic>
#include <cmath>
#include <numbers>
#include <cstring>
#include <chrono>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <span>
#include <thread>

#include "bridge/data/dataset.hpp"
#include "bridge/sumo/heading.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/process.hpp"
#include "common/math_util.hpp"
#include "bridge/data/state_tracks.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "bridge/data/sample_cutter.hpp"
#include "sim/record/record.hpp"
#include "sim/record/run_sampler.hpp"
#include "sim/scenario/scenario.hpp"
#include "tests/support/nets.hpp"

#include "tests/support/bridge_fixture.hpp"

namespace intentloop {
namespace {
using test::ScratchDir;

// The largest turn between consecutive segments of vehicle lane shapes, within
// a lane and from a lane's last segment into a successor's first.
double sharpest_corner_rad(const LaneGraph& g) {
  auto heading = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return std::atan2(b.y() - a.y(), b.x() - a.x()); };
  double worst = 0.0;
  for (const Lane& lane : g.lanes()) {
    if (!lane.vclasses.contains(VClass::passenger)) continue;
    const auto& p = lane.shape;
    for (std::size_t i = 1; i + 1 < p.size(); ++i) {
      worst = std::max(worst, std::abs(angle_difference_rad(heading(p[i], p[i + 1]), heading(p[i - 1], p[i]))));
    }
    for (LaneId next : lane.successors) {
      const auto& q = g.lane(next).shape;
      if (!g.lane(next).vclasses.contains(VClass::passenger)) continue;
      worst = std::max(worst, std::abs(angle_difference_rad(heading(q[0], q[1]), heading(p[p.size() - 2], p.back()))));
    }
  }
  return worst;
}

// The largest change of node heading from a lane's last node into a successor's first.
double sharpest_node_joint_rad(const LaneGraph& g) {
  double worst = 0.0;
  for (const Lane& lane : g.lanes()) {
    if (!lane.vclasses.contains(VClass::passenger)) continue;
    for (LaneId next : lane.successors) {
      if (!g.lane(next).vclasses.contains(VClass::passenger)) continue;
      worst = std::max(worst, std::abs(angle_difference_rad(g.node(g.lane(next).first_node).heading_rad, g.node(lane.last_node()).heading_rad)));
    }
  }
  return worst;
}

TEST_F(Bridge, CompiledNetsTurnSmoothlyAcrossJunctions) {
  // The lane shapes the graph's node headings come from turn by at most 8.5
  // degrees at any vertex or lane joint (internal lanes of 20 points, round
  // corners); the same grid with netconvert's defaults turns by over 20.
  std::string text = kSmallScenario;
  text.replace(text.find("  crossings: true\n"), 17, "  crossings: true\n  turnarounds: false\n");
  const CompiledScenario c = build_scenario(load_scenario(scenario_file(text)), 7, cache());
  const double bound_rad = 8.5 * std::numbers::pi / 180.0;
  const SumoNet compiled = load_sumo_net(c.net_file);
  EXPECT_LE(sharpest_corner_rad(compiled.graph), bound_rad);
  // The node headings themselves (each the chord to the next node, 1 m on) change
  // across a junction joint by at most 13.5 degrees here: the chord of the
  // tightest turn (radius about 3.6 m) over one node spacing.
  EXPECT_LE(sharpest_node_joint_rad(compiled.graph), 13.5 * std::numbers::pi / 180.0);
  const SumoNet defaults = load_sumo_net(test::netgenerate(dir.path(), "defaults", {"--grid", "--grid.number", "3", "--grid.length", "80",
                                                                                     "--default.lanenumber", "2", "--no-turnarounds"}));
  EXPECT_GT(sharpest_corner_rad(defaults.graph), 20.0 * std::numbers::pi / 180.0);

}

TEST_F(Bridge, RecordedPathsBendNoMoreThanACarsAndNoVehicleJumpsSideways) {
  // On a generated net and on Berlin's: no vehicle faster than 2 m/s turns more
  // than 10 degrees in a step or beyond 8 m/s2 (yaw rate x speed), none moves
  // sideways by more than 1 m in a step, and, from positions alone, no path
  // bends beyond 10 m/s2 (tests/tools/smoothness.py; issue 32: Berlin's
  // polyline kinks and SUMO's junction angles took 1.7 % of its vehicle
  // samples there). Berlin again with its corners as OpenStreetMap draws them
  // and SUMO's drivers left to take them at full speed (fillet_corners: false,
  // corner_lateral_accel: 0): then some do.
  const std::string berlin = "name: berlin_short\nnetwork: {file: " + (sumo_home() / "tools/game/DRT/osm.net.xml").string() +
                             "}\ndemand:\n  vehicle: {period: 1.0, min_distance: 300}\nduration: 300\nwarmup: 10\n";
  std::string sharp = berlin;
  sharp.replace(sharp.find("}\ndemand"), 1, ", fillet_corners: false}");
  const std::vector<std::pair<std::string, std::string>> runs = {
      {"generated", kSmallScenario}, {"berlin", berlin}, {"berlin_sharp_corners", sharp + "corner_lateral_accel: 0\n"}};
  for (const auto& [name, text] : runs) {
    RecordOptions options;
    options.cache_dir = cache();
    options.progress = false;
    const auto out = dir / (name + ".h5");
    record_dataset(load_scenario(scenario_file(text)), options, out);
    const ProcessResult r = run_process({system_python(), std::string(INTENTLOOP_SOURCE_DIR) + "/tests/tools/smoothness.py", out.string()});
    const auto j = nlohmann::json::parse(r.stdout_text);
    EXPECT_GT(j["vehicle_samples"].get<int>(), 30) << name;
    EXPECT_EQ(j["heading_jump_steps"].get<int>(), 0) << name << r.stdout_text;
    EXPECT_EQ(j["lateral_accel_steps"].get<int>(), 0) << name << r.stdout_text;
    EXPECT_EQ(j["position_jump_samples"].get<int>(), 0) << name << r.stdout_text;
    if (name == "berlin_sharp_corners") {
      EXPECT_GT(j["sideways_jump_steps"].get<int>() + j["path_lateral_accel_over_10_samples"].get<int>(), 0) << r.stdout_text;
    } else {
      EXPECT_EQ(j["sideways_jump_steps"].get<int>(), 0) << name << r.stdout_text;
      EXPECT_EQ(j["path_lateral_accel_over_10_samples"].get<int>(), 0) << name << r.stdout_text;
      EXPECT_LE(j["path_lateral_accel_p999_mps2"].get<double>(), 8.0) << name << r.stdout_text;
    }
  }
}
}  // namespace
}  // namespace intentloop
