// intentloop demo: the quick start's open-loop job (sim/demo/demo.hpp).

#include <memory>

#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"
#include "sim/demo/demo.hpp"

namespace intentloop::cli {

void register_demo_command(CLI::App& app) {
  struct DemoArgs {
    std::string scenario = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_small.yaml";
    std::string out_dir = "out/demo";
    std::string cache_dir = "build/cache";
    std::string model = std::string(INTENTLOOP_SOURCE_DIR) + "/results/models/mixed";
  };
  auto args = std::make_shared<DemoArgs>();
  CLI::App* demo = app.add_subcommand("demo", describe("demo"));
  demo->add_option("--scenario", args->scenario, "Scenario file")->capture_default_str();
  demo->add_option("-o,--out", args->out_dir, "Output folder")->capture_default_str();
  demo->add_option("--cache", args->cache_dir, "Cache folder for compiled scenarios")->capture_default_str();
  demo->add_option("--model", args->model, "Trained model whose six modes the figures draw ('none': no predictions)")->capture_default_str();
  demo->callback([args] {
    run_demo({.scenario = args->scenario,
              .out_dir = args->out_dir,
              .cache_dir = args->cache_dir,
              .model = args->model,
              .static_intents = shipped_static_intents_file()});
  });
}

}  // namespace intentloop::cli
