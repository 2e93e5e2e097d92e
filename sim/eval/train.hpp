#pragma once
// `intentloop train`: recorded datasets -> training scenes -> the MTR-style
// model (predictor/model), validated each epoch with the WOMD metrics.

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "bridge/data/dataset.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "predictor/model/mtr.hpp"

namespace intentloop {

/// Datasets with the nets they embed and an intent generator per net, loaded once.
class DatasetNets {
 public:
  explicit DatasetNets(StaticIntents statics) : statics_(std::move(statics)) {}
  /// The generator of a run of `dataset` (its embedded net), loading it on first use.
  const IntentGenerator& generator(const std::filesystem::path& dataset, const DatasetRun& run);
  const StaticIntents& statics() const { return statics_; }

 private:
  struct Net {
    std::unique_ptr<SumoNet> net;
    std::unique_ptr<IntentGenerator> generator;
  };
  StaticIntents statics_;
  std::map<std::string, Net> by_hash_;
};

/// Every scene (run and sample time) of a dataset: its samples as targets, their
/// neighbours as context, every agent's future, the signal states.
/// `stride` keeps every n-th scene of each run.
std::vector<TrainingScene> training_scenes(const std::filesystem::path& dataset, DatasetNets& nets, int stride = 1);

/// Scores a model on held-out scenes (the WOMD metrics, the same code as eval).
class Validator {
 public:
  Validator(const std::filesystem::path& dataset, DatasetNets& nets, IntentMode mode, int stride, int threads);
  ValidationResult operator()(const MtrModel& model) const;
  std::size_t samples() const { return samples_.size(); }

 private:
  std::vector<TrainingScene> scenes_;
  std::vector<std::vector<const Sample*>> scene_samples_;
  std::shared_ptr<Dataset> dataset_;
  std::vector<const Sample*> samples_;
  IntentMode mode_;
  int threads_;
};

struct TrainCommand {
  std::filesystem::path config;
  std::optional<std::uint64_t> seed;  ///< Overrides the config's train.seed.
  IntentMode intents = IntentMode::mixed;
  std::vector<std::filesystem::path> train, validation;
  std::filesystem::path static_intents;  ///< Empty: the built-in set.
  std::filesystem::path out_dir;
  int threads = 2;
  double max_minutes = 0.0;
  int validation_stride = 5;  ///< Every n-th validation scene.
  bool progress = true;
};

/// Loads, trains, and writes out_dir (model.pt, last.pt, checkpoint.pt,
/// train_log.jsonl, config.yaml, training.json).
TrainSummary run_train(const TrainCommand& command);

}  // namespace intentloop
