// `intentloop drive`: one closed-loop run of a scenario's ego.

#include <cstdio>
#include <memory>

#include "sim/cli/commands.hpp"
#include "sim/ego/drive.hpp"

namespace intentloop::cli {

void register_drive_command(CLI::App& app) {
  struct DriveArgs {
    std::string scenario, output, seeds, predictor = "intent-kinematic", intents = "mixed", statics, cache = "build/cache";
    std::string backend = "libsumo";
    double duration_s = 0.0, violation_scale = 1.0;
    bool quiet = false;
  };
  auto a = std::make_shared<DriveArgs>();
  CLI::App* drive = app.add_subcommand(
      "drive", "Closed loop: our planner drives the scenario's ego on a predictor's predictions; writes closed_loop.json and ego.csv");
  drive->add_option("SCENARIO", a->scenario, "Scenario YAML with an 'ego:' section")->required();
  drive->add_option("-o,--output", a->output, "Output folder (one per seed: DIR/seed-N with several seeds)")->required();
  drive->add_option("--predictor", a->predictor, kDrivePredictorNames)->capture_default_str();
  drive->add_option("--intents", a->intents, "static | dynamic | mixed")->capture_default_str()->check(CLI::IsMember({"static", "dynamic", "mixed"}));
  drive->add_option("--static", a->statics, kStaticOptionHelp);
  drive->add_option("--seeds", a->seeds, "Seeds, e.g. 1-3 (default: the scenario's)");
  drive->add_option("--duration", a->duration_s, "Simulated seconds, instead of the scenario's")->check(CLI::PositiveNumber);
  drive->add_option("--violation-scale", a->violation_scale, "Multiplies the scenario's violation rates (0: none)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  drive->add_option("--backend", a->backend, "libsumo or libtraci")->capture_default_str()->check(CLI::IsMember({"libsumo", "libtraci"}));
  drive->add_option("--cache", a->cache, "Cache folder for compiled scenarios")->capture_default_str();
  drive->add_flag("-q,--quiet", a->quiet, "No progress bar");
  drive->callback([a] {
    Scenario s = load_scenario(a->scenario);
    if (a->duration_s > 0.0) s.duration_s = a->duration_s;
    s.violations = scaled(s.violations, a->violation_scale);
    DriveOptions o;
    o.predictor = a->predictor;
    if (!is_reference_arm(o.predictor)) check_predictor_name(o.predictor);
    o.intents = *parse_intent_mode(a->intents);
    o.static_intents = a->statics == "builtin" ? std::filesystem::path() : static_intents_file(a->statics);
    o.session.backend = a->backend == "libtraci" ? SumoBackend::libtraci : SumoBackend::libsumo;
    o.cache_dir = a->cache;
    o.progress = !a->quiet;
    const std::vector<std::uint64_t> seeds = a->seeds.empty() ? std::vector<std::uint64_t>{s.seed} : parse_seed_list(a->seeds);
    if (seeds.size() > 1 && o.session.backend == SumoBackend::libsumo) {
      throw std::invalid_argument("drive: libsumo runs one simulation per process; pass one seed, or --backend libtraci");
    }
    for (std::uint64_t seed : seeds) {
      const std::filesystem::path out = seeds.size() == 1 ? std::filesystem::path(a->output)
                                                          : std::filesystem::path(a->output) / ("seed-" + std::to_string(seed));
      const DriveSummary r = drive_closed_loop(s, seed, o, out);
      std::printf("%s seed %llu, %s: score %.3f (progress not yet weighed), %zu at-fault collisions, min TTC %s, %zu conflict brakes "
                  "(%zu false alarms), %zu hard brakes, %.0f m driven%s\n",
                  s.name.c_str(), static_cast<unsigned long long>(seed), o.predictor.c_str(), r.score.score, r.at_fault_collisions,
                  r.min_ttc_s < 0 ? "none" : (std::to_string(r.min_ttc_s) + " s").c_str(), r.conflict_brakes, r.false_alarm_brakes,
                  r.hard_brakes, r.distance_m, r.arrived ? ", arrived" : "");
      std::printf("wrote %s/closed_loop.json, ego.csv\n", out.c_str());
    }
  });
}

}  // namespace intentloop::cli
