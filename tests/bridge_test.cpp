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

#include "bridge/dataset.hpp"
#include "bridge/heading.hpp"
#include "bridge/sumo_net.hpp"
#include "bridge/process.hpp"
#include "predictor/math_util.hpp"
#include "bridge/state_tracks.hpp"
#include "bridge/sumo_session.hpp"
#include "bridge/track_store.hpp"
#include "sim/record.hpp"
#include "sim/run_sampler.hpp"
#include "sim/scenario.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

using test::ScratchDir;

constexpr const char* kSmallScenario = R"(name: tiny
network:
  generate: grid
  size: 3
  block_length: 80
  lanes: 2
  junction_type: traffic_light
  sidewalks: true
  crossings: true
demand:
  vehicle: {period: 1.0}
  pedestrian: {period: 3.0}
duration: 20
warmup: 2
step_length: 0.1
sample_every: 1.0
seed: 7
)";

class Bridge : public ::testing::Test {
 protected:
  ScratchDir dir{"bridge"};
  std::filesystem::path scenario_file(const std::string& text = kSmallScenario) {
    return test::write_text(dir.path(), "scenario.yaml", text);
  }
  std::filesystem::path cache() const { return dir / "cache"; }
  bool leftovers(const std::filesystem::path& folder) const {
    for (const auto& e : std::filesystem::recursive_directory_iterator(folder)) {
      if (e.path().string().find(".tmp.") != std::string::npos) return true;
    }
    return false;
  }
};

TrackStoreParams store_params(const CompiledScenario& c) {
  return {.step_length_s = c.step_length_s, .sample_every_s = c.sample_every_s, .warmup_s = c.warmup_s, .end_s = c.duration_s,
          .seed = c.seed};
}

// The frames of a whole run, to feed to more than one consumer.
std::vector<Frame> run_frames(const CompiledScenario& c, SumoBackend backend = SumoBackend::libsumo) {
  auto session = open_session(c.sumocfg, {.backend = backend});
  std::vector<Frame> frames;
  const auto steps = static_cast<int>(std::lround(c.duration_s / c.step_length_s));
  for (int i = 0; i < steps; ++i) frames.push_back(session->step());
  return frames;
}

// What a track store cuts from `frames`, in order.
std::vector<Sample> cut_samples(const CompiledScenario& c, std::span<const Frame> frames) {
  TrackStore store(store_params(c));
  std::vector<Sample> all;
  for (const Frame& f : frames) {
    store.push(f);
    for (Sample& s : store.take_ready()) all.push_back(std::move(s));
  }
  return all;
}

std::vector<Sample> run_samples(const CompiledScenario& c, SumoBackend backend) { return cut_samples(c, run_frames(c, backend)); }

// Field by field: Track has padding bytes that memcmp would compare.
bool same_track(const Track& a, const Track& b) {
  return std::memcmp(a.history.data(), b.history.data(), sizeof(a.history)) == 0 && a.history_valid == b.history_valid;
}

void expect_same(const Sample& a, const Sample& b) {
  ASSERT_EQ(a.agent_id, b.agent_id);
  EXPECT_EQ(a.agent_class, b.agent_class);
  EXPECT_EQ(a.vclass, b.vclass);
  EXPECT_DOUBLE_EQ(a.time_s, b.time_s);
  EXPECT_EQ(a.lane_id, b.lane_id);
  EXPECT_TRUE(same_track(a.track, b.track)) << a.agent_id;
  EXPECT_EQ(std::memcmp(a.future.data(), b.future.data(), sizeof(a.future)), 0) << a.agent_id;
  EXPECT_EQ(a.future_valid, b.future_valid);
  ASSERT_EQ(a.neighbours.size(), b.neighbours.size());
  for (std::size_t i = 0; i < a.neighbours.size(); ++i) {
    EXPECT_EQ(a.neighbours[i].id, b.neighbours[i].id);
    EXPECT_EQ(a.neighbours[i].vclass, b.neighbours[i].vclass);
    EXPECT_TRUE(same_track(a.neighbours[i].track(), b.neighbours[i].track())) << a.neighbours[i].id;
    const Future &fa = a.neighbours[i].future(), &fb = b.neighbours[i].future();
    EXPECT_EQ(std::memcmp(fa.states.data(), fb.states.data(), sizeof(fa.states)), 0) << a.neighbours[i].id;
    EXPECT_EQ(fa.valid, fb.valid) << a.neighbours[i].id;
  }
}

