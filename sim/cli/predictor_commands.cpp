// intentloop predictor serve: a predictor as a DDS node (bridge/dds/DDS.md);
// intentloop run: live SUMO, live predictions, scored as they come.

#include <csignal>

#include <atomic>
#include <cstdio>
#include <memory>

#include "bridge/dds/predictor_node.hpp"
#include "sim/eval/run.hpp"
#include "sim/scenario/scenario.hpp"
#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"

namespace intentloop::cli {
namespace {

std::atomic<bool> g_stop{false};

extern "C" void request_stop(int) { g_stop.store(true); }

// The DDS options `predictor serve` and `run` share.
struct DdsArgs {
  std::uint32_t domain = 0;
  std::string config, security_dir;
  bool insecure = false;
};

void add_dds_options(CLI::App* cmd, DdsArgs& a) {
  cmd->add_option("--domain", a.domain, "DDS domain id")->capture_default_str()->check(CLI::Range(0, 230));
  cmd->add_option("--dds-config", a.config, "Cyclone DDS XML configuration instead of the loopback-only one (to reach other hosts)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--dds-security", a.security_dir,
                  "Folder of DDS Security's CA, certificates, governance and permissions, made if missing (default: "
                  "$INTENTLOOP_DDS_SECURITY_DIR or ~/.local/state/intentloop/dds-security; bridge/dds/DDS.md)");
  cmd->add_flag("--dds-insecure", a.insecure,
                "Turn DDS Security off: then any host that can reach this one can join the domain, read the map and the "
                "scenes, and write predictions the ego acts on");
}

dds::DomainOptions domain_options(const DdsArgs& a, dds::Identity identity) {
  return {.domain_id = a.domain, .config_file = a.config, .security_dir = a.security_dir, .identity = identity, .insecure = a.insecure};
}

}  // namespace

void register_predictor_commands(CLI::App& app) {
  CLI::App* group = app.add_subcommand("predictor", describe("predictor"));
  group->require_subcommand(1);
  struct ServeArgs {
    std::string predictor = "intent-kinematic";
    std::string intents = "mixed";
    std::string statics;
    int threads = 1;
    DdsArgs dds;
  };
  auto certs_dir = std::make_shared<std::string>();
  CLI::App* certs = group->add_subcommand(
      "certs", "Make (if missing) and list DDS Security's files: the CA, the bridge's and the predictor's certificates and keys, "
               "the signed governance and permissions (hand the predictor's to an external predictor; bridge/dds/DDS.md)");
  certs->add_option("--dds-security", *certs_dir, "The folder (default: $INTENTLOOP_DDS_SECURITY_DIR or ~/.local/state/intentloop/dds-security)");
  certs->callback([certs_dir] {
    const dds::SecurityFiles f = dds::ensure_security_files(certs_dir->empty() ? dds::default_security_dir() : std::filesystem::path(*certs_dir));
    std::printf("%s\n  CA certificate         %s\n  bridge certificate     %s\n  bridge key             %s\n"
                "  predictor certificate  %s\n  predictor key          %s\n  governance (signed)    %s\n  permissions (signed)   %s\n",
                f.dir.c_str(), f.ca_cert().c_str(), f.cert(dds::Identity::bridge).c_str(), f.key(dds::Identity::bridge).c_str(),
                f.cert(dds::Identity::predictor).c_str(), f.key(dds::Identity::predictor).c_str(), f.governance().c_str(),
                f.permissions().c_str());
  });

  auto args = std::make_shared<ServeArgs>();
  CLI::App* serve = group->add_subcommand(
      "serve", "Answer every Scene with Predictions until SIGINT or SIGTERM; the lane graph comes from the LaneMap topic alone");
  serve->add_option("--predictor", args->predictor, kPredictorNames)->capture_default_str();
  CLI::Option* serve_intents = serve->add_option("--intents", args->intents, kIntentsHelp)->capture_default_str()->check(intents_validator());
  serve->add_option("--static", args->statics, kStaticOptionHelp);
  serve->add_option("--threads", args->threads, "Threads for the predictor: intent-kinematic splits a scene's targets over them (cv and ctra use one)")
      ->capture_default_str()->check(CLI::Range(1, 64));
  add_dds_options(serve, args->dds);
  serve->callback([args, serve_intents] {
    dds::PredictorNodeOptions options;
    options.predictor = args->predictor;
    options.intents = intents_for(args->predictor, serve_intents, args->intents);
    options.static_intents = static_intents_of(args->statics);
    options.threads = args->threads;
    options.domain = domain_options(args->dds, dds::Identity::predictor);
    std::signal(SIGINT, request_stop);
    std::signal(SIGTERM, request_stop);
    const dds::PredictorNodeStats stats = dds::serve_predictions(options, g_stop);
    std::printf("served %zu scenes on %zu maps, rejected %zu samples\n", stats.scenes, stats.maps, stats.rejected);
  });
}

void register_run_command(CLI::App& app) {
  struct RunArgs {
    std::string scenario, output, seeds, predictor = "intent-kinematic", intents = "mixed", statics, transport = "inproc";
    std::string cache = "build/cache", backend = "libsumo";
    bool spawn = false, dump = false, quiet = false;
    double tick_s = 0.1, timeout_s = 10.0, duration_s = 0.0;
    DdsArgs dds;
    int threads = 1;
  };
  auto a = std::make_shared<RunArgs>();
  CLI::App* run = app.add_subcommand("run", describe("run"));
  run->add_option("SCENARIO", a->scenario, "Scenario YAML")->required();
  run->add_option("-o,--output", a->output, "Output folder (one per seed: DIR/seed-N with several seeds)")->required();
  run->add_option("--predictor", a->predictor, kPredictorNames)->capture_default_str();
  CLI::Option* intents = run->add_option("--intents", a->intents, kIntentsHelp)->capture_default_str()->check(intents_validator());
  run->add_option("--static", a->statics, kStaticOptionHelp);
  run->add_option("--threads", a->threads, "Predictor threads (a trained model's; intent-kinematic splits the targets), in process or in the spawned node")
      ->capture_default_str()->check(CLI::Range(1, 64));
  run->add_option("--transport", a->transport, "inproc (this process) or dds (a predictor node over DDS)")
      ->capture_default_str()->check(CLI::IsMember({"inproc", "dds"}));
  run->add_flag("--spawn", a->spawn, "dds: start `intentloop predictor serve` for the run (otherwise wait for one)");
  run->add_option("--tick", a->tick_s, "Seconds between prediction ticks")->capture_default_str()->check(CLI::PositiveNumber);
  run->add_option("--timeout", a->timeout_s, "Seconds a tick's predictions may take")->capture_default_str()->check(CLI::PositiveNumber);
  run->add_option("--seeds", a->seeds, "Seeds, e.g. 1-3 (default: the scenario's)");
  run->add_option("--duration", a->duration_s, "Simulated seconds, instead of the scenario's")->check(CLI::PositiveNumber);
  add_dds_options(run, a->dds);
  run->add_option("--backend", a->backend, "libsumo or libtraci")->capture_default_str()->check(CLI::IsMember({"libsumo", "libtraci"}));
  run->add_option("--cache", a->cache, "Cache folder for compiled scenarios")->capture_default_str();
  run->add_flag("--dump", a->dump, "Also write data.h5 and predictions.h5 (eval on them gives the same numbers)");
  run->add_flag("-q,--quiet", a->quiet, "No progress bar");
  run->callback([a, intents] {
    Scenario s = load_scenario(a->scenario);
    if (a->duration_s > 0.0) {
      if (a->duration_s <= s.warmup_s) throw std::invalid_argument("--duration must be longer than the scenario's warm-up");
      s.duration_s = a->duration_s;
    }
    RunOptions o;
    o.predictor = a->predictor;
    check_predictor_name(o.predictor);
    o.intents = intents_for(o.predictor, intents, a->intents);
    o.threads = a->threads;
    o.static_intents = a->statics == "builtin" ? std::filesystem::path() : static_intents_file(a->statics);
    o.transport = a->transport == "dds" ? Transport::dds : Transport::inproc;
    o.spawn = a->spawn;
    o.intentloop_binary = std::filesystem::read_symlink("/proc/self/exe");
    o.domain = domain_options(a->dds, dds::Identity::bridge);
    o.tick_s = a->tick_s;
    o.timeout_s = a->timeout_s;
    o.dump = a->dump;
    o.session.backend = a->backend == "libtraci" ? SumoBackend::libtraci : SumoBackend::libsumo;
    o.cache_dir = a->cache;
    o.progress = !a->quiet;
    const std::vector<std::uint64_t> seeds = a->seeds.empty() ? std::vector<std::uint64_t>{s.seed} : parse_seed_list(a->seeds);
    for (std::uint64_t seed : seeds) {
      const std::filesystem::path out = seeds.size() == 1 ? std::filesystem::path(a->output)
                                                          : std::filesystem::path(a->output) / ("seed-" + std::to_string(seed));
      run_live(s, seed, o, out);
      std::printf("wrote %s/metrics.json, samples.csv, report.md%s\n", out.c_str(), a->dump ? ", data.h5, predictions.h5" : "");
    }
  });
}

}  // namespace intentloop::cli
