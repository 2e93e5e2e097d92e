#pragma once
// What `record` does with each frame that does not feed back into SUMO:
// cutting samples (the track store), labelling them, the traffic lights'
// states, the safety checks, and writing. It runs on a thread of its own, so
// that on a second core it overlaps the simulation instead of adding to it.
// Frames are handed over in step order and handled in that order: the file
// holds the same bytes as if it all ran on the simulation's thread.

#include <array>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <exception>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include "bridge/data/dataset.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/data/sample_cutter.hpp"
#include "sim/traffic/violations/injector.hpp"

namespace intentloop {

/// The agents that injected violations have taken so far, sorted.
using Violators = std::vector<std::string>;

/// What a run left besides its written samples.
struct RunSamples {
  std::vector<DatasetEvent> events;  ///< Collisions and off-road, per step.
  DatasetSignals signals;            ///< The signalled connections' states at the sample times.
  std::size_t samples = 0;
  std::array<std::size_t, 3> samples_by_class{};
  std::map<std::string, std::size_t> samples_by_violation;  ///< "none" included.
  std::map<std::string, std::size_t> events_by_type;
  double busy_s = 0.0;  ///< Wall time the sampler's thread worked (overlapping the simulation).
};

class RunSampler {
 public:
  /// `net`, `writer` and `deviations` must outlive the sampler; only its
  /// thread uses `writer` and `deviations` until finish(). `context` (the
  /// scenario file and seed) begins the message of a bad frame's error.
  RunSampler(const SumoNet& net, DatasetWriter& writer, DeviationLabeller& deviations, const SampleCutterParams& store,
             std::uint16_t run, std::string context);
  ~RunSampler();
  RunSampler(const RunSampler&) = delete;
  RunSampler& operator=(const RunSampler&) = delete;

  /// Whether the frame of `step` completes samples: those at
  /// step - kFutureSteps, at sample_time_s(step).
  bool completes_samples(std::int64_t step) const { return schedule_.completes_samples(step); }
  double sample_time_s(std::int64_t step) const { return schedule_.time_s(step - kFutureSteps); }

  /// Hands over the next frame, with the violation labels of the samples it
  /// completes (ViolationInjector::labels, read at this step) and the agents
  /// injected violations have taken by then, sorted (a collision of two
  /// others is SUMO's own: DatasetEvent::cause). Blocks while the sampler is
  /// far behind; rethrows its failure. Returns the seconds it blocked.
  double push(Frame frame, std::vector<AgentViolationLabel> labels = {}, std::shared_ptr<const Violators> violators = nullptr);

  /// Samples cut so far.
  std::size_t samples() const;

  /// Waits until every frame is handled; rethrows a failure.
  RunSamples finish();

 private:
  struct Job {
    Frame frame;
    std::vector<AgentViolationLabel> labels;
    std::shared_ptr<const Violators> violators;
  };

  /// This frame's safety events, with their causes; notes SUMO's collisions.
  void check_frame(const Job& job);
  /// Whether `s`'s target collided in its window with no violator involved.
  bool sumo_contact(const Sample& s) const;

  void run();
  void handle(Job& job);
  void stop();

  const SumoNet& net_;
  DatasetWriter& writer_;
  DeviationLabeller& deviations_;
  const std::uint16_t run_;
  const std::string context_;
  const SampleSchedule schedule_;  // the store's, apart: the simulation thread reads it, store_ is this thread's
  SampleCutter store_;
  RunSamples out_;
  std::unordered_map<std::string, std::vector<double>> sumo_collisions_s_;  ///< Per agent, ascending.

  mutable std::mutex mutex_;
  std::condition_variable ready_, space_;
  std::deque<Job> queue_;
  bool done_ = false;
  std::exception_ptr error_;
  std::thread worker_;  // last: it starts once everything above is built
};

}  // namespace intentloop
