// MtrModel: weights with their config and static points, saved as one file;
// and the Predictor that runs them on a scene.
#include <cmath>
#include <fstream>
#include <iterator>
#include <mutex>
#include <stdexcept>

#include "predictor/model/mtr.hpp"
#include "predictor/model/mtr_impl.hpp"
#include "predictor/model/mtr_plugin.hpp"
#include "common/allocator.hpp"
#include "common/parallel.hpp"

namespace intentloop {

MtrModel::Impl::Impl(const MtrConfig& c, StaticIntents s, IntentMode m) : config(c), statics(std::move(s)), mode(m) {
  keep_freed_memory();
  torch::manual_seed(c.train.seed);
  net = mtr::Net(c.model);
}

namespace {

std::size_t parameter_count(const MtrModel::Impl& model) {
  std::size_t n = 0;
  for (const auto& p : model.net->parameters()) n += static_cast<std::size_t>(p.numel());
  return n;
}

torch::Tensor statics_tensor(const StaticIntents& s) {
  torch::Tensor t = torch::zeros({3, 2, s.k}, torch::kDouble);
  for (std::size_t c = 0; c < 3; ++c) {
    for (int k = 0; k < s.k; ++k) {
      t[static_cast<std::int64_t>(c)][0][k] = s.points[c](0, k);
      t[static_cast<std::int64_t>(c)][1][k] = s.points[c](1, k);
    }
  }
  return t;
}

StaticIntents statics_of(const torch::Tensor& t, std::string provenance) {
  StaticIntents s;
  s.k = static_cast<int>(t.size(2));
  s.provenance = std::move(provenance);
  const auto a = t.accessor<double, 3>();
  for (std::size_t c = 0; c < 3; ++c) {
    s.points[c].resize(2, s.k);
    for (int k = 0; k < s.k; ++k) s.points[c].col(k) = Eigen::Vector2d(a[static_cast<std::int64_t>(c)][0][k], a[static_cast<std::int64_t>(c)][1][k]);
  }
  return s;
}

}  // namespace

void MtrModel::Impl::write(torch::serialize::OutputArchive& archive) const {
  net->save(archive);
  archive.write("intentloop_format", torch::IValue(std::string("intentloop-mtr-1")));
  archive.write("intentloop_config", torch::IValue(to_yaml(config)));
  archive.write("intentloop_mode", torch::IValue(std::string(to_string(mode))));
  archive.write("intentloop_statics", statics_tensor(statics));
  archive.write("intentloop_statics_provenance", torch::IValue(statics.provenance));
}

namespace {

void save_model(const MtrModel::Impl& model, const std::filesystem::path& file) {
  torch::serialize::OutputArchive archive;
  model.write(archive);
  save_archive_atomically(archive, file);
}

}  // namespace

void save_archive_atomically(torch::serialize::OutputArchive& archive, const std::filesystem::path& file) {
  const std::filesystem::path tmp = file.string() + ".tmp";
  archive.save_to(tmp.string());
  std::filesystem::rename(tmp, file);
}

namespace {

std::shared_ptr<MtrModel::Impl> load_model(const std::filesystem::path& path) {
  const std::filesystem::path file = model_file_of(path);
  if (!std::filesystem::is_regular_file(file)) throw std::runtime_error(file.string() + ": no model file there");
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(file.string());
  } catch (const c10::Error& e) {
    throw std::runtime_error(file.string() + ": not a torch archive (" + std::string(e.what_without_backtrace()) + ")");
  }
  torch::IValue format, config, mode, provenance;
  torch::Tensor statics;
  if (!archive.try_read("intentloop_format", format) || format.toStringRef() != "intentloop-mtr-1" ||
      !archive.try_read("intentloop_config", config) || !archive.try_read("intentloop_mode", mode) ||
      !archive.try_read("intentloop_statics", statics) || !archive.try_read("intentloop_statics_provenance", provenance)) {
    throw std::runtime_error(file.string() + ": not an intentloop MTR model (format intentloop-mtr-1)");
  }
  const auto trained = parse_intent_mode(mode.toStringRef());
  if (!trained || *trained == IntentMode::adaptive) {
    throw std::runtime_error(file.string() + ": unknown intent mode '" + mode.toStringRef() + "'");
  }
  auto impl = std::make_shared<MtrModel::Impl>(parse_mtr_config(config.toStringRef(), file.string() + ":intentloop_config"),
                                     statics_of(statics, provenance.toStringRef()), *trained);
  try {
    impl->net->load(archive);
  } catch (const c10::Error& e) {
    throw std::runtime_error(file.string() + ": weights do not fit the stored config (" + std::string(e.what_without_backtrace()) + ")");
  }
  return impl;
}

}  // namespace

