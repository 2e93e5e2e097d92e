// Sweeps: killed and resumed, sharded and merged, on a real one-node Slurm
// cluster, and their file's errors.

#include <gtest/gtest.h>

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <map>
#include <optional>
#include <tuple>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "bridge/sumo/process.hpp"
#include "predictor/model/mtr.hpp"
#include "predictor/intents/static_intents.hpp"
#include "sim/scenario/scenario.hpp"
#include "sim/sweep/report.hpp"
#include "sim/sweep/sweep.hpp"
#include "tests/support/nets.hpp"
#include "tests/support/slurm.hpp"

namespace intentloop {
namespace {

// The report reads run folders that the tests write by hand.
class Sweep : public ::testing::Test {
 protected:
  test::ScratchDir dir{"sweep-report"};
};

// A run's closed_loop.json with the given stress events (type, hard brakes, min TTC or null).
std::string run_json(const std::vector<std::tuple<std::string, int, std::optional<double>>>& events) {
  nlohmann::json metrics = {{"at_fault_collisions", 0}, {"collisions", 0},     {"min_ttc_s", 3.0},   {"ttc_within_bound", 1},
                            {"hard_brakes", 0},         {"conflict_brakes", 0}, {"false_alarm_brakes", 0}, {"comfort", 1},
                            {"speed_limit", 1},         {"score_without_progress", 1}, {"events", events.size()},
                            {"event_at_fault_collisions", 0}, {"event_min_ttc_s", nullptr}, {"event_hard_brakes", 0}};
  nlohmann::json list = nlohmann::json::array();
  for (const auto& [type, hard, ttc] : events) {
    list.push_back({{"type", type}, {"at_fault_collisions", 0}, {"hard_brakes", hard}, {"conflict_brakes", 1},
                    {"false_alarm_brakes", 0}, {"min_ttc_s", ttc ? nlohmann::json(*ttc) : nlohmann::json(nullptr)}});
  }
  return nlohmann::json{{"ego", {{"distance_m", 100.0}, {"arrived", true}}}, {"metrics", metrics}, {"events", list}}.dump();
}

TEST_F(Sweep, ReportSplitsEveryEventMetricByEventType) {
  const auto runs = dir / "fixture/runs/s/cv/violations-1";
  for (const auto& [seed, text] : std::vector<std::pair<std::string, std::string>>{
           {"seed-1", run_json({{"cut_in", 2, 1.5}, {"cut_in", 0, 0.9}, {"oncoming_uturn", 1, std::nullopt}})},
           {"seed-2", run_json({{"cut_in", 1, 2.0}})},
           {"seed-3", run_json({})}}) {
    std::filesystem::create_directories(runs / seed);
    test::write_text(runs / seed, "closed_loop.json", text);
  }
  const std::vector<ReportGroup> groups = collect_report({dir / "fixture"});
  ASSERT_EQ(groups.size(), 1u);
  const auto& cut_in = groups[0].by_event.at("cut_in");
  EXPECT_EQ(cut_in.at("count").n, 3u);  // every run, 0 where none happened
  EXPECT_DOUBLE_EQ(cut_in.at("count").mean, 1.0);
  EXPECT_EQ(cut_in.at("hard_brakes").n, 2u);  // only the runs with a cut-in
  EXPECT_DOUBLE_EQ(cut_in.at("hard_brakes").mean, 1.5);
  EXPECT_DOUBLE_EQ(cut_in.at("min_ttc_s").mean, (0.9 + 2.0) / 2);  // the smaller of seed 1's two
  const auto& uturn = groups[0].by_event.at("oncoming_uturn");
  EXPECT_EQ(uturn.at("min_ttc_s").n, 0u);  // no TTC in its window
  EXPECT_DOUBLE_EQ(uturn.at("count").mean, 1.0 / 3.0);
  const std::string md = write_report(groups, dir / "fixture_report", false);
  EXPECT_NE(md.find("## Per stress event: s, violations-1"), std::string::npos) << md;
  EXPECT_NE(md.find("| cv | oncoming_uturn |"), std::string::npos) << md;
}

// A run's closed_loop.json and ego.csv: the ego at `speed_mps` along x from t = 20 s for `driven_s`.
void write_progress_run(const std::filesystem::path& d, double speed_mps, double driven_s, double comfort) {
  std::filesystem::create_directories(d);
  nlohmann::json metrics = {{"no_at_fault_collisions", 1}, {"drivable_area", 1}, {"driving_direction", 1}, {"ttc_within_bound", 1},
                            {"speed_limit", 1}, {"comfort", comfort}, {"score_without_progress", 1}};
  test::write_text(d, "closed_loop.json",
                   nlohmann::json{{"ego", {{"distance_m", speed_mps * driven_s}, {"arrived", true}, {"driven_s", driven_s}}},
                                  {"metrics", metrics}}.dump());
  std::string csv = "time_s,x_m,y_m,heading_rad\n";
  for (int i = 0; i <= static_cast<int>(driven_s * 10.0 + 0.5); ++i) {
    csv += std::to_string(20.0 + 0.1 * i) + "," + std::to_string(speed_mps * 0.1 * i) + ",5,0\n";
  }
  test::write_text(d, "ego.csv", csv);
}

TEST_F(Sweep, ReportWeighsProgressAgainstTheOracleEgoOfTheSameSeed) {
  const auto runs = dir / "fixture/runs/s";
  write_progress_run(runs / "oracle/violations-1/seed-1", 10.0, 10.0, 1.0);  // 100 m in 10 s
  write_progress_run(runs / "oracle/violations-1/seed-3", 10.0, 10.0, 1.0);
  write_progress_run(runs / "cv/violations-1/seed-1", 5.0, 20.0, 0.0);  // 50 m of its 100 within the oracle's 10 s
  write_progress_run(runs / "cv/violations-1/seed-3", 1.0, 10.0, 1.0);  // 10 m: below nuPlan's 0.2, no progress made
  write_progress_run(runs / "cv/violations-1/seed-4", 5.0, 10.0, 1.0);  // no oracle run with seed 4
  const std::vector<ReportGroup> groups = collect_report({dir / "fixture"});
  ASSERT_EQ(groups.size(), 2u);
  const ReportGroup& cv = groups[0].arm == "cv" ? groups[0] : groups[1];
  const ReportGroup& oracle = groups[0].arm == "cv" ? groups[1] : groups[0];
  EXPECT_EQ(cv.metrics.at("progress").n, 2u);
  EXPECT_NEAR(cv.metrics.at("progress").mean, (0.5 + 0.1) / 2, 1e-9);
  // Two seeds far apart: the t-interval spans more than [0, 1]; the report clips it to the range.
  EXPECT_GT(cv.metrics.at("progress").ci95, 1.0);
  EXPECT_DOUBLE_EQ(cv.metrics.at("progress").lo, 0.0);
  EXPECT_DOUBLE_EQ(cv.metrics.at("progress").hi, 1.0);
  // Seed 1: (5·TTC + 5·0.5 + 4·speed + 2·comfort 0) / 16; seed 3: the making-progress multiplier is 0.
  EXPECT_NEAR(cv.metrics.at("score").mean, (5.0 + 2.5 + 4.0) / 16.0 / 2, 1e-9);
  EXPECT_EQ(cv.metrics.at("score_without_progress").n, 3u);
  EXPECT_DOUBLE_EQ(oracle.metrics.at("progress").mean, 1.0);
  EXPECT_DOUBLE_EQ(oracle.metrics.at("score").mean, 1.0);
}

TEST_F(Sweep, ReportWeighsProgressAgainstTheExpertBeforeTheOracleAndCountsArrivalsInTime) {
  const auto runs = dir / "fixture/runs/s";
  write_progress_run(runs / "expert/violations-1/seed-1", 10.0, 20.0, 1.0);  // 200 m in 20 s
  write_progress_run(runs / "oracle/violations-1/seed-1", 10.0, 10.0, 1.0);  // 100 m in 10 s
  write_progress_run(runs / "cv/violations-1/seed-1", 5.0, 40.0, 1.0);       // 100 m of its 200 within the expert's 20 s; 40 s > 1.5 x 20
  write_progress_run(runs / "none/violations-1/seed-1", 8.0, 25.0, 1.0);     // 160 m of 200 within 20 s; 25 s <= 30
  const std::vector<ReportGroup> groups = collect_report({dir / "fixture"});
  std::map<std::string, const ReportGroup*> by_arm;
  for (const ReportGroup& g : groups) by_arm[g.arm] = &g;
  ASSERT_EQ(by_arm.size(), 4u);
  EXPECT_NEAR(by_arm.at("cv")->metrics.at("progress").mean, 0.5, 1e-9);
  EXPECT_NEAR(by_arm.at("none")->metrics.at("progress").mean, 0.8, 1e-9);
  EXPECT_NEAR(by_arm.at("oracle")->metrics.at("progress").mean, 0.5, 1e-9) << "the oracle is weighed against the expert too";
  EXPECT_DOUBLE_EQ(by_arm.at("expert")->metrics.at("progress").mean, 1.0);
  EXPECT_EQ(by_arm.at("cv")->worst_run, runs / "cv/violations-1/seed-1");
  EXPECT_DOUBLE_EQ(by_arm.at("cv")->metrics.at("arrived_in_time").mean, 0.0);
  EXPECT_DOUBLE_EQ(by_arm.at("none")->metrics.at("arrived_in_time").mean, 1.0);
}
}  // namespace
}  // namespace intentloop
