#include "sim/record.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "bridge/dataset.hpp"
#include "bridge/process.hpp"
#include "predictor/allocator.hpp"
#include "predictor/atomic_file.hpp"
#include "bridge/scoring.hpp"
#include "sim/violations/injector.hpp"
#include "bridge/sumo_net.hpp"
#include "sim/corner_speed.hpp"
#include "sim/safety_checks.hpp"
#include "bridge/track_store.hpp"
#include "sim/progress.hpp"

#include <condition_variable>
#include <functional>
#include <deque>
#include <exception>
#include <atomic>
#include <mutex>
#include <thread>

namespace intentloop {
namespace {

// Compressing and writing HDF5 costs about as much as simulating; on a second
// core it overlaps the simulation instead of adding to it. Only the worker
// thread touches the HDF5 file.
class BackgroundWriter {
 public:
  using Prepare = std::function<void(std::vector<Sample>&)>;
  /// `prepare` runs on the worker thread on each batch before it is written.
  BackgroundWriter(DatasetWriter& writer, Prepare prepare)
      : writer_(writer), prepare_(std::move(prepare)), worker_([this] { run(); }) {}
  ~BackgroundWriter() { stop(); }

  void write(std::vector<Sample> samples, std::uint16_t run) {
    if (samples.empty()) return;
    std::unique_lock lock(mutex_);
    // Bounded: a slow disk throttles the simulation rather than filling memory.
    space_.wait(lock, [&] { return queue_.size() < 64 || error_; });
    rethrow_locked();
    queue_.push_back({std::move(samples), run});
    ready_.notify_one();
  }

  /// Waits until the queue is empty; rethrows a writer failure.
  void drain() {
    std::unique_lock lock(mutex_);
    space_.wait(lock, [&] { return (queue_.empty() && !busy_) || error_; });
    rethrow_locked();
  }

  /// Waits for everything queued to be written; rethrows a writer failure.
  void finish() {
    stop();
    std::unique_lock lock(mutex_);
    rethrow_locked();
  }

 private:
  struct Job {
    std::vector<Sample> samples;
    std::uint16_t run;
  };

  void run() {
    for (;;) {
      Job job;
      {
        std::unique_lock lock(mutex_);
        ready_.wait(lock, [&] { return !queue_.empty() || done_; });
        if (queue_.empty()) return;
        job = std::move(queue_.front());
        queue_.pop_front();
        busy_ = true;
        space_.notify_all();
      }
      try {
        if (prepare_) prepare_(job.samples);
        writer_.write(job.samples, job.run);
        std::unique_lock lock(mutex_);
        busy_ = false;
        space_.notify_all();
      } catch (...) {
        std::unique_lock lock(mutex_);
        error_ = std::current_exception();
        queue_.clear();
        space_.notify_all();
        return;
      }
    }
  }

  void stop() {
    {
      std::unique_lock lock(mutex_);
      done_ = true;
      ready_.notify_all();
    }
    if (worker_.joinable()) worker_.join();
  }

  void rethrow_locked() {
    if (error_) std::rethrow_exception(error_);
  }

  DatasetWriter& writer_;
  Prepare prepare_;
  std::mutex mutex_;
  std::condition_variable ready_, space_;
  std::deque<Job> queue_;
  bool done_ = false, busy_ = false;
  std::exception_ptr error_;
  std::thread worker_;
};

// The states of the net's signalled connections at every sample time (the
// times the track store cuts samples at).
class SignalRecorder {
 public:
  SignalRecorder(const SumoNet& net, const TrackStore& store) : store_(store) {
    for (const SumoConnection& c : net.connections) {
      if (c.traffic_light.empty() || c.link_index < 0) continue;
      signals_.links.push_back({net.graph.lane(c.from).id, net.graph.lane(c.to).id, c.traffic_light, c.link_index});
    }
  }

  void observe(const Frame& frame) {
    if (!store_.is_sample_step(frame.step)) return;
    signals_.times_s.push_back(frame.time_s);
    for (const auto& link : signals_.links) signals_.states.push_back(link_state(frame.signals, link.traffic_light, link.link_index));
  }

  const DatasetSignals& result() const { return signals_; }