std::vector<TargetPrediction> decode_predictions(const mtr::Output& out, const Scene& scene, const std::vector<std::size_t>& targets,
                                                 const MtrModelConfig& config) {
  const torch::Tensor probs = torch::softmax(out.scores.back(), -1).to(torch::kDouble).contiguous();
  const torch::Tensor mu = out.trajectories.back().narrow(-1, 0, 2).to(torch::kDouble).contiguous();
  const auto p = probs.accessor<double, 2>();
  const auto m = mu.accessor<double, 4>();
  const auto Q = probs.size(1);
  std::vector<TargetPrediction> result(targets.size());
  for (std::size_t t = 0; t < targets.size(); ++t) {
    const auto ti = static_cast<std::int64_t>(t);
    std::vector<Eigen::Vector2d> ends(static_cast<std::size_t>(Q));
    std::vector<double> scores(static_cast<std::size_t>(Q));
    for (std::int64_t q = 0; q < Q; ++q) {
      ends[static_cast<std::size_t>(q)] = {m[ti][q][kFutureSteps - 1][0], m[ti][q][kFutureSteps - 1][1]};
      scores[static_cast<std::size_t>(q)] = p[ti][q];
    }
    const AgentPose pose = scene.agents[targets[t]].current_pose();
    TargetPrediction& tp = result[t];
    tp.agent = targets[t];
    double total = 0.0;
    for (int q : nms_select(ends, scores, config.modes, config.nms_distance_m)) {
      Trajectory traj;
      for (std::size_t k = 0; k < kFutureSteps; ++k) {
        traj.xy[k] = to_map_frame(pose, {m[ti][q][static_cast<std::int64_t>(k)][0], m[ti][q][static_cast<std::int64_t>(k)][1]});
      }
      traj.score = scores[static_cast<std::size_t>(q)];
      total += traj.score;
      tp.modes.push_back(traj);
    }
    for (Trajectory& traj : tp.modes) traj.score = total > 0 ? traj.score / total : 1.0 / static_cast<double>(tp.modes.size());
    temper_scores(tp.modes, config.score_temperature[static_cast<std::size_t>(scene.agents[targets[t]].agent_class)]);
  }
  return result;
}

namespace {

constexpr std::size_t kMaxDecodeChunk = 32;  // targets decoded in one call

class MtrPredictor final : public Predictor {
 public:
  MtrPredictor(std::shared_ptr<MtrModel::Impl> model, const IntentGenerator& generator, IntentMode mode, int threads)
      : model_(std::move(model)), generator_(generator.graph(), model_->statics, generator.params()), mode_(mode),
        threads_(std::max(1, threads)), map_(generator.graph(), model_->config.model) {}

  std::string name() const override { return "mtr"; }

