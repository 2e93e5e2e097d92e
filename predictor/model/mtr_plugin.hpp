#pragma once
// The model's torch half lives in its own shared library, libintentloop_mtr.so,
// loaded the first time a command touches a model: loading libtorch costs about
// half a second per process, which every other command (help, map info,
// record, eval of a baseline) should not pay. MtrModel's methods forward to
// this table; the library fills it (mtr_model.cpp) and the loader
// (mtr_loader.cpp) finds the library beside libintentloop_predictor.so.

#include <cstddef>
#include <filesystem>
#include <memory>
#include <vector>

#include "predictor/model/mtr.hpp"

namespace intentloop {

/// Bumped whenever a member changes: a stale library is refused by name.
inline constexpr int kMtrPluginAbi = 2;
inline constexpr const char* kMtrPluginFile = "libintentloop_mtr.so";
inline constexpr const char* kMtrPluginEntry = "intentloop_mtr_plugin";

struct MtrPluginApi {
  int abi = kMtrPluginAbi;
  std::shared_ptr<MtrModel::Impl> (*create)(const MtrConfig&, StaticIntents, IntentMode) = nullptr;
  std::shared_ptr<MtrModel::Impl> (*load)(const std::filesystem::path&) = nullptr;
  void (*save)(const MtrModel::Impl&, const std::filesystem::path&) = nullptr;
  const MtrConfig& (*config)(const MtrModel::Impl&) = nullptr;
  const StaticIntents& (*statics)(const MtrModel::Impl&) = nullptr;
  IntentMode (*trained_mode)(const MtrModel::Impl&) = nullptr;
  std::size_t (*parameter_count)(const MtrModel::Impl&) = nullptr;
  std::unique_ptr<Predictor> (*predictor)(std::shared_ptr<MtrModel::Impl>, const IntentGenerator&, IntentMode, int) = nullptr;
  TrainSummary (*train)(const std::vector<TrainingScene>&, const MtrModel&, const TrainOptions&) = nullptr;
  std::shared_ptr<MtrModel::Impl> (*with_score_temperature)(const MtrModel::Impl&, const std::array<double, 3>&) = nullptr;
};

/// The table of the loaded library; loads it on first use. Throws
/// std::runtime_error naming the library's path and the loader's reason.
const MtrPluginApi& mtr_plugin();

}  // namespace intentloop

extern "C" const intentloop::MtrPluginApi* intentloop_mtr_plugin();
