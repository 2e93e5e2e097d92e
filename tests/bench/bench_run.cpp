// Real-time factor of `run` with the cv predictor, in process and over DDS
// (a spawned `predictor serve`), against `record` of the same scenario, in the
// same run. Plain traffic (the scenario's violations off), 10 Hz ticks. With
// --model, the trained model (in its trained intent mode) runs both ways too.
//
//   build/tests/bench/bench_run [--scenario FILE] [--duration S] [--cache DIR] [--model DIR --threads N]

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <utility>

#include "predictor/model/mtr.hpp"
#include "sim/record/record.hpp"
#include "sim/eval/run.hpp"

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
  std::string model;
  int threads = 2;
  double duration_s = 200.0;  // grid_urban warms up for 120 s
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--scenario") == 0) scenario_file = argv[i + 1];
    else if (std::strcmp(argv[i], "--cache") == 0) cache = argv[i + 1];
    else if (std::strcmp(argv[i], "--duration") == 0) duration_s = std::stod(argv[i + 1]);
    else if (std::strcmp(argv[i], "--model") == 0) model = argv[i + 1];
    else if (std::strcmp(argv[i], "--threads") == 0) threads = std::stoi(argv[i + 1]);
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
  run.intentloop_binary = INTENTLOOP_CLI;
  run.domain.domain_id = 43;
  auto both_ways = [&](const std::string& label) {
    run.transport = Transport::inproc;
    run.spawn = false;
    const double inproc_s = seconds_of([&] { run_live(s, s.seed, run, tmp + "-inproc-" + label); });
    run.transport = Transport::dds;
    run.spawn = true;
    const double dds_s = seconds_of([&] { run_live(s, s.seed, run, tmp + "-dds-" + label); });
    return std::pair{inproc_s, dds_s};
  };
  const auto [cv_inproc_s, cv_dds_s] = both_ways("cv");
  std::printf("scenario %s, %.0f simulated s (%.0f s of ticks after the warm-up), ticks every 0.1 s\n", s.name.c_str(), duration_s,
              duration_s - s.warmup_s);
  std::printf("  record               : %6.2f s wall, real-time factor %5.1fx\n", record_s, duration_s / record_s);
  // The warm-up has no ticks, so the wall time beyond record's, per tick, is
  // what the predictor and the scoring cost.
  const double ticks = (duration_s - s.warmup_s) / run.tick_s;
  auto print = [&](const char* what, double wall_s) {
    std::printf("  %-21s: %6.2f s wall, real-time factor %5.1fx (%.2fx record's time; %.1f ms per tick beyond it)\n", what, wall_s,
                duration_s / wall_s, wall_s / record_s, 1e3 * (wall_s - record_s) / ticks);
  };
  print("run cv inproc", cv_inproc_s);
  print("run cv over DDS", cv_dds_s);
  if (!model.empty()) {
    run.predictor = model;
    run.intents = MtrModel::load(model).trained_mode();
    run.threads = threads;
    const auto [model_inproc_s, model_dds_s] = both_ways("model");
    std::printf("  trained model %s (%s intents, %d threads):\n", model.c_str(), std::string(to_string(run.intents)).c_str(), threads);
    print("run model inproc", model_inproc_s);
    print("run model over DDS", model_dds_s);
  }
  return 0;
}