  std::vector<TargetPrediction> predict(const Scene& scene) const override {
    if (scene.targets.empty()) return {};
    const std::lock_guard lock(mutex_);  // torch's thread count is global
    // One torch thread, and our own threads over independent work: these ops
    // are too small for torch's intra-op threads to pay (bench_model: two were
    // no faster on a full scene and 1.6x slower on a small one).
    torch::set_num_threads(1);
    model_->net->eval();
    std::vector<Intents> intents(scene.targets.size());
    SceneInputs inputs;
    mtr::Batch batch;
    mtr::Encoding encoding;
    // The encoder does not read the intention points: one thread encodes the
    // scene while the others compute them.
    const std::size_t helpers = threads_ > 1 ? static_cast<std::size_t>(threads_ - 1) : 1;
    auto points_share = [&](std::size_t h) {  // strided: the costly vehicles cluster in scene order
      for (std::size_t i = h; i < intents.size(); i += helpers) {
        intents[i] = generator_.generate(scene.agents.at(scene.targets[i]).current_pose(), mode_);
      }
    };
    auto encode_scene = [&] {
      at::init_num_threads();  // a new thread has OpenMP's default team size, not torch's
      const torch::InferenceMode inference;  // thread-local, as below
      // Cropped as in training: agents beyond agent_radius_m of every target stay out.
      inputs = build_scene_inputs(map_, scene, scene.targets, model_->config.model, /*crop=*/true);
      batch = mtr::to_batch(inputs);
      encoding = model_->net->encode(batch);
    };
    // With one thread, both run in turn on it.
    parallel_slices(helpers + 1, threads_, [&](std::size_t first, std::size_t last) {
      for (std::size_t w = first; w < last; ++w) w == 0 ? encode_scene() : points_share(w - 1);
    });
    std::vector<const Eigen::Matrix2Xd*> points;
    for (const Intents& i : intents) points.push_back(&i.points);
    set_intention_points(inputs, points);
    batch.intention_points = mtr::intention_point_tensor(inputs);
    // Targets in chunks shared by the threads, small enough for the allocator's
    // heap and the caches; an even number, so that two threads share even a
    // small scene, and a function of the target count only, so that results do
    // not depend on the thread count.
    const std::size_t n_targets = scene.targets.size();
    const std::size_t chunks = std::min(n_targets, 2 * ((n_targets + 2 * kMaxDecodeChunk - 1) / (2 * kMaxDecodeChunk)));
    const std::size_t chunk_size = (n_targets + chunks - 1) / chunks;
    std::vector<std::vector<TargetPrediction>> decoded(chunks);
    parallel_slices(chunks, threads_, [&](std::size_t first, std::size_t last) {
      at::init_num_threads();
      const torch::InferenceMode inference;
      for (std::size_t c = first; c < last; ++c) {
        const std::size_t begin = std::min(n_targets, c * chunk_size), n = std::min(chunk_size, n_targets - begin);
        if (n == 0) continue;
        const std::vector<std::size_t> chunk(scene.targets.begin() + static_cast<std::ptrdiff_t>(begin),
                                             scene.targets.begin() + static_cast<std::ptrdiff_t>(begin + n));
        const mtr::Output o = model_->net->decode(encoding, batch, static_cast<std::int64_t>(begin), static_cast<std::int64_t>(n));
        decoded[c] = decode_predictions(o, scene, chunk, model_->config.model);
      }
    });
    std::vector<TargetPrediction> out;
    out.reserve(scene.targets.size());
    for (auto& part : decoded) std::move(part.begin(), part.end(), std::back_inserter(out));
    for (std::size_t i = 0; i < out.size(); ++i) out[i].intents = std::move(intents[i]);
    return out;
  }

 private:
  std::shared_ptr<MtrModel::Impl> model_;
  IntentGenerator generator_;  // the caller's graph and parameters, the model's own static points
  IntentMode mode_;
  int threads_;
  MapPolylines map_;
  mutable std::mutex mutex_;
};

}  // namespace

const MtrPluginApi kApi = [] {
  MtrPluginApi api;
  api.create = [](const MtrConfig& config, StaticIntents statics, IntentMode mode) {
    return std::make_shared<MtrModel::Impl>(config, std::move(statics), mode);
  };
  api.load = &load_model;
  api.save = &save_model;
  api.config = [](const MtrModel::Impl& m) -> const MtrConfig& { return m.config; };
  api.statics = [](const MtrModel::Impl& m) -> const StaticIntents& { return m.statics; };
  api.trained_mode = [](const MtrModel::Impl& m) { return m.mode; };
  api.parameter_count = &parameter_count;
  api.predictor = [](std::shared_ptr<MtrModel::Impl> model, const IntentGenerator& generator, IntentMode mode,
                     int threads) -> std::unique_ptr<Predictor> {
    return std::make_unique<MtrPredictor>(std::move(model), generator, mode, threads);
  };
  api.train = &train_mtr_in_library;
  api.with_score_temperature = [](const MtrModel::Impl& m, const std::array<double, 3>& temperature) {
    auto copy = std::make_shared<MtrModel::Impl>(m);  // the same weights (a module holder shares them)
    copy->config.model.score_temperature = temperature;
    return copy;
  };
  return api;
}();

}  // namespace intentloop

extern "C" const intentloop::MtrPluginApi* intentloop_mtr_plugin() { return &intentloop::kApi; }
