// Real-time factor of `run` with the cv predictor, in process and over DDS
// (a spawned `predictor serve`), against `record` of the same scenario, in the
// same run. Plain traffic (the scenario's violations off), 10 Hz ticks.
//
//   build/tests/bench/bench_run [--scenario FILE] [--duration S] [--cache DIR]

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>

#include "sim/record.hpp"
#include "sim/run.hpp"

using namespace intentloop;

namespace {

template <class F>
double seconds_of(F&& f) {
  const auto t = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario_file = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_urban.yaml";
  std::string cache = "build/cache";
  double duration_s = 200.0;  // grid_urban warms up for 120 s
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--scenario") == 0) scenario_file = argv[i + 1];
    else if (std::strcmp(argv[i], "--cache") == 0) cache = argv[i + 1];
    else if (std::strcmp(argv[i], "--duration") == 0) duration_s = std::stod(argv[i + 1]);
  }
  Scenario s = load_scenario(scenario_file);
  s.violations = {};
  s.duration_s = duration_s;
  const std::string tmp = "/tmp/intentloop-bench-run-" + std::to_string(::getpid());
  RecordOptions record;
  record.cache_dir = cache;
  record.progress = false;
  const double record_s = seconds_of([&] { record_dataset(s, record, tmp + ".h5"); });
  RunOptions run;
  run.predictor = "cv";
  run.cache_dir = cache;
  run.progress = false;
  const double inproc_s = seconds_of([&] { run_live(s, s.seed, run, tmp + "-inproc"); });
  run.transport = Transport::dds;
  run.spawn = true;
  run.intentloop_binary = INTENTLOOP_CLI;
  run.domain.domain_id = 43;
  const double dds_s = seconds_of([&] { run_live(s, s.seed, run, tmp + "-dds"); });
  std::printf("scenario %s, %.0f simulated s, cv predictor, ticks every 0.1 s\n", s.name.c_str(), duration_s);
  std::printf("  record        : %6.2f s wall, real-time factor %5.1fx\n", record_s, duration_s / record_s);
  std::printf("  run inproc    : %6.2f s wall, real-time factor %5.1fx (%.2fx record's time)\n", inproc_s, duration_s / inproc_s, inproc_s / record_s);
  std::printf("  run over DDS  : %6.2f s wall, real-time factor %5.1fx (%.2fx record's time)\n", dds_s, duration_s / dds_s, dds_s / record_s);
  return 0;
}