TEST_F(Bridge, ScenarioBuildIsCachedAndHashed) {
  const Scenario s = load_scenario(scenario_file());
  const CompiledScenario a = build_scenario(s, 1, cache());
  const auto stamp = std::filesystem::last_write_time(a.sumocfg);
  const CompiledScenario b = build_scenario(s, 1, cache());
  EXPECT_EQ(a.dir, b.dir);
  EXPECT_EQ(std::filesystem::last_write_time(b.sumocfg), stamp);  // reused, not rebuilt
  const CompiledScenario c = build_scenario(s, 2, cache());
  EXPECT_NE(a.dir, c.dir);
  EXPECT_EQ(a.net_file, c.net_file);  // one net for every seed
  EXPECT_TRUE(std::filesystem::exists(a.dir / "vehicle.rou.xml"));
  EXPECT_TRUE(std::filesystem::exists(a.dir / "pedestrian.rou.xml"));
  EXPECT_FALSE(leftovers(cache()));
}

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
    for (const NeighbourTrack& nb : s.neighbours) EXPECT_FALSE(nb.vclass.empty()) << nb.id;
    if (s.agent_class != AgentClass::pedestrian) continue;
    pedestrian = true;
    EXPECT_LT(s.track.history.back().speed_mps, 3.0f);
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
    std::vector<StateRow> states(s.track.history.begin(), s.track.history.end());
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
  // SUMO's own lane changes move a whole lane (3.2 m) within one step.
  EXPECT_GT(largest_sideways_step_m(instant), 2.5);
  EXPECT_LE(largest_sideways_step_m(continuous), 1.0);
}

TEST(Heading, FollowsTheBodyAtACarsYawRate) {
  // A 30 degree jump at 10 m/s is spread over steps no larger than the bound;
  // a slow turn is followed exactly.
  const double jump = 30.0 * std::numbers::pi / 180.0, dt = 0.1, length = 5.0;
  const double step = max_heading_step_rad(10.0, length, dt, 10.0);
  EXPECT_GT(step, 0.02);
  // Centre lateral acceleration (v + L/2 w) w stays within the bound at that step.
  EXPECT_LE((10.0 + 0.5 * length * step / dt) * step / dt, HeadingLimits{}.max_lateral_accel_mps2 + 1e-9);
  // A standing car does not turn, whatever its front does; a slow one turns
  // no tighter than its turning circle.
  EXPECT_EQ(max_heading_step_rad(0.5, length, dt, 0.0), 0.0);
  EXPECT_NEAR(max_heading_step_rad(1.0, length, dt, 1.0), dt * 1.0 / HeadingLimits{}.min_turn_radius_m, 1e-12);
  EXPECT_LE(max_heading_step_rad(30.0, length, dt, 30.0), HeadingLimits{}.max_step_rad);
  double h = 0.0;
  int steps = 0;
  while (std::abs(h - jump) > 1e-12 && steps < 100) {
    const double next = follow_heading_rad(h, jump, 10.0, length, dt, 10.0);
    EXPECT_LE(std::abs(next - h), step + 1e-12);
    h = next;
    ++steps;
  }
  EXPECT_EQ(steps, static_cast<int>(std::ceil(jump / step)));
  EXPECT_DOUBLE_EQ(follow_heading_rad(0.1, 0.1 + 0.5 * step, 10.0, length, dt, 10.0), 0.1 + 0.5 * step);
  // Across the +-pi seam, the short way round (through pi, not back through 0).
  EXPECT_NEAR(angle_difference_rad(follow_heading_rad(3.1, -3.1, 10.0, length, dt, 10.0), 3.1), step, 1e-12);
}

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

