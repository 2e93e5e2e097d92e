#pragma once
// `intentloop fit-adaptive`: the tolerance of adaptive intents
// (predictor/adaptive/adaptive.hpp) fitted on validation data. Both models
// predict every sample once; each candidate tolerance then sends each
// vehicle sample to one of the two answers, and the tolerance with the best
// mean mAP (the campaign's selection metric) is written as the bundle.

#include <filesystem>
#include <limits>
#include <vector>

#include "sim/eval/eval.hpp"

namespace intentloop {

/// Candidate tolerances (m): 0 sends nearly every vehicle to the other model,
/// infinity every associated one to the dynamic model.
inline const std::vector<double> kAdaptiveTolerances_m = {0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 5.0,
                                                         std::numeric_limits<double>::infinity()};

struct AdaptiveFitRow {
  double max_deviation_m = 0.0;
  double conforming_share = 0.0;  ///< Of the vehicle samples, the share the dynamic model answers.
  double mean_map = 0.0;          ///< Mean over classes of the mean over 3, 5 and 8 s.
  double vehicle_map_8s = 0.0, vehicle_min_fde_8s_m = 0.0;
};

struct AdaptiveFit {
  std::vector<AdaptiveFitRow> rows;  ///< One per kAdaptiveTolerances_m, in its order.
  std::size_t chosen = 0;            ///< The row with the best mean mAP (the first of equals).
  AdaptiveFitRow conforming_only, otherwise_only;  ///< Each model alone, for reference.
  std::size_t vehicle_samples = 0;
};

/// Fits, then writes `out_dir`/adaptive.yaml (the bundle) and fit.json (every
/// row). `options` gives intents' static points, threads, stride, progress.
AdaptiveFit fit_adaptive(const std::filesystem::path& conforming_model, const std::filesystem::path& otherwise_model,
                         const std::filesystem::path& dataset, const EvalOptions& options, const std::filesystem::path& out_dir);

}  // namespace intentloop
