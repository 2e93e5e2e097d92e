#include "sim/eval/train.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "bridge/metrics/scoring.hpp"
#include "common/allocator.hpp"
#include "common/atomic_file.hpp"

namespace intentloop {

const IntentGenerator& DatasetNets::generator(const std::filesystem::path& dataset, const DatasetRun& run) {
  Net& n = by_hash_[run.net_hash];
  if (!n.net) {
    n.net = std::make_unique<SumoNet>(parse_sumo_net(read_embedded_net(dataset, run), dataset.string() + ":/nets/" + run.net_hash));
    n.generator = std::make_unique<IntentGenerator>(n.net->graph, statics_);
  }
  return *n.generator;
}

namespace {

AgentFuture future_of(const std::array<StateRow, kFutureSteps>& states, const std::array<std::uint8_t, kFutureSteps>& valid) {
  AgentFuture f;
  for (std::size_t k = 0; k < kFutureSteps; ++k) {
    f.valid[k] = valid[k];
    f.xy[k] = {states[k].x_m, states[k].y_m};
    f.velocity[k] = {states[k].vx_mps, states[k].vy_mps};
  }
  return f;
}

TrainingScene training_scene(const Dataset& ds, const std::vector<std::size_t>& members, const IntentGenerator& generator) {
  TrainingScene ts;
  ts.generator = &generator;
  ts.scene = scene_of_group(ds, members, generator.graph());
  std::map<std::string, std::size_t> index;
  for (std::size_t a = 0; a < ts.scene.agents.size(); ++a) index[ts.scene.agents[a].id] = a;
  ts.futures.resize(ts.scene.agents.size());
  for (std::size_t i : members) {
    const Sample* s = &ds.samples[i];
    ts.futures[index.at(s->agent_id)] = future_of(s->future, s->future_valid);
    for (const Neighbour& nb : s->neighbours) ts.futures[index.at(nb.id)] = future_of(nb.future().states, nb.future().valid);
  }
  return ts;
}

// A scene's targets without those whose target SUMO's own model let overlap
// another agent (samples/sumo_contact): such ground truth is not traffic, so
// neither training nor validation learns from it (they stay in the scene as
// context, as neighbours).
std::vector<std::vector<std::size_t>> scenes_without_sumo_contact(const Dataset& ds, int stride) {
  std::vector<std::vector<std::size_t>> out;
  for (std::vector<std::size_t>& members : scene_groups(ds, stride)) {
    std::erase_if(members, [&](std::size_t i) { return ds.samples[i].sumo_contact; });
    if (!members.empty()) out.push_back(std::move(members));
  }
  return out;
}

}  // namespace

std::vector<TrainingScene> training_scenes(const std::filesystem::path& dataset, DatasetNets& nets, int stride) {
  const Dataset ds = read_dataset(dataset);
  std::vector<TrainingScene> out;
  for (const std::vector<std::size_t>& members : scenes_without_sumo_contact(ds, stride)) {
    out.push_back(training_scene(ds, members, nets.generator(dataset, ds.runs.at(ds.sample_run[members.front()]))));
  }
  return out;
}

Validator::Validator(const std::filesystem::path& dataset, DatasetNets& nets, IntentMode mode, int stride, int threads)
    : dataset_(std::make_shared<Dataset>(read_dataset(dataset))), mode_(mode), threads_(threads) {
  const Dataset& ds = *dataset_;
  for (const std::vector<std::size_t>& members : scenes_without_sumo_contact(ds, stride)) {
    scenes_.push_back(training_scene(ds, members, nets.generator(dataset, ds.runs.at(ds.sample_run[members.front()]))));
    scene_samples_.emplace_back();
    for (std::size_t i : members) {
      scene_samples_.back().push_back(&ds.samples[i]);
      samples_.push_back(&ds.samples[i]);
    }
  }
}

ValidationResult Validator::operator()(const MtrModel& model) const {
  std::map<const IntentGenerator*, std::unique_ptr<Predictor>> predictors;
  std::vector<ObjectPrediction> objects;
  std::vector<SampleScore> scores;
  for (std::size_t s = 0; s < scenes_.size(); ++s) {
    const TrainingScene& ts = scenes_[s];
    auto& predictor = predictors[ts.generator];
    if (!predictor) predictor = model.predictor(*ts.generator, mode_, threads_);
    const std::vector<TargetPrediction> predictions = predictor->predict(ts.scene);
    for (std::size_t k = 0; k < predictions.size(); ++k) {
      ObjectPrediction o = object_of(*scene_samples_[s][k], predictions[k]);
      o.scene = static_cast<std::int64_t>(s);
      SampleScore score = score_object(o);
      score.violation = std::string(to_string(scene_samples_[s][k]->violation));
      objects.push_back(std::move(o));
      scores.push_back(std::move(score));
    }
  }
  const EvalTables tables = evaluate_split(objects, scores);
  nlohmann::ordered_json j;
  double map = 0, fde = 0, mr = 0;
  int n = 0;
  for (AgentClass c : kAgentClasses) {
    const MetricCell m = tables.overall.class_mean(c);
    j[std::string(to_string(c))] = {{"min_ade_m", m.min_ade_m}, {"min_fde_m", m.min_fde_m}, {"miss_rate", m.miss_rate}, {"map", m.map},
                                    {"min_fde_8s_m", tables.overall.cells[static_cast<std::size_t>(c)][2].min_fde_m},
                                    // how far the 8 s top mode's probability can be trusted (METRICS.md), epoch by epoch
                                    {"top_mode_ece_8s", tables.overall.cells[static_cast<std::size_t>(c)][2].top_mode_ece}};
    if (!std::isfinite(m.map)) continue;
    map += m.map;
    fde += m.min_fde_m;
    mr += m.miss_rate;
    ++n;
  }
  ValidationResult v;
  v.map = n > 0 ? map / n : 0.0;
  j["overall"] = {{"map", v.map}, {"min_fde_m", n > 0 ? fde / n : NAN}, {"miss_rate", n > 0 ? mr / n : NAN}, {"objects", objects.size()}};
  char line[200];
  std::snprintf(line, sizeof line, "validation (%zu samples): mAP %.4f, minFDE %.2f m, miss rate %.3f; vehicle minFDE@8s %.2f m",
                objects.size(), v.map, n > 0 ? fde / n : NAN, n > 0 ? mr / n : NAN,
                tables.overall.cells[0][2].min_fde_m);
  v.summary = line;
  v.json = j.dump();
  return v;
}

TrainSummary run_train(const TrainCommand& cmd) {
  keep_freed_memory();
  share_one_malloc_arena();  // first, before loading starts any thread
  const MtrConfig config = [&] {
    MtrConfig c = load_mtr_config(cmd.config);
    if (cmd.seed) c.train.seed = *cmd.seed;
    return c;
  }();
  DatasetNets nets(cmd.static_intents.empty() ? default_static_intents() : load_static_intents(cmd.static_intents));
  std::vector<TrainingScene> scenes;
  std::size_t targets = 0;
  for (const auto& file : cmd.train) {
    std::vector<TrainingScene> part = training_scenes(file, nets, config.train.scene_stride);
    for (const TrainingScene& s : part) targets += s.scene.targets.size();
    std::fprintf(stderr, "train: %s: %zu scenes\n", file.c_str(), part.size());
    scenes.insert(scenes.end(), std::make_move_iterator(part.begin()), std::make_move_iterator(part.end()));
  }
  std::fprintf(stderr, "train: %zu scenes, %zu target samples, intents %s\n", scenes.size(), targets, std::string(to_string(cmd.intents)).c_str());
  std::vector<std::unique_ptr<Validator>> validators;
  for (const auto& file : cmd.validation) validators.push_back(std::make_unique<Validator>(file, nets, cmd.intents, cmd.validation_stride, cmd.threads));

  std::filesystem::create_directories(cmd.out_dir);
  write_file_atomically(cmd.out_dir / "config.yaml", to_yaml(config));
  nlohmann::ordered_json provenance;
  provenance["config"] = cmd.config.string();
  provenance["intents"] = std::string(to_string(cmd.intents));
  for (const auto& f : cmd.train) provenance["train"].push_back(f.string());
  for (const auto& f : cmd.validation) provenance["validation"].push_back(f.string());
  provenance["static_intents"] = nets.statics().provenance;
  provenance["threads"] = cmd.threads;
  provenance["scenes"] = scenes.size();
  provenance["target_samples"] = targets;
  write_file_atomically(cmd.out_dir / "training.json", provenance.dump(2) + "\n");

  TrainOptions options;
  options.config = config;
  options.intents = cmd.intents;
  options.out_dir = cmd.out_dir;
  options.threads = cmd.threads;
  options.max_minutes = cmd.max_minutes;
  options.progress = cmd.progress;
  if (!validators.empty()) {
    options.validate = [&](const MtrModel& model) {
      // Several validation sets: the mean mAP selects; each set's numbers are logged.
      ValidationResult all;
      all.json = "[";
      for (std::size_t i = 0; i < validators.size(); ++i) {
        const ValidationResult v = (*validators[i])(model);
        all.map += v.map / static_cast<double>(validators.size());
        all.summary += (i ? "; " : "") + v.summary;
        all.json += (i ? ", " : "") + v.json;
      }
      all.json += "]";
      return all;
    };
  }
  const MtrModel model(config, nets.statics(), cmd.intents);
  std::fprintf(stderr, "train: %zu parameters, %d threads\n", model.parameter_count(), cmd.threads);
  return train_mtr(scenes, model, options);
}

}  // namespace intentloop