TEST_F(Bridge, SameSeedSameBytesOtherSeedOtherBytes) {
  const Scenario s = load_scenario(scenario_file());
  RecordOptions options;
  options.cache_dir = cache();
  options.progress = false;
  options.seeds = {3, 4};
  record_dataset(s, options, dir / "a.h5");
  record_dataset(s, options, dir / "b.h5");
  options.seeds = {5, 4};
  record_dataset(s, options, dir / "c.h5");
  EXPECT_EQ(test::read_bytes(dir / "a.h5"), test::read_bytes(dir / "b.h5"));
  EXPECT_NE(test::read_bytes(dir / "a.h5"), test::read_bytes(dir / "c.h5"));
  const DatasetSummary summary = summarize_dataset(dir / "a.h5");
  EXPECT_EQ(summary.seeds, (std::vector<std::uint64_t>{3, 4}));
  EXPECT_GT(summary.samples_by_class[0], 0u);
  EXPECT_GT(summary.samples_by_class[2], 0u);
}

TEST_F(Bridge, SameBytesFromANetCompiledAnotherTime) {
  // netgenerate writes the date into the net; the dataset must not carry it.
  RecordOptions options;
  options.cache_dir = cache();
  options.progress = false;
  const Scenario s = load_scenario(scenario_file());
  record_dataset(s, options, dir / "first.h5");
  std::filesystem::remove_all(cache());
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // the date has whole seconds
  record_dataset(s, options, dir / "second.h5");
  EXPECT_TRUE(test::read_bytes(dir / "first.h5") == test::read_bytes(dir / "second.h5"));  // not EXPECT_EQ: it would print megabytes
}

TEST_F(Bridge, DatasetReadsBackEqualToTheSamples) {
  const CompiledScenario c = build_scenario(load_scenario(scenario_file()), 7, cache());
  const auto samples = run_samples(c, SumoBackend::libsumo);
  ASSERT_GT(samples.size(), 50u);
  {
    DatasetWriter w(dir / "d.h5", {.step_length_s = 0.1, .sample_every_s = 1.0});
    const auto run = w.add_run({"tiny", c.hash, 7, c.net_file.string(), "scenario.yaml"});
    // Batches by sample time, as record writes them.
    std::vector<Sample> batch;
    for (const Sample& s : samples) {
      if (!batch.empty() && batch.back().time_s != s.time_s) {
        w.write(batch, run);
        batch.clear();
      }
      batch.push_back(s);
    }
    w.write(batch, run);
    w.commit();
  }
  const Dataset ds = read_dataset(dir / "d.h5");
  ASSERT_EQ(ds.samples.size(), samples.size());
  ASSERT_EQ(ds.runs.size(), 1u);
  EXPECT_EQ(ds.runs[0].scenario_hash, c.hash);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    expect_same(samples[i], ds.samples[i]);
    EXPECT_EQ(ds.samples[i].seed, 7u);
  }
  // A neighbour's future is that agent's own: equal to its sample's where it is
  // a target too, and present for agents too young to be targets.
  std::map<std::pair<double, std::string>, const Sample*> target;
  for (const Sample& s : ds.samples) target[{s.time_s, s.agent_id}] = &s;
  std::size_t compared = 0, young_with_future = 0;
  for (const Sample& s : ds.samples) {
    for (const NeighbourTrack& nb : s.neighbours) {
      const auto it = target.find({s.time_s, nb.id});
      if (it == target.end()) {
        young_with_future += nb.future().valid[0];
        continue;
      }
      EXPECT_EQ(std::memcmp(nb.future().states.data(), it->second->future.data(), sizeof(it->second->future)), 0) << nb.id;
      EXPECT_EQ(nb.future().valid, it->second->future_valid) << nb.id;
      ++compared;
    }
  }
  EXPECT_GT(compared, 100u);
  EXPECT_GT(young_with_future, 0u);
}

