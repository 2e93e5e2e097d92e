// `intentloop drive`: the ego on real SUMO, its scenario keys, and the
// closed-loop outputs checked against the planner's own bounds.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <tuple>

#include "common/read_file.hpp"
#include "bridge/sumo/process.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "sim/scenario/scenario.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

const std::string kScenario = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/closed_loop/grid_small_ego.yaml";

// The ego.csv columns as numbers, by header name.
std::vector<std::map<std::string, std::string>> read_csv(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  for (std::stringstream h(line); std::getline(h, line, ',');) header.push_back(line);
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    std::map<std::string, std::string> row;
    std::stringstream cells(line);
    std::string cell;
    for (const std::string& name : header) {
      std::getline(cells, cell, ',');
      row[name] = cell;
    }
    rows.push_back(row);
  }
  return rows;
}

// The ego's hardest commanded braking within 10 s of t0 while it brakes for
// `agent`: following it (IDM's leader) or yielding to its predicted conflict.
// Other braking in that window (a red light) does not count.
double hardest_braking_for(const std::filesystem::path& ego_csv, const std::string& agent, double t0_s) {
  double hardest = 0.0;
  for (const auto& row : read_csv(ego_csv)) {
    const double t = std::stod(row.at("time_s"));
    if (t < t0_s || t >= t0_s + 10.0) continue;
    if (row.at("idm_obstacle") == "leader " + agent || row.at("conflict_agent") == agent) {
      hardest = std::min(hardest, std::stod(row.at("accel_cmd_mps2")));
    }
  }
  return hardest;
}

class Drive : public ::testing::Test {
 protected:
  test::ScratchDir dir{"drive"};
  ProcessResult drive(const std::string& scenario, const std::string& predictor, const std::filesystem::path& out) {
    return run_process({INTENTLOOP_CLI, "drive", scenario, "--predictor", predictor, "-q", "--cache", (dir / "cache").string(), "-o",
                        out.string()},
                       {.check = false});
  }
  std::filesystem::path scenario_with(const std::string& ego_section) {
    std::string text = read_file_bytes(kScenario);
    text = text.substr(0, text.find("ego:")) + ego_section;
    return test::write_text(dir.path(), "s.yaml", text);
  }
};

TEST_F(Drive, TheEgoDrivesItsRouteWithinItsBoundsAndTheSameTwice) {
  const ProcessResult a = drive(kScenario, "cv", dir / "a");
  ASSERT_EQ(a.exit_code, 0) << a.stderr_text;
  const ProcessResult b = drive(kScenario, "cv", dir / "b");
  ASSERT_EQ(b.exit_code, 0) << b.stderr_text;
  for (const char* f : {"closed_loop.json", "ego.csv"}) EXPECT_EQ(read_file_bytes(dir / "a" / f), read_file_bytes(dir / "b" / f)) << f;
  const auto j = nlohmann::json::parse(read_file_bytes(dir / "a/closed_loop.json"));
  EXPECT_TRUE(j["ego"]["arrived"].get<bool>()) << j.dump(1);
  EXPECT_GT(j["ego"]["distance_m"].get<double>(), 250.0) << "three 100 m blocks, minus the junction halves";
  EXPECT_EQ(j["metrics"]["at_fault_collisions"], 0);
  EXPECT_EQ(j["metrics"]["drivable_area"], 1.0);
  // Every commanded acceleration within the planner's bounds (scenario: 1.5, 6, 8 m/s^3).
  const auto rows = read_csv(dir / "a/ego.csv");
  ASSERT_GT(rows.size(), 300u);
  double previous = 0.0;
  std::set<std::string> lanes;
  for (const auto& r : rows) {
    const double accel = std::stod(r.at("accel_cmd_mps2"));
    EXPECT_LE(accel, 1.5 + 1e-9);
    EXPECT_GE(accel, -6.0 - 1e-9);
    EXPECT_LE(std::abs(accel - previous), 8.0 * 0.1 + 1e-9) << "at " << r.at("time_s");
    previous = accel;
    lanes.insert(r.at("lane_id").substr(0, r.at("lane_id").find('_')));
  }
  // Its route's edges, in order, and the junctions between them.
  for (const char* edge : {"A0A1", "A1A2", "A2B2"}) EXPECT_TRUE(lanes.contains(edge)) << edge;
  // The same predictions scored open-loop against what followed: womd/ as eval writes it,
  // its mAP recomputed with numpy from samples.csv, its summary in closed_loop.json.
  const auto womd = nlohmann::json::parse(read_file_bytes(dir / "a/womd/metrics.json"));
  EXPECT_GT(womd["samples"].get<int>(), 100);
  EXPECT_EQ(j["womd"]["min_fde_m"], womd["overall"]["min_fde_m"]);
  EXPECT_EQ(j["womd"]["map"], womd["overall"]["map"]);
  const ProcessResult check = run_process(
      {system_python(), std::string(INTENTLOOP_SOURCE_DIR) + "/tests/tools/check_map.py", (dir / "a/womd").string()}, {.check = false});
  EXPECT_EQ(check.exit_code, 0) << check.stdout_text << check.stderr_text;
}

