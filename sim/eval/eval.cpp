#include "sim/eval/eval.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <map>
#include <random>
#include <memory>
#include <set>
#include <sstream>

#include "bridge/data/dataset.hpp"
#include "sim/eval/scored_dataset.hpp"
#include "bridge/sumo/process.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/womd/womd_export.hpp"
#include "bridge/womd/womd_predictions.hpp"
#include "common/atomic_file.hpp"
#include "sim/viz/intents_view.hpp"
#include "common/progress.hpp"
#include "predictor/model/mtr.hpp"

namespace intentloop {
namespace {

using Json = nlohmann::ordered_json;

Json cell_json(const MetricCell& c) {
  auto num = [](double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); };
  return {{"min_ade_m", num(c.min_ade_m)}, {"min_fde_m", num(c.min_fde_m)}, {"miss_rate", num(c.miss_rate)},
          {"map", num(c.map)},             {"soft_map", num(c.soft_map)},   {"overlap_rate", num(c.overlap_rate)},
          {"top_mode_hit_rate", num(c.top_mode_hit_rate)}, {"top_mode_confidence", num(c.top_mode_confidence)},
          {"top_mode_ece", num(c.top_mode_ece)}, {"objects", c.fde_count}};
}


Json metrics_json(const MotionMetrics& m) {
  Json j;
  j["overall"] = cell_json(overall_of(m));
  for (AgentClass c : kAgentClasses) {
    Json& cj = j["classes"][std::string(to_string(c))];
    MetricCell mean = m.class_mean(c);
    mean.fde_count = m.cells[static_cast<std::size_t>(c)][2].ade_count;  // objects, as in overall_of
    cj["mean"] = cell_json(mean);
    for (std::size_t h = 0; h < kHorizons.size(); ++h) {
      const MetricCell& cell = m.cells[static_cast<std::size_t>(c)][h];
      Json hj = cell_json(cell);
      for (int b = 0; b < kBucketCount; ++b) {
        if (cell.bucket_count[static_cast<std::size_t>(b)] == 0) continue;
        hj["buckets"][to_string(static_cast<TrajectoryBucket>(b))] = {{"ap", cell.bucket_ap[static_cast<std::size_t>(b)]},
                                                                      {"objects", cell.bucket_count[static_cast<std::size_t>(b)]}};
      }
      cj[std::to_string(static_cast<int>(kHorizons[h].seconds)) + "s"] = hj;
    }
  }
  return j;
}

std::string fmt(const Json& v, int digits = 3) {
  if (v.is_null()) return "–";
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v.get<double>();
  return s.str();
}

void table_row(std::ostringstream& md, const std::string& label, const Json& c) {
  md << "| " << label << " | " << fmt(c["min_ade_m"]) << " | " << fmt(c["min_fde_m"]) << " | " << fmt(c["miss_rate"])
     << " | " << fmt(c["map"]) << " | " << fmt(c["soft_map"]) << " | " << fmt(c["overlap_rate"]) << " | "
     << fmt(c.value("top_mode_ece", Json())) << " | " << c["objects"].get<std::size_t>() << " |\n";
}

constexpr const char* kTableHead =
    "| | minADE (m) | minFDE (m) | miss rate | mAP | soft mAP | overlap rate | top-mode ECE | objects |\n"
    "|---|---|---|---|---|---|---|---|---|\n";

std::string report_markdown(const Json& metrics) {
  std::ostringstream md;
  md << "# " << metrics["predictor"].get<std::string>() << " with " << metrics["intents"].get<std::string>()
     << " intention points\n\n"
     << "Dataset `" << metrics["dataset"].get<std::string>() << "`, " << metrics["samples"].get<std::size_t>()
     << " samples. WOMD metrics (top 6, 3/5/8 s; mAP buckets of the "
     << (metrics.value("buckets", "2024") == "mtr" ? "2021-2024 classifier MTR used" : "March 2024 classifier")
     << "), definitions in bridge/metrics/METRICS.md.\n\n";
  md << "## Overall\n\nMean over classes of the mean over 3, 5 and 8 s.\n\n" << kTableHead;
  table_row(md, "all", metrics["overall"]);
  md << "\n## Per class (mean over 3, 5 and 8 s)\n\n" << kTableHead;
  for (const auto& [name, c] : metrics["classes"].items()) table_row(md, name, c["mean"]);
  md << "\n## Per class and horizon\n\n" << kTableHead;
  for (const auto& [name, c] : metrics["classes"].items()) {
    for (const char* h : {"3s", "5s", "8s"}) table_row(md, name + " " + h, c[h]);
  }
  md << "\n## Per violation type\n\n" << kTableHead;
  for (const auto& [label, v] : metrics["by_violation"].items()) table_row(md, label, v["overall"]);
  md << "\n## Plots\n\n![deviation curve](deviation_curve.png)\n\n![per horizon](horizons.png)\n";
  return md.str();
}


}  // namespace

