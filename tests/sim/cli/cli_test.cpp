// The intentloop binary as a user runs it.

#include <gtest/gtest.h>

#include <fstream>
#include <tuple>

#include "bridge/sumo/process.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

ProcessResult cli(const std::vector<std::string>& args) {
  std::vector<std::string> argv = {INTENTLOOP_CLI};
  argv.insert(argv.end(), args.begin(), args.end());
  return run_process(argv, {.check = false});
}

class Cli : public ::testing::Test {
 protected:
  test::ScratchDir dir{"cli"};
};

TEST_F(Cli, HelpListsSubcommands) {
  const ProcessResult r = cli({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  for (const char* sub : {"map", "intents", "scenario", "record", "dataset", "demo"}) EXPECT_NE(r.stdout_text.find(sub), std::string::npos) << sub;
  EXPECT_EQ(cli({"map", "--help"}).exit_code, 0);
  EXPECT_NE(cli({"no-such-command"}).exit_code, 0);
}

TEST_F(Cli, MapInfoJsonHasTheCounts) {
  const auto net = test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "3", "--sidewalks.guess",
                                                       "--crossings.guess", "-j", "traffic_light"});
  const ProcessResult r = cli({"map", "info", net.string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  const auto j = nlohmann::json::parse(r.stdout_text);
  const auto facts = test::net_facts(net);
  EXPECT_EQ(j["lanes"], facts["lanes"]);
  EXPECT_EQ(j["lanes_by_function"], facts["lanes_by_function"]);
  EXPECT_EQ(j["lanes_by_class"], facts["lanes_by_class"]);
  EXPECT_EQ(j["lanes_by_vclass"], facts["lanes_by_vclass"]);
  for (const char* key : {"nodes", "successor_links", "lane_change_links", "opposite_links", "bbox"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_GT(j["nodes"].get<int>(), j["lanes"].get<int>());
  EXPECT_LT(j["bbox"]["min_x_m"].get<double>(), j["bbox"]["max_x_m"].get<double>());

  const ProcessResult table = cli({"map", "info", net.string()});
  EXPECT_EQ(table.exit_code, 0);
  EXPECT_NE(table.stdout_text.find("successor links"), std::string::npos);
}

TEST_F(Cli, MapRenderWritesPngAndSvg) {
  const auto net = test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "2"});
  for (const char* name : {"map.png", "map.svg"}) {
    const auto out = dir / name;
    const ProcessResult r = cli({"map", "render", net.string(), "-o", out.string(), "--size-px", "400"});
    ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
    std::ifstream in(out, std::ios::binary);
    std::string head(8, '\0');
    in.read(head.data(), 8);
    if (std::string(name).ends_with(".png")) EXPECT_EQ(head.substr(1, 3), "PNG");
    else EXPECT_NE(head.find('<'), std::string::npos);
  }
}

TEST_F(Cli, BadNetFailsCleanlyWithoutOutput) {
  const auto broken = test::write_text(dir.path(), "broken.net.xml", "<net><edge id=\"e\"><lane id=");
  const auto out = dir / "map.png";
  const ProcessResult r = cli({"map", "render", broken.string(), "-o", out.string()});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.stderr_text.find("broken.net.xml"), std::string::npos) << r.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(out));
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().string().find(".tmp."), std::string::npos) << entry.path();
  }
  const ProcessResult info = cli({"map", "info", (dir / "nope.net.xml").string()});
  EXPECT_NE(info.exit_code, 0);
  EXPECT_NE(info.stderr_text.find("nope.net.xml"), std::string::npos);
}

TEST_F(Cli, DemoRunsOnTheDefaultScenario) {
  const ProcessResult r = cli({"demo", "--out", (dir / "out").string(), "--cache", (dir / "cache").string()});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  EXPECT_TRUE(std::filesystem::exists(dir / "out/map.png"));
  const auto j = nlohmann::json::parse(std::ifstream(dir / "out/map_info.json"));
  EXPECT_GT(j["lanes"].get<int>(), 100);
}