TEST_F(Drive, ACarBesideTheEgoOvertakesAndCutsInAndTheEgoThatSeesOnlyNowBrakesHarder) {
  // Seed 6: the cutter overtakes and cuts in 2 m ahead, for both egos (on seeds 2, 4 and 5 it never gets
  // the gap), at about 30 s, some 30 m before a red light that both egos stop for.
  std::map<std::string, double> min_accel;
  for (const char* predictor : {"cv", "none"}) {
    const auto out = dir / predictor;
    const ProcessResult r = run_process({INTENTLOOP_CLI, "drive", kScenario, "--predictor", predictor, "--seeds", "6", "-q", "--cache",
                                         (dir / "cache").string(), "-o", out.string()},
                                        {.check = false});
    ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
    const auto j = nlohmann::json::parse(read_file_bytes(out / "closed_loop.json"));
    ASSERT_GE(j["events"].size(), 1u) << predictor << ": " << j["events"].dump();
    const auto& e = j["events"][0];  // the jaywalker comes later (after 40 s)
    EXPECT_EQ(e["type"], "cut_in");
    EXPECT_EQ(e["agent"], "cut_in");
    EXPECT_GE(e["gap_m"].get<double>(), 2.0);
    EXPECT_LE(e["gap_m"].get<double>(), 25.0);
    EXPECT_EQ(e["at_fault_collisions"], 0) << predictor;
    // Once it is in the lane the ego follows it (IDM's leader).
    const double t0 = e["time_s"].get<double>();
    bool follows = false;
    for (const auto& row : read_csv(out / "ego.csv")) {
      const double t = std::stod(row.at("time_s"));
      if (t >= t0 && t < t0 + 10.0) follows |= row.at("idm_obstacle") == "leader cut_in";
    }
    EXPECT_TRUE(follows) << predictor;
    min_accel[predictor] = hardest_braking_for(out / "ego.csv", "cut_in", t0);
  }
  // The ego that sees only the current state brakes harder for the cut than the one that predicts it
  // (-2.7 against -2.3 m/s^2 since pdm's side margin is 0.2 m; with 0.5 m at the sides `none` braked
  // at -5.0 for the cutter still beside it).
  EXPECT_LT(min_accel["none"], min_accel["cv"] - 0.25) << "none " << min_accel["none"] << ", cv " << min_accel["cv"];
}

