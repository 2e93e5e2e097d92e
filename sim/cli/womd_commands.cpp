// `intentloop export womd`: a recording as WOMD Scenario protos (bridge/womd/WOMD.md).
#include <cstdio>
#include <memory>
#include <string>

#include "bridge/womd/womd_export.hpp"
#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"

namespace intentloop::cli {

void register_womd_commands(CLI::App& app) {
  struct ExportArgs {
    std::string dataset, output;
    womd::ExportOptions options;
    bool quiet = false;
  };
  auto a = std::make_shared<ExportArgs>();
  CLI::App* group = app.add_subcommand("export", describe("export"));
  group->require_subcommand(1);
  CLI::App* w = group->add_subcommand(
      "womd", "Every scene of a dataset as a WOMD Scenario (TFRecord files), the violation labels in labels.json (bridge/womd/WOMD.md)");
  w->add_option("DATA", a->dataset, "A recorded dataset (.h5)")->required()->check(CLI::ExistingFile);
  w->add_option("-o,--output", a->output, "Output folder: womd.tfrecord-NNNNN-of-MMMMM and labels.json")->required();
  w->add_option("--shard-size", a->options.shard_size, "Scenarios per TFRecord file")->capture_default_str()->check(CLI::PositiveNumber);
  w->add_option("--map-radius", a->options.map_radius_m, "Lanes within this many metres of a track at t are exported")
      ->capture_default_str()->check(CLI::PositiveNumber);
  w->add_flag("-q,--quiet", a->quiet, "No progress bar");
  w->callback([a] {
    a->options.progress = !a->quiet;
    const womd::ExportStats s = womd::export_womd(a->dataset, a->output, a->options);
    std::printf("wrote %s: %zu scenarios (%zu tracks, %zu to predict, %zu map features) in %zu TFRecord file%s, labels.json\n",
                a->output.c_str(), s.scenarios, s.tracks, s.targets, s.map_features, s.shards, s.shards == 1 ? "" : "s");
  });
}

}  // namespace intentloop::cli
