// The SUMO bridge with real SUMO: scenarios, both backends, sampling, datasets
// and failures. Each test simulates a few seconds.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <signal.h>
#include <sys/types.h>

#include <algorithm>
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

TEST_F(Bridge, BothBackendsGiveIdenticalSamples) {
  const CompiledScenario c = build_scenario(load_scenario(scenario_file()), 7, cache());
  const auto embedded = run_samples(c, SumoBackend::libsumo);
  const auto socket = run_samples(c, SumoBackend::libtraci);
  ASSERT_GT(embedded.size(), 50u);
  ASSERT_EQ(embedded.size(), socket.size());
  for (std::size_t i = 0; i < embedded.size(); ++i) expect_same(embedded[i], socket[i]);
  // Pedestrians are sampled too, with plausible walking speeds; every agent has its SUMO vClass.
  bool pedestrian = false;
  for (const Sample& s : embedded) {
    EXPECT_EQ(s.vclass, s.agent_class == AgentClass::pedestrian ? "pedestrian" : "passenger") << s.agent_id;
    for (const Neighbour& nb : s.neighbours) EXPECT_FALSE(nb.vclass.empty()) << nb.id;
    if (s.agent_class != AgentClass::pedestrian) continue;
    pedestrian = true;
    EXPECT_LT(s.past.states.back().speed_mps, 3.0f);
  }
  EXPECT_TRUE(pedestrian);
}

// The largest sideways move (relative to the heading at the step's start) in
// one 0.1 s step of any vehicle sample's history or future, over the steps in
// which the heading turns by less than 5 degrees: a lane change, not a corner.
// (SUMO turns its vehicles at polyline vertices, which moves the centre sideways
// too; that is a matter of headings, not of lane changes.)
double largest_sideways_step_m(const std::vector<Sample>& samples) {
  double largest = 0.0;
  for (const Sample& s : samples) {
    if (s.agent_class != AgentClass::vehicle) continue;
    std::vector<StateRow> states(s.past.states.begin(), s.past.states.end());
    for (int i = 0; i < kFutureSteps && s.future_valid[static_cast<std::size_t>(i)]; ++i) states.push_back(s.future[static_cast<std::size_t>(i)]);
    for (std::size_t i = 1; i < states.size(); ++i) {
      const double h = states[i - 1].heading_rad;
      if (std::abs(angle_difference_rad(states[i].heading_rad, h)) > 5.0 * std::numbers::pi / 180.0) continue;
      const double side = -std::sin(h) * (states[i].x_m - states[i - 1].x_m) + std::cos(h) * (states[i].y_m - states[i - 1].y_m);
      largest = std::max(largest, std::abs(side));
    }
  }
  return largest;
}

// Every agent's centre per step, as text that compares exactly (hexfloat).
std::string centres(SumoSession& session, int steps) {
  std::ostringstream out;
  out << std::hexfloat;
  for (int i = 0; i < steps; ++i) {
    const Frame f = session.step();
    out << f.time_s << '\n';
    for (const AgentState& a : f.agents) out << a.id << ' ' << a.centre_m.x() << ' ' << a.centre_m.y() << ' ' << a.heading_rad << '\n';
  }
  return out.str();
}

TEST_F(Bridge, AForkOfTheInProcessSimulationStepsTheFutureItWillHaveAndLeavesItWhereItWas) {
  // What the closed loop's oracle predicts with: run_in_fork on libsumo.
  const CompiledScenario c = build_scenario(load_scenario(scenario_file()), 7, cache());
  auto session = open_session(c.sumocfg, {.backend = SumoBackend::libsumo});
  ASSERT_TRUE(session->in_process());
  for (int i = 0; i < 80; ++i) session->step();
  const double now_s = session->time_s();
  const std::string foreseen = run_in_fork([&] { return centres(*session, 50); }, "look-ahead");
  EXPECT_DOUBLE_EQ(session->time_s(), now_s);
  const std::string happened = centres(*session, 50);
  EXPECT_GT(std::count(happened.begin(), happened.end(), '\n'), 50 + 50 * 5) << "several agents per step";
  EXPECT_EQ(foreseen, happened);
  // The fork's failures reach the caller with their message.
  try {
    run_in_fork([]() -> std::string { throw std::runtime_error("no such vehicle 'x'"); }, "look-ahead at t = 8 s");
    ADD_FAILURE() << "no error";
  } catch (const ProcessError& e) {
    EXPECT_STREQ(e.what(), "look-ahead at t = 8 s: no such vehicle 'x'");
  }
  EXPECT_THROW(run_in_fork([]() -> std::string { ::raise(SIGKILL); return ""; }, "look-ahead"), ProcessError);
  // And the simulation goes on.
  EXPECT_FALSE(session->step().agents.empty());
}

