#pragma once
// The MTR-style learned predictor (predictor/model/MODEL.md): a scene encoded once,
// decoded per target with one query pair per intention point. Torch stays
// behind this header: it names no torch type.

#include <array>
#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "predictor/intents/intent_generator.hpp"
#include "predictor/model/mtr_config.hpp"
#include "predictor/model/scene_inputs.hpp"
#include "predictor/predictor.hpp"

namespace intentloop {

/// The weights file in a model folder.
inline constexpr const char* kModelFileName = "model.pt";

/// Trained (or freshly initialised) weights with their config and the static
/// intention points they were trained with. Cheap to copy (shared weights).
class MtrModel {
 public:
  /// Random weights from `config.train.seed`.
  MtrModel(const MtrConfig& config, StaticIntents statics, IntentMode trained_mode);
  /// Reads a model file, or `kModelFileName` in a folder. Throws std::runtime_error
  /// naming the file when it is missing or not an intentloop model.
  static MtrModel load(const std::filesystem::path& path);
  /// Writes atomically (temporary file, then rename).
  void save(const std::filesystem::path& file) const;

  const MtrConfig& config() const;
  const StaticIntents& statics() const;
  IntentMode trained_mode() const;
  std::size_t parameter_count() const;
  /// The same weights with per-class score temperatures (MtrModelConfig::score_temperature), as `intentloop calibrate` fits them.
  MtrModel with_score_temperature(const std::array<double, 3>& temperature) const;

  /// A predictor over `generator`'s lane graph; `threads` torch threads per call.
  std::unique_ptr<Predictor> predictor(const IntentGenerator& generator, IntentMode mode, int threads = 1) const;

  struct Impl;
  std::shared_ptr<Impl> impl() const { return impl_; }

 private:
  explicit MtrModel(std::shared_ptr<Impl> impl) : impl_(std::move(impl)) {}
  std::shared_ptr<Impl> impl_;
};

/// The model file a path names: `kModelFileName` in it if it is a folder, else the path.
std::filesystem::path model_file_of(const std::filesystem::path& path);
/// Whether `name` is a model file or a folder holding one.
bool is_model_path(const std::string& name);

/// One training scene: its samples' agents, the targets to learn, every agent's
/// future, and the generator (lane graph and static points) of its net.
struct TrainingScene {
  const IntentGenerator* generator = nullptr;
  Scene scene;                       ///< targets: the samples (agents with a full history)
  std::vector<AgentFuture> futures;  ///< Per scene agent.
};

struct ValidationResult {
  double map = 0.0;     ///< Mean average precision, the selection metric.
  std::string summary;  ///< One line for the log.
  std::string json;     ///< Stored per epoch in the training log.
};

struct TrainOptions {
  MtrConfig config;
  IntentMode intents = IntentMode::static_points;
  std::filesystem::path out_dir;  ///< model.pt (best), last.pt, checkpoint, train_log.jsonl
  int threads = 2;
  /// Network replicas that split each step's rows and targets (predictor/model/MODEL.md,
  /// Training): 0 picks two with two or more threads, else one.
  int replicas = 0;
  double max_minutes = 0.0;  ///< Stop after the epoch that passes this (0: run all epochs).
  bool progress = true;
  std::function<ValidationResult(const MtrModel&)> validate;  ///< Run after each epoch; may be empty.
};

struct TrainSummary {
  int epochs_done = 0;
  int best_epoch = -1;
  double best_map = -1.0;
  double target_samples_per_s = 0.0;  ///< Over the epochs run in this call, validation and checkpoints included.
  /// Each epoch's training steps alone (no validation, no checkpoint), in this call's order.
  std::vector<double> epoch_target_samples_per_s;
  double first_step_loss = NAN, last_step_loss = NAN;  ///< Of this call's first and last training step.
  bool resumed = false;
};

/// Trains (or resumes from out_dir's checkpoint), keeping the best model by mAP.
TrainSummary train_mtr(const std::vector<TrainingScene>& scenes, const MtrModel& initial, const TrainOptions& options);

}  // namespace intentloop