TEST_F(Bridge, TheSamplerThreadWritesWhatTheTrackStoreCutsWithTheLabelsOfTheirStep) {
  const CompiledScenario c = build_scenario(load_scenario(scenario_file()), 7, cache());
  const SumoNet net = load_sumo_net(c.net_file);
  const std::vector<Frame> frames = run_frames(c);
  const std::vector<Sample> serial = cut_samples(c, frames);
  ASSERT_GT(serial.size(), 50u);
  const std::string labelled = serial.front().agent_id;  // said to speed at every sample time
  const auto out = dir / "sampled.h5";
  {
    DatasetWriter writer(out, {.step_length_s = c.step_length_s, .sample_every_s = c.sample_every_s});
    const std::uint16_t run = writer.add_run({c.name, c.hash, c.seed, c.net_file.string(), scenario_file().string()});
    DeviationLabeller deviations;
    RunSampler sampler(net, writer, deviations, store_params(c), run, "tiny seed 7");
    std::size_t completing = 0;
    for (const Frame& f : frames) {
      std::vector<AgentViolationLabel> labels;
      if (sampler.completes_samples(f.step)) {
        ++completing;
        labels.push_back({labelled, {ViolationType::speeding, ViolationPhase::over_limit, sampler.sample_time_s(f.step)}});
      }
      sampler.push(f, std::move(labels));
    }
    const RunSamples done = sampler.finish();
    EXPECT_EQ(done.samples, serial.size());
    EXPECT_EQ(done.signals.times_s.size(), completing);
    EXPECT_EQ(done.samples_by_violation.at("speeding") + done.samples_by_violation.at("none"), serial.size());
    writer.add_events(done.events, run);
    writer.add_signals(done.signals, run);
    writer.commit();
  }
  const Dataset ds = read_dataset(out);
  ASSERT_EQ(ds.samples.size(), serial.size());
  std::size_t speeding = 0, with_deviation = 0;
  for (std::size_t i = 0; i < serial.size(); ++i) {
    const Sample& s = ds.samples[i];
    expect_same(s, serial[i]);
    if (s.agent_id == labelled) {
      ++speeding;
      EXPECT_EQ(s.violation, ViolationType::speeding) << s.time_s;
      EXPECT_EQ(s.violation_phase, ViolationPhase::over_limit) << s.time_s;
      EXPECT_EQ(s.violation_start_s, s.time_s);  // the label of the step that completed this sample, not of another
    } else {
      EXPECT_EQ(s.violation, ViolationType::none) << s.agent_id;
    }
    with_deviation += std::isfinite(s.deviation_m);
  }
  EXPECT_GT(speeding, 1u);
  EXPECT_GT(with_deviation, 10u);  // labelled on the sampler's thread too
}

