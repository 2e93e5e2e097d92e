#include <cstdio>

#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"
#include "sim/eval/train.hpp"

namespace intentloop::cli {

void register_train_command(CLI::App& app) {
  struct Args {
    std::string config = std::string(INTENTLOOP_SOURCE_DIR) + "/predictor/configs/default.yaml", intents = "mixed", static_file, output;
    std::vector<std::string> train, validation;
    int threads = 2, validation_stride = 5;
    std::int64_t seed = -1;
    double minutes = 0.0;
    bool quiet = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("train", describe("train"));
  cmd->add_option("--config", a->config, "Model and training config (predictor/configs/*.yaml)")->capture_default_str()->check(CLI::ExistingFile);
  cmd->add_option("--intents", a->intents, "Intention points the decoder is queried with: static | dynamic | mixed")
      ->capture_default_str()->check(CLI::IsMember({"static", "dynamic", "mixed"}));
  cmd->add_option("--train", a->train, "Training datasets (.h5)")->required()->expected(1, -1)->check(CLI::ExistingFile);
  cmd->add_option("--val", a->validation, "Validation datasets (.h5), scored each epoch; the best mAP is kept")->expected(1, -1)->check(CLI::ExistingFile);
  cmd->add_option("--val-stride", a->validation_stride, "Score every n-th validation scene")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--static", a->static_file, kStaticOptionHelp);
  cmd->add_option("-o,--output", a->output, "Output folder: model.pt (best), last.pt, checkpoint.pt, train_log.jsonl")->required();
  cmd->add_option("--threads", a->threads,
                  "Threads: with two or more, two network replicas split each step's encoder rows and targets (predictor/model/MODEL.md)")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  cmd->add_option("--seed", a->seed, "Training seed: initial weights and scene order (default: the config's train.seed)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--minutes", a->minutes, "Stop after the epoch that passes this many minutes (default: run every epoch)");
  cmd->add_flag("-q,--quiet", a->quiet, "No per-step progress");
  cmd->callback([a] {
    TrainCommand c;
    c.config = a->config;
    if (a->seed >= 0) c.seed = static_cast<std::uint64_t>(a->seed);
    c.intents = *parse_intent_mode(a->intents);
    for (const auto& f : a->train) c.train.emplace_back(f);
    for (const auto& f : a->validation) c.validation.emplace_back(f);
    c.static_intents = a->static_file == "builtin" ? std::filesystem::path() : static_intents_file(a->static_file);
    c.out_dir = a->output;
    c.threads = a->threads;
    c.max_minutes = a->minutes;
    c.validation_stride = a->validation_stride;
    c.progress = !a->quiet;
    const TrainSummary s = run_train(c);
    std::printf("trained %d epochs%s: best epoch %d (mAP %.4f), %.0f target samples/s; %s/model.pt\n", s.epochs_done,
                s.resumed ? " (resumed)" : "", s.best_epoch, s.best_map, s.target_samples_per_s, a->output.c_str());
  });
}

}  // namespace intentloop::cli
