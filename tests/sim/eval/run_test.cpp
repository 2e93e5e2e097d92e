// `intentloop run` as a user runs it: live SUMO, predictions in process or from
// a predictor node over DDS, scored as they come.

#include <gtest/gtest.h>

#include <signal.h>

#include <chrono>
#include <fstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "bridge/sumo/process.hpp"
#include "tests/support/dds.hpp"
#include "bridge/dds/security.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

std::string bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

class Run : public ::testing::Test {
 protected:
  test::ScratchDir dir{"run"};
  const std::string scenario = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_small.yaml";
  std::vector<std::string> run_args(const std::string& out) const {
    return {INTENTLOOP_CLI, "run", scenario, "--predictor", "intent-kinematic", "--intents", "dynamic", "--duration", "30",
            "--tick", "0.5", "--cache", (dir / "cache").string(), "-q", "-o", out};
  }
};

TEST_F(Run, OverDdsEqualsInProcessByteForByteAndEvalOnTheDumpAgrees) {
  auto inproc = run_args((dir / "inproc").string());
  inproc.push_back("--dump");
  const ProcessResult a = run_process(inproc, {.check = false});
  ASSERT_EQ(a.exit_code, 0) << a.stderr_text;
  auto dds = run_args((dir / "dds").string());
  dds.insert(dds.end(), {"--dump", "--transport", "dds", "--spawn", "--domain", std::to_string(test::dds_test_domain())});
  const ProcessResult b = run_process(dds, {.check = false});
  ASSERT_EQ(b.exit_code, 0) << b.stderr_text;
  for (const char* f : {"metrics.json", "samples.csv", "report.md", "data.h5", "predictions.h5"}) {
    EXPECT_FALSE(bytes(dir / "inproc" / f).empty()) << f;
    EXPECT_TRUE(bytes(dir / "inproc" / f) == bytes(dir / "dds" / f)) << f << " differs between inproc and dds";
  }
  const auto live = nlohmann::json::parse(bytes(dir / "inproc" / "metrics.json"));
  EXPECT_GT(live["samples"].get<int>(), 200);
  // eval on the dumped dataset gives the same numbers.
  const ProcessResult e = run_process({INTENTLOOP_CLI, "eval", (dir / "inproc" / "data.h5").string(), "--predictor", "intent-kinematic",
                                       "--intents", "dynamic", "-o", (dir / "eval").string(), "-q", "--no-plots"},
                                      {.check = false});
  ASSERT_EQ(e.exit_code, 0) << e.stderr_text;
  auto offline = nlohmann::json::parse(bytes(dir / "eval" / "metrics.json"));
  offline["dataset"] = live["dataset"];
  EXPECT_EQ(offline, live);
  EXPECT_TRUE(bytes(dir / "eval" / "samples.csv") == bytes(dir / "inproc" / "samples.csv"));
}

TEST_F(Run, ThePlainCExamplePredictorServesARunLikeTheBuiltInOne) {
  // bridge/dds/example/cv_predictor.c knows only wire.idl and DDS.md.
  const std::string domain = std::to_string(test::dds_test_domain() + 3);
  // The example joins with the predictor's certificate from the tests' security folder.
  dds::ensure_security_files(dds::default_security_dir());
  test::ChildProcess example({CV_PREDICTOR_EXAMPLE, domain}, (dir / "example.log").string());
  auto outside = run_args((dir / "outside").string());
  outside[4] = "cv";
  outside.insert(outside.end(), {"--transport", "dds", "--domain", domain, "--dump"});
  const ProcessResult a = run_process(outside, {.check = false});
  ASSERT_EQ(a.exit_code, 0) << a.stderr_text << bytes(dir / "example.log");
  auto inside = run_args((dir / "inside").string());
  inside[4] = "cv";
  inside.push_back("--dump");
  const ProcessResult b = run_process(inside, {.check = false});
  ASSERT_EQ(b.exit_code, 0) << b.stderr_text;
  for (const char* f : {"metrics.json", "samples.csv", "predictions.h5"}) {
    EXPECT_TRUE(bytes(dir / "outside" / f) == bytes(dir / "inside" / f)) << f;
  }
  example.signal(SIGTERM);
  EXPECT_EQ(example.wait(2.0), 0);
}

TEST_F(Run, APredictorKilledMidRunFailsTheRunNamingItAndTheTickWithNoOutput) {
  const std::string domain = std::to_string(test::dds_test_domain() + 1);
  test::ChildProcess node({INTENTLOOP_CLI, "predictor", "serve", "--predictor", "cv", "--domain", domain}, (dir / "node.log").string());
  for (int i = 0; i < 200 && bytes(dir / "node.log").find("serving") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  auto args = run_args((dir / "out").string());
  args[4] = "cv";
  args[8] = "200";  // --duration: long enough to be running when the node dies
  args.insert(args.end(), {"--transport", "dds", "--domain", domain, "--timeout", "2"});
  test::ChildProcess run(args, (dir / "run.log").string());
  // Running: compiled, matched, ticking (the node logs its first 100 scenes).
  for (int i = 0; i < 600 && bytes(dir / "node.log").find("100 scenes") == std::string::npos && run.running(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(run.running()) << bytes(dir / "run.log") << bytes(dir / "node.log");
  node.signal(SIGKILL);
  const auto killed = std::chrono::steady_clock::now();
  const int code = run.wait(30.0);
  const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  EXPECT_NE(code, 0);
  EXPECT_LT(took_s, 10.0) << "the 2 s timeout, plus SUMO's shutdown";
  const std::string log = bytes(dir / "run.log");
  EXPECT_NE(log.find("predictor 'cv' did not answer tick"), std::string::npos) << log;
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "metrics.json"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "samples.csv"));
}

TEST_F(Run, WithoutAPredictorNodeDdsSaysWhatToStart) {
  auto args = run_args((dir / "none").string());
  args.insert(args.end(), {"--transport", "dds", "--domain", std::to_string(test::dds_test_domain() + 2), "--timeout", "1"});
  // It waits 15 s for a node to appear, then says what to start.
  const ProcessResult r = run_process(args, {.check = false});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.stderr_text.find("intentloop predictor serve"), std::string::npos) << r.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(dir / "none" / "metrics.json"));
}

}  // namespace
}  // namespace intentloop
