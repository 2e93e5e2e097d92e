#include "sim/eval/fit_adaptive.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <sstream>

#include "common/atomic_file.hpp"
#include "predictor/adaptive/adaptive.hpp"
#include "predictor/model/mtr.hpp"
#include "sim/eval/scored_dataset.hpp"

namespace intentloop {
namespace {

using Json = nlohmann::ordered_json;

// Samples answered by `a` where `use_a(i)`, else by `b`; the scene context (ground truth only) is the same in both.
Scored compose(const Scored& a, const Scored& b, const std::vector<bool>& use_a) {
  Scored out = b;
  for (std::size_t i = 0; i < use_a.size(); ++i) {
    if (!use_a[i]) continue;
    out.objects[i] = a.objects[i];
    out.scores[i] = a.scores[i];
  }
  return out;
}

AdaptiveFitRow row_of(const Scored& s, double tolerance_m, double share) {
  const MotionMetrics m = evaluate_split(s.objects, s.scores).overall;
  const MetricCell& vehicle = m.cells[static_cast<std::size_t>(AgentClass::vehicle)][2];
  return {tolerance_m, share, overall_of(m).map, vehicle.map, vehicle.min_fde_m};
}

Json row_json(const AdaptiveFitRow& r) {
  auto num = [](double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); };
  return {{"max_deviation_m", std::isinf(r.max_deviation_m) ? Json("inf") : Json(r.max_deviation_m)},
          {"conforming_share", r.conforming_share}, {"mean_map", num(r.mean_map)}, {"vehicle_map_8s", num(r.vehicle_map_8s)},
          {"vehicle_min_fde_8s_m", num(r.vehicle_min_fde_8s_m)}};
}

// Every sample's history deviation from the road graph (infinite for non-vehicles).
std::vector<double> deviations_of(const Prepared& p) {
  std::vector<double> out(p.ds.samples.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const IntentGenerator& generator = *p.context_of_run[p.ds.sample_run[i]]->generator;
    out[i] = history_road_graph_deviation_m(generator, history_of(p.ds.samples[i]));
  }
  return out;
}

// fit.json, then the bundle: `models`' paths and hashes with the chosen tolerance.
void write_fit(const AdaptiveFit& fit, AdaptiveBundle models, const std::filesystem::path& dataset, const std::filesystem::path& out_dir) {
  Json j = {{"format", "intentloop-adaptive-fit"}, {"version", 1}, {"conforming", models.conforming.string()},
            {"conforming_hash", models.conforming_hash}, {"otherwise", models.otherwise.string()}, {"otherwise_hash", models.otherwise_hash},
            {"dataset", dataset.string()}, {"vehicle_samples", fit.vehicle_samples}, {"selection", "mean_map"}};
  for (const AdaptiveFitRow& r : fit.rows) j["rows"].push_back(row_json(r));
  j["chosen"] = row_json(fit.rows[fit.chosen]);
  j["conforming_only"] = row_json(fit.conforming_only);
  j["otherwise_only"] = row_json(fit.otherwise_only);
  write_file_atomically(out_dir / "fit.json", j.dump(2) + "\n");
  models.conformity.max_deviation_m = fit.rows[fit.chosen].max_deviation_m;
  std::ostringstream note;
  note << "Adaptive intents, fitted by `intentloop fit-adaptive` on " << dataset.string() << " (fit.json): the tolerance\n"
       << "with the best validation mean mAP, " << fit.rows[fit.chosen].mean_map << ".";
  save_adaptive_bundle(models, out_dir, note.str());
}

}  // namespace

AdaptiveFit fit_adaptive(const std::filesystem::path& conforming_model, const std::filesystem::path& otherwise_model,
                         const std::filesystem::path& dataset, const EvalOptions& options, const std::filesystem::path& out_dir) {
  // Hashed before they are read: a campaign may write a new best meanwhile.
  const std::string conforming_hash = model_weights_hash(conforming_model), otherwise_hash = model_weights_hash(otherwise_model);
  const IntentMode otherwise_mode = MtrModel::load(otherwise_model).trained_mode();
  EvalOptions o = options;
  o.predictor = conforming_model.string();
  o.intents = IntentMode::dynamic;
  const std::unique_ptr<Prepared> prepared = prepare(dataset, o);
  const Scored a = predict_and_score(prepared->ds, prepared->context_of_run, o);
  o.predictor = otherwise_model.string();
  o.intents = otherwise_mode;
  for (auto& [hash, ctx] : prepared->contexts) ctx.predictor = make_predictor(o.predictor, *ctx.generator, o.intents, o.threads);
  const Scored b = predict_and_score(prepared->ds, prepared->context_of_run, o);

  const std::vector<double> deviation = deviations_of(*prepared);
  AdaptiveFit fit;
  for (const Sample& s : prepared->ds.samples) fit.vehicle_samples += s.agent_class == AgentClass::vehicle;
  for (const double tolerance : kAdaptiveTolerances_m) {
    std::vector<bool> use_a(deviation.size());
    std::size_t conforming = 0;
    for (std::size_t i = 0; i < deviation.size(); ++i) conforming += (use_a[i] = deviation_conforms(deviation[i], tolerance));
    const double share = fit.vehicle_samples > 0 ? static_cast<double>(conforming) / static_cast<double>(fit.vehicle_samples) : 0.0;
    fit.rows.push_back(row_of(compose(a, b, use_a), tolerance, share));
    if (fit.rows.back().mean_map > fit.rows[fit.chosen].mean_map) fit.chosen = fit.rows.size() - 1;
  }
  fit.conforming_only = row_of(a, std::nan(""), 1.0);
  fit.otherwise_only = row_of(b, std::nan(""), 0.0);
  std::filesystem::create_directories(out_dir);
  write_fit(fit, {conforming_model, otherwise_model, {}, conforming_hash, otherwise_hash}, dataset, out_dir);
  return fit;
}

}  // namespace intentloop