namespace {

using MapDraws = std::array<std::array<std::array<std::vector<double>, 4>, 3>, 3>;

// One resample's mAP per cell, per class and overall, aggregated by
// class_mean and overall_of as the point estimate is: cells without mAP count
// as empty.
void add_map_draws(const std::array<std::array<double, 3>, 3>& map, MapDraws& draws, std::array<std::vector<double>, 3>& class_draws,
                   std::vector<double>& overall_draws) {
  MotionMetrics m;
  for (std::size_t c = 0; c < 3; ++c) {
    for (std::size_t h = 0; h < 3; ++h) {
      m.cells[c][h].map = map[c][h];
      m.cells[c][h].mr_count = std::isnan(map[c][h]) ? 0 : 1;
      if (!std::isnan(map[c][h])) draws[c][h][3].push_back(map[c][h]);
    }
    const double class_map = m.class_mean(kAgentClasses[c]).map;
    if (!std::isnan(class_map)) class_draws[c].push_back(class_map);
  }
  const double overall = overall_of(m).map;
  if (!std::isnan(overall)) overall_draws.push_back(overall);
}

// 95% intervals of minADE, minFDE, miss rate and mAP per class and horizon,
// and of mAP per class and overall, by resampling scenes with replacement: the
// samples of a scene share traffic, so they are not independent draws.
void add_bootstrap_intervals(const std::vector<ObjectPrediction>& objects, const std::vector<SampleScore>& scores, int resamples,
                             BucketRules buckets, Json& metrics) {
  std::map<std::int64_t, std::size_t> scene_index;
  for (std::size_t i = 0; i < scores.size(); ++i) scene_index.try_emplace(objects[i].scene, scene_index.size());
  const std::size_t S = scene_index.size();
  if (S == 0) return;
  // Per scene, class, horizon and metric: sum and count.
  struct Sum { double ade = 0, fde = 0, miss = 0; int ade_n = 0, fde_n = 0, miss_n = 0; };
  std::vector<std::array<std::array<Sum, 3>, 3>> per(S);
  for (std::size_t i = 0; i < scores.size(); ++i) {
    const SampleScore& sc = scores[i];
    for (std::size_t h = 0; h < 3; ++h) {
      Sum& x = per[scene_index.at(objects[i].scene)][static_cast<std::size_t>(sc.agent_class)][h];
      if (std::isfinite(sc.min_ade_m[h])) { x.ade += sc.min_ade_m[h]; ++x.ade_n; }
      if (std::isfinite(sc.min_fde_m[h])) { x.fde += sc.min_fde_m[h]; ++x.fde_n; }
      if (sc.miss[h] >= 0) { x.miss += sc.miss[h]; ++x.miss_n; }
    }
  }
  // mAP pools its entries across scenes, so it is resampled by weighting each
  // scene with how often it was drawn; objects of no scored scene weigh 0.
  std::vector<std::uint32_t> scene_of(objects.size(), static_cast<std::uint32_t>(S));
  for (std::size_t i = 0; i < objects.size(); ++i) {
    if (const auto it = scene_index.find(objects[i].scene); it != scene_index.end()) scene_of[i] = static_cast<std::uint32_t>(it->second);
  }
  const MapResampler map_resampler(objects, scene_of, buckets);
  std::mt19937_64 rng(1);  // fixed: the same evaluation gives the same intervals
  MapDraws draws;  // [class][horizon][metric]
  std::array<std::vector<double>, 3> class_map_draws;
  std::vector<double> overall_map_draws;
  for (int r = 0; r < resamples; ++r) {
    std::array<std::array<Sum, 3>, 3> total{};
    std::vector<double> weight(S + 1, 0.0);
    for (std::size_t k = 0; k < S; ++k) {
      const std::size_t drawn = rng() % S;
      weight[drawn] += 1.0;
      const auto& s = per[drawn];
      for (std::size_t c = 0; c < 3; ++c) {
        for (std::size_t h = 0; h < 3; ++h) {
          Sum& t = total[c][h];
          t.ade += s[c][h].ade; t.ade_n += s[c][h].ade_n;
          t.fde += s[c][h].fde; t.fde_n += s[c][h].fde_n;
          t.miss += s[c][h].miss; t.miss_n += s[c][h].miss_n;
        }
      }
    }
    for (std::size_t c = 0; c < 3; ++c) {
      for (std::size_t h = 0; h < 3; ++h) {
        const Sum& t = total[c][h];
        if (t.ade_n > 0) draws[c][h][0].push_back(t.ade / t.ade_n);
        if (t.fde_n > 0) draws[c][h][1].push_back(t.fde / t.fde_n);
        if (t.miss_n > 0) draws[c][h][2].push_back(t.miss / t.miss_n);
      }
    }
    add_map_draws(map_resampler.map(weight), draws, class_map_draws, overall_map_draws);
  }
  auto interval = [](std::vector<double> v) {
    if (v.size() < 2) return Json(nullptr);
    std::sort(v.begin(), v.end());
    auto at = [&](double q) { return v[static_cast<std::size_t>(std::lround(q * static_cast<double>(v.size() - 1)))]; };
    return Json::array({at(0.025), at(0.975)});
  };
  const char* names[] = {"min_ade_m", "min_fde_m", "miss_rate", "map"};
  for (AgentClass c : kAgentClasses) {
    Json& class_json = metrics["classes"][std::string(to_string(c))];
    for (std::size_t h = 0; h < 3; ++h) {
      Json& cell = class_json[std::to_string(static_cast<int>(kHorizons[h].seconds)) + "s"];
      for (std::size_t m = 0; m < 4; ++m) cell["ci95"][names[m]] = interval(draws[static_cast<std::size_t>(c)][h][m]);
    }
    class_json["mean"]["ci95"]["map"] = interval(class_map_draws[static_cast<std::size_t>(c)]);
  }
  metrics["overall"]["ci95"]["map"] = interval(overall_map_draws);
  metrics["bootstrap"] = {{"resamples", resamples}, {"unit", "scene"}, {"scenes", S}};
}

}  // namespace

