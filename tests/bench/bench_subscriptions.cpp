// The floor under `record`'s speed: libsumo stepping a scenario while
// subscribing every vehicle's and person's position, angle, speed and lane (what
// intentloop samples) and reading all results each step, and while reading the
// same by getters (what record's libsumo session does), against libsumo
// stepping alone, in the same run. Nothing of intentloop's own work is timed.
//
//   build/tests/bench/bench_subscriptions [--scenario FILE] [--cache DIR]

#include "tests/bench/subscription_floor.hpp"

#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>

#include "sim/scenario/scenario.hpp"

int main(int argc, char** argv) {
  std::string scenario_file = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_urban.yaml";
  std::string cache = "build/cache";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--scenario") == 0) scenario_file = argv[i + 1];
    else if (std::strcmp(argv[i], "--cache") == 0) cache = argv[i + 1];
  }
  const intentloop::Scenario scenario = intentloop::load_scenario(scenario_file);
  const auto compiled = intentloop::build_scenario(scenario, scenario.seed, cache);
  std::size_t steps = 0;
  double alone_s = 1e9, subscribed_s = 1e9, getters_s = 1e9;
  for (int round = 0; round < 2; ++round) {  // alternated, best of two: the VM is noisy
    alone_s = std::min(alone_s, intentloop::bench::step_all(compiled.sumocfg.string(), scenario.duration_s, false, steps));
    subscribed_s = std::min(subscribed_s, intentloop::bench::step_all(compiled.sumocfg.string(), scenario.duration_s, true, steps));
    getters_s = std::min(getters_s, intentloop::bench::step_all_reading_by_getters(compiled.sumocfg.string(), scenario.duration_s, steps));
  }
  std::printf("scenario: %s, %.0f simulated s, %zu agent-steps read\n", scenario.name.c_str(), scenario.duration_s, steps);
  std::printf("libsumo stepping alone             : %6.2f s\n", alone_s);
  std::printf("libsumo stepping with subscriptions: %6.2f s  ratio %.2fx (the floor under record's ratio)\n", subscribed_s,
              subscribed_s / alone_s);
  std::printf("libsumo stepping with getters       : %6.2f s  ratio %.2fx (the same reads, as record makes them)\n", getters_s,
              getters_s / alone_s);
  return 0;
}
