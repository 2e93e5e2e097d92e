// Python predictors (predictor/python/PYTHON.md) through the CLI, as a user
// runs them: the numpy constant-velocity example scores exactly as the
// built-in cv, and bad Python is refused naming the file, the class and the
// field, with no output written.

#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "bridge/sumo/process.hpp"
#include "common/read_file.hpp"
#include "tests/support/dds.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

const std::string kDataset = std::string(INTENTLOOP_SOURCE_DIR) + "/tests/data/fuzz/grid_small_20s.h5";  // 20 s, with violations
const std::string kExample = std::string(INTENTLOOP_SOURCE_DIR) + "/predictor/python/examples/constant_velocity.py";
const std::string kTorchExample = std::string(INTENTLOOP_SOURCE_DIR) + "/predictor/python/examples/torch_mlp.py";
const std::string kGridSmall = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_small.yaml";

// metrics.json without its "predictor" line (the predictor's name).
std::string without_name(const std::string& json) {
  std::istringstream in(json);
  std::string out, line;
  while (std::getline(in, line)) {
    if (line.find("\"predictor\":") == std::string::npos) out += line + "\n";
  }
  return out;
}

// /usr/bin/python3 with build/python on its path: the start of a command line.
// In the sanitizer build ASan's runtime goes first, and the interpreter's own
// objects, never freed at its exit, are not reported as leaks.
std::vector<std::string> python3() {
  std::vector<std::string> args{"/usr/bin/env", std::string("PYTHONPATH=") + INTENTLOOP_PYTHON_DIR};
#ifdef INTENTLOOP_ASAN_RUNTIME
  args.push_back(std::string("LD_PRELOAD=") + INTENTLOOP_ASAN_RUNTIME);
  args.push_back("ASAN_OPTIONS=detect_leaks=0");
#endif
  args.push_back("/usr/bin/python3");
  return args;
}

std::vector<std::string> with(std::vector<std::string> head, const std::vector<std::string>& tail) {
  head.insert(head.end(), tail.begin(), tail.end());
  return head;
}

class PythonPredictor : public ::testing::Test {
 protected:
  test::ScratchDir dir{"python"};

  ProcessResult eval(const std::string& predictor, const std::filesystem::path& out) {
    return run_process({INTENTLOOP_CLI, "eval", kDataset, "--predictor", predictor, "-q", "-o", out.string()}, {.check = false});
  }
  ProcessResult eval_on(const std::filesystem::path& data, const std::string& predictor, const std::filesystem::path& out) {
    return run_process({INTENTLOOP_CLI, "eval", data.string(), "--predictor", predictor, "-q", "--no-plots", "-o", out.string()},
                       {.check = false});
  }
  ProcessResult record(const std::string& seed, const std::string& duration_s, const std::filesystem::path& out) {
    return run_process({INTENTLOOP_CLI, "record", kGridSmall, "--seeds", seed, "--duration", duration_s, "-q", "--cache",
                        (dir / "cache").string(), "-o", out.string()},
                       {.check = false});
  }
};

double vehicle_min_fde_8s(const std::filesystem::path& metrics) {
  const auto m = nlohmann::json::parse(read_file_bytes(metrics));
  return m["classes"]["vehicle"]["8s"]["min_fde_m"].get<double>();
}

TEST_F(PythonPredictor, TheNumpyConstantVelocityExampleScoresByteForByteAsTheBuiltInCv) {
  const ProcessResult builtin = eval("cv", dir / "cv");
  ASSERT_EQ(builtin.exit_code, 0) << builtin.stderr_text;
  const ProcessResult python = eval("py:" + kExample + ":ConstantVelocity", dir / "py");
  ASSERT_EQ(python.exit_code, 0) << python.stderr_text;
  const std::string metrics = read_file_bytes(dir / "py/metrics.json");
  EXPECT_NE(metrics.find("\"predictor\": \"py:"), std::string::npos);
  EXPECT_EQ(without_name(metrics), without_name(read_file_bytes(dir / "cv/metrics.json")));
  EXPECT_EQ(read_file_bytes(dir / "py/samples.csv"), read_file_bytes(dir / "cv/samples.csv"));
}