void write_eval_outputs(const EvalHeader& header, const std::vector<ObjectPrediction>& objects, const std::vector<SampleScore>& scores,
                        const std::filesystem::path& out_dir) {
  const EvalTables tables = evaluate_split(objects, scores, header.buckets);
  Json metrics;
  metrics["format"] = "intentloop-eval";
  metrics["version"] = 1;
  metrics["predictor"] = header.predictor;
  // Only the intent-following predictor uses intention points.
  metrics["intents"] = uses_intention_points(header.predictor) ? std::string(to_string(header.intents)) : std::string("none");
  metrics["dataset"] = header.dataset;
  metrics["samples"] = header.samples;
  metrics["sumo_contact_left_out"] = header.sumo_contact_left_out;
  metrics["buckets"] = to_string(header.buckets);
  const Json all = metrics_json(tables.overall);
  metrics["overall"] = all["overall"];
  metrics["classes"] = all["classes"];
  for (const auto& [label, m] : tables.by_violation) metrics["by_violation"][label] = metrics_json(m);
  if (header.bootstrap > 0) add_bootstrap_intervals(objects, scores, header.bootstrap, header.buckets, metrics);

  std::filesystem::create_directories(out_dir);
  write_file_atomically(out_dir / "metrics.json", metrics.dump(2) + "\n");
  std::ostringstream csv;
  csv << "index,agent_id,class,time_s,run,violation,deviation_m,mode_used,fallback";
  for (const char* h : {"3s", "5s", "8s"}) csv << ",min_ade_" << h << "_m,min_fde_" << h << "_m,miss_" << h;
  // mAP's inputs, so that it can be recomputed outside: the trajectory bucket
  // and the entries "score:true_positive" in score order (METRICS.md).
  for (const char* h : {"3s", "5s", "8s"}) csv << ",map_bucket_" << h << ",map_entries_" << h;
  csv << "\n" << std::setprecision(9);
  auto num = [](double v) { return std::isfinite(v) ? std::to_string(v) : std::string(); };
  for (std::size_t i = 0; i < scores.size(); ++i) {
    const SampleScore& s = scores[i];
    csv << s.index << ',' << s.agent_id << ',' << to_string(s.agent_class) << ',' << s.time_s << ',' << s.run << ','
        << s.violation << ',' << num(s.deviation_m) << ',' << s.mode_used << ',' << s.fallback;
    for (std::size_t h = 0; h < 3; ++h) {
      csv << ',' << num(s.min_ade_m[h]) << ',' << num(s.min_fde_m[h]) << ',' << (s.miss[h] < 0 ? std::string() : std::to_string(s.miss[h]));
    }
    const ObjectMapEntries map = object_map_entries(objects[i], header.buckets);
    for (std::size_t h = 0; h < 3; ++h) {
      csv << ',' << (map.bucket[h] ? to_string(*map.bucket[h]) : "") << ',';
      for (std::size_t e = 0; e < map.entries[h].size(); ++e) {
        csv << (e > 0 ? " " : "") << map.entries[h][e].score << ':' << (map.entries[h][e].true_positive ? 1 : 0);
      }
    }
    csv << '\n';
  }
  write_file_atomically(out_dir / "samples.csv", csv.str());
  write_file_atomically(out_dir / "report.md", report_markdown(metrics));
}


