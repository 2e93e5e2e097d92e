// MtrModel's methods without torch: each forwards to libintentloop_mtr.so,
// loaded on first use (mtr_plugin.hpp).
#include <stdexcept>
#include <string>

#include "predictor/model/mtr_plugin.hpp"
#include "predictor/plugin_library.hpp"

namespace intentloop {

const MtrPluginApi& mtr_plugin() {
  return plugin_table<MtrPluginApi>(kMtrPluginFile, kMtrPluginEntry, "model library", false);
}

MtrModel::MtrModel(const MtrConfig& config, StaticIntents statics, IntentMode trained_mode)
    : impl_(mtr_plugin().create(config, std::move(statics), trained_mode)) {}
MtrModel MtrModel::load(const std::filesystem::path& path) { return MtrModel(mtr_plugin().load(path)); }
void MtrModel::save(const std::filesystem::path& file) const { mtr_plugin().save(*impl_, file); }
const MtrConfig& MtrModel::config() const { return mtr_plugin().config(*impl_); }
const StaticIntents& MtrModel::statics() const { return mtr_plugin().statics(*impl_); }
IntentMode MtrModel::trained_mode() const { return mtr_plugin().trained_mode(*impl_); }
std::size_t MtrModel::parameter_count() const { return mtr_plugin().parameter_count(*impl_); }
MtrModel MtrModel::with_score_temperature(const std::array<double, 3>& temperature) const {
  return MtrModel(mtr_plugin().with_score_temperature(*impl_, temperature));
}
std::unique_ptr<Predictor> MtrModel::predictor(const IntentGenerator& generator, IntentMode mode, int threads) const {
  return mtr_plugin().predictor(impl_, generator, mode, threads);
}

std::filesystem::path model_file_of(const std::filesystem::path& path) {
  std::error_code ec;
  return std::filesystem::is_directory(path, ec) ? path / kModelFileName : path;
}

bool is_model_path(const std::string& name) {
  std::error_code ec;
  return std::filesystem::is_regular_file(model_file_of(name), ec);
}

TrainSummary train_mtr(const std::vector<TrainingScene>& scenes, const MtrModel& initial, const TrainOptions& options) {
  return mtr_plugin().train(scenes, initial, options);
}

}  // namespace intentloop
