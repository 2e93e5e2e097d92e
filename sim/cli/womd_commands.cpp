// `intentloop export womd` and `import womd`: our datasets as WOMD Scenario protos and back (bridge/womd/WOMD.md).
#include <cstdio>
#include <memory>
#include <string>

#include "bridge/womd/womd_export.hpp"
#include "bridge/womd/womd_import.hpp"
#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"

namespace intentloop::cli {

void register_womd_import(CLI::App& app);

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
  w->add_option("--threads", a->options.threads, "Scenes built at once (the same bytes for any number)")->capture_default_str()->check(CLI::Range(1, 64));
  w->add_flag("-q,--quiet", a->quiet, "No progress bar");
  w->callback([a] {
    a->options.progress = !a->quiet;
    const womd::ExportStats s = womd::export_womd(a->dataset, a->output, a->options);
    std::printf("wrote %s: %zu scenarios (%zu tracks, %zu to predict, %zu map features) in %zu TFRecord file%s, labels.json\n",
                a->output.c_str(), s.scenarios, s.tracks, s.targets, s.map_features, s.shards, s.shards == 1 ? "" : "s");
  });
  register_womd_import(app);
}

void register_womd_import(CLI::App& app) {
  struct ImportArgs {
    std::vector<std::string> files;
    std::string output, labels;
    womd::ImportOptions options;
    bool quiet = false, no_labels = false;
  };
  auto a = std::make_shared<ImportArgs>();
  CLI::App* group = app.add_subcommand("import", describe("import"));
  group->require_subcommand(1);
  CLI::App* w = group->add_subcommand(
      "womd", "WOMD Scenario protos (TFRecord files) as a dataset that eval, train and every predictor read (bridge/womd/WOMD.md)");
  w->add_option("FILES", a->files, "TFRecord files of waymo.open_dataset.Scenario records")->required()->check(CLI::ExistingFile);
  w->add_option("-o,--output", a->output, "The dataset to write (.h5)")->required();
  w->add_option("--labels", a->labels, "labels.json of an `export womd` (default: the one beside the first file, if any)")->check(CLI::ExistingFile);
  w->add_flag("--no-labels", a->no_labels, "Ignore any labels.json: import as foreign WOMD data")->excludes("--labels");
  w->add_option("--neighbour-radius", a->options.neighbour_radius_m, "A sample's neighbours: agents within this many metres of its target at t")
      ->capture_default_str()->check(CLI::PositiveNumber);
  w->add_flag("-q,--quiet", a->quiet, "No progress bar");
  w->callback([a] {
    a->options.progress = !a->quiet;
    a->options.use_labels = !a->no_labels;
    if (!a->labels.empty()) a->options.labels = a->labels;
    const std::vector<std::filesystem::path> files(a->files.begin(), a->files.end());
    const womd::ImportStats s = womd::import_womd(files, a->output, a->options);
    std::printf("wrote %s: %zu scenarios as %zu run%s, %zu samples, %zu lanes%s\n", a->output.c_str(), s.scenarios, s.runs,
                s.runs == 1 ? "" : "s", s.samples, s.lanes, s.labels.empty() ? " (no labels)" : (", labels from " + s.labels.string()).c_str());
  });
}

}  // namespace intentloop::cli