TEST_F(Drive, TheOracleEgoSeesTheCutInComingAndTheEgoThatSeesOnlyNowBrakesHarderBothTheSameTwice) {
  // Seed 6 again, to 12 s after the cut (at about 30.5 s). The oracle sees the
  // cutter pull away in its fork's future, so nothing of the cut conflicts
  // with its plan; `none` sees it standing in its lane and brakes.
  std::map<std::string, double> min_accel, min_ade;
  for (const char* predictor : {"oracle", "none"}) {
    for (const char* copy : {"a", "b"}) {
      const auto out = dir / (std::string(predictor) + copy);
      const ProcessResult r = run_process({INTENTLOOP_CLI, "drive", kScenario, "--predictor", predictor, "--seeds", "6", "--duration",
                                           "43", "-q", "--cache", (dir / "cache").string(), "-o", out.string()},
                                          {.check = false});
      ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
    }
    const auto out = dir / (std::string(predictor) + "a");
    for (const char* f : {"closed_loop.json", "ego.csv"}) {
      EXPECT_EQ(read_file_bytes(out / f), read_file_bytes(dir / (std::string(predictor) + "b") / f)) << predictor << ' ' << f;
    }
    const auto j = nlohmann::json::parse(read_file_bytes(out / "closed_loop.json"));
    ASSERT_EQ(j["events"].size(), 1u) << predictor << ": " << j["events"].dump();
    const auto& e = j["events"][0];
    ASSERT_EQ(e["type"], "cut_in");
    EXPECT_EQ(j["metrics"]["collisions"], 0) << predictor;
    min_accel[predictor] = hardest_braking_for(out / "ego.csv", "cut_in", e["time_s"].get<double>());
    if (std::string(predictor) == "oracle") {
      EXPECT_EQ(e["false_alarm_brakes"], 0) << j["conflict_brakes"].dump();
    }
    min_ade[predictor] = j["womd"]["min_ade_m"].get<double>();
  }
  EXPECT_LT(min_accel["none"], min_accel["oracle"] - 1.0) << "none " << min_accel["none"] << ", oracle " << min_accel["oracle"];
  // Open loop, the oracle's one mode is what happened, but where the ego left its plan.
  EXPECT_LT(min_ade["oracle"], 0.2 * min_ade["none"]) << "oracle " << min_ade["oracle"] << " m, none " << min_ade["none"] << " m";
}

TEST_F(Drive, TheExpertIsSumosOwnDriverOnTheSameEgoWithNoPlannerAndNoPredictions) {
  const ProcessResult r = drive(kScenario, "expert", dir / "expert");
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  const auto j = nlohmann::json::parse(read_file_bytes(dir / "expert/closed_loop.json"));
  EXPECT_EQ(j["planner"], "sumo");
  EXPECT_TRUE(j["ego"]["arrived"].get<bool>());
  EXPECT_GT(j["ego"]["distance_m"].get<double>(), 250.0);
  EXPECT_EQ(j["metrics"]["conflict_brakes"], 0);
  EXPECT_TRUE(j["womd"].is_null()) << "the expert predicts nothing";
  const auto rows = read_csv(dir / "expert/ego.csv");
  ASSERT_GT(rows.size(), 200u);
  for (const auto& row : rows) ASSERT_EQ(row.at("proposal"), "sumo");
  // SUMO's Krauss driver is not our IDM: its speeds differ from the planner's ego on the same seed.
  ASSERT_EQ(drive(kScenario, "none", dir / "planned").exit_code, 0);
  EXPECT_NE(read_file_bytes(dir / "expert/ego.csv"), read_file_bytes(dir / "planned/ego.csv"));
}