TEST_F(PythonPredictor, BadPythonIsRefusedNamingTheFileTheClassAndTheField) {
  // Each model: its source, and what the error must say.
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"import no_such_module_here\n", "ModuleNotFoundError"},
      {"class Other:\n    pass\n", "defines no Model"},
      {"class Model:\n    pass\n", "no predict(scene) method"},
      {"class Model:\n    def predict(self, scene):\n        raise ValueError('boom')\n", "raised ValueError: boom"},
      {"import numpy as np\nclass Model:\n    def predict(self, scene):\n        return np.zeros((len(scene.targets), 6, 80)), np.ones((len(scene.targets), 6)) / 6\n",
       "'xy' has shape"},
      {"import numpy as np\nclass Model:\n    def predict(self, scene):\n        T = len(scene.targets)\n        return np.full((T, 1, 80, 2), np.nan), np.ones((T, 1))\n",
       "is not finite"},
      {"import numpy as np\nclass Model:\n    def predict(self, scene):\n        T = len(scene.targets)\n        return np.zeros((T, 2, 16, 2)), np.full((T, 2), 0.4)\n",
       "sum to 0.8"},
      {"class Model:\n    def predict(self, scene):\n        return 3\n", "must return (xy, scores)"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const std::string name = "model" + std::to_string(i) + ".py";
    const auto file = test::write_text(dir.path(), name, cases[i].first);
    const auto out = dir / ("out" + std::to_string(i));
    const ProcessResult r = eval("py:" + file.string() + ":Model", out);
    EXPECT_NE(r.exit_code, 0) << name;
    EXPECT_NE(r.stderr_text.find(name), std::string::npos) << r.stderr_text;
    EXPECT_NE(r.stderr_text.find("class Model"), std::string::npos) << r.stderr_text;
    EXPECT_NE(r.stderr_text.find(cases[i].second), std::string::npos) << name << ": " << r.stderr_text;
    EXPECT_FALSE(std::filesystem::exists(out)) << name;
    if (cases[i].second.rfind("raised", 0) == 0) {
      EXPECT_NE(r.stderr_text.find("run "), std::string::npos) << "the run is named: " << r.stderr_text;
      EXPECT_NE(r.stderr_text.find(" seed "), std::string::npos) << r.stderr_text;
      EXPECT_NE(r.stderr_text.find("at t = "), std::string::npos) << "and the tick: " << r.stderr_text;
    }
  }
  // A name without its class, and a file that is not there.
  const ProcessResult bare = eval("py:" + kExample, dir / "bare");
  EXPECT_NE(bare.exit_code, 0);
  EXPECT_NE(bare.stderr_text.find("py:FILE.py:CLASS"), std::string::npos) << bare.stderr_text;
  const ProcessResult missing = eval("py:/no/such/model.py:Model", dir / "missing");
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.stderr_text.find("/no/such/model.py"), std::string::npos) << missing.stderr_text;
}

TEST_F(PythonPredictor, ASweepRunsAPythonArmBesideTheBuiltInOnesAndReportsIt) {
  // The example's file relative to the sweep file, as a user writes it.
  const std::filesystem::path examples = std::filesystem::path(INTENTLOOP_SOURCE_DIR) / "predictor/python/examples";
  const std::string relative = std::filesystem::relative(examples / "constant_velocity.py", dir.path()).string();
  const auto sweep = test::write_text(dir.path(), "sweep.yaml",
                                      "name: py\nscenarios: [" + std::string(INTENTLOOP_SOURCE_DIR) +
                                          "/scenarios/closed_loop/grid_small_ego.yaml]\npredictors: [cv, \"py:" + relative +
                                          ":ConstantVelocity\"]\nseeds: 1\nexpert: false\n");
  const ProcessResult r = run_process({INTENTLOOP_CLI, "sweep", sweep.string(), "-o", (dir / "out").string(), "-j", "2"}, {.check = false});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  const std::string report = read_file_bytes(dir / "out/report.md");
  // Both arms' rows, and the same closed loop: constant velocity either way.
  auto row_of = [&](const std::string& arm) {
    const std::size_t at = report.find("\n| " + arm + " | 1 |");
    return at == std::string::npos ? std::string() : report.substr(at + arm.size() + 4, report.find('\n', at + 1) - at - arm.size() - 4);
  };
  const std::string cv = row_of("cv"), py = row_of("py-constant_velocity-ConstantVelocity");
  ASSERT_FALSE(py.empty()) << report;
  EXPECT_EQ(py, cv);
}

