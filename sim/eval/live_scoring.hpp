#pragma once
// Predictions made live (`run`, `drive`) scored with the WOMD metrics as
// `eval` scores a recording: each is kept by (tick, agent) until the agent's
// 8 s future has happened, then matched to its sample, labelled (violation,
// deviation) and scored.

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/data/sample_cutter.hpp"
#include "sim/eval/eval.hpp"
#include "sim/traffic/violations/injector.hpp"

namespace intentloop {

class LiveScorer {
 public:
  /// `injector` (may be null) labels the samples with their violations.
  LiveScorer(const SumoNet& net, const ViolationInjector* injector) : net_(net), injector_(injector) {}

  /// A prediction of `agent` made at `tick` (time × 10), to score once its future is known.
  void expect(std::int64_t tick, const std::string& agent, TargetPrediction prediction);
  /// Scores the samples whose futures are complete (SampleCutter::take_ready)
  /// and that a prediction waits for; the others are dropped.
  void take(std::vector<Sample> all_ready);

  const std::vector<Sample>& samples() const { return samples_; }
  const std::vector<SampleScore>& scores() const { return scores_; }
  /// The scored objects, then the agents of each tick that were not targets
  /// as scene context (as eval has them).
  std::vector<ObjectPrediction> objects_with_context() const;

  /// metrics.json, samples.csv and report.md of what was scored.
  void write(EvalHeader header, const std::filesystem::path& out_dir) const;

 private:
  const SumoNet& net_;
  const ViolationInjector* injector_;
  std::map<std::pair<std::int64_t, std::string>, TargetPrediction> pending_;
  DeviationLabeller deviations_;
  std::vector<Sample> samples_;
  std::vector<ObjectPrediction> objects_;
  std::vector<SampleScore> scores_;
};

}  // namespace intentloop