// A priority junction: the ego goes straight on the major road; an oncoming
// car turns left across it and must yield. It enters the junction first and
// waits inside it; the ego, braking for the turn it saw coming, stands in the
// junction too. Under conflict-stop both wait for each other: a deadlock,
// named in closed_loop.json. The proposal planner takes the waiting turner
// for one that yields and drives on. The junction is compiled as netconvert
// places it by default (internal junctions for a 1.8 m crossing vehicle),
// where the waiting turner's corner reaches into the ego's lane; with the
// 3 m our scenarios default to it waits clear and nobody deadlocks.
TEST_F(Drive, AnEgoThatStopsInAJunctionForACarThatYieldsToItDeadlocksUnderConflictStopAndNotUnderPdm) {
  std::string edges = "<edges>";
  for (const auto& [id, from, to, priority] : {std::tuple{"WC", "W", "C", 3}, {"CW", "C", "W", 3}, {"CE", "C", "E", 3}, {"EC", "E", "C", 3},
                                              {"SC", "S", "C", 1}, {"CS", "C", "S", 1}, {"NC", "N", "C", 1}, {"CN", "C", "N", 1}}) {
    edges += std::string("<edge id=\"") + id + "\" from=\"" + from + "\" to=\"" + to + "\" priority=\"" + std::to_string(priority) +
             "\" numLanes=\"1\" speed=\"13.9\"/>";
  }
  const auto scenario = test::plain_road_scenario(
      dir.path(),
      "<nodes><node id=\"W\" x=\"-200\" y=\"0\"/><node id=\"C\" x=\"0\" y=\"0\" type=\"priority\"/><node id=\"E\" x=\"200\" y=\"0\"/>"
      "<node id=\"S\" x=\"0\" y=\"-200\"/><node id=\"N\" x=\"0\" y=\"200\"/></nodes>",
      edges + "</edges>",
      "<routes><vehicle id=\"turner\" depart=\"1\" departSpeed=\"max\"><route edges=\"EC CS\"/></vehicle></routes>", 60,
      ", internal_junction_vehicle_width: 1.8");
  const std::string text = read_file_bytes(scenario);
  std::map<std::string, nlohmann::json> runs;
  for (const char* kind : {"conflict-stop", "pdm"}) {
    const auto file = test::write_text(dir.path(), std::string(kind) + ".yaml",
                                       text + "ego:\n  route: [WC, CE]\n  depart: 0\n  planner: {kind: " + kind + "}\n");
    const ProcessResult r = drive(file.string(), "cv", dir / kind);
    ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
    runs[kind] = nlohmann::json::parse(read_file_bytes(dir / kind / "closed_loop.json"));
  }
  const nlohmann::json& stuck = runs["conflict-stop"];
  ASSERT_EQ(stuck["liveness"]["deadlocks"].size(), 1u) << stuck["liveness"].dump();
  EXPECT_EQ(stuck["liveness"]["deadlocks"][0]["agent"], "turner");
  EXPECT_EQ(stuck["liveness"]["deadlocks"][0]["junction"], "C");
  EXPECT_GE(stuck["liveness"]["longest_junction_standstill_s"].get<double>(), 10.0);
  EXPECT_FALSE(stuck["ego"]["arrived"].get<bool>());
  EXPECT_EQ(stuck["metrics"]["deadlocks"], 1);
  const nlohmann::json& pdm = runs["pdm"];
  EXPECT_TRUE(pdm["liveness"]["deadlocks"].empty()) << pdm["liveness"].dump();
  EXPECT_LT(pdm["liveness"]["longest_junction_standstill_s"].get<double>(), 10.0);
  EXPECT_TRUE(pdm["ego"]["arrived"].get<bool>());
  EXPECT_EQ(pdm["metrics"]["at_fault_collisions"], 0);
}

// Berlin, seed 2: an oncoming left-turner inside a junction waits for the ego
// with its box's corner in the ego's path when netconvert places internal
// junctions for 1.8 m of vehicle width (its default); ego and turner then
// waited for each other from 108 s to the end (issue 37). Nets are compiled
// with room for 3 m (sim/scenario/scenario.cpp), so the turner waits clear.
TEST_F(Drive, OnBerlinAnOncomingLeftTurnerWaitsClearOfTheEgosPathAndTheEgoArrives) {
  const std::string berlin = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/closed_loop/berlin_ego.yaml";
  const ProcessResult r = run_process({INTENTLOOP_CLI, "drive", berlin, "--predictor", "cv", "--seeds", "2", "-q", "--cache",
                                       (dir / "cache").string(), "-o", (dir / "berlin").string()},
                                      {.check = false});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  const auto run = nlohmann::json::parse(read_file_bytes(dir / "berlin" / "closed_loop.json"));
  EXPECT_TRUE(run["liveness"]["deadlocks"].empty()) << run["liveness"].dump();
  EXPECT_LT(run["liveness"]["longest_junction_standstill_s"].get<double>(), 10.0) << run["liveness"].dump();
  EXPECT_TRUE(run["ego"]["arrived"].get<bool>()) << run["ego"].dump();
  EXPECT_EQ(run["metrics"]["at_fault_collisions"], 0);
}

