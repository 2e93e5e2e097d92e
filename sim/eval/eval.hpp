#pragma once
// `intentloop eval`: a predictor under an intent mode on a recorded dataset,
// scored with the WOMD metrics, split by violation label, with the paper's
// deviation curve; and `intentloop report` to compare evaluations.

#include <filesystem>
#include <string>
#include <vector>

#include "bridge/metrics/calibration.hpp"
#include "bridge/metrics/motion_metrics.hpp"
#include "bridge/metrics/scoring.hpp"
#include "predictor/intents/intent_generator.hpp"

namespace intentloop {

/// Scene resamples behind the 95% intervals of eval and run.
inline constexpr int kBootstrapResamples = 200;

struct EvalOptions {
  std::string predictor = "intent-kinematic";  ///< cv | ctra | intent-kinematic
  IntentMode intents = IntentMode::mixed;
  std::filesystem::path static_intents;        ///< Empty: the built-in set.
  bool dump_predictions = false;
  bool plots = true;
  bool progress = true;
  std::size_t example_scenes = 3;
  BucketRules buckets = BucketRules::womd2024;  ///< mAP's trajectory classifier.
  std::size_t deviation_window = 0;            ///< Moving-average window in samples; 0: n / 20, at most 7,500 (the paper's).
  int threads = 1;                             ///< Predictor threads.
  int scene_stride = 1;                        ///< Score every n-th scene (run and sample time) only.
  int bootstrap = kBootstrapResamples;         ///< Resamples of scenes for the 95% intervals (0: none).
  bool keep_sumo_contact = false;              ///< Also score samples flagged sumo_contact (bridge/data/DATASET.md).
  /// A foreign model's predictions in WOMD's submission layout (bridge/womd/WOMD.md), scored instead of `predictor`.
  std::vector<std::filesystem::path> predictions;
};

/// Writes metrics.json, samples.csv, report.md, (predictions.h5) and the plots
/// into `out_dir`. Throws naming the dataset or run on bad input.
void run_eval(const std::filesystem::path& dataset, const EvalOptions& options, const std::filesystem::path& out_dir);

/// What metrics.json says about an evaluation besides its numbers.
struct EvalHeader {
  std::string predictor;
  IntentMode intents = IntentMode::mixed;
  std::string dataset;  ///< The dataset file, or the scenario of a live run.
  std::size_t samples = 0;
  BucketRules buckets = BucketRules::womd2024;
  int bootstrap = 0;  ///< Scene resamples for the 95% intervals (0: none).
  std::size_t sumo_contact_left_out = 0;  ///< Samples not scored: their target overlapped another agent in SUMO's own model.
};

/// metrics.json, samples.csv and report.md of scored objects (the first
/// scores.size() objects are the samples, the rest scene context), atomically.
void write_eval_outputs(const EvalHeader& header, const std::vector<ObjectPrediction>& objects, const std::vector<SampleScore>& scores,
                        const std::filesystem::path& out_dir);

/// `intentloop calibrate`: the model's predictions on a validation dataset,
/// a score temperature per class fitted to them (bridge/metrics/calibration.hpp),
/// and the calibrated model written to out_dir (model.pt, config.yaml,
/// calibration.json with the fit before and after). Returns the fits, each
/// with the calibrated model's temperature (the loaded model's times the fit's).
std::array<TemperatureFit, 3> calibrate_model(const std::filesystem::path& model, const std::filesystem::path& dataset,
                                              const EvalOptions& options, const std::filesystem::path& out_dir);

/// Side-by-side tables of several eval folders (their metrics.json).
void write_comparison(const std::vector<std::filesystem::path>& eval_dirs, const std::filesystem::path& output);

}  // namespace intentloop
