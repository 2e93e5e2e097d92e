// Injected rule violations in real SUMO: each type's trajectory signature, the
// kinematic bounds of the scripted ones, the deviation label against a run
// without the violation, and the labels in recorded datasets.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <map>
#include <numbers>
#include <optional>

#include "bridge/data/dataset.hpp"
#include "bridge/sumo/process.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "sim/traffic/maneuver.hpp"
#include "sim/record/record.hpp"
#include "sim/scenario/scenario.hpp"
#include "sim/traffic/violations/injector.hpp"
#include "sim/traffic/violations/kind.hpp"
#include "tests/support/nets.hpp"

#include "tests/support/violation_scenarios.hpp"

#include "tests/support/kinematics.hpp"

namespace intentloop {
namespace {

using test::scenario_text;
using test::ScratchDir;
using test::derive;
using test::expect_within;

// Long straight blocks, two lanes each way, no turnarounds: every U-turn is illegal.

struct TimedState {
  double time_s;
  AgentState state;
};

struct SimRun {
  std::unique_ptr<SumoNet> net;
  std::vector<Frame> frames;
  std::vector<ViolationRecord> records;
  std::size_t red_light_misses = 0;
  std::map<std::string, std::vector<TimedState>> tracks;

  std::vector<TimedState> track_between(const std::string& id, double from_s, double to_s) const {
    std::vector<TimedState> out;
    for (const auto& ts : tracks.at(id)) {
      if (ts.time_s >= from_s - 1e-6 && ts.time_s <= to_s + 1e-6) out.push_back(ts);
    }
    return out;
  }
  std::vector<const ViolationRecord*> of_type(ViolationType type) const {
    std::vector<const ViolationRecord*> out;
    for (const auto& r : records) {
      if (r.type == type) out.push_back(&r);
    }
    return out;
  }
};

class Violations : public ::testing::Test {
 protected:
  ScratchDir dir{"violations"};

  Scenario scenario(const std::string& violations, double duration_s = 100.0, int lanes = 2) {
    return load_scenario(test::write_text(dir.path(), "scenario.yaml", scenario_text(violations, duration_s, lanes)));
  }

