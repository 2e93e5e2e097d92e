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
#include "predictor/adaptive/adaptive.hpp"
#include "predictor/intents/static_intents.hpp"
#include "sim/scenario/scenario.hpp"
#include "sim/sweep/report.hpp"
#include "sim/sweep/sweep.hpp"
#include "tests/support/nets.hpp"
#include "tests/support/slurm.hpp"

namespace intentloop {
namespace {
std::string read_all(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// What a run writes: closed_loop.json, ego.csv, and womd/'s metrics.json, samples.csv and report.md.
constexpr std::size_t kFilesPerRun = 5;

// Every file under runs/, by its path there, with its bytes.
std::map<std::string, std::string> run_files(const std::filesystem::path& sweep_dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(sweep_dir / "runs")) {
    if (e.is_regular_file()) out[std::filesystem::relative(e.path(), sweep_dir / "runs").string()] = read_all(e.path());
  }
  return out;
}

class Sweep : public ::testing::Test {
 protected:
  test::ScratchDir dir{"sweep"};
  // Two predictors, two seeds: four runs of the ego on grid_small (without the expert arm a sweep adds by default).
  std::filesystem::path sweep_file(const std::string& extra = "") {
    const std::string scenario = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/closed_loop/grid_small_ego.yaml";
    return test::write_text(dir.path(), "s.yaml",
                            "name: t\nscenarios: [" + scenario + "]\npredictors: [cv, none]\nseeds: 1-2\n" + extra + "expert: false\n");
  }
  ProcessResult sweep(const std::vector<std::string>& args) {
    std::vector<std::string> argv = {INTENTLOOP_CLI, "sweep", sweep_file().string(), "--cache", (dir / "cache").string()};
    argv.insert(argv.end(), args.begin(), args.end());
    return run_process(argv, {.check = false});
  }
};

TEST_F(Sweep, AKilledSweepResumesWithoutLosingOrRepeatingARun) {
  const auto out = dir / "out";
  // Compile the scenario first, so the sweep's first run does not also pay for it.
  ASSERT_EQ(sweep({"-o", (dir / "warm").string(), "--shard", "1/4", "-q"}).exit_code, 0);
  BackgroundProcess running({INTENTLOOP_CLI, "sweep", sweep_file().string(), "--cache", (dir / "cache").string(), "-o", out.string(), "-q"},
                            dir / "first.out", dir / "first.err");
  // Kill it once at least one run is finished and before all are.
  std::map<std::string, std::filesystem::file_time_type> finished;
  for (int i = 0; i < 3000 && finished.empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (!std::filesystem::exists(out / "runs")) continue;
    for (const auto& e : std::filesystem::recursive_directory_iterator(out / "runs")) {
      if (e.path().filename() == "closed_loop.json") finished[e.path().string()] = std::filesystem::last_write_time(e.path());
    }
  }
  ASSERT_FALSE(finished.empty()) << read_all(dir / "first.err");
  ::kill(static_cast<pid_t>(running.pid()), SIGKILL);
  EXPECT_EQ(running.wait(), 128 + SIGKILL);
  ASSERT_LT(finished.size(), 4u) << "the sweep finished before it was killed";
  // Resumed: the finished runs stay as they were, the rest are done now.
  const ProcessResult resumed = sweep({"-o", out.string(), "-q"});
  ASSERT_EQ(resumed.exit_code, 0) << resumed.stderr_text;
  EXPECT_NE(resumed.stdout_text.find(std::to_string(4 - finished.size()) + " done now, " + std::to_string(finished.size()) +
                                     " finished before"),
            std::string::npos)
      << resumed.stdout_text;
  for (const auto& [file, time] : finished) EXPECT_EQ(std::filesystem::last_write_time(file), time) << file << " was run again";
  EXPECT_EQ(run_files(out).size(), 4u * kFilesPerRun) << "closed_loop.json, ego.csv and womd/ of four runs";
  EXPECT_TRUE(std::filesystem::exists(out / "report.md"));
  // Done, asked for replays: nothing runs again, each arm's worst run is drawn and linked.
  const ProcessResult replays = sweep({"-o", out.string(), "-q", "--replays"});
  ASSERT_EQ(replays.exit_code, 0) << replays.stderr_text;
  EXPECT_NE(replays.stdout_text.find("0 done now, 4 finished before"), std::string::npos) << replays.stdout_text;
  const std::string md = read_all(out / "report.md");
  for (const char* arm : {"cv", "none"}) {
    const std::string video = std::string("grid_small_ego-") + arm + "-violations-1.mp4";
    EXPECT_TRUE(std::filesystem::exists(out / "replays" / video)) << video;
    EXPECT_NE(md.find("(replays/" + video + ")"), std::string::npos) << md;
  }
}

TEST_F(Sweep, ShardsMergedEqualTheWholeSweepByteForByte) {
  ASSERT_EQ(sweep({"-o", (dir / "whole").string(), "-j", "2", "-q"}).exit_code, 0);
  ASSERT_EQ(sweep({"-o", (dir / "one").string(), "--shard", "1/2", "-q"}).exit_code, 0);
  ASSERT_EQ(sweep({"-o", (dir / "two").string(), "--shard", "2/2", "-q"}).exit_code, 0);
  const auto a = run_files(dir / "one"), b = run_files(dir / "two");
  EXPECT_EQ(a.size(), 2u * kFilesPerRun);
  EXPECT_EQ(b.size(), 2u * kFilesPerRun);
  std::map<std::string, std::string> merged = a;
  merged.insert(b.begin(), b.end());
  EXPECT_EQ(merged, run_files(dir / "whole"));
  const ProcessResult report = run_process({INTENTLOOP_CLI, "report", (dir / "one").string(), (dir / "two").string(), "-o",
                                            (dir / "merged").string(), "--no-figures"},
                                           {.check = false});
  ASSERT_EQ(report.exit_code, 0) << report.stderr_text;
  for (const char* f : {"report.md", "report.json"}) EXPECT_EQ(read_all(dir / "merged" / f), read_all(dir / "whole" / f)) << f;
  EXPECT_NE(read_all(dir / "whole/report.md").find("| none | 2 |"), std::string::npos) << read_all(dir / "whole/report.md");
}

TEST_F(Sweep, RunsAsAJobArrayOnASingleNodeSlurmCluster) {
  ASSERT_TRUE(test::slurm_installed()) << "slurm-wlm and munge are missing: run scripts/install-deps.sh";
  // Ports of their own per test process, so two test runs on one machine do not meet.
  const test::SlurmCluster cluster(dir / "slurm", 17000 + 2 * (::getpid() % 1000));
  const ProcessResult r = sweep({"-o", (dir / "out").string(), "--slurm", "--tasks", "2", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.stdout_text << r.stderr_text;
  EXPECT_NE(r.stdout_text.find("Slurm job"), std::string::npos);
  EXPECT_EQ(run_files(dir / "out").size(), 4u * kFilesPerRun);
  const std::string script = read_all(dir / "out/sweep.sbatch");
  EXPECT_NE(script.find("#SBATCH --array=0-1"), std::string::npos) << script;
  EXPECT_NE(script.find("--shard $((SLURM_ARRAY_TASK_ID + 1))/2"), std::string::npos) << script;
  // The same runs as a local sweep gives, byte for byte.
  ASSERT_EQ(sweep({"-o", (dir / "local").string(), "-j", "2", "-q"}).exit_code, 0);
  EXPECT_EQ(run_files(dir / "out"), run_files(dir / "local"));
}

TEST_F(Sweep, ATrainedModelIsAnArmInItsTrainedModeOrTheListedOnes) {
  const MtrConfig tiny = load_mtr_config(std::string(INTENTLOOP_SOURCE_DIR) + "/predictor/configs/tiny.yaml");
  std::filesystem::create_directories(dir / "models/mixed");
  MtrModel(tiny, default_static_intents(), IntentMode::mixed).save(dir / "models/mixed" / kModelFileName);
  // An adaptive bundle is an arm too, run adaptive (the same model on both sides will do here).
  save_adaptive_bundle({dir / "models/mixed", dir / "models/mixed", {}}, dir / "models/adaptive", "test");
  const std::string scenario = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/closed_loop/grid_small_ego.yaml";
  const auto file = test::write_text(dir.path(), "m.yaml",
                                     "scenarios: [" + scenario +
                                         "]\npredictors:\n  - models/mixed\n  - models/mixed: [static]\n  - models/adaptive\nseeds: 1\n");
  const SweepSpec spec = load_sweep(file);
  ASSERT_EQ(spec.arms.size(), 4u);
  EXPECT_EQ(spec.arms[0].label(), "mtr-mixed");
  EXPECT_EQ(spec.arms[0].intents, "mixed");
  EXPECT_EQ(spec.arms[1].label(), "mtr-mixed-static");
  EXPECT_EQ(spec.arms[2].label(), "mtr-adaptive");
  EXPECT_EQ(spec.arms[2].intents, "adaptive");
  EXPECT_EQ(spec.arms[3].label(), "expert") << "SUMO's own driver, beside every sweep by default";
  EXPECT_EQ(spec.arms[0].predictor, (dir / "models/mixed").string());
  // Both drive the ego to the end.
  const ProcessResult r = run_process({INTENTLOOP_CLI, "sweep", file.string(), "--cache", (dir / "cache").string(), "-j", "2", "-o",
                                       (dir / "out").string()},
                                      {.check = false});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  for (const char* arm : {"mtr-mixed", "mtr-mixed-static", "mtr-adaptive", "expert"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / "out/runs/grid_small_ego" / arm / "violations-1/seed-1/closed_loop.json")) << arm;
  }
  // Progress is weighed against the expert: its own is 1.
  const auto report = nlohmann::json::parse(read_all(dir / "out/report.json"));
  EXPECT_NE(report.dump().find("expert"), std::string::npos);
  // A folder without a model is named with what is missing.
  const auto bad = test::write_text(dir.path(), "b.yaml", "scenarios: [" + scenario + "]\npredictors: [models/none_here]\n");
  try {
    load_sweep(bad);
    ADD_FAILURE() << "a folder without a model was accepted";
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("models/none_here/model.pt"), std::string::npos) << e.what();
  }
  // A bundle runs adaptive only, one model never.
  for (const char* entry : {"models/adaptive: [mixed]", "models/mixed: [adaptive]"}) {
    const auto wrong = test::write_text(dir.path(), "w.yaml", "scenarios: [" + scenario + "]\npredictors:\n  - " + entry + "\n");
    try {
      load_sweep(wrong);
      ADD_FAILURE() << entry << " was accepted";
    } catch (const ScenarioError& e) {
      EXPECT_NE(std::string(e.what()).find("adaptive bundle"), std::string::npos) << e.what();
    }
  }
}

TEST_F(Sweep, BadSweepKeysNameTheKeyAndTheLine) {
  auto error_of = [&](const std::string& extra) -> std::string {
    try {
      load_sweep(sweep_file(extra));
    } catch (const ScenarioError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(error_of("sedes: 3\n").find(":5: unknown key 'sedes'"), std::string::npos) << error_of("sedes: 3\n");
  EXPECT_NE(error_of("violation_scales: [-1]\n").find(":5: 'violation_scales' must be non-negative"), std::string::npos)
      << error_of("violation_scales: [-1]\n");
  const auto bad_arm = test::write_text(dir.path(), "b.yaml", "scenarios: [" + std::string(INTENTLOOP_SOURCE_DIR) +
                                                                  "/scenarios/closed_loop/grid_small_ego.yaml]\npredictors:\n  - mtr\n");
  try {
    load_sweep(bad_arm);
    ADD_FAILURE() << "an unknown predictor was accepted";
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("'predictors' names 'mtr'"), std::string::npos) << e.what();
  }
  const auto no_ego = test::write_text(dir.path(), "n.yaml", "scenarios: [" + std::string(INTENTLOOP_SOURCE_DIR) +
                                                                 "/scenarios/grid_small.yaml]\npredictors: [cv]\n");
  try {
    load_sweep(no_ego);
    ADD_FAILURE() << "a scenario without an ego was accepted";
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find(":1: 'scenarios':"), std::string::npos) << e.what();
  }
}
}  // namespace
}  // namespace intentloop