// Frame `n` of a video below its text line, as raw RGB (ffmpeg decodes it).
std::string frame_pixels(const std::filesystem::path& video, int n) {
  const ProcessResult r = run_process({"ffmpeg", "-v", "error", "-i", video.string(), "-vf", "select=eq(n\\," + std::to_string(n) + "),crop=iw:ih-40:0:40",
                                       "-vframes", "1", "-f", "rawvideo", "-pix_fmt", "rgb24", "-"});
  return r.stdout_text;
}

int frame_count(const std::filesystem::path& video) {
  const ProcessResult r = run_process({"ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                                       "stream=nb_read_frames", "-of", "csv=p=0", video.string()});
  return std::stoi(r.stdout_text);
}

TEST_F(Drive, AReplayHasOneFramePerTickTheEgoMovesInItAndReplayingARunDrivesItAgainExactly) {
  const ProcessResult r = run_process({INTENTLOOP_CLI, "drive", kScenario, "--predictor", "cv", "--duration", "40", "--replay", "-q",
                                       "--cache", (dir / "cache").string(), "-o", (dir / "run").string()},
                                      {.check = false});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  const auto rows = read_csv(dir / "run/ego.csv");
  ASSERT_GT(rows.size(), 150u);
  EXPECT_EQ(frame_count(dir / "run/replay.mp4"), static_cast<int>(rows.size()));
  ASSERT_GT(std::stod(rows[150].at("x_m")) + std::stod(rows[150].at("y_m")),
            std::stod(rows[10].at("x_m")) + std::stod(rows[10].at("y_m")) + 10.0) << "the ego drove on";
  const std::string early = frame_pixels(dir / "run/replay.mp4", 10), late = frame_pixels(dir / "run/replay.mp4", 150);
  ASSERT_FALSE(early.empty());
  EXPECT_EQ(early.size(), late.size());
  EXPECT_NE(early, late) << "the map moves under the ego";
  // `replay` drives the run again from its closed_loop.json: the same frames.
  const ProcessResult again = run_process({INTENTLOOP_CLI, "replay", (dir / "run").string(), "-o", (dir / "again.mp4").string(), "-q",
                                           "--cache", (dir / "cache").string()},
                                          {.check = false});
  ASSERT_EQ(again.exit_code, 0) << again.stderr_text;
  EXPECT_EQ(frame_count(dir / "again.mp4"), static_cast<int>(rows.size()));
  EXPECT_EQ(frame_pixels(dir / "again.mp4", 150), late);
  // A record that does not reproduce (another seed written in) gives no video, and says so.
  auto j = nlohmann::json::parse(read_file_bytes(dir / "run/closed_loop.json"));
  j["seed"] = 2;
  std::filesystem::create_directories(dir / "tampered");
  test::write_text(dir / "tampered", "closed_loop.json", j.dump(2) + "\n");
  const ProcessResult bad = run_process({INTENTLOOP_CLI, "replay", (dir / "tampered").string(), "-o", (dir / "bad.mp4").string(), "-q",
                                         "--cache", (dir / "cache").string()},
                                        {.check = false});
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.stderr_text.find("came out differently"), std::string::npos) << bad.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.mp4"));
  const ProcessResult avi = run_process({INTENTLOOP_CLI, "replay", (dir / "run").string(), "-o", (dir / "x.avi").string(), "-q"},
                                        {.check = false});
  EXPECT_NE(avi.exit_code, 0);
  EXPECT_NE(avi.stderr_text.find(".avi"), std::string::npos) << avi.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(dir / "x.avi"));
}

TEST_F(Drive, TheOracleNeedsTheInProcessBackend) {
  const ProcessResult r = run_process({INTENTLOOP_CLI, "drive", kScenario, "--predictor", "oracle", "--backend", "libtraci", "--duration",
                                       "20", "-q", "--cache", (dir / "cache").string(), "-o", (dir / "o").string()},
                                      {.check = false});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.stderr_text.find("'oracle' predictor needs the libsumo backend"), std::string::npos) << r.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(dir / "o" / "closed_loop.json"));
}