TEST_F(Cli, IntentsGenJsonOnAGeneratedNet) {
  const auto net = test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "3", "-L", "2"});
  // A2A1_0 runs south along x = -4.8 from y = 193.6 to 110.4 (netgenerate's 3x3 grid, 2 lanes).
  for (const char* mode : {"static", "dynamic", "mixed"}) {
    const ProcessResult r = cli({"intents", "gen", net.string(), "--x=-4.8", "--y", "150", "--heading-deg", "-90",
                                 "--speed-mps", "10", "--class", "vehicle", "--mode", mode, "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
    const auto j = nlohmann::json::parse(r.stdout_text);
    EXPECT_EQ(j["mode_requested"], mode);
    EXPECT_EQ(j["mode_used"], mode);
    EXPECT_EQ(j["fallback_reason"], "none");
    ASSERT_EQ(j["points"].size(), 64u);
    EXPECT_EQ(j["points"][0].size(), 2u);
    if (std::string(mode) != "static") {
      EXPECT_EQ(j["start_nodes"].size(), 1u);
      EXPECT_GT(j["road_graph_nodes"].get<int>(), 100);
    }
  }
  // Static points come from the shipped, data-fit file unless 'builtin' asks for the synthetic prior.
  const auto shipped = nlohmann::json::parse(std::ifstream(std::string(INTENTLOOP_SOURCE_DIR) + "/results/intents/static_64.json"));
  auto static_points = [&](const std::vector<std::string>& extra) {
    std::vector<std::string> args = {"intents", "gen", net.string(), "--x=-4.8", "--y", "150", "--heading-deg", "-90",
                                     "--mode", "static", "--json"};
    args.insert(args.end(), extra.begin(), extra.end());
    const ProcessResult r = cli(args);
    EXPECT_EQ(r.exit_code, 0) << r.stderr_text;
    return nlohmann::json::parse(r.stdout_text)["points"];
  };
  EXPECT_EQ(static_points({}), shipped["classes"]["vehicle"]);
  EXPECT_NE(static_points({"--static", "builtin"}), shipped["classes"]["vehicle"]);
  // Turned around: dynamic falls back with the reason.
  const ProcessResult turned = cli({"intents", "gen", net.string(), "--x=-4.8", "--y", "150", "--heading-deg", "90",
                                    "--mode", "dynamic", "--json"});
  ASSERT_EQ(turned.exit_code, 0) << turned.stderr_text;
  const auto j = nlohmann::json::parse(turned.stdout_text);
  EXPECT_EQ(j["mode_used"], "static");
  EXPECT_EQ(j["fallback_reason"], "heading_misaligned");
  // Same arguments, same bytes.
  EXPECT_EQ(cli({"intents", "gen", net.string(), "--x=-4.8", "--y", "150", "--heading-deg", "-90", "--mode", "mixed",
                 "--json"}).stdout_text,
            cli({"intents", "gen", net.string(), "--x=-4.8", "--y", "150", "--heading-deg", "-90", "--mode", "mixed",
                 "--json"}).stdout_text);
}

TEST_F(Cli, IntentsShowAndFitStatic) {
  const auto net = test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "3", "-L", "2"});
  const auto fig = dir / "intents.png";
  const ProcessResult show = cli({"intents", "show", net.string(), "--x=-4.8", "--y", "150", "--heading-deg", "-90",
                                  "-o", fig.string()});
  ASSERT_EQ(show.exit_code, 0) << show.stderr_text;
  EXPECT_GT(std::filesystem::file_size(fig), 1000u);

  std::string csv = "class,x_m,y_m\n";
  for (int i = 0; i < 300; ++i) {
    csv += "vehicle," + std::to_string(5 + i % 90) + "," + std::to_string(i % 9 - 4) + "\n";
    csv += "cyclist," + std::to_string(2 + i % 40) + "," + std::to_string(i % 5 - 2) + "\n";
    csv += "pedestrian," + std::to_string(1 + i % 12) + "," + std::to_string(i % 3 - 1) + "\n";
  }
  const auto endpoints = test::write_text(dir.path(), "endpoints.csv", csv);
  const auto fitted = dir / "static.json";
  const ProcessResult fit = cli({"intents", "fit-static", endpoints.string(), "-o", fitted.string()});
  ASSERT_EQ(fit.exit_code, 0) << fit.stderr_text;
  const ProcessResult gen = cli({"intents", "gen", net.string(), "--x=-4.8", "--y", "150", "--heading-deg", "-90",
                                 "--mode", "static", "--static", fitted.string(), "--json"});
  ASSERT_EQ(gen.exit_code, 0) << gen.stderr_text;
  const auto j = nlohmann::json::parse(gen.stdout_text);
  for (const auto& p : j["points"]) EXPECT_LE(p[0].get<double>(), 94.0 + 1e-9);  // from the fitted set, not the prior

  // A broken endpoints file and a broken static file fail with the file named, and write nothing.
  const auto bad_csv = test::write_text(dir.path(), "bad.csv", "class,x_m,y_m\nvehicle,1,oops\n");
  const auto out = dir / "never.json";
  const ProcessResult bad_fit = cli({"intents", "fit-static", bad_csv.string(), "-o", out.string()});
  EXPECT_NE(bad_fit.exit_code, 0);
  EXPECT_NE(bad_fit.stderr_text.find("bad.csv:2"), std::string::npos) << bad_fit.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(out));
  const auto bad_static = test::write_text(dir.path(), "bad_static.json", R"({"format":"intentloop-static-intents"})");
  const ProcessResult bad_gen = cli({"intents", "gen", net.string(), "--x", "0", "--y", "0", "--heading-deg", "0",
                                     "--static", bad_static.string()});
  EXPECT_NE(bad_gen.exit_code, 0);
  EXPECT_NE(bad_gen.stderr_text.find("bad_static.json"), std::string::npos) << bad_gen.stderr_text;
}