TEST_F(Bridge, ABadFrameFailsTheSamplerNamingTheRunAndTheAgentAndLeavesNoFile) {
  const CompiledScenario c = build_scenario(load_scenario(scenario_file()), 7, cache());
  const SumoNet net = load_sumo_net(c.net_file);
  std::vector<Frame> frames = run_frames(c);
  const std::size_t bad_index = frames.size() * 3 / 4;
  const std::size_t before = cut_samples(c, std::span(frames).first(bad_index)).size();  // of the frames before the bad one
  ASSERT_GT(before, 0u);
  Frame& bad = frames[bad_index];
  ASSERT_FALSE(bad.agents.empty());
  bad.agents.front().heading_rad = std::numeric_limits<double>::quiet_NaN();
  const std::string agent = bad.agents.front().id;
  const auto out = dir / "bad.h5";
  std::string error;
  {
    DatasetWriter writer(out, {.step_length_s = c.step_length_s, .sample_every_s = c.sample_every_s});
    const std::uint16_t run = writer.add_run({c.name, c.hash, c.seed, c.net_file.string(), scenario_file().string()});
    DeviationLabeller deviations;
    RunSampler sampler(net, writer, deviations, store_params(c), run, "tiny.yaml seed 7");
    try {
      for (const Frame& f : frames) sampler.push(f);
      sampler.finish();
    } catch (const std::runtime_error& e) {
      error = e.what();
    }
    EXPECT_EQ(sampler.samples(), before);  // what came before was cut, and nothing after
  }
  EXPECT_NE(error.find("tiny.yaml seed 7: agent '" + agent + "'"), std::string::npos) << error;
  EXPECT_NE(error.find("non-finite heading"), std::string::npos) << error;
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(leftovers(dir.path()));
}

