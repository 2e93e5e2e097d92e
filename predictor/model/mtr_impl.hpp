#pragma once
// What MtrModel holds (torch). Included only by the model library's own .cpp
// files (libintentloop_mtr.so, mtr_plugin.hpp).

#include <filesystem>

#include "predictor/model/mtr.hpp"
#include "predictor/model/mtr_net.hpp"

namespace intentloop {

struct MtrModel::Impl {
  Impl(const MtrConfig& config, StaticIntents statics, IntentMode mode);
  void write(torch::serialize::OutputArchive& archive) const;

  MtrConfig config;
  StaticIntents statics;
  IntentMode mode;
  mtr::Net net{nullptr};
};

/// train_mtr's body (mtr_train.cpp), reached through the plugin table.
TrainSummary train_mtr_in_library(const std::vector<TrainingScene>& scenes, const MtrModel& initial, const TrainOptions& options);

void save_archive_atomically(torch::serialize::OutputArchive& archive, const std::filesystem::path& file);

/// The network's last layer turned into predictions: softmax over the queries,
/// NMS of endpoints down to `modes`, probabilities renormalised, map frame.
std::vector<TargetPrediction> decode_predictions(const mtr::Output& out, const Scene& scene, const std::vector<std::size_t>& targets,
                                                 const MtrModelConfig& config);

}  // namespace intentloop
