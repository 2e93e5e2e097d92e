// `intentloop sweep` (its report: `intentloop report`, in eval_commands.cpp).

#include <cstdio>
#include <memory>

#include "bridge/sumo/process.hpp"
#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"
#include "sim/sweep/report.hpp"
#include "sim/sweep/sweep.hpp"

namespace intentloop::cli {

void register_sweep_commands(CLI::App& app) {
  struct SweepArgs {
    std::string file, output, shard, cache = "build/cache", partition;
    int jobs = 1, tasks = 0;
    bool slurm = false, quiet = false, no_report = false, replays = false;
  };
  auto a = std::make_shared<SweepArgs>();
  CLI::App* sweep = app.add_subcommand("sweep", describe("sweep"));
  sweep->add_option("SWEEP", a->file, "Sweep YAML")->required()->check(CLI::ExistingFile);
  sweep->add_option("-o,--output", a->output, "Output folder: runs/, failed/, logs/, report.md")->required();
  sweep->add_option("-j,--jobs", a->jobs, "Runs at once, one process each")->capture_default_str()->check(CLI::Range(1, 256));
  sweep->add_option("--shard", a->shard, "i/N: run only every N-th run from the i-th (a deterministic slice)");
  sweep->add_flag("--slurm", a->slurm, "Submit as a Slurm job array (one task per shard), wait, then report");
  sweep->add_option("--tasks", a->tasks, "--slurm: array tasks (default: one per run, at most 100)")->check(CLI::Range(1, 10000));
  sweep->add_option("--partition", a->partition, "--slurm: the partition (default: the cluster's)");
  sweep->add_option("--cache", a->cache, "Cache folder for compiled scenarios")->capture_default_str();
  sweep->add_flag("--no-report", a->no_report, "Do not write the report when done");
  sweep->add_flag("-q,--quiet", a->quiet, "No progress line");
  sweep->add_flag("--replays", a->replays, "Before the report, draw each arm's worst run as DIR/replays/*.mp4 (intentloop replay)");
  sweep->callback([a] {
    const SweepSpec spec = load_sweep(a->file);
    SweepOptions o;
    o.jobs = a->jobs;
    if (!a->shard.empty()) o.shard = parse_shard(a->shard);
    o.intentloop_binary = std::filesystem::read_symlink("/proc/self/exe");
    o.cache_dir = a->cache;
    o.progress = !a->quiet;
    const std::filesystem::path out(a->output);
    if (a->slurm) {
      const std::string job = run_sweep_on_slurm(spec, out, o, {.partition = a->partition, .tasks = a->tasks});
      std::printf("Slurm job %s done\n", job.c_str());
    } else {
      const SweepTally t = run_sweep(spec, out, o);
      std::printf("sweep %s: %zu runs, %zu done now, %zu finished before, %zu failed\n", spec.name.c_str(), t.total, t.done, t.skipped,
                  t.failed);
      if (t.failed > 0) throw std::runtime_error(std::to_string(t.failed) + " runs failed: see " + (out / "failed").string());
    }
    // A shard reports nothing: the report is of the whole sweep.
    if (!a->no_report && !o.shard) {
      const std::vector<ReportGroup> groups = collect_report({out});
      if (a->replays) {
        for (const ReportGroup& g : groups) {
          if (g.worst_run.empty()) continue;
          const std::filesystem::path video = worst_run_replay(out, g);
          if (std::filesystem::exists(video)) continue;  // resumed: drawn before
          if (o.progress) std::printf("replay of %s / %s: %s\n", g.scenario.c_str(), g.arm.c_str(), g.worst_run.c_str());
          run_process({o.intentloop_binary.string(), "replay", g.worst_run.string(), "-o", video.string(), "-q", "--cache", a->cache});
        }
      }
      std::printf("%s", write_report(groups, out, true).c_str());
      std::printf("wrote %s/report.md, report.json and a figure per metric\n", out.c_str());
    }
  });

}

}  // namespace intentloop::cli