TEST_F(Drive, AnOncomingCarUturnsAndACrossingCarRunsItsRedAsTheEgoComes) {
  // Seed 1: both happen (a U-turn 51 m ahead at 21 s, a red-light runner at 45 s).
  const auto out = dir / "events";
  const ProcessResult r = run_process({INTENTLOOP_CLI, "drive", kScenario, "--predictor", "cv", "--seeds", "1", "-q", "--cache",
                                       (dir / "cache").string(), "-o", out.string()},
                                      {.check = false});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  const auto j = nlohmann::json::parse(read_file_bytes(out / "closed_loop.json"));
  std::map<std::string, nlohmann::json> events;
  for (const auto& e : j["events"]) events[e["type"].get<std::string>()] = e;
  ASSERT_TRUE(events.contains("oncoming_uturn")) << j["events"].dump(1);
  ASSERT_TRUE(events.contains("red_light_runner")) << j["events"].dump(1);
  EXPECT_GE(events["oncoming_uturn"]["gap_m"].get<double>(), 25.0);
  EXPECT_LE(events["oncoming_uturn"]["gap_m"].get<double>(), 70.0);
  // Each event's vehicle did what it was chosen for: its violation is on record, with the behaviour's phase.
  auto violation_of = [&](const std::string& agent) -> nlohmann::json {
    for (const auto& v : j["violations"]) {
      if (v["agent"] == agent) return v;
    }
    return nullptr;
  };
  const auto uturn = violation_of(events["oncoming_uturn"]["agent"].get<std::string>());
  ASSERT_FALSE(uturn.is_null());
  EXPECT_EQ(uturn["type"], "illegal_uturn");
  EXPECT_FALSE(uturn["phases"].empty());
  const auto red = violation_of(events["red_light_runner"]["agent"].get<std::string>());
  ASSERT_FALSE(red.is_null());
  EXPECT_EQ(red["type"], "red_light");
  ASSERT_FALSE(red["phases"].empty()) << "the runner's light had turned before it entered";
  EXPECT_EQ(red["phases"][0]["phase"], "red_entry");
  EXPECT_EQ(j["metrics"]["at_fault_collisions"], 0);
  EXPECT_EQ(j["metrics"]["events"], j["events"].size());
}

// Where the planner holds the ego off its lane's centreline (a lateral
// proposal), SUMO has it there: its centre that far to the side of the lane
// SUMO reports it on, and some tick is off by 0.2 m or more.
void expect_offsets_where_planned(const std::filesystem::path& scenario, const std::filesystem::path& ego_csv) {
  const CompiledScenario c = build_scenario(load_scenario(scenario), 1, ego_csv.parent_path().parent_path() / "cache");
  const SumoNet net = load_sumo_net(c.net_file);
  int held = 0;
  for (const auto& row : read_csv(ego_csv)) {
    const double planned_m = std::stod(row.at("lateral_offset_m"));
    const auto lane = net.graph.find_lane(row.at("lane_id"));
    if (std::abs(planned_m) < 0.2 || !lane || net.graph.lane(*lane).function != LaneFunction::normal) continue;
    const Eigen::Vector2d xy(std::stod(row.at("x_m")), std::stod(row.at("y_m")));
    const LaneNode& n = net.graph.node(net.graph.nearest_node_on_lane(*lane, xy));
    const double side_m = (xy - n.position).dot(Eigen::Vector2d(-std::sin(n.heading_rad), std::cos(n.heading_rad)));
    EXPECT_NEAR(side_m, planned_m, 0.1) << "t " << row.at("time_s") << " on " << row.at("lane_id");
    ++held;
  }
  EXPECT_GT(held, 0) << "the run takes no lateral proposal any more: find another that does";
}