TEST_F(PythonPredictor, ThePyTorchExampleTrainsInPythonScoresBeyondCvAndDrivesTheEgo) {
  // Trained in Python on one seed of grid_small with the module's reader, scored on another.
  ASSERT_EQ(record("1", "160", dir / "train.h5").exit_code, 0);
  ASSERT_EQ(record("2", "100", dir / "test.h5").exit_code, 0);
  for (const char* weights : {"a.pt", "b.pt"}) {
    const ProcessResult t = run_process(
        with(python3(), {kTorchExample, "train", (dir / "train.h5").string(), "-o", (dir / weights).string(), "--epochs", "25"}),
        {.check = false});
    ASSERT_EQ(t.exit_code, 0) << t.stdout_text << t.stderr_text;
  }
  EXPECT_TRUE(read_file_bytes(dir / "a.pt") == read_file_bytes(dir / "b.pt")) << "same data and seed: the same weights";
  const std::string model = "py:" + kTorchExample + ":TorchMlp:weights=" + (dir / "a.pt").string();
  const ProcessResult mlp = eval_on(dir / "test.h5", model, dir / "mlp");
  ASSERT_EQ(mlp.exit_code, 0) << mlp.stderr_text;
  ASSERT_EQ(eval_on(dir / "test.h5", "cv", dir / "cv").exit_code, 0);
  // Six learnt modes end nearer the truth than one straight line (on held-out data).
  EXPECT_LT(vehicle_min_fde_8s(dir / "mlp/metrics.json"), vehicle_min_fde_8s(dir / "cv/metrics.json"));
  // Driven in closed loop: the ego plans on its predictions.
  const ProcessResult drive = run_process({INTENTLOOP_CLI, "drive", std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/closed_loop/grid_small_ego.yaml",
                                           "--predictor", model, "--duration", "60", "-q", "--cache", (dir / "cache").string(), "-o",
                                           (dir / "drive").string()},
                                          {.check = false});
  ASSERT_EQ(drive.exit_code, 0) << drive.stderr_text;
  const auto loop = nlohmann::json::parse(read_file_bytes(dir / "drive/closed_loop.json"));
  EXPECT_EQ(loop["predictor"], model);
  EXPECT_GT(loop["ego"]["distance_m"].get<double>(), 50.0) << "the ego drove on the model's predictions";
  // A missing weights file is the constructor's error, named.
  const ProcessResult missing = eval_on(dir / "test.h5", "py:" + kTorchExample + ":TorchMlp:weights=/no/such.pt", dir / "missing");
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.stderr_text.find("weights=/no/such.pt: no such file"), std::string::npos) << missing.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(dir / "missing"));
  const ProcessResult bad_option = eval_on(dir / "test.h5", "py:" + kTorchExample + ":TorchMlp:weights", dir / "bad");
  EXPECT_NE(bad_option.exit_code, 0);
  EXPECT_NE(bad_option.stderr_text.find("option 'weights' is not KEY=VALUE"), std::string::npos) << bad_option.stderr_text;
}