TEST_F(Bridge, LaneChangesAreContinuous) {
  // Dense two-lane traffic, so that SUMO's drivers change lanes.
  std::string busy = kSmallScenario;
  busy.replace(busy.find("vehicle: {period: 1.0}"), 22, "vehicle: {period: 0.4}");
  busy.replace(busy.find("duration: 20"), 12, "duration: 40");
  const auto continuous = run_samples(build_scenario(load_scenario(scenario_file(busy)), 7, cache()), SumoBackend::libsumo);
  const auto instant = run_samples(build_scenario(load_scenario(scenario_file(busy + "lane_change_duration: 0\n")), 7, cache()),
                                   SumoBackend::libsumo);
  ASSERT_GT(continuous.size(), 200u);
  EXPECT_LE(largest_sideways_step_m(continuous), 1.0);
  // SUMO's instant lane changes move the front a whole lane (3.2 m) within one
  // step; the bridge works that off at 1 m/s (bridge/sumo/front_correction.hpp).
  EXPECT_GT(largest_sideways_step_m(instant), 0.05) << "the instant changes happened";
  EXPECT_LE(largest_sideways_step_m(instant), 1.0);
}

TEST_F(Bridge, FutureIsInvalidAfterTheVehicleArrives) {
  // One car on a 150 m road: it leaves the simulation mid-way through later samples' futures.
  const auto scenario = test::plain_road_scenario(
      dir.path(), R"(<nodes><node id="a" x="0" y="0"/><node id="b" x="150" y="0"/></nodes>)",
      R"(<edges><edge id="ab" from="a" to="b" numLanes="1" speed="13.89"/></edges>)", R"(<routes>
  <vType id="car" length="5.0" maxSpeed="10" accel="10" decel="10" sigma="0"/>
  <vehicle id="car0" type="car" depart="0" departSpeed="10"><route edges="ab"/></vehicle>
</routes>)",
      30);
  const CompiledScenario c = build_scenario(load_scenario(scenario), 1, cache());
  const auto samples = run_samples(c, SumoBackend::libsumo);
  ASSERT_GE(samples.size(), 5u);
  // About 15 s on the road at 10 m/s: the sample at t = 8 s sees the car leave after ~6-7 s.
  const Sample* late = nullptr;
  for (const Sample& s : samples) {
    if (s.time_s > 7.5 && s.time_s < 8.5) late = &s;
  }
  ASSERT_NE(late, nullptr);
  int valid = 0;
  for (int i = 0; i < kFutureSteps; ++i) valid += late->future_valid[static_cast<std::size_t>(i)];
  EXPECT_GT(valid, 30);
  EXPECT_LT(valid, 80);
  // Valid steps come first, then only invalid ones.
  for (int i = 0; i < kFutureSteps; ++i) EXPECT_EQ(late->future_valid[static_cast<std::size_t>(i)], i < valid ? 1 : 0);
  // While valid, the car moves at 10 m/s along +x.
  EXPECT_NEAR(late->future[9].x_m - late->past.states.back().x_m, 10.0, 0.05);
  EXPECT_NEAR(late->past.states.back().heading_rad, 0.0, 1e-6);
}

