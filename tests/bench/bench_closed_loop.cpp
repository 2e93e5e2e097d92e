// The closed loop's cost, in the same run: the real-time factor of
// `intentloop drive` on grid_urban_ego (simulated seconds per wall second,
// from the ego's departure to its arrival or the run's end) with each
// predictor (the trained mixed model of results/models/ among them), against
// `record` of the same scenario, under both planners (pdm, conflict-stop); then sweep throughput
// (runs per hour) of four grid_small_ego runs at -j 1 and -j 2.
//
//   build/tests/bench/bench_closed_loop [--cache DIR]

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include "bridge/sumo/process.hpp"

using namespace intentloop;

namespace {

// The simulated time a drive covered: it stops once the ego has arrived.
double simulated_s(const std::filesystem::path& run_dir, double fallback_s) {
  std::ifstream in(run_dir / "ego.csv");
  std::string line, last;
  while (std::getline(in, line)) last = line;
  return last.empty() || last[0] == 't' ? fallback_s : std::stod(last.substr(0, last.find(','))) + 0.1;
}

double seconds_of(const std::vector<std::string>& argv) {
  const auto t = std::chrono::steady_clock::now();
  run_process(argv);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

int main(int argc, char** argv) {
  std::string cache = "build/cache";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--cache") == 0) cache = argv[i + 1];
  }
  const std::string source = INTENTLOOP_SOURCE_DIR;
  const std::string urban = source + "/scenarios/closed_loop/grid_urban_ego.yaml";
  const auto tmp = std::filesystem::temp_directory_path() / ("intentloop-bench-closed-loop-" + std::to_string(::getpid()));
  std::filesystem::create_directories(tmp);
  // Compile once, so no timing below includes netconvert or randomTrips.
  run_process({INTENTLOOP_CLI, "drive", urban, "--predictor", "none", "--duration", "130", "-q", "--cache", cache, "-o", (tmp / "warm").string()});
  const double sim_s = 260.0;  // the scenario's duration
  const double record_s = seconds_of({INTENTLOOP_CLI, "record", urban, "-q", "--cache", cache, "-o", (tmp / "r.h5").string()});
  std::printf("grid_urban_ego, %.0f simulated s (the ego from 125 s)\n", sim_s);
  std::printf("  record                            : %6.2f s wall, real-time factor %5.1fx\n", record_s, sim_s / record_s);
  struct Arm {
    std::string label, predictor, intents;
  };
  const std::vector<Arm> arms = {{"none", "none", "dynamic"},
                                 {"cv", "cv", "dynamic"},
                                 {"oracle (forked look-aheads)", "oracle", "dynamic"},
                                 {"intent-kinematic", "intent-kinematic", "dynamic"},
                                 {"trained mixed model", source + "/results/models/mixed", "mixed"}};
  // The same scenario under the first planner (its net is generated: the copy needs no relative paths).
  std::ifstream in(urban);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  text.replace(text.find("\nego:\n"), 6, "\nego:\n  planner: {kind: conflict-stop}\n");
  const std::string urban_cs = (tmp / "grid_urban_ego_conflict_stop.yaml").string();
  std::ofstream(urban_cs) << text;
  for (const auto& [planner, scenario] : {std::pair{"pdm", urban}, std::pair{"conflict-stop", urban_cs}}) {
    for (std::size_t i = 0; i < arms.size(); ++i) {
      const Arm& a = arms[i];
      const auto out = tmp / (std::string(planner) + std::to_string(i));
      const double s = seconds_of({INTENTLOOP_CLI, "drive", scenario, "--predictor", a.predictor, "--intents", a.intents, "-q", "--cache", cache,
                                   "-o", out.string()});
      const double covered_s = simulated_s(out, sim_s);
      std::printf("  drive %-13s %-28s: %6.2f s wall for %.0f simulated s, real-time factor %5.1fx (record's %5.1fx)\n", planner,
                  a.label.c_str(), s, covered_s, covered_s / s, sim_s / record_s);
    }
  }
  const std::string sweep_file = (tmp / "four.yaml").string();
  std::ofstream(sweep_file) << "name: bench\nscenarios: [" << source << "/scenarios/closed_loop/grid_small_ego.yaml]\n"
                            << "predictors: [cv, none]\nseeds: 1-2\nexpert: false\n";
  for (const char* jobs : {"1", "2"}) {
    const double s = seconds_of({INTENTLOOP_CLI, "sweep", sweep_file, "-o", (tmp / ("sweep-j" + std::string(jobs))).string(), "-j", jobs,
                                 "-q", "--no-report", "--cache", cache});
    std::printf("sweep of 4 grid_small_ego runs at -j %s: %6.2f s, %6.0f runs/hour\n", jobs, s, 4 * 3600.0 / s);
  }
  std::filesystem::remove_all(tmp);
  return 0;
}
