// Baselines and scoring: the Predictor interface, constant velocity scoring zero
// on constant-velocity motion, and the eval command cross-checked by numpy.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "bridge/sumo/process.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {
class Eval : public ::testing::Test {
 protected:
  test::ScratchDir dir{"eval"};
  ProcessResult cli(const std::vector<std::string>& args) {
    std::vector<std::string> argv = {INTENTLOOP_CLI};
    argv.insert(argv.end(), args.begin(), args.end());
    return run_process(argv, {.check = false});
  }
  std::filesystem::path record() {
    const auto scenario = test::write_text(dir.path(), "s.yaml", R"(name: evaltest
network: {generate: grid, size: 3, block_length: 100, lanes: 2, sidewalks: true, crossings: true, turnarounds: false}
demand:
  vehicle: {period: 1.2}
  cyclist: {period: 6.0}
  pedestrian: {period: 3.0}
duration: 40
warmup: 2
)");
    const auto out = dir / "data.h5";
    const ProcessResult r = cli({"record", scenario.string(), "-o", out.string(), "--cache", (dir / "cache").string(), "-q"});
    EXPECT_EQ(r.exit_code, 0) << r.stderr_text;
    return out;
  }
};

TEST_F(Eval, AllBaselinesAndIntentModesAndANumpyCrossCheck) {
  const auto data = record();
  std::vector<std::string> dirs;
  const std::vector<std::pair<std::string, std::string>> runs = {
      {"cv", "static"}, {"ctra", "static"}, {"intent-kinematic", "static"}, {"intent-kinematic", "dynamic"}, {"intent-kinematic", "mixed"}};
  for (const auto& [predictor, intents] : runs) {
    const auto out = dir / (predictor + "-" + intents);
    const bool full = predictor == "intent-kinematic" && intents == "mixed";
    std::vector<std::string> args = {"eval", data.string(), "-o", out.string(), "--predictor", predictor, "--intents", intents, "-q"};
    if (full) args.push_back("--dump-predictions");
    else args.push_back("--no-plots");
    const ProcessResult r = cli(args);
    ASSERT_EQ(r.exit_code, 0) << predictor << " " << intents << ": " << r.stderr_text;
    const auto metrics = nlohmann::json::parse(std::ifstream(out / "metrics.json"));
    EXPECT_GT(metrics["samples"].get<int>(), 100);
    EXPECT_TRUE(metrics["overall"]["min_fde_m"].is_number());
    for (const char* c : {"vehicle", "pedestrian"}) {
      for (const char* h : {"3s", "5s", "8s"}) EXPECT_TRUE(metrics["classes"][c][h]["miss_rate"].is_number()) << c << h;
    }
    EXPECT_TRUE(metrics["by_violation"].contains("none"));
    EXPECT_EQ(metrics["buckets"], "2024");
    // One CSV row per sample, and a report with the paper's tables.
    std::ifstream csv(out / "samples.csv");
    std::size_t lines = 0;
    for (std::string line; std::getline(csv, line);) ++lines;
    EXPECT_EQ(lines, metrics["samples"].get<std::size_t>() + 1);
    const std::string report = test::read_bytes(out / "report.md");
    for (const char* section : {"## Overall", "## Per class", "## Per class and horizon", "## Per violation type"}) {
      EXPECT_NE(report.find(section), std::string::npos) << section;
    }
    if (full) {
      for (const char* png : {"deviation_curve.png", "horizons.png", "scene_1.png"}) {
        EXPECT_TRUE(std::filesystem::exists(out / png)) << png;
      }
      const auto script = std::filesystem::path(INTENTLOOP_SOURCE_DIR) / "tests/tools/check_metrics.py";
      const ProcessResult check = run_process({system_python(), script.string(), (out / "predictions.h5").string(),
                                               (out / "metrics.json").string()},
                                              {.check = false});
      EXPECT_EQ(check.exit_code, 0) << check.stdout_text << check.stderr_text;
      EXPECT_NE(check.stdout_text.find("ok"), std::string::npos) << check.stdout_text;
      // Agents too young to be targets are in the scenes, as obstacles for the overlap rate.
      EXPECT_EQ(check.stdout_text.find(" 0 context"), std::string::npos) << check.stdout_text;
      // mAP and its scene-bootstrap interval, recomputed with numpy from samples.csv.
      const auto map_script = std::filesystem::path(INTENTLOOP_SOURCE_DIR) / "tests/tools/check_map.py";
      const ProcessResult map_check = run_process({system_python(), map_script.string(), out.string()}, {.check = false});
      EXPECT_EQ(map_check.exit_code, 0) << map_check.stdout_text << map_check.stderr_text;
      const auto& map_ci = metrics["overall"]["ci95"]["map"];
      ASSERT_TRUE(map_ci.is_array()) << metrics["overall"].dump();
      EXPECT_LT(map_ci[0].get<double>(), map_ci[1].get<double>());
      EXPECT_TRUE(metrics["classes"]["vehicle"]["8s"]["ci95"]["map"].is_array());
    }
    dirs.push_back(out.string());
  }
  // The older bucket rules, which MTR's numbers used, on request; the report says so.
  const auto mtr = dir / "cv-mtr";
  const ProcessResult older = cli({"eval", data.string(), "-o", mtr.string(), "--predictor", "cv", "--buckets", "mtr", "--no-plots", "-q"});
  ASSERT_EQ(older.exit_code, 0) << older.stderr_text;
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(mtr / "metrics.json"))["buckets"], "mtr");
  EXPECT_NE(test::read_bytes(mtr / "report.md").find("classifier MTR used"), std::string::npos);
  EXPECT_NE(cli({"eval", data.string(), "-o", (dir / "bad").string(), "--buckets", "2019"}).exit_code, 0);
  std::vector<std::string> args = {"report"};
  args.insert(args.end(), dirs.begin(), dirs.end());
  args.insert(args.end(), {"-o", (dir / "compare.md").string()});
  const ProcessResult r = cli(args);
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  const std::string text = test::read_bytes(dir / "compare.md");
  EXPECT_NE(text.find("intent-kinematic / dynamic"), std::string::npos);
  EXPECT_NE(text.find("vehicle 8s"), std::string::npos);
}

