#include "sim/record/record.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <mutex>
#include <thread>

#include "bridge/data/dataset.hpp"
#include "bridge/sumo/process.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "common/allocator.hpp"
#include "common/atomic_file.hpp"
#include "sim/traffic/corner_speed.hpp"
#include "common/progress.hpp"
#include "sim/record/run_sampler.hpp"
#include "sim/traffic/violations/injector.hpp"

namespace intentloop {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// The agents the injector's violations have taken, sorted and distinct.
Violators violator_ids(const ViolationInjector& injector) {
  Violators ids;
  for (const ViolationRecord& v : injector.records()) ids.push_back(v.agent);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

// Steps one run to its end (or until its demand is done), handing each frame
// on to `sampler` once the injector and the corner governor have acted on it
// (their commands take effect in the next step). Returns the simulated time
// it ended at.
double simulate_run(const Scenario& scenario, const SumoNet& net, const std::filesystem::path& sumocfg, const SessionOptions& options,
                    ViolationInjector* injector, RunSampler& sampler, RecordStats& stats,
                    const std::function<void(std::int64_t step)>& on_step) {
  const auto steps = static_cast<std::int64_t>(std::llround(scenario.duration_s / scenario.step_length_s));
  const double horizon_s = kFutureSteps * scenario.step_length_s;
  CornerSpeedGovernor corners(net.graph, {.max_lateral_accel_mps2 = scenario.corner_lateral_accel_mps2});
  std::unique_ptr<SumoSession> session = open_session(sumocfg, options);
  auto violators = std::make_shared<const Violators>();
  std::size_t violators_seen = 0;
  for (std::int64_t step = 1; step <= steps; ++step) {
    const auto start = Clock::now();
    Frame frame = session->step();
    if (injector) injector->act(frame, *session);
    corners.act(frame, *session, injector);
    std::vector<AgentViolationLabel> labels;
    if (injector && sampler.completes_samples(frame.step)) labels = injector->labels(sampler.sample_time_s(frame.step), horizon_s);
    if (injector && injector->records().size() != violators_seen) {
      violators_seen = injector->records().size();
      violators = std::make_shared<const Violators>(violator_ids(*injector));
    }
    stats.simulate_s += seconds_since(start);
    stats.write_s += sampler.push(std::move(frame), std::move(labels), violators);
    ++stats.steps;
    // Stop early once the demand is exhausted (checked sparsely: it is a TraCI call).
    if (step % 50 == 0 && session->expected_agents() == 0) break;
    on_step(step);
  }
  return session->time_s();
}

// Adds a finished run's events, signal states and violations to the dataset,
// and its counts to the stats.
void add_finished_run(RunSamples done, ViolationInjector* injector, double end_s, std::uint16_t run, DatasetWriter& writer,
                      RecordStats& stats) {
  stats.samples += done.samples;
  for (std::size_t c = 0; c < stats.samples_by_class.size(); ++c) stats.samples_by_class[c] += done.samples_by_class[c];
  for (const auto& [label, n] : done.samples_by_violation) stats.samples_by_violation[label] += n;
  for (const auto& [type, n] : done.events_by_type) stats.events_by_type[type] += n;
  stats.samples_s += done.busy_s;
  writer.add_events(done.events, run);
  writer.add_signals(done.signals, run);
  if (!injector) return;
  injector->finish(end_s);
  std::vector<DatasetViolation> violations;
  for (const ViolationRecord& v : injector->records()) {
    violations.push_back({v.agent, v.type, v.start_s, v.end_s, v.detail, v.phases});
    ++stats.violations_by_type[std::string(to_string(v.type))];
  }
  stats.red_light_misses += injector->red_light_misses();
  writer.add_violations(violations, run);
}

}  // namespace

RecordStats record_dataset(const Scenario& scenario, const RecordOptions& options, const std::filesystem::path& output) {
  keep_freed_memory();  // each step's sample batch would otherwise be mapped and faulted in afresh
  const std::vector<std::uint64_t> seeds = options.seeds.empty() ? std::vector<std::uint64_t>{scenario.seed} : options.seeds;
  if (seeds.size() > 1 && scenario.violations.any() && options.session.backend == SumoBackend::libsumo) {
    throw std::invalid_argument(scenario.source.string() +
                                ": several seeds with violations need one process per seed on libsumo (SUMO 1.15 keeps "
                                "the moved vehicles' state across simulations); use record_seeds_in_parallel or libtraci");
  }
  DatasetWriter writer(output, {.step_length_s = scenario.step_length_s,
                                .sample_every_s = scenario.sample_every_s,
                                .neighbour_radius_m = options.neighbour_radius_m});
  RecordStats stats;
  std::unique_ptr<SumoNet> net;
  DeviationLabeller deviations;  // its road graphs serve every seed of a net
  const auto steps_per_run = static_cast<double>(std::llround(scenario.duration_s / scenario.step_length_s));
  Progress progress("record " + scenario.name, steps_per_run * static_cast<double>(seeds.size()), options.progress);
  for (std::size_t r = 0; r < seeds.size(); ++r) {
    const CompiledScenario compiled = build_scenario(scenario, seeds[r], options.cache_dir);
    const std::uint16_t run = writer.add_run({scenario.name, compiled.hash, seeds[r], compiled.net_file.string(),
                                              std::filesystem::absolute(scenario.source).string()});
    // One net serves every seed of a scenario: load it once.
    if (!net || net->path != compiled.net_file) net = std::make_unique<SumoNet>(load_sumo_net(compiled.net_file));
    std::unique_ptr<ViolationInjector> injector;
    if (scenario.violations.any()) {
      injector = std::make_unique<ViolationInjector>(scenario.violations, *net, seeds[r], scenario.step_length_s);
    }
    RunSampler sampler(*net, writer, deviations,
                       {.step_length_s = scenario.step_length_s,
                        .sample_every_s = scenario.sample_every_s,
                        .warmup_s = scenario.warmup_s,
                        .end_s = scenario.duration_s,
                        .neighbour_radius_m = options.neighbour_radius_m,
                        .seed = seeds[r]},
                       run, scenario.source.string() + " seed " + std::to_string(seeds[r]));
    const double end_s = simulate_run(scenario, *net, compiled.sumocfg, options.session, injector.get(), sampler, stats,
                                      [&](std::int64_t step) {
                                        progress.update(static_cast<double>(r) * steps_per_run + static_cast<double>(step),
                                                        "seed " + std::to_string(seeds[r]) + ", " +
                                                            std::to_string(stats.samples + sampler.samples()) + " samples");
                                      });
    const auto wait_start = Clock::now();
    RunSamples done = sampler.finish();
    stats.write_s += seconds_since(wait_start);
    add_finished_run(std::move(done), injector.get(), end_s, run, writer, stats);
  }
  writer.commit();
  progress.finish(std::to_string(stats.samples) + " samples");
  return stats;
}

void record_seeds_in_parallel(const Scenario& scenario, const RecordOptions& options, const std::filesystem::path& output,
                              int jobs, const SeedRecorder& command) {
  const std::vector<std::uint64_t> seeds = options.seeds.empty() ? std::vector<std::uint64_t>{scenario.seed} : options.seeds;
  // Compile every seed first, here: the children then find the cache complete
  // instead of racing to build the same net.
  for (std::uint64_t seed : seeds) build_scenario(scenario, seed, options.cache_dir);
  const std::filesystem::path parts = temporary_sibling(output);
  std::filesystem::create_directories(parts);
  struct RemoveParts {
    std::filesystem::path dir;
    ~RemoveParts() {
      std::error_code ignored;
      std::filesystem::remove_all(dir, ignored);
    }
  } remove_parts{parts};
  std::vector<std::filesystem::path> files;
  for (std::uint64_t seed : seeds) files.push_back(parts / ("seed-" + std::to_string(seed) + ".h5"));

  std::atomic<std::size_t> next{0}, done{0};
  std::mutex mutex;
  std::string failure;  // the first failed seed, with its stderr
  Progress progress("record " + scenario.name + " (" + std::to_string(jobs) + " processes)", static_cast<double>(seeds.size()),
                    options.progress);
  auto worker = [&] {
    for (std::size_t i = next++; i < seeds.size(); i = next++) {
      {
        std::lock_guard lock(mutex);
        if (!failure.empty()) return;
      }
      const ProcessResult r = run_process(command(seeds[i], files[i]), {.check = false});
      std::lock_guard lock(mutex);
      if (r.exit_code != 0 && failure.empty()) {
        failure = "seed " + std::to_string(seeds[i]) + " failed (exit " + std::to_string(r.exit_code) + "): " + r.stderr_text;
      }
      progress.update(static_cast<double>(++done), "seed " + std::to_string(seeds[i]) + " done");
    }
  };
  std::vector<std::thread> pool;
  for (int j = 0; j < std::max(1, jobs); ++j) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  if (!failure.empty()) throw std::runtime_error(scenario.source.string() + ": " + failure);
  merge_datasets(files, output);
  progress.finish(std::to_string(seeds.size()) + " seeds merged");
}

}  // namespace intentloop