  SimRun run(const Scenario& s, SumoBackend backend = SumoBackend::libsumo) {
    const CompiledScenario compiled = build_scenario(s, s.seed, dir / "cache");
    SimRun out;
    out.net = std::make_unique<SumoNet>(load_sumo_net(compiled.net_file));
    ViolationInjector injector(s.violations, *out.net, s.seed, s.step_length_s);
    auto session = open_session(compiled.sumocfg, {.backend = backend});
    const auto steps = static_cast<int>(std::llround(s.duration_s / s.step_length_s));
    for (int k = 0; k < steps; ++k) {
      Frame frame = session->step();
      injector.act(frame, *session);
      for (const AgentState& a : frame.agents) out.tracks[a.id].push_back({frame.time_s, a});
      out.frames.push_back(std::move(frame));
    }
    injector.finish(session->time_s());
    out.records = injector.records();
    out.red_light_misses = injector.red_light_misses();
    return out;
  }
};

std::string edge_of(const std::string& lane_id) { return lane_id.substr(0, lane_id.rfind('_')); }

double lane_heading_at(const LaneGraph& g, const std::string& lane_id, const Eigen::Vector2d& p) {
  const LaneId lane = *g.find_lane(lane_id);
  return g.node(g.nearest_node_on_lane(lane, p)).heading_rad;
}

bool connected(const SumoNet& net, const std::string& from_edge, const std::string& to_edge) {
  for (const SumoConnection& c : net.connections) {
    if (net.graph.lane(c.from).edge_id == from_edge && net.graph.lane(c.to).edge_id == to_edge) return true;
  }
  return false;
}

// Distance from a point to the nearest vehicle lane's edge (its polygon).
double distance_to_vehicle_lanes_m(const LaneGraph& g, const Eigen::Vector2d& p) {
  const auto nearest = g.nearest_nodes(p, 1, AgentClass::vehicle);
  const double half_width = 0.5 * g.lane(g.node(nearest.front().node).lane).width_m;
  const auto centreline = g.distance_to_vehicle_centreline_m(p, 60.0);
  return centreline ? *centreline - half_width : 60.0;
}

// The scripted violations keep to their limits at every step, from the
// hand-over from SUMO to the hand-back, judged by what was recorded: speed,
// acceleration, jerk, yaw rate, yaw acceleration and lateral acceleration are
// derived from the positions and headings SUMO reports after each step (the
// reported speed of a placed vehicle is the script's own, so it proves nothing).
void expect_kinematic_bounds(const SimRun& run, const ViolationRecord& r, const KinematicLimits& k, double step_s);

TEST_F(Violations, IllegalUturnTurnsAroundOntoAnUnconnectedOppositeLane) {
  const Scenario s = scenario("  illegal_uturn: {fraction: 0.3}\n");
  const SimRun r = run(s);
  const auto uturns = r.of_type(ViolationType::illegal_uturn);
  ASSERT_GE(uturns.size(), 2u);
  for (const ViolationRecord* v : uturns) {
    if (std::getenv("DEBUG_TRACK")) {
      std::printf("%s %s %.1f-%.1f\n", v->agent.c_str(), v->detail.c_str(), v->start_s, v->end_s);
      for (const auto& ts : r.track_between(v->agent, v->start_s - 0.3, v->end_s + 8.0)) {
        std::printf("  %.1f %s (%.2f %.2f) h %.3f v %.2f\n", ts.time_s, ts.state.lane_id.c_str(), ts.state.centre_m.x(), ts.state.centre_m.y(), ts.state.heading_rad, ts.state.speed_mps);
      }
    }
    if (v->end_s >= s.duration_s - 0.05) continue;  // cut off by the end of the run
    const auto track = r.track_between(v->agent, v->start_s, v->end_s);
    ASSERT_GE(track.size(), 10u);
    // Heading change of at least 150 degrees within 70 m of travel: braking from
    // 14 m/s to the turn's speed takes up to about 35 m, the half circle and its
    // clothoids about 25 m more.
    double travelled_m = 0.0;
    std::optional<double> turned_after_m;
    for (std::size_t i = 1; i < track.size(); ++i) {
      travelled_m += (track[i].state.centre_m - track[i - 1].state.centre_m).norm();
      if (std::abs(angle_difference_rad(track[i].state.heading_rad, track.front().state.heading_rad)) >= 150.0 * std::numbers::pi / 180.0) {
        turned_after_m = travelled_m;
        break;
      }
    }
    ASSERT_TRUE(turned_after_m) << v->agent << " never turned 150 degrees (" << v->detail << ")";
    EXPECT_LE(*turned_after_m, 70.0) << v->agent;
    // It ends on an opposite-direction lane that no connection reaches.
    const AgentState& first = track.front().state;
    const AgentState& last = track.back().state;
    ASSERT_FALSE(first.lane_id.empty());
    ASSERT_FALSE(last.lane_id.empty()) << v->agent << " ended off the lanes";
    EXPECT_NE(edge_of(first.lane_id), edge_of(last.lane_id));
    const double start_heading = lane_heading_at(r.net->graph, first.lane_id, first.centre_m);
    const double end_heading = lane_heading_at(r.net->graph, last.lane_id, last.centre_m);
    EXPECT_GE(std::abs(angle_difference_rad(end_heading, start_heading)), 150.0 * std::numbers::pi / 180.0) << v->detail;
    EXPECT_FALSE(connected(*r.net, edge_of(first.lane_id), edge_of(last.lane_id))) << v->detail;
    expect_kinematic_bounds(r, *v, s.violations.types[0].limits, s.step_length_s);
    // SUMO drives it on afterwards: it is still in the simulation a second later.
    if (v->end_s + 1.0 < s.duration_s) {
      EXPECT_FALSE(r.track_between(v->agent, v->end_s + 1.0, v->end_s + 1.0).empty()) << v->agent << " was dropped";
    }
  }
}

TEST_F(Violations, LaneCutOnTwoLaneRoadsGoesIntoTheOncomingLane) {
  // Two lanes each way: no lane two over in the same direction, so the cut
  // crosses the centre line.
  const Scenario s = scenario("  lane_cut: {fraction: 0.3}\n");
  const SimRun r = run(s);
  const auto cuts = r.of_type(ViolationType::lane_cut);
  ASSERT_GE(cuts.size(), 2u);
  for (const ViolationRecord* v : cuts) {
    const auto track = r.track_between(v->agent, v->start_s, v->end_s);
    ASSERT_GE(track.size(), 10u);
    const AgentState& first = track.front().state;
    const double start_heading = lane_heading_at(r.net->graph, first.lane_id, first.centre_m);
    std::optional<double> oncoming_after_s;
    for (const auto& ts : track) {
      const std::string& lane = ts.state.lane_id;
      if (lane.empty() || lane.front() == ':' || edge_of(lane) == edge_of(first.lane_id)) continue;
      if (std::abs(angle_difference_rad(lane_heading_at(r.net->graph, lane, ts.state.centre_m), start_heading)) >
          150.0 * std::numbers::pi / 180.0) {
        oncoming_after_s = ts.time_s - v->start_s;
        break;
      }
    }
    ASSERT_TRUE(oncoming_after_s) << v->agent << " (" << v->detail << ") never entered an opposite lane";
    EXPECT_LE(*oncoming_after_s, 4.0) << v->agent;
    expect_kinematic_bounds(r, *v, s.violations.types[0].limits, s.step_length_s);
  }
}

TEST_F(Violations, LaneCutAcrossTwoSameDirectionLanesWithLibtraci) {
  const Scenario s = scenario("  lane_cut: {fraction: 0.3, target: same_direction}\n", 100.0, 3);
  const SimRun r = run(s, SumoBackend::libtraci);
  const auto cuts = r.of_type(ViolationType::lane_cut);
  ASSERT_GE(cuts.size(), 2u);
  for (const ViolationRecord* v : cuts) {
    const auto track = r.track_between(v->agent, v->start_s, v->start_s + 4.0);
    const int start_index = r.net->graph.lane(*r.net->graph.find_lane(track.front().state.lane_id)).index;
    int crossed = 0;
    for (const auto& ts : track) {
      const auto lane = r.net->graph.find_lane(ts.state.lane_id);
      if (lane && edge_of(ts.state.lane_id) == edge_of(track.front().state.lane_id)) {
        crossed = std::max(crossed, std::abs(r.net->graph.lane(*lane).index - start_index));
      }
    }
    EXPECT_GE(crossed, 2) << v->agent << " (" << v->detail << ")";
    expect_kinematic_bounds(r, *v, s.violations.types[0].limits, s.step_length_s);
  }
}

TEST_F(Violations, OffroadStopsFarFromEveryLaneAndStaysInTheScene) {
  const Scenario s = scenario("  offroad: {fraction: 0.2, park: 15}\n");
  const SimRun r = run(s);
  const auto [low, high] = r.net->graph.bounding_box();
  std::size_t checked = 0;
  for (const ViolationRecord* v : r.of_type(ViolationType::offroad)) {
    if (v->start_s > s.duration_s - 45.0) continue;  // still pulling off or parked when the run ends
    ++checked;
    const auto track = r.track_between(v->agent, v->start_s, 1e9);
    ASSERT_FALSE(track.empty());
    for (const auto& ts : track) {
      // A real place near the map, never SUMO's "invalid position" sentinel.
      ASSERT_TRUE(ts.state.centre_m.x() > low.x() - 50.0 && ts.state.centre_m.x() < high.x() + 50.0 &&
                  ts.state.centre_m.y() > low.y() - 50.0 && ts.state.centre_m.y() < high.y() + 50.0)
          << v->agent << " at " << ts.time_s << ": " << ts.state.centre_m.transpose();
    }
    const Eigen::Vector2d stop = track.back().state.centre_m;
    EXPECT_GT(distance_to_vehicle_lanes_m(r.net->graph, stop), 5.0) << v->agent << " (" << v->detail << ")";
    // Parked there (in every frame, not moving) for at least 10 s, then gone.
    double parked_s = 0.0;
    for (auto it = track.rbegin(); it != track.rend() && (it->state.centre_m - stop).norm() < 0.05; ++it) {
      parked_s = track.back().time_s - it->time_s;
    }
    EXPECT_GE(parked_s, 10.0) << v->agent << " stopped at " << track.back().time_s;
    EXPECT_NEAR(track.back().time_s, v->end_s - s.step_length_s, 0.11) << v->agent << " should leave when the parking ends";
    expect_kinematic_bounds(r, *v, s.violations.types[0].limits, s.step_length_s);
  }
  EXPECT_GE(checked, 2u);
}

TEST_F(Violations, SpeedingExceedsTheLimitBy15MphForThreeSeconds) {
  const Scenario s = scenario("  speeding: {fraction: 0.3, duration: 14}\n");
  const SimRun r = run(s);
  const auto speeders = r.of_type(ViolationType::speeding);
  ASSERT_GE(speeders.size(), 2u);
  std::size_t with_signature = 0;
  for (const ViolationRecord* v : speeders) {
    double longest_s = 0.0, since = -1.0;
    for (const auto& ts : r.track_between(v->agent, v->start_s, v->end_s)) {
      const auto lane = r.net->graph.find_lane(ts.state.lane_id);
      const bool over = lane && ts.state.speed_mps >= r.net->graph.lane(*lane).speed_limit_mps + 6.7056;
      if (over && since < 0.0) since = ts.time_s;
      if (!over) since = -1.0;
      if (since >= 0.0) longest_s = std::max(longest_s, ts.time_s - since + s.step_length_s);
    }
    if (longest_s >= 3.0) ++with_signature;
  }
  // Traffic ahead or a red light can cut a stretch short, but most speeders show it.
  EXPECT_GE(static_cast<double>(with_signature), 0.6 * static_cast<double>(speeders.size()))
      << with_signature << " of " << speeders.size();
  EXPECT_GE(with_signature, 2u);
}

TEST_F(Violations, RedLightRunnersEnterTheJunctionOnRed) {
  const Scenario s = scenario("  red_light: {fraction: 0.5}\n");
  const SimRun r = run(s);
  const auto runners = r.of_type(ViolationType::red_light);
  ASSERT_GE(runners.size(), 2u);
  std::map<std::string, const SumoConnection*> connection_via;
  for (const SumoConnection& c : r.net->connections) {
    if (c.via != kNoId) connection_via[r.net->graph.lane(c.via).id] = &c;
  }
  for (const ViolationRecord* v : runners) {
    std::optional<char> state_on_entry;
    for (const Frame& f : r.frames) {
      if (f.time_s < v->start_s - 1e-6) continue;
      const auto a = std::find_if(f.agents.begin(), f.agents.end(), [&](const AgentState& x) { return x.id == v->agent; });
      if (a == f.agents.end()) break;
      const auto c = connection_via.find(a->lane_id);
      if (c == connection_via.end()) continue;
      ASSERT_FALSE(c->second->traffic_light.empty()) << a->lane_id << " is not signalised";
      const auto light = std::find_if(f.signals.begin(), f.signals.end(), [&](const SignalState& x) { return x.id == c->second->traffic_light; });
      ASSERT_NE(light, f.signals.end());
      state_on_entry = light->state.at(static_cast<std::size_t>(c->second->link_index));
      break;
    }
    ASSERT_TRUE(state_on_entry) << v->agent << " never entered the junction (" << v->detail << ")";
    EXPECT_EQ(*state_on_entry, 'r') << v->agent << " (" << v->detail << ")";
  }
  EXPECT_EQ(r.red_light_misses, 0u);
  // Once in, a runner drives through: it does not stand inside the junction
  // waiting for the cross traffic it cut off (which would wait for it).
  for (const ViolationRecord* v : runners) {
    double standing_since_s = -1.0, longest_s = 0.0;
    for (const Frame& f : r.frames) {
      if (f.time_s < v->start_s - 1e-6 || f.time_s > v->end_s + 1e-6) continue;
      const auto a = std::find_if(f.agents.begin(), f.agents.end(), [&](const AgentState& x) { return x.id == v->agent; });
      if (a == f.agents.end()) break;
      const bool standing_inside = !a->lane_id.empty() && a->lane_id.front() == ':' && a->speed_mps < 0.5;
      if (!standing_inside) standing_since_s = -1.0;
      else if (standing_since_s < 0.0) standing_since_s = f.time_s;
      else longest_s = std::max(longest_s, f.time_s - standing_since_s);
    }
    EXPECT_LT(longest_s, 2.0) << v->agent << " stood inside the junction (" << v->detail << ")";
  }
}

// The paper's deviation: a U-turn's or an off-road stop's ground-truth endpoint
// lies farther from the road graph than the same vehicle's in the same run
// without the violation. Compared on the recorded datasets' labels.
void expect_deviation_grows(const std::string& violations, ViolationType type, ScratchDir& dir) {
  const auto with_file = test::write_text(dir.path(), "with.yaml", scenario_text(violations, 80.0));
  const auto without_file = test::write_text(dir.path(), "without.yaml", scenario_text("", 80.0));
  RecordOptions options;
  options.cache_dir = dir / "cache";
  options.progress = false;
  options.session.backend = SumoBackend::libtraci;  // two simulations in one process
  record_dataset(load_scenario(with_file), options, dir / "with.h5");
  record_dataset(load_scenario(without_file), options, dir / "without.h5");
  const Dataset with = read_dataset(dir / "with.h5", false);
  const Dataset without = read_dataset(dir / "without.h5", false);
  std::map<std::pair<std::string, double>, const Sample*> baseline;
  for (const Sample& s : without.samples) baseline[{s.agent_id, s.time_s}] = &s;
  std::size_t compared = 0, larger = 0;
  for (const Sample& s : with.samples) {
    if (s.violation != type || !std::isfinite(s.deviation_m)) continue;
    // The sample's future holds the whole manoeuvre and its pose is before it.
    if (s.violation_start_s < s.time_s || s.violation_start_s > s.time_s + 3.0) continue;
    const auto b = baseline.find({s.agent_id, s.time_s});
    if (b == baseline.end() || !std::isfinite(b->second->deviation_m)) continue;
    ++compared;
    if (s.deviation_m > b->second->deviation_m) ++larger;
    EXPECT_GT(s.deviation_m, b->second->deviation_m) << s.agent_id << " at " << s.time_s;
  }
  EXPECT_GE(compared, 1u);
  EXPECT_EQ(larger, compared);
}

TEST_F(Violations, UturnEndpointDeviatesMoreThanWithoutIt) {
  expect_deviation_grows("  illegal_uturn: {fraction: 0.2}\n", ViolationType::illegal_uturn, dir);
}

TEST_F(Violations, OffroadEndpointDeviatesMoreThanWithoutIt) {
  expect_deviation_grows("  offroad: {fraction: 0.1}\n", ViolationType::offroad, dir);
}

TEST_F(Violations, AllFiveTypesAreLabelledInTheDataset) {
  const auto file = test::write_text(dir.path(), "all.yaml",
                                     scenario_text("  illegal_uturn: {fraction: 0.1}\n"
                                                   "  lane_cut: {fraction: 0.1}\n"
                                                   "  offroad: {per_hour: 200}\n"
                                                   "  speeding: {fraction: 0.2}\n"
                                                   "  red_light: {fraction: 0.3}\n",
                                                   120.0));
  RecordOptions options;
  options.cache_dir = dir / "cache";
  options.progress = false;
  const RecordStats stats = record_dataset(load_scenario(file), options, dir / "all.h5");
  const DatasetSummary summary = summarize_dataset(dir / "all.h5");
  EXPECT_EQ(summary.schema_version, kDatasetSchemaVersion);
  std::size_t total = 0;
  for (int v = 0; v < kViolationTypeCount; ++v) {
    const std::string name(to_string(static_cast<ViolationType>(v)));
    total += summary.samples_by_violation[static_cast<std::size_t>(v)];
    EXPECT_GT(summary.samples_by_violation[static_cast<std::size_t>(v)], 0u) << name;
    if (v > 0) {
      EXPECT_EQ(summary.violations_by_type[static_cast<std::size_t>(v)], stats.violations_by_type.at(name)) << name;
    }
    EXPECT_EQ(summary.samples_by_violation[static_cast<std::size_t>(v)], stats.samples_by_violation.at(name)) << name;
  }
  EXPECT_EQ(total, summary.samples);
  // A labelled sample's window holds a step of one of its vehicle's violation
  // phases, and the label names that phase.
  const Dataset ds = read_dataset(dir / "all.h5", false);
  std::size_t speeding = 0, speeding_fast = 0;
  for (const Sample& s : ds.samples) {
    if (s.violation == ViolationType::none) {
      EXPECT_TRUE(std::isnan(s.violation_start_s));
      EXPECT_EQ(s.violation_phase, ViolationPhase::none);
      continue;
    }
    bool found = false;
    for (const DatasetViolation& v : ds.violations) {
      if (v.agent != s.agent_id || v.type != s.violation) continue;
      for (const PhaseSpan& p : v.phases) {
        found |= p.phase == s.violation_phase && p.start_s == s.violation_start_s && p.start_s <= s.time_s + 8.0 + 1e-9 &&
                 p.end_s > s.time_s + 0.1 + 1e-9;
      }
    }
    EXPECT_TRUE(found) << s.agent_id << " at " << s.time_s << ": " << to_string(s.violation) << "/" << to_string(s.violation_phase);
    if (s.violation == ViolationType::speeding) {
      // The behaviour is in the future window: faster than the 13.89 m/s limit by the 4 m/s threshold.
      ++speeding;
      float fastest = 0.0f;
      for (int i = 0; i < kFutureSteps; ++i) {
        if (s.future_valid[static_cast<std::size_t>(i)]) fastest = std::max(fastest, s.future[static_cast<std::size_t>(i)].speed_mps);
      }
      speeding_fast += fastest > 13.89f + 4.0f - 0.05f;
    }
  }
  ASSERT_GT(speeding, 0u);
  // Internal junction lanes have lower limits, so a few labels come from there.
  EXPECT_GE(static_cast<double>(speeding_fast), 0.9 * static_cast<double>(speeding));
  // And an independent recomputation of every label from /violation_phases (h5py).
  const ProcessResult check = run_process({system_python(), std::string(INTENTLOOP_SOURCE_DIR) + "/tests/tools/check_labels.py",
                                           (dir / "all.h5").string()},
                                          {.check = false});
  EXPECT_EQ(check.exit_code, 0) << check.stdout_text << check.stderr_text;
}

TEST_F(Violations, SameSeedSameBytes) {
  // The injector's draws depend on the seed and the ids only, and the labels
  // are computed in a fixed order: two recordings are identical files.
  const auto file = test::write_text(dir.path(), "det.yaml",
                                     scenario_text("  illegal_uturn: {fraction: 0.2}\n  offroad: {per_hour: 300}\n"
                                                   "  speeding: {fraction: 0.2}\n",
                                                   60.0));
  RecordOptions options;
  options.cache_dir = dir / "cache";
  options.progress = false;
  options.session.backend = SumoBackend::libtraci;  // two simulations in one process
  const RecordStats a = record_dataset(load_scenario(file), options, dir / "a.h5");
  record_dataset(load_scenario(file), options, dir / "b.h5");
  std::size_t injected = 0;
  for (const auto& [type, n] : a.violations_by_type) injected += n;
  EXPECT_GE(injected, 2u);
  const std::string bytes_a = test::read_bytes(dir / "a.h5"), bytes_b = test::read_bytes(dir / "b.h5");
  ASSERT_FALSE(bytes_a.empty());
  EXPECT_TRUE(bytes_a == bytes_b) << "the two recordings differ";
}

TEST_F(Violations, OnTheBerlinNetEveryTypeInjectsWithinItsLimits) {
  // A real city map: curved, uneven lanes and junctions of every shape.
  const auto file = test::write_text(dir.path(), "berlin.yaml",
                                     "name: berlin_violations\n"
                                     "network: {file: " + test::shipped_net("tools/game/DRT/osm.net.xml").string() + "}\n"
                                     "demand:\n  vehicle: {period: 1.0, min_distance: 300}\n"
                                     "duration: 200\nwarmup: 10\nseed: 1\n"
                                     "violations:\n"
                                     "  illegal_uturn: {fraction: 0.2}\n  lane_cut: {fraction: 0.1}\n"
                                     "  offroad: {fraction: 0.05}\n  speeding: {fraction: 0.1}\n  red_light: {fraction: 0.2}\n");
  const Scenario s = load_scenario(file);
  const SimRun r = run(s);
  for (const ViolationSpec& spec : s.violations.types) {
    const auto records = r.of_type(spec.type);
    EXPECT_GE(records.size(), 1u) << to_string(spec.type);
    if (spec.type != ViolationType::illegal_uturn && spec.type != ViolationType::lane_cut && spec.type != ViolationType::offroad) continue;
    for (const ViolationRecord* v : records) expect_kinematic_bounds(r, *v, spec.limits, s.step_length_s);
  }
  std::size_t finished_uturns = 0;
  for (const ViolationRecord* v : r.of_type(ViolationType::illegal_uturn)) {
    // A U-turn the run's end cut short has not turned yet.
    if (v->end_s >= s.duration_s - s.step_length_s) continue;
    ++finished_uturns;
    const auto track = r.track_between(v->agent, v->start_s, v->end_s);
    ASSERT_FALSE(track.empty());
    EXPECT_GE(std::abs(angle_difference_rad(track.back().state.heading_rad, track.front().state.heading_rad)),
              150.0 * std::numbers::pi / 180.0)
        << v->agent << " (" << v->detail << ") " << v->start_s << "-" << v->end_s << " s";
    EXPECT_FALSE(connected(*r.net, edge_of(track.front().state.lane_id), edge_of(track.back().state.lane_id))) << v->detail;
  }
  EXPECT_GE(finished_uturns, 1u);
  EXPECT_EQ(r.red_light_misses, 0u);
}

void expect_kinematic_bounds(const SimRun& run, const ViolationRecord& r, const KinematicLimits& k, double step_s) {
  // From SUMO's last state, where the script starts.
  const auto track = run.track_between(r.agent, r.start_s, r.end_s);
  ASSERT_GE(track.size(), 10u) << r.agent;
  std::vector<Pose> poses;
  for (std::size_t i = 0; i < track.size(); ++i) {
    if (i > 0) {
      ASSERT_NEAR(track[i].time_s - track[i - 1].time_s, step_s, 1e-6) << r.agent << " vanished at " << track[i].time_s;
    }
    poses.push_back({track[i].state.centre_m, track[i].state.heading_rad, track[i].state.speed_mps});
  }
  SCOPED_TRACE(std::string(to_string(r.type)) + " " + r.agent + " (" + r.detail + ") from " + std::to_string(r.start_s) + " s to " +
               std::to_string(r.end_s) + " s");
  expect_within(derive(poses, step_s), k);
  // The hand-over joins SUMO's own acceleration within the jerk limit. SUMO's
  // side is its reported speed: its positions carry the front-bumper geometry.
  const auto before = run.track_between(r.agent, r.start_s - step_s, r.start_s);
  if (before.size() == 2) {
    const double sumo_accel = (before[1].state.speed_mps - before[0].state.speed_mps) / step_s;
    const double first_accel = ((poses[1].centre_m - poses[0].centre_m).norm() / step_s - before[1].state.speed_mps) / step_s;
    EXPECT_LE(std::abs(first_accel - sumo_accel) / step_s, k.max_jerk_mps3 * 1.1 + 1.0) << "at the hand-over";
  }
  // The heading stays continuous when SUMO takes over again.
  const auto after = run.track_between(r.agent, r.end_s, r.end_s + step_s);
  if (after.size() == 2) {
    EXPECT_LE(std::abs(angle_difference_rad(after[1].state.heading_rad, after[0].state.heading_rad)),
              k.max_yaw_rate_rad_s * step_s * 1.5 + 0.02)
        << r.agent << " at the hand-back";
  }
}
}  // namespace
}  // namespace intentloop
