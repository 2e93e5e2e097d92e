// intentloop eval | report

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"
#include "sim/sweep/report.hpp"
#include "sim/eval/eval.hpp"
#include "sim/eval/fit_adaptive.hpp"
#include "predictor/model/mtr.hpp"

namespace intentloop::cli {
namespace {

std::string model_file_check(const std::string& path) {
  return is_model_path(path) ? std::string() : "no model file at '" + path + "'";
}

// fit-adaptive: both models on the validation data once, then every candidate tolerance.
void register_fit_adaptive_command(CLI::App& app) {
  struct FitArgs {
    std::string conforming, otherwise, dataset, output, static_file;
    int threads = 1, scene_stride = 1;
    bool quiet = false;
  };
  auto f = std::make_shared<FitArgs>();
  CLI::App* cmd = app.add_subcommand("fit-adaptive", describe("fit-adaptive"));
  cmd->add_option("--dynamic", f->conforming, "The model for targets that follow the road graph, run with dynamic points (trained dynamic)")
      ->required()->check(model_file_check);
  cmd->add_option("--otherwise", f->otherwise, "The model for the rest, run in the mode it was trained in (mixed or static)")
      ->required()->check(model_file_check);
  cmd->add_option("--val", f->dataset, "Validation dataset (.h5), not the test data")->required()->check(CLI::ExistingFile);
  cmd->add_option("-o,--output", f->output, "Folder for the bundle (adaptive.yaml, fit.json); use it as --predictor")->required();
  cmd->add_option("--static", f->static_file, kStaticOptionHelp);
  cmd->add_option("--threads", f->threads, "Predictor threads")->capture_default_str()->check(CLI::Range(1, 64));
  cmd->add_option("--scene-stride", f->scene_stride, "Use every n-th scene only")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_flag("-q,--quiet", f->quiet, "No progress bar");
  cmd->callback([f] {
    EvalOptions o;
    o.static_intents = f->static_file == "builtin" ? std::filesystem::path() : static_intents_file(f->static_file);
    o.progress = !f->quiet;
    o.threads = f->threads;
    o.scene_stride = f->scene_stride;
    o.bootstrap = 0;
    const AdaptiveFit fit = fit_adaptive(f->conforming, f->otherwise, f->dataset, o, f->output);
    std::printf("max deviation  dynamic share  mean mAP  vehicle mAP 8 s  vehicle minFDE 8 s\n");
    auto line = [](const char* label, const AdaptiveFitRow& r, const char* mark) {
      std::printf("%13s  %13.3f  %8.4f  %15.4f  %16.3f m%s\n", label, r.conforming_share, r.mean_map, r.vehicle_map_8s,
                  r.vehicle_min_fde_8s_m, mark);
    };
    for (std::size_t i = 0; i < fit.rows.size(); ++i) {
      const std::string label = std::isinf(fit.rows[i].max_deviation_m) ? "inf" : std::to_string(fit.rows[i].max_deviation_m).substr(0, 4) + " m";
      line(label.c_str(), fit.rows[i], i == fit.chosen ? "  <- chosen" : "");
    }
    line("dynamic only", fit.conforming_only, "");
    line("other only", fit.otherwise_only, "");
    std::printf("(%zu vehicle samples)\nwrote %s/adaptive.yaml, fit.json\n", fit.vehicle_samples, f->output.c_str());
  });
}

void register_eval_command(CLI::App& app) {
  struct EvalArgs {
    std::string dataset, output, predictor = "intent-kinematic", intents = "mixed", static_file;
    std::vector<std::string> predictions;
    bool dump = false, no_plots = false, quiet = false, keep_sumo_contact = false;
    std::size_t window = 0;
    std::string buckets = "2024";
    int threads = 1, scene_stride = 1, bootstrap = kBootstrapResamples;
  };
  auto a = std::make_shared<EvalArgs>();
  CLI::App* eval = app.add_subcommand("eval", describe("eval"));
  eval->add_option("DATASET", a->dataset, "Recorded dataset (.h5)")->required();
  eval->add_option("-o,--output", a->output, "Output folder")->required();
  eval->add_option("--predictor", a->predictor, "cv | ctra | intent-kinematic | a trained model (folder or model.pt) | py:FILE.py:CLASS (predictor/python/PYTHON.md)")
      ->capture_default_str()->check(predictor_validator());
  eval->add_option("--predictions", a->predictions,
                   "Score a foreign model's predictions instead: WOMD MotionChallengeSubmission files, for a dataset exported with "
                   "`export womd` or imported with `import womd` (bridge/womd/WOMD.md)")
      ->check(CLI::ExistingFile)->excludes("--predictor");
  CLI::Option* intents = eval->add_option("--intents", a->intents, kIntentsHelp)->capture_default_str()->check(intents_validator());
  eval->add_option("--static", a->static_file, kStaticOptionHelp);
  eval->add_flag("--dump-predictions", a->dump, "Also write predictions.h5 (every prediction and the ground truth)");
  eval->add_flag("--no-plots", a->no_plots, "Skip the PNG plots");
  eval->add_option("--window", a->window, "Deviation-curve moving-average window in samples (default: n/20, at most 7500)");
  eval->add_flag("-q,--quiet", a->quiet, "No progress bar");
  eval->add_option("--threads", a->threads, "Predictor threads (a trained model's torch threads; intent-kinematic's target split)")
      ->capture_default_str()->check(CLI::Range(1, 64));
  eval->add_option("--scene-stride", a->scene_stride, "Score every n-th scene (run and sample time) only")
      ->capture_default_str()->check(CLI::PositiveNumber);
  eval->add_option("--bootstrap", a->bootstrap, "Scene resamples for the 95% bootstrap intervals in metrics.json (0: none)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  eval->add_flag("--keep-sumo-contact", a->keep_sumo_contact,
                 "Also score the samples whose target SUMO's own model let overlap another agent (samples/sumo_contact; left out by default)");
  eval->add_option("--buckets", a->buckets,
                   "mAP trajectory buckets: 2024 (WOMD since March 2024) or mtr (2021-2024 rules, used by MTR's published numbers and the paper)")
      ->capture_default_str()->check(CLI::IsMember({"2024", "mtr"}));
  eval->callback([a, intents] {
    EvalOptions o;
    o.predictor = a->predictor;
    o.intents = a->predictions.empty() ? intents_for(o.predictor, intents, a->intents) : *parse_intent_mode(a->intents);
    // The library reads an empty path as the built-in prior.
    o.static_intents = a->static_file == "builtin" ? std::filesystem::path() : static_intents_file(a->static_file);
    o.dump_predictions = a->dump;
    o.plots = !a->no_plots;
    o.progress = !a->quiet;
    o.deviation_window = a->window;
    o.buckets = *bucket_rules_from_string(a->buckets);
    o.threads = a->threads;
    o.scene_stride = a->scene_stride;
    o.bootstrap = a->bootstrap;
    o.keep_sumo_contact = a->keep_sumo_contact;
    o.predictions.assign(a->predictions.begin(), a->predictions.end());
    run_eval(a->dataset, o, a->output);
    std::printf("wrote %s/metrics.json, samples.csv, report.md%s\n", a->output.c_str(), a->dump ? ", predictions.h5" : "");
  });
}

// calibrate: a temperature per class, fitted on validation data.
void register_calibrate_command(CLI::App& app) {
  struct CalibrateArgs {
    std::string model, dataset, output, intents, static_file;
    int threads = 1;
    bool quiet = false;
  };
  auto c = std::make_shared<CalibrateArgs>();
  CLI::App* calibrate = app.add_subcommand("calibrate", describe("calibrate"));
  calibrate->add_option("MODEL", c->model, "A trained model (folder or model.pt)")->required()->check(model_file_check);
  calibrate->add_option("--val", c->dataset, "Validation dataset (.h5), not the test data")->required()->check(CLI::ExistingFile);
  calibrate->add_option("-o,--output", c->output, "Folder for the calibrated model (model.pt, config.yaml, calibration.json)")->required();
  calibrate->add_option("--intents", c->intents, "static | dynamic | mixed (default: the mode the model was trained in)")
      ->check(CLI::IsMember({"static", "dynamic", "mixed"}));
  calibrate->add_option("--static", c->static_file, kStaticOptionHelp);
  calibrate->add_option("--threads", c->threads, "Predictor threads")->capture_default_str()->check(CLI::Range(1, 64));
  calibrate->add_flag("-q,--quiet", c->quiet, "No progress bar");
  calibrate->callback([c] {
    EvalOptions o;
    o.intents = c->intents.empty() ? MtrModel::load(c->model).trained_mode() : *parse_intent_mode(c->intents);
    o.static_intents = c->static_file == "builtin" ? std::filesystem::path() : static_intents_file(c->static_file);
    o.progress = !c->quiet;
    o.threads = c->threads;
    o.bootstrap = 0;
    const auto fits = calibrate_model(c->model, c->dataset, o, c->output);
    std::printf("class        objects  temperature  hit rate  confidence before -> after  ECE before -> after  log loss before -> after\n");
    for (const AgentClass k : kAgentClasses) {
      const TemperatureFit& f = fits[static_cast<std::size_t>(k)];
      std::printf("%-12s %7zu  %11.3f%s %8.3f  %17.3f -> %.3f  %10.3f -> %.3f  %15.3f -> %.3f\n", std::string(to_string(k)).c_str(),
                  f.objects, f.temperature, f.fitted ? " " : "*", f.hit_rate, f.confidence_before, f.confidence_after, f.ece_before,
                  f.ece_after, f.log_loss_before, f.log_loss_after);
    }
    std::printf("(* too few objects to fit: T stays 1; the 8 s horizon)\nwrote %s/model.pt, config.yaml, calibration.json\n",
                c->output.c_str());
  });
}

void register_report_command(CLI::App& app) {
  struct ReportArgs {
    std::vector<std::string> dirs;
    std::string output;
    bool no_figures = false;
  };
  auto r = std::make_shared<ReportArgs>();
  CLI::App* report = app.add_subcommand("report", describe("report"));
  report->add_option("DIR", r->dirs, "Eval folders, or sweep output folders (with runs/)")->required()->check(CLI::ExistingDirectory);
  report->add_option("-o,--output", r->output, "Output markdown (eval folders) or folder (sweeps)")->required();
  report->add_flag("--no-figures", r->no_figures, "Sweeps: only report.md and report.json");
  report->callback([r] {
    std::vector<std::filesystem::path> dirs(r->dirs.begin(), r->dirs.end());
    const bool sweeps = std::all_of(dirs.begin(), dirs.end(), [](const auto& d) { return std::filesystem::is_directory(d / "runs"); });
    if (sweeps) {
      std::printf("%s", write_report(collect_report(dirs), r->output, !r->no_figures).c_str());
      std::printf("wrote %s/report.md, report.json%s\n", r->output.c_str(), r->no_figures ? "" : " and a figure per metric");
      return;
    }
    write_comparison(dirs, r->output);
    std::printf("wrote %s\n", r->output.c_str());
  });
}

}  // namespace

void register_eval_commands(CLI::App& app) {
  register_eval_command(app);
  register_calibrate_command(app);
  register_fit_adaptive_command(app);
  register_report_command(app);
}

}  // namespace intentloop::cli