TEST_F(Eval, DatasetEvaluatesWithoutTheCacheAndRefusesADamagedNet) {
  const auto recorded = record();
  const auto moved = dir / "elsewhere" / "data.h5";
  std::filesystem::create_directories(moved.parent_path());
  std::filesystem::rename(recorded, moved);
  std::filesystem::remove_all(dir / "cache");  // the recorded net_file is gone
  const auto ok = dir / "ok";
  const ProcessResult r = cli({"eval", moved.string(), "-o", ok.string(), "--predictor", "intent-kinematic", "--intents", "dynamic",
                               "--no-plots", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  EXPECT_GT(nlohmann::json::parse(std::ifstream(ok / "metrics.json"))["samples"].get<int>(), 100);
  // One byte of the embedded net changed: the hash check names the net.
  const ProcessResult damage = run_process(
      {system_python(), "-c",
       "import h5py,sys; f=h5py.File(sys.argv[1],'r+'); h=f['runs/net_hash'][0].decode(); d=f['nets/'+h]; "
       "d[1000]=d[1000]^1; print(h)",
       moved.string()});
  const std::string hash = damage.stdout_text.substr(0, 16);
  const auto bad = dir / "bad";
  const ProcessResult refused = cli({"eval", moved.string(), "-o", bad.string(), "--no-plots", "-q"});
  EXPECT_NE(refused.exit_code, 0);
  for (const std::string& fragment : {std::string("data.h5"), "/nets/" + hash, std::string("damaged")}) {
    EXPECT_NE(refused.stderr_text.find(fragment), std::string::npos) << refused.stderr_text;
  }
  EXPECT_FALSE(std::filesystem::exists(bad / "metrics.json"));
}

TEST_F(Eval, BadInputFailsCleanly) {
  const auto junk = test::write_text(dir.path(), "junk.h5", "not hdf5");
  const ProcessResult r = cli({"eval", junk.string(), "-o", (dir / "out").string(), "-q"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.stderr_text.find("junk.h5"), std::string::npos) << r.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "metrics.json"));
  const ProcessResult rep = cli({"report", (dir / "nothing").string(), "-o", (dir / "c.md").string()});
  EXPECT_NE(rep.exit_code, 0);
  EXPECT_FALSE(std::filesystem::exists(dir / "c.md"));
}
}  // namespace
}  // namespace intentloop
