// intentloop eval | report

#include <algorithm>
#include <cstdio>
#include <memory>

#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"
#include "sim/sweep/report.hpp"
#include "sim/eval/eval.hpp"

namespace intentloop::cli {

void register_eval_commands(CLI::App& app) {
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
  eval->add_option("--intents", a->intents, "static | dynamic | mixed (for predictors that use intention points)")
      ->capture_default_str()->check(CLI::IsMember({"static", "dynamic", "mixed"}));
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
  eval->callback([a] {
    EvalOptions o;
    o.predictor = a->predictor;
    o.intents = *parse_intent_mode(a->intents);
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

}  // namespace intentloop::cli