 private:
  const TrackStore& store_;
  DatasetSignals signals_;
};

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
  // The deviation label needs a road-graph expansion per vehicle sample: done
  // on the writer's thread, where it overlaps the simulation. The net is only
  // read there (the lane graph's lazy indexes are built once, thread-safely).
  const SumoNet* labelling_net = nullptr;
  std::mutex labelling_net_mutex;
  DeviationLabeller deviations;
  BackgroundWriter background(writer, [&](std::vector<Sample>& samples) {
    const SumoNet* current = nullptr;
    {
      std::lock_guard lock(labelling_net_mutex);
      current = labelling_net;
    }
    deviations.label(current->graph, samples);
  });
  const auto steps_per_run = static_cast<std::int64_t>(std::llround(scenario.duration_s / scenario.step_length_s));
  Progress progress("record " + scenario.name, static_cast<double>(steps_per_run * static_cast<std::int64_t>(seeds.size())),
                    options.progress);
  for (std::size_t r = 0; r < seeds.size(); ++r) {
    const CompiledScenario compiled = build_scenario(scenario, seeds[r], options.cache_dir);
    const std::uint16_t run = writer.add_run({scenario.name, compiled.hash, seeds[r], compiled.net_file.string(),
                                              std::filesystem::absolute(scenario.source).string()});
    TrackStore store({.step_length_s = scenario.step_length_s,
                      .sample_every_s = scenario.sample_every_s,
                      .warmup_s = scenario.warmup_s,
                      .end_s = scenario.duration_s,
                      .neighbour_radius_m = options.neighbour_radius_m,
                      .seed = seeds[r]});
    // One net serves every seed of a scenario: load it once.
    if (!net || net->path != compiled.net_file) {
      // A new net only after the previous run's samples have been labelled.
      background.drain();
      auto loaded = std::make_unique<SumoNet>(load_sumo_net(compiled.net_file));
      std::lock_guard lock(labelling_net_mutex);
      net = std::move(loaded);
      labelling_net = net.get();
    }
    std::unique_ptr<ViolationInjector> injector;
    if (scenario.violations.any()) {
      injector = std::make_unique<ViolationInjector>(scenario.violations, *net, seeds[r], scenario.step_length_s);
    }
    const double horizon_s = kFutureSteps * scenario.step_length_s;
    std::vector<DatasetEvent> events;
    SignalRecorder signals(*net, store);
    CornerSpeedGovernor corners(net->graph, {.max_lateral_accel_mps2 = scenario.corner_lateral_accel_mps2});
    std::unique_ptr<SumoSession> session = open_session(compiled.sumocfg, options.session);
    using Clock = std::chrono::steady_clock;
    auto seconds = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
    for (std::int64_t step = 1; step <= steps_per_run; ++step) {
      const auto t0 = Clock::now();
      const Frame frame = session->step();
      if (injector) injector->act(frame, *session);
      corners.act(frame, *session, injector.get());
      signals.observe(frame);
      const auto t1 = Clock::now();
      try {
        store.push(frame);
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error(scenario.source.string() + " seed " + std::to_string(seeds[r]) + ": " + e.what());
      }
      std::vector<Sample> ready = store.take_ready();
      for (Sample& s : ready) {
        if (injector) {
          const ViolationLabel label = injector->label(s.agent_id, s.time_s, horizon_s);
          s.violation = label.type;
          s.violation_phase = label.phase;
          s.violation_start_s = label.start_s;
        }
        ++stats.samples_by_violation[std::string(to_string(s.violation))];
        ++stats.samples_by_class[static_cast<std::size_t>(s.agent_class)];
      }
      for (const SafetyEvent& e : check_safety(frame, net->graph)) {
        events.push_back({e.time_s, to_string(e.type), e.agent, e.other});
        ++stats.events_by_type[to_string(e.type)];
      }
      const auto t2 = Clock::now();
      stats.samples += ready.size();
      background.write(std::move(ready), run);
      const auto t3 = Clock::now();
      stats.simulate_s += seconds(t0, t1);
      stats.samples_s += seconds(t1, t2);
      stats.write_s += seconds(t2, t3);
      ++stats.steps;
      // Stop early once the demand is exhausted (checked sparsely: it is a TraCI call).
      if (step % 50 == 0 && session->expected_agents() == 0) break;
      progress.update(static_cast<double>(r) * static_cast<double>(steps_per_run) + static_cast<double>(step),
                      "seed " + std::to_string(seeds[r]) + ", " + std::to_string(stats.samples) + " samples");
    }
    writer.add_events(events, run);
    writer.add_signals(signals.result(), run);
    if (injector) {
      injector->finish(session->time_s());
      std::vector<DatasetViolation> violations;
      for (const ViolationRecord& v : injector->records()) {
        violations.push_back({v.agent, v.type, v.start_s, v.end_s, v.detail, v.phases});
        ++stats.violations_by_type[std::string(to_string(v.type))];
      }
      stats.red_light_misses += injector->red_light_misses();
      writer.add_violations(violations, run);
    }
  }
  const auto wait_start = std::chrono::steady_clock::now();
  background.finish();
  stats.write_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - wait_start).count();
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