TEST_F(PythonPredictor, RunAndAServedNodeTakeAPythonPredictorAsTheyTakeCv) {
  // `run` in process, and over DDS with a spawned `predictor serve` running the numpy example.
  const std::string domain = std::to_string(test::dds_test_domain() + 1);
  auto run = [&](const std::string& predictor, const std::string& out, std::vector<std::string> extra) {
    std::vector<std::string> args = {INTENTLOOP_CLI, "run", kGridSmall, "--predictor", predictor, "--duration", "30", "--tick", "0.5",
                                     "--cache", (dir / "cache").string(), "-q", "-o", (dir / out).string()};
    args.insert(args.end(), extra.begin(), extra.end());
    return run_process(args, {.check = false});
  };
  const std::string py = "py:" + kExample + ":ConstantVelocity";
  const ProcessResult cv = run("cv", "cv", {});
  ASSERT_EQ(cv.exit_code, 0) << cv.stderr_text;
  const ProcessResult inproc = run(py, "inproc", {});
  ASSERT_EQ(inproc.exit_code, 0) << inproc.stderr_text;
  const ProcessResult served = run(py, "dds", {"--transport", "dds", "--spawn", "--domain", domain});
  ASSERT_EQ(served.exit_code, 0) << served.stderr_text;
  const std::string want = without_name(read_file_bytes(dir / "cv/metrics.json"));
  EXPECT_GT(want.size(), 100u);
  EXPECT_EQ(without_name(read_file_bytes(dir / "inproc/metrics.json")), want);
  EXPECT_EQ(without_name(read_file_bytes(dir / "dds/metrics.json")), want);
  EXPECT_EQ(read_file_bytes(dir / "dds/samples.csv"), read_file_bytes(dir / "cv/samples.csv"));
}

TEST_F(PythonPredictor, TheImportableModuleReadsEverySampleAsH5pyDoes) {
  // build/python/intentloop*.so from plain python3; tests/tools/check_python_reader.py rebuilds every
  // sample's past and future from /agents, /tracks and /states with h5py and compares.
  const ProcessResult r =
      run_process(with(python3(), {std::string(INTENTLOOP_SOURCE_DIR) + "/tests/tools/check_python_reader.py", kDataset}), {.check = false});
  EXPECT_EQ(r.exit_code, 0) << r.stdout_text << r.stderr_text;
  EXPECT_NE(r.stdout_text.find("36 samples, "), std::string::npos) << r.stdout_text;
  EXPECT_NE(r.stdout_text.find(" neighbour rows, 0 differ"), std::string::npos) << r.stdout_text;
  EXPECT_EQ(r.stdout_text.find(" 0 neighbour rows"), std::string::npos) << "the recording's targets have neighbours: " << r.stdout_text;
  // A damaged file is a Python RuntimeError naming it.
  const ProcessResult bad =
      run_process(with(python3(), {"-c", "import intentloop; intentloop.read_samples('/no/such.h5')"}), {.check = false});
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.stderr_text.find("RuntimeError: /no/such.h5"), std::string::npos) << bad.stderr_text;
}

TEST_F(PythonPredictor, TheModulesIntentionPointsAreTheCommandLines) {
  // A vehicle on a lane of SUMO's ramp net, 5 nodes in: its dynamic and mixed points from
  // intentloop.Map, and from `intentloop intents gen --json` for the same pose.
  const std::string net = "/usr/share/sumo/tools/game/ramp/ramp.net.xml";
  const std::string script =
      "import intentloop, json, math, sys\n"
      "m = intentloop.Map(sys.argv[1])\nL, N = m.lanes(), m.nodes()\n"
      // The links agree with each other: successors and predecessors, left and right neighbours.
      "assert all(i in L['predecessors'][j] for i, s in enumerate(L['successors']) for j in s)\n"
      "assert all(L['right'][j] == i for i, j in enumerate(L['left']) if j >= 0)\n"
      "assert any(j >= 0 for j in L['left']) and any(L['internal'])\n"
      "i = next(k for k, l in enumerate(L['id']) if not l.startswith(':') and L['node_count'][k] > 20)\n"
      "n = L['first_node'][i] + 5\nx, y = N['xy'][n]\nh = N['heading_rad'][n]\nout = {'x': x, 'y': y, 'deg': math.degrees(h)}\n"
      "for mode in ('dynamic', 'mixed'):\n"
      "    pts, used, why = m.intention_points(x, y, h, 10.0, 0, 'passenger', mode)\n"
      "    out[mode] = {'used': used, 'points': pts.tolist()}\n"
      "print(json.dumps(out))\n";
  const ProcessResult py = run_process(with(python3(), {"-c", script, net}), {.check = false});
  ASSERT_EQ(py.exit_code, 0) << py.stderr_text;
  const auto mine = nlohmann::json::parse(py.stdout_text);
  for (const char* mode : {"dynamic", "mixed"}) {
    EXPECT_EQ(mine[mode]["used"], mode) << "the pose is on a lane: no fallback";
    std::ostringstream x, y, deg;
    x.precision(17), y.precision(17), deg.precision(17);
    x << mine["x"].get<double>(), y << mine["y"].get<double>(), deg << mine["deg"].get<double>();
    const ProcessResult cli = run_process({INTENTLOOP_CLI, "intents", "gen", net, "--x", x.str(), "--y", y.str(), "--heading-deg", deg.str(),
                                           "--speed-mps", "10", "--mode", mode, "--json"},
                                          {.check = false});
    ASSERT_EQ(cli.exit_code, 0) << cli.stderr_text;
    const auto theirs = nlohmann::json::parse(cli.stdout_text)["points"];
    ASSERT_EQ(theirs.size(), mine[mode]["points"].size());
    for (std::size_t k = 0; k < theirs.size(); ++k) {
      EXPECT_NEAR(theirs[k][0].get<double>(), mine[mode]["points"][k][0].get<double>(), 1e-6) << mode << " point " << k;
      EXPECT_NEAR(theirs[k][1].get<double>(), mine[mode]["points"][k][1].get<double>(), 1e-6) << mode << " point " << k;
    }
  }
}