void run_eval(const std::filesystem::path& dataset_path, const EvalOptions& options, const std::filesystem::path& out_dir) {
  const std::unique_ptr<Prepared> prepared = prepare(dataset_path, options);
  const Dataset& ds = prepared->ds;
  const std::vector<RunContext*>& context_of_run = prepared->context_of_run;
  const std::size_t sumo_contact_left_out = prepared->sumo_contact_left_out;
  const Scored scored = predict_and_score(ds, context_of_run, options);
  const std::vector<ObjectPrediction>& objects = scored.objects;
  const std::vector<SampleScore>& scores = scored.scores;
  const std::vector<std::size_t>& scene_candidates = scored.example_scenes;
  const std::string predictor = options.predictions.empty() ? options.predictor : "predictions:" + options.predictions.front().string();
  EvalHeader header{predictor, options.intents, dataset_path.string(), ds.samples.size(), options.buckets, options.bootstrap,
                    sumo_contact_left_out};
  write_eval_outputs(header, objects, scores, out_dir);
  if (options.dump_predictions) dump_predictions(out_dir / "predictions.h5", objects);

  if (!options.plots) return;
  // Example scenes: static, dynamic and mixed points, the predictions and the ground truth.
  for (std::size_t n = 0; n < scene_candidates.size(); ++n) {
    const Sample& s = ds.samples[scene_candidates[n]];
    const RunContext& ctx = *context_of_run[ds.sample_run[scene_candidates[n]]];
    const AgentHistory history = history_of(s);
    IntentFigure fig;
    fig.agent = history.current_pose();
    fig.agent_length_m = history.length_m;
    fig.agent_width_m = history.width_m;
    for (IntentMode m : {IntentMode::static_points, IntentMode::dynamic, IntentMode::mixed}) fig.intents.push_back(ctx.generator->generate(fig.agent, m));
    fig.ground_truth = ground_truth_path(s);
    // A submission answers for its scenes only, not for an agent alone.
    if (options.predictions.empty()) {
      for (const Trajectory& t : predict_alone(*ctx.predictor, history).modes) fig.predictions.emplace_back(t.xy.begin(), t.xy.end());
    }
    render_intents(ctx.net->graph, fig, out_dir / ("scene_" + std::to_string(n + 1) + ".png"), 900);
  }
  const std::size_t window = options.deviation_window > 0 ? options.deviation_window
                                                          : std::clamp<std::size_t>(ds.samples.size() / 20, 10, 7500);
  const auto script = std::filesystem::path(INTENTLOOP_SOURCE_DIR) / "scripts/plot_eval.py";
  run_process({system_python(), script.string(), out_dir.string(), "--window", std::to_string(window)});
}

