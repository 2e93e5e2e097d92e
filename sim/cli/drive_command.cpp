// `intentloop drive`: one closed-loop run of a scenario's ego.

#include <unistd.h>

#include <cstdio>
#include <memory>

#include <nlohmann/json.hpp>

#include "common/content_hash.hpp"

#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"
#include "sim/ego/drive.hpp"
#include "common/read_file.hpp"

namespace intentloop::cli {

namespace {

// `intentloop replay RUN_DIR -o FILE`: the run driven again from what its
// closed_loop.json records (same seed, same bytes), drawn frame by frame.
void register_replay_command(CLI::App& app) {
  struct ReplayArgs {
    std::string run_dir, output, cache = "build/cache";
    bool quiet = false;
  };
  auto a = std::make_shared<ReplayArgs>();
  CLI::App* replay = app.add_subcommand("replay", describe("replay"));
  replay->add_option("RUN_DIR", a->run_dir, "A run's folder (closed_loop.json), from drive or a sweep's runs/")->required();
  replay->add_option("-o,--output", a->output, "The video: .mp4 or .gif")->required();
  replay->add_option("--cache", a->cache, "Cache folder for compiled scenarios")->capture_default_str();
  replay->add_flag("-q,--quiet", a->quiet, "No progress bar");
  replay->callback([a] {
    const std::filesystem::path run = std::filesystem::path(a->run_dir) / "closed_loop.json";
    const std::string recorded = read_file_bytes(run);
    const nlohmann::json j = nlohmann::json::parse(recorded);
    Scenario s = load_scenario(j.at("scenario_file").get<std::string>());
    const double duration_s = j.value("duration_override_s", -1.0);
    if (duration_s > 0.0) s.duration_s = duration_s;
    s.violations = scaled(s.violations, j.value("violation_scale", 1.0));
    DriveOptions o;
    o.predictor = j.at("predictor").get<std::string>();
    o.intents = *parse_intent_mode(j.at("intents").get<std::string>());
    o.static_intents = j.value("static_intents", std::string());
    o.cache_dir = a->cache;
    o.progress = !a->quiet;
    o.violation_scale = j.value("violation_scale", 1.0);
    o.duration_override_s = duration_s;
    const std::filesystem::path out(a->output);
    const std::filesystem::path scratch = std::filesystem::temp_directory_path() / ("intentloop-replay-" + std::to_string(getpid()));
    o.replay = scratch / ("replay" + out.extension().string());
    drive_closed_loop(s, j.at("seed").get<std::uint64_t>(), o, scratch);
    // The run must come out as it was, or the video shows another one.
    const bool same = read_file_bytes(scratch / "closed_loop.json") == recorded;
    if (same) {
      if (out.has_parent_path()) std::filesystem::create_directories(out.parent_path());
      std::filesystem::copy_file(o.replay, out.string() + ".partial", std::filesystem::copy_options::overwrite_existing);
      std::filesystem::rename(out.string() + ".partial", out);
    }
    std::filesystem::remove_all(scratch);
    if (!same) throw std::runtime_error(run.string() + ": driven again, the run came out differently (another build or inputs?); no video written");
    std::printf("wrote %s\n", out.c_str());
  });
}

}  // namespace

void register_drive_command(CLI::App& app) {
  struct DriveArgs {
    std::string scenario, output, seeds, predictor = "intent-kinematic", intents = "mixed", statics, cache = "build/cache";
    std::string backend = "libsumo";
    double duration_s = 0.0, violation_scale = 1.0;
    bool quiet = false, replay = false;
  };
  auto a = std::make_shared<DriveArgs>();
  CLI::App* drive = app.add_subcommand("drive", describe("drive"));
  drive->add_option("SCENARIO", a->scenario, "Scenario YAML with an 'ego:' section")->required();
  drive->add_option("-o,--output", a->output, "Output folder (one per seed: DIR/seed-N with several seeds)")->required();
  drive->add_option("--predictor", a->predictor, kDrivePredictorNames)->capture_default_str();
  CLI::Option* intents = drive->add_option("--intents", a->intents, kIntentsHelp)->capture_default_str()->check(intents_validator());
  drive->add_option("--static", a->statics, kStaticOptionHelp);
  drive->add_option("--seeds", a->seeds, "Seeds, e.g. 1-3 (default: the scenario's)");
  drive->add_option("--duration", a->duration_s, "Simulated seconds, instead of the scenario's")->check(CLI::PositiveNumber);
  drive->add_option("--violation-scale", a->violation_scale, "Multiplies the scenario's violation rates (0: none)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  drive->add_option("--backend", a->backend, "libsumo or libtraci")->capture_default_str()->check(CLI::IsMember({"libsumo", "libtraci"}));
  drive->add_option("--cache", a->cache, "Cache folder for compiled scenarios")->capture_default_str();
  drive->add_flag("-q,--quiet", a->quiet, "No progress bar");
  drive->add_flag("--replay", a->replay, "Also write each run as a video, DIR/replay.mp4 (sim/ego/EGO.md)");
  drive->callback([a, intents] {
    Scenario s = load_scenario(a->scenario);
    if (a->duration_s > 0.0) s.duration_s = a->duration_s;
    s.violations = scaled(s.violations, a->violation_scale);
    DriveOptions o;
    o.predictor = a->predictor;
    if (!is_reference_arm(o.predictor)) check_predictor_name(o.predictor);
    o.intents = is_reference_arm(o.predictor) ? *parse_intent_mode(a->intents) : intents_for(o.predictor, intents, a->intents);
    o.static_intents = a->statics == "builtin" ? std::filesystem::path() : static_intents_file(a->statics);
    o.session.backend = a->backend == "libtraci" ? SumoBackend::libtraci : SumoBackend::libsumo;
    o.cache_dir = a->cache;
    o.progress = !a->quiet;
    o.violation_scale = a->violation_scale;
    o.duration_override_s = a->duration_s > 0.0 ? a->duration_s : -1.0;
    const std::vector<std::uint64_t> seeds = a->seeds.empty() ? std::vector<std::uint64_t>{s.seed} : parse_seed_list(a->seeds);
    if (seeds.size() > 1 && o.session.backend == SumoBackend::libsumo) {
      throw std::invalid_argument("drive: libsumo runs one simulation per process; pass one seed, or --backend libtraci");
    }
    for (std::uint64_t seed : seeds) {
      const std::filesystem::path out = seeds.size() == 1 ? std::filesystem::path(a->output)
                                                          : std::filesystem::path(a->output) / ("seed-" + std::to_string(seed));
      if (a->replay) o.replay = out / "replay.mp4";
      const DriveSummary r = drive_closed_loop(s, seed, o, out);
      std::printf("%s seed %llu, %s: score %.3f (progress not yet weighed), %zu at-fault collisions, min TTC %s, %zu conflict brakes "
                  "(%zu false alarms), %zu hard brakes, %.0f m driven%s\n",
                  s.name.c_str(), static_cast<unsigned long long>(seed), o.predictor.c_str(), r.score.score, r.at_fault_collisions,
                  r.min_ttc_s < 0 ? "none" : (std::to_string(r.min_ttc_s) + " s").c_str(), r.conflict_brakes, r.false_alarm_brakes,
                  r.hard_brakes, r.distance_m, r.arrived ? ", arrived" : "");
      std::printf("wrote %s/closed_loop.json, ego.csv%s\n", out.c_str(), a->replay ? ", replay.mp4" : "");
    }
  });
  register_replay_command(app);
}

}  // namespace intentloop::cli
