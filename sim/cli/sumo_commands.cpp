// intentloop scenario build | record | dataset info

#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "bridge/data/dataset.hpp"
#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"
#include "sim/record/record.hpp"
#include "sim/scenario/scenario.hpp"

namespace intentloop::cli {

namespace {

struct RecordArgs {
  std::string file;
  std::string output;
  std::string seeds;
  std::string backend = "libsumo";
  std::string cache = "build/cache";
  bool gui = false;
  bool quiet = false;
  double duration_s = 0.0;
  int jobs = 1;
};

// record -j N: each seed in a child `intentloop record`, then merged.
void record_in_processes(const RecordArgs& rec, const Scenario& s, const RecordOptions& options) {
  const std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
  record_seeds_in_parallel(s, options, rec.output, rec.jobs, [&](std::uint64_t seed, const std::filesystem::path& out) {
    std::vector<std::string> argv = {self, "record", rec.file, "--seeds", std::to_string(seed), "-o", out.string(),
                                     "--cache", rec.cache, "--backend", rec.backend, "-q"};
    if (rec.duration_s > 0.0) {
      std::ostringstream d;
      d << std::setprecision(17) << rec.duration_s;
      argv.insert(argv.end(), {"--duration", d.str()});
    }
    return argv;
  });
  const DatasetSummary sum = summarize_dataset(rec.output);
  std::printf("wrote %s: %zu samples (vehicle %zu, cyclist %zu, pedestrian %zu) from %zu seeds in %d processes\n", rec.output.c_str(),
              sum.samples, sum.samples_by_class[0], sum.samples_by_class[1], sum.samples_by_class[2], sum.seeds.size(), rec.jobs);
}

void record(const RecordArgs& rec) {
  Scenario s = load_scenario(rec.file);
  if (rec.duration_s > 0.0) {
    if (rec.duration_s <= s.warmup_s) throw std::invalid_argument("--duration must be longer than the scenario's warm-up");
    s.duration_s = rec.duration_s;
  }
  RecordOptions options;
  if (!rec.seeds.empty()) options.seeds = parse_seed_list(rec.seeds);
  options.session.backend = rec.backend == "libtraci" || rec.gui ? SumoBackend::libtraci : SumoBackend::libsumo;
  options.session.gui = rec.gui;
  if (rec.gui) options.session.extra_args = {"--start", "--quit-on-end"};
  options.cache_dir = rec.cache;
  options.progress = !rec.quiet;
  // libsumo keeps one simulation per process: a second seed in the same
  // process crashes SUMO 1.15 once vehicles were moved (remote-control state
  // survives the close). So several seeds on libsumo always run as children.
  const bool several = options.seeds.size() > 1;
  if (several && !rec.gui && (rec.jobs > 1 || options.session.backend == SumoBackend::libsumo)) {
    record_in_processes(rec, s, options);
    return;
  }
  const RecordStats stats = record_dataset(s, options, rec.output);
  std::printf("wrote %s: %zu samples (vehicle %zu, cyclist %zu, pedestrian %zu)\n", rec.output.c_str(), stats.samples,
              stats.samples_by_class[0], stats.samples_by_class[1], stats.samples_by_class[2]);
  for (const auto& [type, n] : stats.events_by_type) std::printf("%s events (agent-steps): %zu\n", type.c_str(), n);
  for (const auto& [type, n] : stats.violations_by_type) std::printf("injected %s: %zu\n", type.c_str(), n);
  for (const auto& [type, n] : stats.samples_by_violation) std::printf("samples labelled %s: %zu\n", type.c_str(), n);
  if (stats.violations_by_type.contains("red_light")) {
    std::printf("red-light runs that did not enter the junction on red: %zu\n", stats.red_light_misses);
  }
  std::printf("time: SUMO + TraCI %.1f s; samples and HDF5 %.1f s, on their own thread; waiting for them %.1f s\n",
              stats.simulate_s, stats.samples_s, stats.write_s);
}

// `dataset info --json`: the keys in the order README.md lists them.
nlohmann::ordered_json dataset_info_json(const DatasetSummary& s) {
  nlohmann::ordered_json j;
  j["samples"] = s.samples;
  j["samples_by_class"] = {{"vehicle", s.samples_by_class[0]}, {"cyclist", s.samples_by_class[1]},
                           {"pedestrian", s.samples_by_class[2]}};
  j["seeds"] = s.seeds;
  j["scenario_hashes"] = nlohmann::ordered_json::array();
  j["runs"] = nlohmann::ordered_json::array();
  for (const auto& r : s.runs) {
    if (std::find(j["scenario_hashes"].begin(), j["scenario_hashes"].end(), r.scenario_hash) == j["scenario_hashes"].end()) {
      j["scenario_hashes"].push_back(r.scenario_hash);
    }
    j["runs"].push_back({{"scenario", r.scenario}, {"hash", r.scenario_hash}, {"seed", r.seed}, {"net_file", r.net_file},
                         {"net_hash", r.net_hash}});
  }
  j["events_by_type"] = s.events_by_type;
  j["collisions_by_cause"] = nlohmann::ordered_json::object();
  for (const char* cause : {"violation", "sumo"}) {
    const auto it = s.collisions_by_cause.find(cause);
    j["collisions_by_cause"][cause] = it == s.collisions_by_cause.end() ? 0 : it->second;
  }
  j["samples_with_sumo_contact"] = s.samples_with_sumo_contact;
  j["samples_by_violation"] = nlohmann::ordered_json::object();
  j["violations_by_type"] = nlohmann::ordered_json::object();
  for (int v = 0; v < kViolationTypeCount; ++v) {
    const std::string name(to_string(static_cast<ViolationType>(v)));
    j["samples_by_violation"][name] = s.samples_by_violation[static_cast<std::size_t>(v)];
    if (v > 0) j["violations_by_type"][name] = s.violations_by_type[static_cast<std::size_t>(v)];
  }
  j["samples_by_phase"] = nlohmann::ordered_json::object();
  for (int p = 0; p < kViolationPhaseCount; ++p) {
    j["samples_by_phase"][std::string(to_string(static_cast<ViolationPhase>(p)))] = s.samples_by_phase[static_cast<std::size_t>(p)];
  }
  j["schema_version"] = s.schema_version;
  return j;
}

void print_dataset_info(const std::string& file, const DatasetSummary& s, const nlohmann::ordered_json& j) {
  std::printf("%s (schema %d)\n  samples %zu: vehicle %zu, cyclist %zu, pedestrian %zu\n  runs %zu\n", file.c_str(),
              s.schema_version, s.samples, s.samples_by_class[0], s.samples_by_class[1], s.samples_by_class[2], s.runs.size());
  std::printf("  samples by violation:");
  for (int v = 0; v < kViolationTypeCount; ++v) {
    std::printf(" %s %zu", std::string(to_string(static_cast<ViolationType>(v))).c_str(), s.samples_by_violation[static_cast<std::size_t>(v)]);
  }
  std::printf("\n  samples by violation phase:");
  for (int p = 0; p < kViolationPhaseCount; ++p) {
    std::printf(" %s %zu", std::string(to_string(static_cast<ViolationPhase>(p))).c_str(), s.samples_by_phase[static_cast<std::size_t>(p)]);
  }
  std::printf("\n  collision events: %zu with an injected violator, %zu SUMO's own (%zu samples flagged sumo_contact)\n",
              j["collisions_by_cause"]["violation"].get<std::size_t>(), j["collisions_by_cause"]["sumo"].get<std::size_t>(),
              s.samples_with_sumo_contact);
  for (const auto& r : s.runs) {
    std::printf("    %s seed %llu hash %s\n", r.scenario.c_str(), static_cast<unsigned long long>(r.seed), r.scenario_hash.c_str());
  }
}

void add_scenario_command(CLI::App& app) {
  CLI::App* scenario = app.add_subcommand("scenario", describe("scenario"));
  scenario->require_subcommand(1);
  struct BuildArgs {
    std::string file;
    std::string cache = "build/cache";
    std::string seeds;
  };
  auto build_args = std::make_shared<BuildArgs>();
  CLI::App* build = scenario->add_subcommand("build", "Compile a scenario into a content-hashed cache folder (net, routes, sumocfg)");
  build->add_option("FILE", build_args->file, "Scenario YAML")->required();
  build->add_option("--cache", build_args->cache, "Cache folder")->capture_default_str();
  build->add_option("--seeds", build_args->seeds, "Seeds to build, e.g. 1-10 (default: the scenario's seed)");
  build->callback([build_args] {
    const Scenario s = load_scenario(build_args->file);
    const auto seeds = build_args->seeds.empty() ? std::vector<std::uint64_t>{s.seed} : parse_seed_list(build_args->seeds);
    for (std::uint64_t seed : seeds) {
      const CompiledScenario c = build_scenario(s, seed, build_args->cache);
      std::printf("%s seed %llu  hash %s\n  net     %s\n  sumocfg %s\n", c.name.c_str(),
                  static_cast<unsigned long long>(seed), c.hash.c_str(), c.net_file.c_str(), c.sumocfg.c_str());
    }
  });
}

void add_record_command(CLI::App& app) {
  auto rec = std::make_shared<RecordArgs>();
  CLI::App* cmd = app.add_subcommand("record", describe("record"));
  cmd->add_option("FILE", rec->file, "Scenario YAML")->required();
  cmd->add_option("-o,--output", rec->output, "Output dataset (.h5)")->required();
  cmd->add_option("--seeds", rec->seeds, "Seeds, e.g. 1-10 or 1,3,5 (default: the scenario's seed)");
  cmd->add_option("--backend", rec->backend, "libsumo (embedded) or libtraci (SUMO over TCP)")
      ->capture_default_str()->check(CLI::IsMember({"libsumo", "libtraci"}));
  cmd->add_option("--cache", rec->cache, "Cache folder for compiled scenarios")->capture_default_str();
  cmd->add_flag("--gui", rec->gui, "Run sumo-gui for a person to watch (uses libtraci)");
  cmd->add_flag("-q,--quiet", rec->quiet, "No progress bar");
  cmd->add_option("--duration", rec->duration_s, "Simulated seconds, instead of the scenario's duration")->check(CLI::PositiveNumber);
  cmd->add_option("-j,--jobs", rec->jobs,
                  "Seeds recorded at once, one process each, merged into the same file a serial recording gives")
      ->default_val(1)->check(CLI::Range(1, 256));
  cmd->callback([rec] { record(*rec); });
}

void add_dataset_command(CLI::App& app) {
  CLI::App* dataset = app.add_subcommand("dataset", describe("dataset"));
  dataset->require_subcommand(1);
  struct InfoArgs {
    std::string file;
    bool json = false;
  };
  auto info_args = std::make_shared<InfoArgs>();
  CLI::App* info = dataset->add_subcommand("info", "Sample counts, seeds and scenario hashes of a dataset");
  info->add_option("FILE", info_args->file, "Dataset (.h5)")->required();
  info->add_flag("--json", info_args->json, "Print JSON");
  info->callback([info_args] {
    const DatasetSummary s = summarize_dataset(info_args->file);
    const nlohmann::ordered_json j = dataset_info_json(s);
    if (info_args->json) {
      std::cout << j.dump(2) << '\n';
      return;
    }
    print_dataset_info(info_args->file, s, j);
  });
}

}  // namespace

void register_sumo_commands(CLI::App& app) {
  add_scenario_command(app);
  add_record_command(app);
  add_dataset_command(app);
}

}  // namespace intentloop::cli