TEST_F(Cli, CollisionsNameTheirCauseAndSumosOwnFlagTheSamplesTheyTouch) {
  // Issue 32: grid_small's injected violators collide; on Pasubio SUMO's own
  // drivers and pedestrians overlap where its lanes and walking areas do.
  // tests/tools/check_events.py recomputes every cause and flag from
  // /violations and /events alone; dataset info counts what the file holds.
  const std::vector<std::tuple<std::string, std::string, const char*>> runs = {
      {"grid_small", std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_small.yaml", "violation"},
      {"pasubio", std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/training/bologna_pasubio.yaml", "sumo"}};
  for (const auto& [name, scenario, cause] : runs) {
    const auto out = dir / (name + ".h5");
    const ProcessResult rec = cli({"record", scenario, "--seeds", "1", "-o", out.string(), "--cache", (dir / "cache").string()});
    ASSERT_EQ(rec.exit_code, 0) << rec.stderr_text;
    const ProcessResult check =
        run_process({system_python(), std::string(INTENTLOOP_SOURCE_DIR) + "/tests/tools/check_events.py", out.string()}, {.check = false});
    ASSERT_EQ(check.exit_code, 0) << name << check.stdout_text << check.stderr_text;
    const auto py = nlohmann::json::parse(check.stdout_text);
    const ProcessResult info = cli({"dataset", "info", out.string(), "--json"});
    ASSERT_EQ(info.exit_code, 0) << info.stderr_text;
    const auto j = nlohmann::json::parse(info.stdout_text);
    EXPECT_GT(j["collisions_by_cause"][cause].get<int>(), 0) << name << info.stdout_text;
    EXPECT_EQ(j["collisions_by_cause"]["violation"].get<int>(), py["collisions_violation"].get<int>()) << name;
    EXPECT_EQ(j["collisions_by_cause"]["sumo"].get<int>(), py["collisions_sumo"].get<int>()) << name;
    EXPECT_EQ(j["samples_with_sumo_contact"].get<int>(), py["samples_with_sumo_contact"].get<int>()) << name;
    if (std::string(cause) != "sumo") continue;
    EXPECT_GT(j["samples_with_sumo_contact"].get<int>(), 0) << name;
    // eval leaves the flagged samples out, and says so; --keep-sumo-contact scores them too.
    for (const bool keep : {false, true}) {
      const auto eval_dir = dir / (name + (keep ? "_eval_all" : "_eval"));
      std::vector<std::string> args = {"eval", out.string(), "--predictor", "cv", "--bootstrap", "0", "--no-plots", "-q", "-o", eval_dir.string()};
      if (keep) args.push_back("--keep-sumo-contact");
      const ProcessResult e = cli(args);
      ASSERT_EQ(e.exit_code, 0) << e.stderr_text;
      std::ifstream in(eval_dir / "metrics.json");
      const auto m = nlohmann::json::parse(in);
      const int left_out = keep ? 0 : j["samples_with_sumo_contact"].get<int>();
      EXPECT_EQ(m["sumo_contact_left_out"].get<int>(), left_out);
      EXPECT_EQ(m["samples"].get<int>(), j["samples"].get<int>() - left_out);
    }
  }
}

TEST_F(Cli, RecordAndDatasetInfo) {
  const auto scenario = test::write_text(dir.path(), "s.yaml", R"(name: cli
network: {generate: grid, size: 3, block_length: 80, lanes: 1, sidewalks: true, crossings: true}
demand:
  vehicle: {period: 1.5}
  cyclist: {period: 5.0}
  pedestrian: {period: 3.0}
duration: 20
warmup: 1
)");
  const auto out = dir / "data.h5";
  const ProcessResult rec = cli({"record", scenario.string(), "--seeds", "1-2", "-o", out.string(), "--cache",
                                 (dir / "cache").string()});
  ASSERT_EQ(rec.exit_code, 0) << rec.stderr_text;
  EXPECT_NE(rec.stderr_text.find("100%"), std::string::npos) << "progress is shown";
  const ProcessResult info = cli({"dataset", "info", out.string(), "--json"});
  ASSERT_EQ(info.exit_code, 0) << info.stderr_text;
  const auto j = nlohmann::json::parse(info.stdout_text);
  EXPECT_GT(j["samples"].get<int>(), 0);
  int by_class = 0;
  for (const char* c : {"vehicle", "cyclist", "pedestrian"}) by_class += j["samples_by_class"][c].get<int>();
  EXPECT_EQ(by_class, j["samples"].get<int>());
  EXPECT_GT(j["samples_by_class"]["vehicle"].get<int>(), 0);
  EXPECT_EQ(j["seeds"], nlohmann::json::parse("[1, 2]"));
  EXPECT_EQ(j["scenario_hashes"].size(), 1u);
  // Python users read it with h5py (Debian's python3-h5py) and numpy
  // (tests/tools/dataset_windows.py). Each agent state is stored once (the
  // recording is shorter than a track's 60 s): the valid states in /states are
  // as many as the distinct (run, agent, step) that the rows' windows cover.
  const ProcessResult py = run_process(
      {system_python(), "-c",
       "import sys; sys.path.insert(0, sys.argv[2]); import h5py, numpy as np; from dataset_windows import windows; "
       "f=h5py.File(sys.argv[1],'r'); n=f['agents/step'].shape[0]; w, v = windows(f, np.arange(n)); "
       "run, ids, steps = f['agents/run'][:], f['agents/agent_id'][:], f['agents/step'][:]; "
       "covered = {(int(run[i]), ids[i], int(steps[i]) + int(d) - 10) for i, d in zip(*np.nonzero(v))}; "
       "print(w.shape[1], f['states'].shape[1], f.attrs['schema_version'], "
       "f['samples/violation'].shape[0] == f['samples/time_s'].shape[0], len(f['violations/type']), "
       "'future' in f['agents'], len(covered) == int(f['state_valid'][:].sum()), bool(v[:, 10].all()))",
       out.string(), std::string(INTENTLOOP_SOURCE_DIR) + "/tests/tools"},
      {.check = false});
  ASSERT_EQ(py.exit_code, 0) << py.stderr_text;
  EXPECT_EQ(py.stdout_text, "91 9 7 True 0 False True True\n");
  EXPECT_TRUE(j.contains("events_by_type"));
  // No violations section: every sample is labelled "none", and every type is listed.
  int by_violation = 0;
  for (const char* v : {"none", "illegal_uturn", "lane_cut", "offroad", "speeding", "red_light"}) {
    ASSERT_TRUE(j["samples_by_violation"].contains(v)) << v;
    by_violation += j["samples_by_violation"][v].get<int>();
  }
  EXPECT_EQ(by_violation, j["samples"].get<int>());
  EXPECT_EQ(j["samples_by_violation"]["none"].get<int>(), j["samples"].get<int>());

  // Static intention points fit from the recording, checked by an independent
  // recomputation of the endpoints (numpy) and k-means (scikit-learn).
  const auto fitted = dir / "static.json";
  const ProcessResult fit = cli({"intents", "fit-static", out.string(), "-k", "8", "-o", fitted.string()});
  ASSERT_EQ(fit.exit_code, 0) << fit.stderr_text;
  const auto provenance = nlohmann::json::parse(std::ifstream(fitted))["provenance"].get<std::string>();
  EXPECT_NE(provenance.find("cli seed 1"), std::string::npos) << provenance;
  EXPECT_NE(provenance.find("cli seed 2"), std::string::npos) << provenance;
  const ProcessResult check = run_process({system_python(), std::string(INTENTLOOP_SOURCE_DIR) + "/tests/tools/check_static_fit.py",
                                           out.string(), fitted.string()},
                                          {.check = false});
  EXPECT_EQ(check.exit_code, 0) << check.stdout_text << check.stderr_text;

  // A file of an older schema is refused by name and version, not misread.
  const auto old = dir / "old.h5";
  std::filesystem::copy_file(out, old);
  ASSERT_EQ(run_process({system_python(), "-c", "import h5py,sys; h5py.File(sys.argv[1],'r+').attrs['schema_version']=4", old.string()},
                        {.check = false}).exit_code, 0);
  const ProcessResult stale = cli({"dataset", "info", old.string()});
  EXPECT_NE(stale.exit_code, 0);
  EXPECT_NE(stale.stderr_text.find("old.h5: dataset schema version 4"), std::string::npos) << stale.stderr_text;

  // A copy edited by `python_edit` (h5py, the file as f) is refused by field,
  // with a message containing `expected`, and no output.
  // `eval` reads the neighbours too; fit-static does not.
  auto expect_refused = [&](const std::string& name, const std::string& python_edit, const std::string& expected,
                            bool by_eval = false) {
    const auto edited = dir / (name + ".h5");
    std::filesystem::copy_file(out, edited);
    ASSERT_EQ(run_process({system_python(), "-c", "import h5py,sys; f=h5py.File(sys.argv[1],'r+'); " + python_edit, edited.string()},
                          {.check = false}).exit_code, 0);
    const auto output = dir / (name + (by_eval ? "_eval" : ".json"));
    const ProcessResult r = by_eval ? cli({"eval", edited.string(), "--predictor", "cv", "-o", output.string()})
                                    : cli({"intents", "fit-static", edited.string(), "-k", "8", "-o", output.string()});
    EXPECT_NE(r.exit_code, 0) << name;
    EXPECT_NE(r.stderr_text.find(expected), std::string::npos) << r.stderr_text;
    EXPECT_FALSE(std::filesystem::exists(output)) << name;
  };
  // A sample whose agent_row names another agent's row, not read as that agent's states.
  expect_refused("crossed",
                 "r=f['samples/agent_row']; i=int((f['agents/agent_id'][:] != f['agents/agent_id'][r[0]]).argmax()); r[0]=i",
                 "samples/agent_row[0] is not the row of");
  // An /agents row whose track is another agent's.
  expect_refused("retracked",
                 "t=f['agents/track']; i=int((f['tracks/agent_id'][:] != f['agents/agent_id'][0]).argmax()); t[0]=i",
                 "agents/track[0] is not a track of");
  // A row whose step is not its time's (the two must agree: the step finds its states).
  expect_refused("restepped", "s=f['agents/step']; s[0]=s[0]+1", "agents/step[0] is");
  // A track whose states would run past /states.
  expect_refused("overrun", "b=f['tracks/state_begin']; b[0]=f['states'].shape[0]", "tracks row 0 runs past /states");
  // Found by fuzz_dataset_fields (tests/fuzz/README.md): a begin near 2^64 wrapped begin + count
  // round past the check, and a first step of -2^63 overflowed the step arithmetic.
  expect_refused("wrapped", "b=f['tracks/state_begin']; b[0]=2**64-1", "tracks row 0 runs past /states");
  expect_refused("wrapped_neighbours", "b=f['samples/neighbour_begin']; b[0]=2**64-1", "sample 0's neighbours run past /neighbour_rows", true);
  expect_refused("first_step", "b=f['tracks/first_step']; b[0]=-2**63", "tracks/first_step[0] is -9223372036854775808");
}

TEST_F(Cli, RecordRejectsABadScenarioWithoutOutput) {
  const auto scenario = test::write_text(dir.path(), "bad.yaml", "network: {generate: grid}\ndemand: {vehicle: {period: 1}}\nduraton: 5\n");
  const auto out = dir / "never.h5";
  const ProcessResult r = cli({"record", scenario.string(), "-o", out.string(), "--cache", (dir / "cache").string()});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.stderr_text.find("bad.yaml:3"), std::string::npos) << r.stderr_text;
  EXPECT_NE(r.stderr_text.find("duraton"), std::string::npos) << r.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(out));
  const ProcessResult info = cli({"dataset", "info", scenario.string()});
  EXPECT_NE(info.exit_code, 0);
  EXPECT_NE(info.stderr_text.find("bad.yaml"), std::string::npos) << info.stderr_text;
}

TEST_F(Cli, RecordSeedsInParallelProcessesGivesTheSerialFile) {
  // With violations: vehicles moved by scripts, which libsumo cannot do twice in one process.
  const std::string scenario = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_small.yaml";
  const std::string cache = (dir / "cache").string();
  const auto serial = dir / "serial.h5", parallel = dir / "parallel.h5";
  const ProcessResult one = cli({"record", scenario, "--seeds", "1-3", "--duration", "40", "--backend", "libtraci", "-o",
                                 serial.string(), "--cache", cache, "-q"});
  ASSERT_EQ(one.exit_code, 0) << one.stderr_text;
  const ProcessResult many = cli({"record", scenario, "--seeds", "1-3", "--duration", "40", "-j", "2", "-o", parallel.string(),
                                  "--cache", cache, "-q"});
  ASSERT_EQ(many.exit_code, 0) << many.stderr_text;
  EXPECT_NE(many.stdout_text.find("from 3 seeds in 2 processes"), std::string::npos) << many.stdout_text;
  const std::string a = test::read_bytes(serial), b = test::read_bytes(parallel);
  EXPECT_GT(a.size(), 100000u);
  EXPECT_TRUE(a == b) << "the merged file differs from the serial recording";
  const auto j = nlohmann::json::parse(cli({"dataset", "info", parallel.string(), "--json"}).stdout_text);
  EXPECT_EQ(j["seeds"], nlohmann::json::parse("[1, 2, 3]"));
  // libsumo with several seeds runs them as child processes even without -j.
  const auto sequential = dir / "sequential.h5";
  ASSERT_EQ(cli({"record", scenario, "--seeds", "1-3", "--duration", "40", "-o", sequential.string(), "--cache", cache, "-q"}).exit_code, 0);
  EXPECT_TRUE(test::read_bytes(sequential) == a);
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().string().find(".tmp."), std::string::npos) << entry.path();
  }
}

}  // namespace
}  // namespace intentloop