TEST_F(Bridge, SignalStatesAtEverySampleTime) {
  const Scenario s = load_scenario(scenario_file());
  RecordOptions options;
  options.cache_dir = cache();
  options.progress = false;
  const auto out = dir / "signals.h5";
  record_dataset(s, options, out);
  const Dataset ds = read_dataset(out, false);
  ASSERT_EQ(ds.signals.size(), 1u);
  const DatasetSignals& sig = ds.signals[0];
  ASSERT_GT(sig.links.size(), 10u);
  ASSERT_EQ(sig.states.size(), sig.times_s.size() * sig.links.size());
  // One row per sample time, and every sample's time has one.
  std::set<double> sample_times;
  for (const Sample& x : ds.samples) sample_times.insert(x.time_s);
  for (double t : sample_times) EXPECT_TRUE(std::binary_search(sig.times_s.begin(), sig.times_s.end(), t)) << t;
  bool red = false, green = false;
  for (char c : sig.states) {
    EXPECT_NE(std::string("rygGsuoO").find(c), std::string::npos) << int(c);
    red |= c == 'r';
    green |= c == 'g' || c == 'G';
  }
  EXPECT_TRUE(red && green);
  // SUMO itself, on the net alone, shows the same states at the same times.
  const ProcessResult check = run_process({system_python(), std::string(INTENTLOOP_SOURCE_DIR) + "/tests/tools/check_signals.py",
                                           out.string()},
                                          {.check = false});
  EXPECT_EQ(check.exit_code, 0) << check.stdout_text << check.stderr_text;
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
  EXPECT_NEAR(late->future[9].x_m - late->track.history.back().x_m, 10.0, 0.05);
  EXPECT_NEAR(late->track.history.back().heading_rad, 0.0, 1e-6);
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
    TrackStore store({.step_length_s = c.step_length_s, .sample_every_s = c.sample_every_s, .end_s = c.duration_s});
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
      float last_x = s.track.history.back().x_m;
      for (int i = 0; i < kFutureSteps; ++i) {
        if (!s.future_valid[static_cast<std::size_t>(i)]) continue;
        EXPECT_LT(std::abs(s.future[static_cast<std::size_t>(i)].x_m - last_x), 1.5) << s.time_s << " step " << i;
        last_x = s.future[static_cast<std::size_t>(i)].x_m;
      }
      for (int i = 1; i < kHistorySteps; ++i) {
        EXPECT_LT(std::abs(s.track.history[static_cast<std::size_t>(i)].x_m - s.track.history[static_cast<std::size_t>(i - 1)].x_m), 1.5);
      }
      if (s.time_s < teleport_s && s.time_s + 8.0 > teleport_s) {
        ++ended;
        EXPECT_EQ(s.future_valid.back(), 0) << "the future of t = " << s.time_s << " s ends at the teleport";
      }
      if (s.time_s > teleport_s) {
        ++restarted;
        EXPECT_GE(s.track.history.front().x_m, after_x_m - 1e-3);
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

TEST(StateTracks, EveryWindowReadsBackAndEachStateIsStoredOnce) {
  // One agent over steps 0-200: absent at 95-105 (a gap: one track goes on
  // across it), teleported at 150 (windows before it end there, after it start
  // there: two tracks). A row every 10 steps where it is present.
  auto present = [](std::int64_t x) { return x >= 0 && x <= 200 && (x < 95 || x > 105); };
  auto segment = [](std::int64_t x) { return x >= 150 ? 1 : 0; };
  auto state = [&](std::int64_t x) { return StateRow{static_cast<float>(x), static_cast<float>(segment(x)), 0, 0, 0, 0, 0, 4.5f, 1.8f}; };
  StateTrackBuilder builder;
  std::vector<std::pair<std::int64_t, StateWindow>> rows;
  std::vector<std::uint64_t> row_tracks;
  std::vector<StateTrack> closed;
  for (std::int64_t t = 10; t <= 200; t += 10) {
    if (!present(t)) continue;
    StateWindow w;
    for (int i = 0; i < kWindowSteps; ++i) {
      const std::int64_t x = t - (kHistorySteps - 1) + i;
      if (!present(x) || segment(x) != segment(t)) continue;
      w.valid[static_cast<std::size_t>(i)] = 1;
      w.states[static_cast<std::size_t>(i)] = state(x);
    }
    rows.emplace_back(t, w);
    row_tracks.push_back(builder.add("a", t, w));
    for (StateTrack& done : builder.close_before(t)) closed.push_back(std::move(done));
  }
  for (StateTrack& done : builder.close_all()) closed.push_back(std::move(done));
  ASSERT_EQ(closed.size(), 2u) << "the gap keeps one track, the teleport starts another";
  std::size_t stored = 0;
  for (const StateTrack& track : closed) {
    for (std::uint8_t v : track.valid) stored += v;
    EXPECT_EQ(track.valid.back(), 1) << "no trailing invalid states";
  }
  EXPECT_EQ(stored, 201u - 11u) << "every present step once";
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const auto& track = *std::find_if(closed.begin(), closed.end(), [&](const StateTrack& c) { return c.index == row_tracks[r]; });
    const StateWindow back = read_window(track.states.data(), track.valid.data(), track.first_step,
                                         static_cast<std::uint32_t>(track.states.size()), rows[r].first);
    EXPECT_EQ(back.valid, rows[r].second.valid) << "row at step " << rows[r].first;
    EXPECT_EQ(std::memcmp(back.states.data(), rows[r].second.states.data(), sizeof(back.states)), 0) << "row at step " << rows[r].first;
  }
}

TEST(StateTracks, ALongLivedAgentIsWrittenAsItGoesAndStillReadsBack) {
  // Present for 300 s: its track is ended every kMaxTrackSteps, so it is not
  // all held until the end, and each row's window still reads back whole.
  StateTrackBuilder builder;
  std::vector<StateTrack> closed;
  std::vector<std::pair<std::int64_t, std::uint64_t>> rows;
  std::size_t closed_before_the_end = 0;
  for (std::int64_t t = 10; t + kFutureSteps <= 3000; t += 10) {
    StateWindow w;
    for (int i = 0; i < kWindowSteps; ++i) {
      w.valid[static_cast<std::size_t>(i)] = 1;
      w.states[static_cast<std::size_t>(i)].x_m = static_cast<float>(t - (kHistorySteps - 1) + i);
    }
    rows.emplace_back(t, builder.add("a", t, w));
    for (StateTrack& done : builder.close_before(t)) closed.push_back(std::move(done));
    closed_before_the_end = closed.size();
  }
  for (StateTrack& done : builder.close_all()) closed.push_back(std::move(done));
  EXPECT_GE(closed_before_the_end, 3u);
  for (const StateTrack& track : closed) EXPECT_LE(track.states.size(), kMaxTrackSteps + kWindowSteps);
  for (const auto& [t, index] : rows) {
    const auto& track = *std::find_if(closed.begin(), closed.end(), [&](const StateTrack& c) { return c.index == index; });
    const StateWindow back = read_window(track.states.data(), track.valid.data(), track.first_step,
                                         static_cast<std::uint32_t>(track.states.size()), t);
    for (int i = 0; i < kWindowSteps; ++i) {
      ASSERT_EQ(back.valid[static_cast<std::size_t>(i)], 1) << "row at " << t << " step " << i;
      ASSERT_EQ(back.states[static_cast<std::size_t>(i)].x_m, static_cast<float>(t - (kHistorySteps - 1) + i));
    }
  }
}

TEST_F(Bridge, UnknownKeysAndBadValuesNameTheKeyAndLine) {
  auto expect_error = [&](const std::string& text, const std::vector<std::string>& fragments) {
    try {
      load_scenario(scenario_file(text));
      ADD_FAILURE() << "expected a ScenarioError";
    } catch (const ScenarioError& e) {
      for (const auto& f : fragments) EXPECT_NE(std::string(e.what()).find(f), std::string::npos) << e.what();
    }
  };
  std::string typo = kSmallScenario;
  typo.replace(typo.find("  lanes: 2"), 10, "  lane: 2");
  expect_error(typo, {"scenario.yaml:6", "unknown key 'network.lane'"});
  std::string bad = kSmallScenario;
  bad.replace(bad.find("duration: 20"), 12, "duration: soon");
  expect_error(bad, {"scenario.yaml:13", "'duration'", "soon"});
  expect_error("network: {file: nowhere.net.xml}\ndemand: {vehicle: {period: 1}}\n", {"nowhere.net.xml", "does not exist"});
  expect_error("network: {generate: hexagon}\ndemand: {vehicle: {period: 1}}\n", {"'network.generate'"});
  expect_error("network: {generate: grid}\n", {"missing key 'demand'"});
  expect_error("network: {generate: grid}\ndemand: {vehicle: {period: 1}}\nwarmup: 100\nduration: 50\n", {"'warmup'"});
  std::string coarse = kSmallScenario;
  coarse.replace(coarse.find("step_length: 0.1"), 16, "step_length: 0.2");
  expect_error(coarse, {"scenario.yaml:15", "'step_length' must be 0.1 s", "got 0.2"});
  std::string lane_change = kSmallScenario + std::string("lane_change_duration: -1\n");
  expect_error(lane_change, {"scenario.yaml:18", "'lane_change_duration' must be non-negative"});
  expect_error("[1, 2", {"malformed YAML"});
  EXPECT_THROW(load_scenario(dir / "missing.yaml"), ScenarioError);
}

TEST_F(Bridge, BrokenRouteFileFailsWithSumosMessageAndNoOutput) {
  test::write_text(dir.path(), "broken.rou.xml", "<routes><vehicle id=\"v\" depart=\"0\"><route edges=\"nosuchedge\"/></vehicle></routes>");
  std::string text = kSmallScenario;
  text.replace(text.find("  vehicle: {period: 1.0}"), 24, "  vehicle: {routes: [broken.rou.xml]}");
  const Scenario s = load_scenario(scenario_file(text));
  for (SumoBackend backend : {SumoBackend::libsumo, SumoBackend::libtraci}) {
    RecordOptions options;
    options.cache_dir = cache();
    options.progress = false;
    options.session.backend = backend;
    try {
      record_dataset(s, options, dir / "out.h5");
      ADD_FAILURE() << "expected a SumoError";
    } catch (const SumoError& e) {
      EXPECT_NE(std::string(e.what()).find("nosuchedge"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(std::filesystem::exists(dir / "out.h5"));
    EXPECT_FALSE(leftovers(dir.path()));
  }
}

// The pid of a `sumo` child of this process, or -1.
pid_t sumo_child() {
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    std::ifstream stat(entry.path() / "stat");
    std::string pid, comm, state;
    long ppid = 0;
    if (!(stat >> pid >> comm >> state >> ppid)) continue;
    if (ppid == ::getpid() && comm == "(sumo)") return static_cast<pid_t>(std::stol(pid));
  }
  return -1;
}

TEST_F(Bridge, AFailedSeedProcessFailsTheRecordingAndLeavesNoFile) {
  const Scenario s = load_scenario(scenario_file());
  RecordOptions options;
  options.cache_dir = cache();
  options.progress = false;
  options.seeds = {1, 2, 3};
  const auto out = dir / "merged.h5";
  // Seed 2's process fails; the others would succeed (sh writes nothing, so they would not merge either).
  const SeedRecorder command = [](std::uint64_t seed, const std::filesystem::path&) -> std::vector<std::string> {
    if (seed == 2) return {"sh", "-c", "echo 'SUMO died' >&2; exit 3"};
    return {"true"};
  };
  try {
    record_seeds_in_parallel(s, options, out, 2, command);
    ADD_FAILURE() << "expected an error";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("seed 2"), std::string::npos) << what;
    EXPECT_NE(what.find("SUMO died"), std::string::npos) << what;
  }
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(leftovers(dir.path()));
  // In one process, libsumo refuses several seeds with violations instead of crashing in SUMO.
  Scenario with = s;
  with.violations.types.push_back({});
  with.violations.types.back().type = ViolationType::speeding;
  with.violations.types.back().fraction = 0.1;
  EXPECT_THROW(record_dataset(with, options, out), std::invalid_argument);
}

TEST_F(Bridge, SumoKilledMidRunIsAClearErrorAndLeavesNoFile) {
  std::string text = kSmallScenario;
  text.replace(text.find("duration: 20"), 12, "duration: 600");
  const Scenario s = load_scenario(scenario_file(text));
  build_scenario(s, 7, cache());  // so that the kill lands while simulating
  std::atomic<bool> killed{false};
  std::thread killer([&] {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (std::chrono::steady_clock::now() < deadline) {
      if (const pid_t pid = sumo_child(); pid > 0) {
        std::this_thread::sleep_for(std::chrono::milliseconds(800));
        ::kill(pid, SIGKILL);
        killed = true;
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  RecordOptions options;
  options.cache_dir = cache();
  options.progress = false;
  options.seeds = {7};
  options.session.backend = SumoBackend::libtraci;
  std::string message;
  try {
    record_dataset(s, options, dir / "killed.h5");
  } catch (const SumoError& e) {
    message = e.what();
  }
  killer.join();
  ASSERT_TRUE(killed);
  EXPECT_NE(message.find("killed by signal 9"), std::string::npos) << message;
  // Killed during a step or during a command on one vehicle (the corner governor's top speeds): either names the time.
  EXPECT_NE(message.find(" at t = "), std::string::npos) << message;
  EXPECT_FALSE(std::filesystem::exists(dir / "killed.h5"));
  EXPECT_FALSE(leftovers(dir.path()));
}

TEST_F(Bridge, NonFiniteStatesNameTheAgent) {
  TrackStore store({});
  Frame f;
  f.step = 1;
  f.time_s = 0.1;
  AgentState a;
  a.id = "veh7";
  a.centre_m.x() = std::nan("");
  f.agents.push_back(a);
  try {
    store.push(f);
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("veh7"), std::string::npos);
  }
}

TEST(SeedList, Parses) {
  EXPECT_EQ(parse_seed_list("1-3,7"), (std::vector<std::uint64_t>{1, 2, 3, 7}));
  EXPECT_THROW(parse_seed_list("3-1"), std::invalid_argument);
  EXPECT_THROW(parse_seed_list("x"), std::invalid_argument);
}

}  // namespace
}  // namespace intentloop