TEST_F(Drive, AJaywalkerStepsOutMidBlockAheadOfTheEgoWhichBrakesForItWithoutHittingIt) {
  const auto out = dir / "jaywalker";
  const ProcessResult r = run_process({INTENTLOOP_CLI, "drive", kScenario, "--predictor", "cv", "--seeds", "1", "-q", "--cache",
                                       (dir / "cache").string(), "-o", out.string()},
                                      {.check = false});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  const auto j = nlohmann::json::parse(read_file_bytes(out / "closed_loop.json"));
  nlohmann::json event;
  for (const auto& e : j["events"]) {
    if (e["type"] == "jaywalker") event = e;
  }
  ASSERT_FALSE(event.is_null()) << j["events"].dump(1);
  EXPECT_EQ(event["agent"], "jaywalker");
  EXPECT_GE(event["time_s"].get<double>(), 40.0) << "the scenario's 'after'";
  EXPECT_EQ(event["at_fault_collisions"], 0);
  for (const auto& c : j["collisions"]) EXPECT_NE(c["agent"], "jaywalker") << c.dump();
  // It walks into the ego's path: the ego brakes for it, within the event's window.
  const double t0 = event["time_s"].get<double>();
  bool braked_for_it = false;
  for (const auto& row : read_csv(out / "ego.csv")) {
    const double t = std::stod(row.at("time_s"));
    braked_for_it |= t >= t0 && t < t0 + 10.0 && row.at("conflict_agent") == "jaywalker" && row.at("braking_for_conflict") == "1";
  }
  EXPECT_TRUE(braked_for_it);
  // It is a pedestrian to the predictor, and gone once across.
  std::ifstream samples(out / "womd/samples.csv");
  std::set<std::string> classes;
  double last_seen_s = 0.0;
  for (std::string line; std::getline(samples, line);) {
    std::stringstream cells(line);
    std::string index, agent, cls, time;
    std::getline(cells, index, ',');
    std::getline(cells, agent, ',');
    std::getline(cells, cls, ',');
    std::getline(cells, time, ',');
    if (agent != "jaywalker") continue;
    classes.insert(cls);
    last_seen_s = std::max(last_seen_s, std::stod(time));
  }
  EXPECT_EQ(classes, std::set<std::string>{"pedestrian"});
  EXPECT_LT(last_seen_s, t0 + 15.0) << "a walk of under 15 m at 1.4 m/s";
}

TEST_F(Drive, AnEgoAllowedIntoTheNextLaneTakesLateralProposalsAndSumoHasItWhereThePlannerPutIt) {
  // grid_small_ego's lanes are 3.2 m: a 1 m offset only fits reaching into the lane beside.
  // Seed 7: cv's ego moves over for 1.4 s (no lateral proposal is taken in seeds 1-6).
  std::string text = read_file_bytes(kScenario);
  const std::string planner = "  planner:                    # sim/ego/planner.hpp; every key has a unit\n";
  ASSERT_NE(text.find(planner), std::string::npos);
  text.replace(text.find(planner), planner.size(), planner + "    lateral_into_next_lane: true\n");
  const auto scenario = test::write_text(dir.path(), "next_lane.yaml", text);
  const auto out = dir / "next_lane";
  const ProcessResult r = run_process({INTENTLOOP_CLI, "drive", scenario.string(), "--predictor", "cv", "--seeds", "7", "-q", "--cache",
                                       (dir / "cache").string(), "-o", out.string()},
                                      {.check = false});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  expect_offsets_where_planned(scenario, out / "ego.csv");
  const auto j = nlohmann::json::parse(read_file_bytes(out / "closed_loop.json"));
  EXPECT_EQ(j["metrics"]["at_fault_collisions"], 0);
  // By default (within the lane only) the same run keeps to the centreline.
  const auto centre = dir / "centre";
  ASSERT_EQ(run_process({INTENTLOOP_CLI, "drive", kScenario, "--predictor", "cv", "--seeds", "7", "-q", "--cache", (dir / "cache").string(),
                         "-o", centre.string()},
                        {.check = false})
                .exit_code,
            0);
  for (const auto& row : read_csv(centre / "ego.csv")) EXPECT_EQ(std::stod(row.at("lateral_offset_m")), 0.0) << row.at("time_s");
}