std::array<TemperatureFit, 3> calibrate_model(const std::filesystem::path& model, const std::filesystem::path& dataset,
                                              const EvalOptions& options, const std::filesystem::path& out_dir) {
  EvalOptions o = options;
  o.predictor = model.string();
  const MtrModel loaded = MtrModel::load(model);
  const std::unique_ptr<Prepared> prepared = prepare(dataset, o);
  const Scored scored = predict_and_score(prepared->ds, prepared->context_of_run, o);
  const std::vector<ObjectPrediction> samples(scored.objects.begin(),
                                              scored.objects.begin() + static_cast<std::ptrdiff_t>(scored.scores.size()));
  std::array<TemperatureFit, 3> fits;
  std::array<double, 3> temperature = loaded.config().model.score_temperature;
  for (const AgentClass c : kAgentClasses) {
    const auto i = static_cast<std::size_t>(c);
    fits[i] = fit_top_mode_temperature(samples, c);
    // The loaded model's own temperature already tempered what was fitted; the product stays in the searched range.
    temperature[i] = std::clamp(temperature[i] * fits[i].temperature, kMinTemperature, kMaxTemperature);
    fits[i].temperature = temperature[i];
  }
  std::filesystem::create_directories(out_dir);
  const MtrModel calibrated = loaded.with_score_temperature(temperature);
  calibrated.save(out_dir / kModelFileName);
  write_file_atomically(out_dir / "config.yaml", to_yaml(calibrated.config()));
  Json report = {{"model", model_file_of(model).string()}, {"dataset", dataset.string()}, {"intents", to_string(o.intents)},
                 {"horizon_s", kHorizons[2].seconds}, {"samples", scored.scores.size()}};
  for (const AgentClass c : kAgentClasses) {
    const TemperatureFit& f = fits[static_cast<std::size_t>(c)];
    report["classes"][std::string(to_string(c))] = {
        {"temperature", temperature[static_cast<std::size_t>(c)]}, {"fitted", f.fitted}, {"objects", f.objects},
        {"hit_rate", f.hit_rate}, {"confidence_before", f.confidence_before}, {"confidence_after", f.confidence_after},
        {"log_loss_before", f.log_loss_before}, {"log_loss_after", f.log_loss_after}, {"ece_before", f.ece_before},
        {"ece_after", f.ece_after}};
  }
  write_file_atomically(out_dir / "calibration.json", report.dump(2) + "\n");
  return fits;
}

void write_comparison(const std::vector<std::filesystem::path>& dirs, const std::filesystem::path& output) {
  std::vector<Json> evals;
  for (const auto& d : dirs) {
    std::ifstream in(d / "metrics.json");
    if (!in) throw std::runtime_error((d / "metrics.json").string() + ": not found (run `intentloop eval` first)");
    try {
      evals.push_back(Json::parse(in));
    } catch (const Json::parse_error& e) {
      throw std::runtime_error((d / "metrics.json").string() + ": not valid JSON: " + e.what());
    }
    if (evals.back().value("format", "") != "intentloop-eval") throw std::runtime_error((d / "metrics.json").string() + ": not an intentloop eval");
  }
  std::ostringstream md;
  md << "# Comparison\n\n";
  auto section = [&](const std::string& title, auto cell_of) {
    md << "## " << title << "\n\n| eval | minADE (m) | minFDE (m) | miss rate | mAP | soft mAP | overlap rate | objects |\n"
       << "|---|---|---|---|---|---|---|---|\n";
    for (std::size_t i = 0; i < evals.size(); ++i) {
      const Json* c = cell_of(evals[i]);
      if (c == nullptr) continue;
      table_row(md, evals[i]["predictor"].get<std::string>() + " / " + evals[i]["intents"].get<std::string>() + " (" +
                        dirs[i].filename().string() + ")",
                *c);
    }
    md << "\n";
  };
  section("Overall", [](const Json& e) { return &e["overall"]; });
  for (const char* c : {"vehicle", "cyclist", "pedestrian"}) {
    for (const char* h : {"3s", "5s", "8s"}) {
      section(std::string(c) + " " + h, [&](const Json& e) { return &e["classes"][c][h]; });
    }
  }
  // Injected violations are vehicles': their split is where intent designs differ.
  std::set<std::string> labels;
  for (const Json& e : evals) {
    if (e.contains("by_violation")) {
      for (const auto& [label, v] : e["by_violation"].items()) labels.insert(label);
    }
  }
  const bool any_violation = labels.size() > 1 || (labels.size() == 1 && !labels.contains("none"));
  if (any_violation) {
    for (const std::string& label : labels) {
      for (const char* h : {"mean", "8s"}) {
        section("vehicles labelled " + label + (std::string(h) == "mean" ? " (mean over 3, 5 and 8 s)" : " at 8 s"),
                [&](const Json& e) -> const Json* {
                  if (!e.contains("by_violation") || !e["by_violation"].contains(label)) return nullptr;
                  const Json& c = e["by_violation"][label]["classes"]["vehicle"][h];
                  return c.value("objects", 0) > 0 ? &c : nullptr;
                });
      }
    }
    const auto figure = output.parent_path() / (output.stem().string() + "_by_violation.png");
    std::vector<std::string> argv = {system_python(), (std::filesystem::path(INTENTLOOP_SOURCE_DIR) / "scripts/plot_report.py").string(),
                                     figure.string()};
    for (const auto& d : dirs) argv.push_back(d.string());
    run_process(argv);
    md << "![by violation label](" << figure.filename().string() << ")\n";
  }
  write_file_atomically(output, md.str());
}

}  // namespace intentloop