TEST_F(Bridge, AJamTeleportEndsTheFutureAndStartsAFreshHistory) {
  // A car waits behind one stopped for good on a one-lane road; after SUMO's
  // time-to-teleport (300 s) SUMO moves it past. That jump must be in no
  // sample: the futures before it end there, the histories after it start there.
  const auto scenario = test::plain_road_scenario(
      dir.path(), R"(<nodes><node id="a" x="0" y="0"/><node id="b" x="300" y="0"/><node id="c" x="600" y="0"/></nodes>)",
      R"(<edges><edge id="ab" from="a" to="b" numLanes="1" speed="13.89"/>
  <edge id="bc" from="b" to="c" numLanes="1" speed="13.89"/></edges>)",
      R"(<routes>
  <vType id="car" length="5.0" maxSpeed="10" sigma="0"/>
  <vehicle id="blocker" type="car" depart="0"><route edges="ab bc"/><stop lane="ab_0" endPos="250" duration="1000"/></vehicle>
  <vehicle id="waiter" type="car" depart="5"><route edges="ab bc"/></vehicle>
</routes>)",
      345);
  const CompiledScenario c = build_scenario(load_scenario(scenario), 1, cache());
  for (const SumoBackend backend : {SumoBackend::libsumo, SumoBackend::libtraci}) {
    auto session = open_session(c.sumocfg, {.backend = backend});
    SampleCutter store({.step_length_s = c.step_length_s, .sample_every_s = c.sample_every_s, .end_s = c.duration_s});
    std::vector<Sample> waiter;
    double teleport_s = -1, before_x_m = 0, after_x_m = 0;
    const auto steps = static_cast<int>(std::lround(c.duration_s / c.step_length_s));
    for (int i = 0; i < steps; ++i) {
      const Frame frame = session->step();
      for (const AgentState& a : frame.agents) {
        if (a.id != "waiter") continue;
        if (a.teleported) teleport_s = frame.time_s, after_x_m = a.centre_m.x();
        else if (teleport_s < 0) before_x_m = a.centre_m.x();
      }
      store.push(frame);
      for (Sample& s : store.take_ready()) {
        if (s.agent_id == "waiter") waiter.push_back(std::move(s));
      }
    }
    ASSERT_GT(teleport_s, 300.0) << "SUMO did not teleport the waiting car";
    EXPECT_GT(after_x_m - before_x_m, 20.0) << "the teleport is a jump";
    int ended = 0, restarted = 0;
    for (const Sample& s : waiter) {
      // Consecutive valid states are one 0.1 s step of a car at most 13.89 m/s apart.
      float last_x = s.past.states.back().x_m;
      for (int i = 0; i < kFutureSteps; ++i) {
        if (!s.future_valid[static_cast<std::size_t>(i)]) continue;
        EXPECT_LT(std::abs(s.future[static_cast<std::size_t>(i)].x_m - last_x), 1.5) << s.time_s << " step " << i;
        last_x = s.future[static_cast<std::size_t>(i)].x_m;
      }
      for (int i = 1; i < kHistorySteps; ++i) {
        EXPECT_LT(std::abs(s.past.states[static_cast<std::size_t>(i)].x_m - s.past.states[static_cast<std::size_t>(i - 1)].x_m), 1.5);
      }
      if (s.time_s < teleport_s && s.time_s + 8.0 > teleport_s) {
        ++ended;
        EXPECT_EQ(s.future_valid.back(), 0) << "the future of t = " << s.time_s << " s ends at the teleport";
      }
      if (s.time_s > teleport_s) {
        ++restarted;
        EXPECT_GE(s.past.states.front().x_m, after_x_m - 1e-3);
      }
    }
    EXPECT_GE(ended, 7);
    EXPECT_GE(restarted, 1) << "a history starts anew after the teleport";
    // Through a dataset (schema 6: a state is stored once per track), the cut
    // survives: the waiter's windows read back as they were, and its tracks
    // end before the jump or begin after it; none spans it.
    const auto file = dir / "teleport.h5";
    {
      DatasetWriter w(file, {.step_length_s = c.step_length_s, .sample_every_s = c.sample_every_s});
      const auto run = w.add_run({"teleport", c.hash, 1, c.net_file.string(), scenario.string()});
      for (std::size_t i = 0; i < waiter.size(); ++i) w.write({waiter[i]}, run);
      w.commit();
    }
    const Dataset ds = read_dataset(file);
    ASSERT_EQ(ds.samples.size(), waiter.size());
    for (std::size_t i = 0; i < waiter.size(); ++i) expect_same(waiter[i], ds.samples[i]);
    const ProcessResult tracks = run_process(
        {system_python(), "-c",
         "import h5py,sys; f=h5py.File(sys.argv[1],'r'); t=int(sys.argv[2]); w=f['tracks/agent_id'][:]==b'waiter'; "
         "first=f['tracks/first_step'][:][w]; end=first+f['tracks/state_count'][:][w]; "
         "print(int(((first < t) & (end > t)).sum()), int((first >= t).any()), int((end <= t).any()))",
         file.string(), std::to_string(std::lround(teleport_s / c.step_length_s))});
    EXPECT_EQ(tracks.stdout_text, "0 1 1\n") << "tracks spanning the teleport; any after it; any before it";
  }
}
// The ego's lateral proposals are driven by placing it on its route
// (moveToXY keepRoute 3): SUMO must hold the offset, keep the route and
// report the vehicle where it was placed, without the sublane model.
TEST_F(Bridge, AVehiclePlacedOnItsRouteHoldsALateralOffsetAndItsRoute) {
  const CompiledScenario c = build_scenario(load_scenario(scenario_file()), 7, cache());
  const SumoNet net = load_sumo_net(c.net_file);
  auto session = open_session(c.sumocfg, {.backend = SumoBackend::libsumo});
  // A car on the right car lane of a two-lane edge (the sidewalk beside it) with 45 m of it ahead.
  std::string id;
  for (int i = 0; i < 200 && id.empty(); ++i) {
    for (const AgentState& a : session->step().agents) {
      const auto lane = a.lane_id.empty() ? std::nullopt : net.graph.find_lane(a.lane_id);
      if (a.agent_class != AgentClass::vehicle || !lane || a.speed_mps < 3.0) continue;
      const Lane& l = net.graph.lane(*lane);
      const LaneNode& n = net.graph.node(net.graph.nearest_node_on_lane(*lane, a.centre_m));
      const bool car_lane_left = l.left.lane != kNoId && net.graph.lane(l.left.lane).vclasses.contains(VClass::passenger);
      const bool car_lane_right = l.right.lane != kNoId && net.graph.lane(l.right.lane).vclasses.contains(VClass::passenger);
      if (l.function == LaneFunction::normal && car_lane_left && !car_lane_right && l.length_m - n.arc_length_m > 45.0) {
        id = a.id;
        break;
      }
    }
  }
  ASSERT_FALSE(id.empty()) << "no car on a right lane with room ahead";
  session->set_speed_mode(id, 0);
  session->set_lane_change_mode(id, 0);
  const std::vector<std::string> route = session->route(id);
  Frame f = session->step();
  const auto find = [&](const Frame& frame) {
    return std::find_if(frame.agents.begin(), frame.agents.end(), [&](const AgentState& a) { return a.id == id; });
  };
  auto it = find(f);
  ASSERT_NE(it, f.agents.end());
  const LaneId lane = *net.graph.find_lane(it->lane_id);
  const double speed_mps = 5.0;
  double s_m = net.graph.node(net.graph.nearest_node_on_lane(lane, it->centre_m)).arc_length_m;
  // 30 steps 1 m left of the centreline, 20 back to it, placed; then 20 by speed alone.
  for (int k = 0; k < 70; ++k) {
    const double offset_m = k < 30 ? 1.0 : std::max(0.0, 1.0 - (k - 29) / 20.0);
    s_m += speed_mps * c.step_length_s;
    const LaneNode& n = net.graph.node(net.graph.nearest_node_on_lane(lane, it->centre_m + speed_mps * c.step_length_s *
                                                                                 Eigen::Vector2d(std::cos(it->heading_rad), std::sin(it->heading_rad))));
    const Eigen::Vector2d left(-std::sin(n.heading_rad), std::cos(n.heading_rad));
    // On the centreline at s, then the offset to the left (the lane is straight: its nodes' line).
    const Eigen::Vector2d on_line = n.position + (s_m - n.arc_length_m) * Eigen::Vector2d(std::cos(n.heading_rad), std::sin(n.heading_rad));
    const Eigen::Vector2d placed = on_line + offset_m * left;
    if (k < 50) session->place_on_route(id, placed, n.heading_rad, speed_mps);
    else session->set_speed(id, speed_mps);
    f = session->step();
    it = find(f);
    ASSERT_NE(it, f.agents.end()) << "step " << k;
    EXPECT_EQ(it->lane_id, net.graph.lane(lane).id) << "step " << k << ": still on its own lane";
    EXPECT_NEAR(session->lateral_lane_offset_m(id), offset_m, 0.05) << "step " << k;
    if (k < 50) {
      EXPECT_LT((it->centre_m - placed).norm(), 0.05) << "step " << k;
    } else {
      EXPECT_LT(std::abs((it->centre_m - on_line).dot(left)), 0.05) << "step " << k << ": back on the centreline by speed alone";
    }
    EXPECT_NEAR(it->speed_mps, speed_mps, 1e-6) << "step " << k;
  }
  EXPECT_EQ(session->route(id), route);
}

}  // namespace
}  // namespace intentloop