TEST_F(Drive, BadEgoKeysNameTheKeyAndTheLine) {
  auto error_of = [&](const std::string& ego) -> std::string {
    try {
      const Scenario s = load_scenario(scenario_with(ego));
      build_scenario(s, 1, dir / "cache");
    } catch (const ScenarioError& e) {
      return e.what();
    }
    return "";
  };
  // The ego section starts on line 28 of the scenario.
  EXPECT_NE(error_of("ego:\n  route: [A0A1]\n  planner:\n    p_mim: 0.2\n").find(":31: unknown key 'ego.planner.p_mim'"), std::string::npos)
      << error_of("ego:\n  route: [A0A1]\n  planner:\n    p_mim: 0.2\n");
  EXPECT_NE(error_of("ego:\n  route: [A0A1]\n  from: A0A1\n  to: B1C1\n").find("either 'route'"), std::string::npos);
  EXPECT_NE(error_of("ego:\n  route: [A0A1]\n  planner:\n    p_min: 2\n").find(":31: 'ego.planner.p_min' is a probability"),
            std::string::npos);
  EXPECT_NE(error_of("ego:\n  route: [A0A1]\n  planner:\n    max_decel: -1\n").find("'ego.planner.max_decel' must be positive"),
            std::string::npos);
  EXPECT_NE(error_of("ego:\n  route: [A0A1, nowhere]\n").find(":29: 'ego' names edge 'nowhere'"), std::string::npos)
      << error_of("ego:\n  route: [A0A1, nowhere]\n");
  const std::string kind = "ego:\n  route: [A0A1]\n  planner:\n    kind: reflex\n";
  EXPECT_NE(error_of(kind).find(":31: 'ego.planner.kind' must be pdm or conflict-stop, got 'reflex'"), std::string::npos) << error_of(kind);
  const std::string budget = "ego:\n  route: [A0A1]\n  planner:\n    risk_budget: 1.5\n";
  EXPECT_NE(error_of(budget).find(":31: 'ego.planner.risk_budget' is a probability"), std::string::npos) << error_of(budget);
  const std::string fractions = "ego:\n  route: [A0A1]\n  planner:\n    speed_fractions: [0.5, 1.5]\n";
  EXPECT_NE(error_of(fractions).find(":31: 'ego.planner.speed_fractions' holds fractions in (0, 1], got 1.5"), std::string::npos)
      << error_of(fractions);
  for (const char* bad : {"0", "2.5"}) {
    const std::string offsets = std::string("ego:\n  route: [A0A1]\n  planner:\n    lateral_offsets: [1.0, ") + bad + "]\n";
    EXPECT_NE(error_of(offsets).find(":31: 'ego.planner.lateral_offsets' holds non-zero offsets within ±1.5 m, got " + std::string(bad)),
              std::string::npos)
        << error_of(offsets);
  }
  const std::string not_a_list = "ego:\n  route: [A0A1]\n  planner:\n    lateral_offsets: 1.0\n";
  EXPECT_NE(error_of(not_a_list).find(":31: 'ego.planner.lateral_offsets' must be a list"), std::string::npos) << error_of(not_a_list);
  EXPECT_EQ(error_of("ego:\n  route: [A0A1]\n  planner:\n    lateral_offsets: []\n"), "");
  const std::string slow = "ego:\n  route: [A0A1]\n  events:\n    jaywalker: {speed: 5}\n";
  EXPECT_NE(error_of(slow).find(":31: 'ego.events.jaywalker.speed' must be at most 3 m/s"), std::string::npos) << error_of(slow);
  const std::string typo = "ego:\n  route: [A0A1]\n  events:\n    jaywalker: {distanse: 20}\n";
  EXPECT_NE(error_of(typo).find("unknown key 'ego.events.jaywalker.distanse'"), std::string::npos) << error_of(typo);
  // And the CLI: a non-zero exit with the message, and no output.
  const ProcessResult r = drive(scenario_with("ego:\n  route: [A0A1, nowhere]\n").string(), "cv", dir / "bad");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.stderr_text.find("nowhere"), std::string::npos) << r.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(dir / "bad/closed_loop.json"));
}

TEST_F(Drive, AScenarioWithoutAnEgoIsRefusedByName) {
  const ProcessResult r = drive(std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_small.yaml", "cv", dir / "none");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.stderr_text.find("needs an 'ego' section"), std::string::npos) << r.stderr_text;
}

}  // namespace
}  // namespace intentloop
