#include "sim/eval/scored_dataset.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "bridge/womd/womd_export.hpp"
#include "bridge/womd/womd_predictions.hpp"
#include "common/progress.hpp"

namespace intentloop {
namespace {

// A scene: one run at one sample time (overlap is checked among its objects).
std::int64_t scene_of(const Dataset& ds, std::size_t sample) {
  return static_cast<std::int64_t>(ds.sample_run[sample]) * 100000000 + tick_index(ds.samples[sample].time_s);
}

// Every sample, by address, for the shared scene helpers.
std::vector<const Sample*> all_samples(const Dataset& ds) {
  std::vector<const Sample*> out;
  out.reserve(ds.samples.size());
  for (const Sample& s : ds.samples) out.push_back(&s);
  return out;
}

// One sample's per-sample numbers: errors, label, intent mode and the paper's deviation.
SampleScore score_sample(const Dataset& ds, std::size_t i, const ObjectPrediction& object, const TargetPrediction& prediction,
                         const LaneGraph& graph) {
  const Sample& s = ds.samples[i];
  SampleScore score = score_object(object);
  score.index = i;
  score.agent_id = s.agent_id;
  score.time_s = s.time_s;
  score.run = ds.sample_run[i];
  score.violation = std::string(to_string(s.violation));
  const auto& intents = prediction.intents;
  if (intents) {
    score.mode_used = std::string(to_string(intents->mode_used));
    score.fallback = intents->mode_used == intents->mode_requested ? "none" : std::string(to_string(intents->fallback));
  }
  const auto endpoint = ground_truth_endpoint(s);
  if (s.agent_class != AgentClass::vehicle || !endpoint) return score;
  // The paper's deviation: the ground-truth endpoint's distance from the road
  // graph. Dynamic and mixed predictions already expanded it; reuse theirs.
  if (intents && intents->mode_used != IntentMode::static_points) {
    score.deviation_m = road_graph_deviation_m(graph, intents->road_graph, *endpoint);
  } else if (std::isfinite(s.deviation_m)) {
    score.deviation_m = s.deviation_m;  // recorded with the sample
  } else {
    score.deviation_m = ground_truth_deviation_m(graph, s);
  }
  return score;
}

// Keeps the samples (and their runs) for which `keep(i)` holds; returns how many went.
template <class Keep>
std::size_t keep_samples_if(Dataset& ds, Keep&& keep) {
  std::vector<Sample> samples;
  std::vector<std::uint16_t> runs;
  for (std::size_t i = 0; i < ds.samples.size(); ++i) {
    if (!keep(i)) continue;
    samples.push_back(std::move(ds.samples[i]));
    runs.push_back(ds.sample_run[i]);
  }
  const std::size_t dropped = ds.samples.size() - samples.size();
  ds.samples = std::move(samples);
  ds.sample_run = std::move(runs);
  return dropped;
}

// Keeps the samples of every n-th scene, scenes counted in order of first appearance.
void keep_every_nth_scene(Dataset& ds, int n) {
  std::map<std::int64_t, std::size_t> scene_number;
  keep_samples_if(ds, [&](std::size_t i) {
    const auto [it, fresh] = scene_number.try_emplace(scene_of(ds, i), scene_number.size());
    return it->second % static_cast<std::size_t>(n) == 0;
  });
}

// Leaves out the samples whose target SUMO's own model let overlap another
// agent (samples/sumo_contact): such ground truth is not traffic. Returns how many.
std::size_t leave_out_sumo_contact(Dataset& ds) {
  return keep_samples_if(ds, [&](std::size_t i) { return !ds.samples[i].sumo_contact; });
}

// A submission's predictor for each run, made before any sample is left out (the samples fix the WOMD object ids).
std::vector<std::unique_ptr<Predictor>> submission_predictors(const Dataset& ds, const EvalOptions& options) {
  std::vector<std::unique_ptr<Predictor>> out;
  if (options.predictions.empty()) return out;
  auto submission = std::make_shared<const womd::Submission>(womd::read_submission(options.predictions));
  std::vector<womd::ObjectIds> ids = womd::object_ids(ds);
  for (std::size_t r = 0; r < ds.runs.size(); ++r) out.push_back(womd::make_submission_predictor(submission, ds.runs[r], std::move(ids[r])));
  return out;
}

}  // namespace

// Every scene through its run's predictor, all its targets in one call.
Scored predict_and_score(const Dataset& ds, const std::vector<RunContext*>& context_of_run, const EvalOptions& options) {
  Scored out;
  out.objects.resize(ds.samples.size());
  out.scores.resize(ds.samples.size());
  Progress progress("eval " + options.predictor, static_cast<double>(ds.samples.size()), options.progress);
  std::size_t done = 0;
  for (const std::vector<std::size_t>& members : scene_groups(ds)) {
    const RunContext& ctx = *context_of_run[ds.sample_run[members.front()]];
    std::vector<TargetPrediction> predictions;
    try {
      predictions = ctx.predictor->predict(scene_of_group(ds, members, ctx.net->graph));
    } catch (const std::exception& e) {
      // The predictor names itself and the scene's time; the run is ours to name.
      const DatasetRun& run = ds.runs.at(ds.sample_run[members.front()]);
      throw std::runtime_error("run " + run.scenario + " seed " + std::to_string(run.seed) + ": " + e.what());
    }
    for (std::size_t k = 0; k < members.size(); ++k) {
      const std::size_t i = members[k];
      out.objects[i] = object_of(ds.samples[i], predictions.at(k));
      out.objects[i].scene = scene_of(ds, i);
      out.scores[i] = score_sample(ds, i, out.objects[i], predictions[k], ctx.net->graph);
    }
    done += members.size();
    progress.update(static_cast<double>(done), std::to_string(done) + " samples");
  }
  progress.finish(std::to_string(ds.samples.size()) + " samples");
  // Figures: fast vehicles with a deviation, at least 5 s apart.
  for (std::size_t i = 0; i < ds.samples.size() && out.example_scenes.size() < options.example_scenes; ++i) {
    const Sample& s = ds.samples[i];
    if (s.agent_class != AgentClass::vehicle || !std::isfinite(out.scores[i].deviation_m) || s.past.states.back().speed_mps <= 4.0) continue;
    if (!out.example_scenes.empty() && s.time_s <= ds.samples[out.example_scenes.back()].time_s + 5.0) continue;
    out.example_scenes.push_back(i);
  }
  append_scene_context(all_samples(ds), [&](std::size_t i) { return scene_of(ds, i); }, out.objects);
  return out;
}

std::unique_ptr<Prepared> prepare(const std::filesystem::path& dataset_path, const EvalOptions& options) {
  auto out = std::make_unique<Prepared>();
  // With the neighbours: scenes carry them, and the overlap rate checks every agent.
  Dataset& ds = out->ds = read_dataset(dataset_path);
  std::vector<std::unique_ptr<Predictor>> submitted = submission_predictors(ds, options);
  if (options.scene_stride > 1) keep_every_nth_scene(ds, options.scene_stride);
  out->sumo_contact_left_out = options.keep_sumo_contact ? 0 : leave_out_sumo_contact(ds);
  if (ds.samples.empty()) throw std::runtime_error(dataset_path.string() + ": the dataset has no samples");
  const StaticIntents statics = options.static_intents.empty() ? default_static_intents() : load_static_intents(options.static_intents);
  for (std::size_t r = 0; r < ds.runs.size(); ++r) {
    const DatasetRun& run = ds.runs[r];
    RunContext& ctx = out->contexts[submitted.empty() ? run.net_hash : std::to_string(r)];
    if (!ctx.net) {
      // The dataset's own copy of the net: it evaluates without the scenario cache.
      ctx.net = std::make_unique<SumoNet>(
          parse_sumo_net(read_embedded_net(dataset_path, run), dataset_path.string() + ":/nets/" + run.net_hash));
      ctx.generator = std::make_unique<IntentGenerator>(ctx.net->graph, statics);
      ctx.predictor = submitted.empty() ? make_predictor(options.predictor, *ctx.generator, options.intents, options.threads)
                                        : std::move(submitted[r]);
    }
    out->context_of_run.push_back(&ctx);
  }
  return out;
}

MetricCell overall_of(const MotionMetrics& m) {
  MetricCell out;
  double* fields[] = {&out.min_ade_m, &out.min_fde_m, &out.miss_rate, &out.map, &out.soft_map, &out.overlap_rate,
                      &out.top_mode_hit_rate, &out.top_mode_confidence, &out.top_mode_ece};
  double MetricCell::*members[] = {&MetricCell::min_ade_m, &MetricCell::min_fde_m, &MetricCell::miss_rate, &MetricCell::map,
                                   &MetricCell::soft_map, &MetricCell::overlap_rate, &MetricCell::top_mode_hit_rate,
                                   &MetricCell::top_mode_confidence, &MetricCell::top_mode_ece};
  for (std::size_t f = 0; f < std::size(fields); ++f) {
    double sum = 0.0;
    int n = 0;
    for (AgentClass c : kAgentClasses) {
      const double v = m.class_mean(c).*members[f];
      if (std::isfinite(v)) {
        sum += v;
        ++n;
      }
    }
    *fields[f] = n > 0 ? sum / n : std::nan("");
  }
  // Objects: those with any valid future step (scored for minADE at 8 s).
  for (AgentClass c : kAgentClasses) out.fde_count += m.cells[static_cast<std::size_t>(c)][2].ade_count;
  return out;
}

}  // namespace intentloop
