#pragma once
// A recorded dataset through a predictor, scored per sample: what eval,
// calibrate and fit-adaptive share. Each run's net is the dataset's own copy.

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "bridge/data/dataset.hpp"
#include "bridge/metrics/motion_metrics.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "predictor/intents/intent_generator.hpp"
#include "predictor/predictor.hpp"
#include "sim/eval/eval.hpp"

namespace intentloop {

/// A net of the dataset, its intent generator and the predictor on it.
struct RunContext {
  std::unique_ptr<SumoNet> net;
  std::unique_ptr<IntentGenerator> generator;
  std::unique_ptr<Predictor> predictor;
};

/// A dataset with the samples an eval scores, and a predictor for each run.
struct Prepared {
  Dataset ds;
  std::size_t sumo_contact_left_out = 0;
  std::map<std::string, RunContext> contexts;  ///< By net content hash; by run for a submission (its predictor knows the run).
  std::vector<RunContext*> context_of_run;
};

/// Reads the dataset, keeps every scene_stride-th scene, leaves out SUMO's
/// contacts unless kept, and makes options.predictor (or the submission's) per net.
std::unique_ptr<Prepared> prepare(const std::filesystem::path& dataset_path, const EvalOptions& options);

struct Scored {
  std::vector<ObjectPrediction> objects;  ///< By sample, then the scenes' context agents.
  std::vector<SampleScore> scores;        ///< By sample.
  std::vector<std::size_t> example_scenes;
};

/// Every scene through its run's predictor, all its targets in one call.
Scored predict_and_score(const Dataset& ds, const std::vector<RunContext*>& context_of_run, const EvalOptions& options);

/// The leaderboard's aggregation: per class the mean over horizons, then the
/// mean over classes with data.
MetricCell overall_of(const MotionMetrics& m);

}  // namespace intentloop