TEST_F(PythonPredictor, WomdExportIsReadBackByProtobufsOwnPythonClassesWithEveryCrcChecked) {
  // `export womd` on a 20 s recording; tests/tools/check_womd.py compiles bridge/womd/womd.proto with protoc,
  // reads the TFRecord frames in plain Python and compares every scenario with h5py's reading of the dataset.
  const auto out = dir / "womd";
  const ProcessResult e = run_process({INTENTLOOP_CLI, "export", "womd", kDataset, "-o", out.string(), "--shard-size", "2", "-q"}, {.check = false});
  ASSERT_EQ(e.exit_code, 0) << e.stderr_text;
  EXPECT_NE(e.stdout_text.find("3 scenarios"), std::string::npos) << e.stdout_text;
  EXPECT_TRUE(std::filesystem::exists(out / "womd.tfrecord-00000-of-00002"));
  EXPECT_TRUE(std::filesystem::exists(out / "womd.tfrecord-00001-of-00002"));
  const std::string check = std::string(INTENTLOOP_SOURCE_DIR) + "/tests/tools/check_womd.py";
  const ProcessResult ok = run_process({"/usr/bin/python3", check, kDataset, out.string()}, {.check = false});
  EXPECT_EQ(ok.exit_code, 0) << ok.stdout_text << ok.stderr_text;
  EXPECT_NE(ok.stdout_text.find("3 scenarios in 2 files, every CRC checked, 0 problems"), std::string::npos) << ok.stdout_text;
  // The same bytes again; and one flipped byte is a CRC the reader names.
  const auto again = dir / "womd_again";
  ASSERT_EQ(run_process({INTENTLOOP_CLI, "export", "womd", kDataset, "-o", again.string(), "--shard-size", "2", "-q"}, {.check = false}).exit_code, 0);
  const std::string shard = read_file_bytes(out / "womd.tfrecord-00000-of-00002");
  EXPECT_TRUE(shard == read_file_bytes(again / "womd.tfrecord-00000-of-00002")) << "same dataset, same bytes";
  std::string flipped = shard;
  flipped[20] = static_cast<char>(flipped[20] ^ 0x40);  // inside the first record's data, past its 12-byte header
  test::write_text(again, "womd.tfrecord-00000-of-00002", flipped);
  const ProcessResult bad = run_process({"/usr/bin/python3", check, kDataset, again.string()}, {.check = false});
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.stderr_text.find("record 0: data CRC mismatch"), std::string::npos) << bad.stderr_text;
  // Bad input: no such dataset, no output.
  const ProcessResult missing = run_process({INTENTLOOP_CLI, "export", "womd", "/no/such.h5", "-o", (dir / "none").string()}, {.check = false});
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.stderr_text.find("/no/such.h5"), std::string::npos) << missing.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(dir / "none"));
}

}  // namespace
}  // namespace intentloop
