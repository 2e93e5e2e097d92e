// `record` on a scenario (default grid_urban, 600 simulated s) against a bare
// `sumo -c` of the same compiled sumocfg and against two floors
// (subscription_floor.hpp), in the same run: libsumo stepping and reading
// what record samples by subscriptions (the yardstick), and by
// getters (what record's libsumo session does; what is left above it is
// intentloop's own work). Wall-time ratios with sampling and HDF5 writing
// included, for libsumo and libtraci, in plain traffic (the scenario's
// violations switched off). libsumo's record and the floors are alternated,
// best of two each: the VM is noisy. The floor once more beside a busy
// thread shows what a second busy core costs the simulation here (on this
// VM, at times much). When the scenario injects violations, a last libsumo
// run with them gives their extra cost.
//
//   build/tests/bench/bench_record [--scenario FILE] [--cache DIR]

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>

#include "bridge/sumo/process.hpp"
#include "tests/bench/subscription_floor.hpp"
#include "sim/record/record.hpp"

using namespace intentloop;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario_file = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_urban.yaml";
  std::string cache = "build/cache";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--scenario") == 0) scenario_file = argv[i + 1];
    else if (std::strcmp(argv[i], "--cache") == 0) cache = argv[i + 1];
  }
  const Scenario with_violations = load_scenario(scenario_file);
  Scenario scenario = with_violations;
  scenario.violations = {};
  const CompiledScenario compiled = build_scenario(scenario, scenario.seed, cache);
  const std::string out = "/tmp/intentloop-bench-record-" + std::to_string(::getpid()) + ".h5";

  auto t = std::chrono::steady_clock::now();
  run_process({"sumo", "-c", compiled.sumocfg.string()}, {.environment = {{"SUMO_HOME", sumo_home().string()}}});
  const double bare_s = seconds_since(t);

  RecordOptions options;
  options.cache_dir = cache;
  options.progress = false;
  RecordStats stats[2];
  double wall[2] = {1e9, 1e9}, floor_s = 1e9, getter_floor_s = 1e9;
  std::size_t agent_steps = 0;
  for (int round = 0; round < 2; ++round) {
    floor_s = std::min(floor_s, bench::step_all(compiled.sumocfg.string(), scenario.duration_s, true, agent_steps));
    getter_floor_s = std::min(getter_floor_s, bench::step_all_reading_by_getters(compiled.sumocfg.string(), scenario.duration_s, agent_steps));
    options.session.backend = SumoBackend::libsumo;
    t = std::chrono::steady_clock::now();
    stats[0] = record_dataset(scenario, options, out);
    wall[0] = std::min(wall[0], seconds_since(t));
  }
  const double busy_floor_s = bench::step_all_beside_a_busy_core(compiled.sumocfg.string(), scenario.duration_s, agent_steps);
  options.session.backend = SumoBackend::libtraci;
  t = std::chrono::steady_clock::now();
  stats[1] = record_dataset(scenario, options, out);
  wall[1] = seconds_since(t);
  double violations_wall = 0.0;
  RecordStats violations_stats;
  if (with_violations.violations.any()) {
    options.session.backend = SumoBackend::libsumo;
    t = std::chrono::steady_clock::now();
    violations_stats = record_dataset(with_violations, options, out);
    violations_wall = seconds_since(t);
  }
  std::remove(out.c_str());

  std::printf("scenario: %s, %.0f simulated s, %zu samples\n", scenario.name.c_str(), scenario.duration_s, stats[0].samples);
  std::printf("bare sumo -c                : %7.2f s\n", bare_s);
  std::printf("subscription floor          : %7.2f s  (libsumo stepping and reading what record samples)\n", floor_s);
  std::printf("getter floor                : %7.2f s  (the same reads by libsumo's getters, as record does them)\n", getter_floor_s);
  std::printf("floor beside a busy core    : %7.2f s  %.2fx the floor (record's sampler thread keeps the other core busy)\n",
              busy_floor_s, busy_floor_s / floor_s);
  for (int b = 0; b < 2; ++b) {
    std::printf("record (%-8s)           : %7.2f s  ratio %.2fx  (SUMO + TraCI %.2f s, samples and HDF5 %.2f s on their own thread, waiting for them %.2f s)\n",
                b == 0 ? "libsumo" : "libtraci", wall[b], wall[b] / bare_s, stats[b].simulate_s, stats[b].samples_s,
                stats[b].write_s);
  }
  if (violations_wall > 0.0) {
    std::size_t injected = 0;
    for (const auto& [type, n] : violations_stats.violations_by_type) injected += n;
    std::printf("record (libsumo, violations): %7.2f s  ratio %.2fx  (%zu injected; %.2fx plain libsumo)\n", violations_wall,
                violations_wall / bare_s, injected, violations_wall / wall[0]);
  }
  std::printf("record (libsumo) / subscription floor: %.2fx  (target <= 1.5x)\n", wall[0] / floor_s);
  std::printf("record (libsumo) / getter floor      : %.2fx  (intentloop's own work on top of SUMO's)\n", wall[0] / getter_floor_s);
  return 0;
}
