// intentloop predictor serve: a predictor as a DDS node (bridge/dds/DDS.md).

#include <csignal>

#include <atomic>
#include <cstdio>
#include <memory>

#include "bridge/dds/predictor_node.hpp"
#include "sim/cli/commands.hpp"

namespace intentloop::cli {
namespace {

std::atomic<bool> g_stop{false};

extern "C" void request_stop(int) { g_stop.store(true); }

}  // namespace

void register_predictor_commands(CLI::App& app) {
  CLI::App* group = app.add_subcommand("predictor", "Run a predictor as a node that other processes talk to over DDS");
  group->require_subcommand(1);
  struct ServeArgs {
    std::string predictor = "intent-kinematic";
    std::string intents = "mixed";
    std::string statics;
    int threads = 1;
    std::uint32_t domain = 0;
    std::string dds_config;
  };
  auto args = std::make_shared<ServeArgs>();
  CLI::App* serve = group->add_subcommand(
      "serve", "Answer every Scene with Predictions until SIGINT or SIGTERM; the lane graph comes from the LaneMap topic alone");
  serve->add_option("--predictor", args->predictor, kPredictorNames)->capture_default_str();
  serve->add_option("--intents", args->intents, "static | dynamic | mixed (for predictors that use intention points)")
      ->capture_default_str()->check(CLI::IsMember({"static", "dynamic", "mixed"}));
  serve->add_option("--static", args->statics, kStaticOptionHelp);
  serve->add_option("--threads", args->threads, "Threads for the predictor (the baselines use one)")
      ->capture_default_str()->check(CLI::Range(1, 64));
  serve->add_option("--domain", args->domain, "DDS domain id")->capture_default_str()->check(CLI::Range(0, 230));
  serve->add_option("--dds-config", args->dds_config,
                    "Cyclone DDS XML configuration instead of the loopback-only one (to reach other hosts)")
      ->check(CLI::ExistingFile);
  serve->callback([args] {
    dds::PredictorNodeOptions options;
    options.predictor = args->predictor;
    options.intents = *parse_intent_mode(args->intents);
    options.static_intents = static_intents_of(args->statics);
    options.domain = {.domain_id = args->domain, .config_file = args->dds_config};
    std::signal(SIGINT, request_stop);
    std::signal(SIGTERM, request_stop);
    const dds::PredictorNodeStats stats = dds::serve_predictions(options, g_stop);
    std::printf("served %zu scenes on %zu maps, rejected %zu samples\n", stats.scenes, stats.maps, stats.rejected);
  });
}

}  // namespace intentloop::cli
