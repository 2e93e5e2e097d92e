#include "sim/sweep/sweep.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <list>
#include <memory>
#include <sstream>
#include <thread>
#include <tuple>

#include "bridge/sumo/process.hpp"
#include "common/atomic_file.hpp"
#include "predictor/python/python_plugin.hpp"
#include "predictor/intents/intent_generator.hpp"
#include "predictor/model/mtr.hpp"
#include "predictor/predictor.hpp"
#include "predictor/adaptive/adaptive.hpp"
#include "sim/ego/drive.hpp"
#include "sim/scenario/scenario.hpp"
#include "common/yaml_fields.hpp"
#include "common/read_file.hpp"
#include "common/progress.hpp"

namespace intentloop {

using Fields = YamlFields<ScenarioError>;

std::string SweepArm::label() const {
  if (model) {
    // The model's folder name; its intent mode too when that differs (a model trained with mixed points run with static ones).
    std::filesystem::path path(predictor);
    if (path.filename() == kModelFileName) path = path.parent_path();
    const std::string folder = path.filename().string();
    return "mtr-" + folder + (folder == intents ? "" : "-" + intents);
  }
  if (const auto py = python_predictor_name(predictor)) {
    // One path component: the options' values may hold slashes.
    std::string label = "py-" + std::filesystem::path(py->file).stem().string() + "-" + py->class_name;
    for (const auto& [key, value] : py->options) label += "-" + key + "=" + std::filesystem::path(value).filename().string();
    return label;
  }
  return predictor == "intent-kinematic" ? predictor + "-" + intents : predictor;
}

namespace {

std::string scale_text(double scale) {
  std::ostringstream s;
  s << scale;
  return s.str();
}

// A key as one path component (logs, failure records, temporary folders).
std::string flat(const std::string& key) {
  std::string f = key;
  std::replace(f.begin(), f.end(), '/', '~');
  return f;
}

// A predictor entry's name: a built-in one as it is, a trained model's folder
// (relative to the sweep file) as its absolute path.
SweepArm arm_of(Fields& top, const YAML::Node& at, const std::string& name, const std::filesystem::path& base) {
  if (is_reference_arm(name) || is_builtin_predictor(name)) return {name, "mixed"};
  std::optional<PythonPredictorName> py;
  try {
    py = python_predictor_name(name);
  } catch (const std::invalid_argument& e) {
    top.fail(at, std::string("'predictors': ") + e.what());
  }
  if (py) {  // py:FILE.py:CLASS[:options], the file relative to the sweep file
    const std::filesystem::path file = std::filesystem::absolute(base / py->file).lexically_normal();
    if (!std::filesystem::is_regular_file(file)) top.fail(at, "'predictors' names '" + name + "': no such Python file " + file.string());
    py->file = file.string();
    return {py->spec(), "mixed"};
  }
  const std::filesystem::path folder = std::filesystem::absolute(base / name).lexically_normal();
  if (is_adaptive_bundle(folder.string())) {
    try {
      load_adaptive_bundle(folder);  // its models must be there before any run starts
    } catch (const std::exception& e) {
      top.fail(at, "'predictors' names '" + name + "': " + e.what());
    }
    return {folder.string(), "adaptive", true};
  }
  if (!is_model_path(folder.string())) {
    top.fail(at, "'predictors' names '" + name + "' (" + kPredictorNames + ", none, oracle, expert, py:FILE.py:CLASS, or a trained model's folder: no " +
                     (folder / kModelFileName).string() + ")");
  }
  SweepArm arm{folder.string(), "mixed", true};
  try {
    arm.intents = std::string(to_string(MtrModel::load(folder).trained_mode()));  // a bare entry runs as trained
  } catch (const std::exception& e) {
    top.fail(at, "'predictors' names '" + name + "': " + e.what());
  }
  return arm;
}

std::vector<SweepArm> read_arms(Fields& top, const YAML::Node& list, const std::filesystem::path& base) {
  std::vector<SweepArm> arms;
  if (!list || !list.IsSequence() || list.size() == 0) top.fail(list ? list : YAML::Node(), "'predictors' must be a non-empty list");
  for (const auto& entry : list) {
    if (entry.IsScalar()) {
      arms.push_back(arm_of(top, entry, entry.as<std::string>(), base));
      continue;
    }
    if (!entry.IsMap() || entry.size() != 1) top.fail(entry, "a 'predictors' entry is a name, or 'name: [intent modes]'");
    const std::string name = entry.begin()->first.as<std::string>();
    const SweepArm arm = arm_of(top, entry, name, base);
    const YAML::Node modes = entry.begin()->second;
    if (!modes.IsSequence() || modes.size() == 0) top.fail(modes, "'predictors." + name + "' must list intent modes");
    for (const auto& m : modes) {
      const std::string mode = m.as<std::string>();
      if (mode != "static" && mode != "dynamic" && mode != "mixed" && mode != "adaptive") {
        top.fail(m, "'predictors." + name + "' has intent mode '" + mode + "' (static, dynamic, mixed or adaptive)");
      }
      try {
        check_predictor_intents(arm.predictor, *parse_intent_mode(mode));
      } catch (const std::invalid_argument& e) {
        top.fail(m, "'predictors." + name + "': " + e.what());
      }
      arms.push_back({arm.predictor, mode, arm.model});
    }
  }
  return arms;
}

}  // namespace

std::string SweepRun::key() const {
  return scenario + "/" + arm.label() + "/violations-" + scale_text(violation_scale) + "/seed-" + std::to_string(seed);
}

SweepSpec load_sweep(const std::filesystem::path& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::BadFile&) {
    throw ScenarioError(path.string() + ": cannot read the sweep file");
  } catch (const YAML::Exception& e) {
    throw ScenarioError(path.string() + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  SweepSpec s;
  s.source = path;
  Fields top(root, path.string(), "");
  s.name = top.get<std::string>("name", path.stem().string());
  const auto base = path.parent_path().empty() ? std::filesystem::path(".") : path.parent_path();
  const YAML::Node scenarios = top.take("scenarios");
  if (!scenarios || !scenarios.IsSequence() || scenarios.size() == 0) top.fail(root, "'scenarios' must be a non-empty list of scenario files");
  for (const auto& f : scenarios) {
    const std::filesystem::path p = base / f.as<std::string>();
    if (!std::filesystem::exists(p)) top.fail(f, "'scenarios' names " + p.string() + ", which does not exist");
    const Scenario scenario = load_scenario(p);  // its own errors name its own lines
    if (!scenario.ego) top.fail(f, "'scenarios': " + p.string() + " has no 'ego' section to drive");
    s.scenarios.push_back(p);
  }
  s.arms = read_arms(top, top.take("predictors"), base);
  // SUMO's own driver on the same ego, the reference progress is weighed against, unless the sweep says no.
  const bool expert = top.get<bool>("expert", true);
  const auto named = [&](const char* arm) {
    return std::any_of(s.arms.begin(), s.arms.end(), [&](const SweepArm& a) { return a.predictor == arm; });
  };
  if (expert && !named(kExpertPredictor)) s.arms.push_back({kExpertPredictor, "mixed"});
  if (const YAML::Node scales = top.take("violation_scales")) {
    s.violation_scales.clear();
    if (!scales.IsSequence() || scales.size() == 0) top.fail(scales, "'violation_scales' must be a non-empty list of numbers");
    for (const auto& v : scales) {
      const double x = v.as<double>();
      if (!(x >= 0.0)) top.fail(v, "'violation_scales' must be non-negative");
      s.violation_scales.push_back(x);
    }
  }
  const std::string seeds = top.get<std::string>("seeds", "1");
  try {
    s.seeds = parse_seed_list(seeds);
  } catch (const std::invalid_argument& e) {
    top.fail(root["seeds"], std::string("'seeds': ") + e.what());
  }
  s.duration_s = top.positive("duration", 0.0, true);
  top.finish();
  return s;
}

std::vector<SweepRun> expand_sweep(const SweepSpec& spec) {
  std::vector<SweepRun> runs;
  for (const auto& file : spec.scenarios) {
    const std::string name = load_scenario(file).name;
    for (const SweepArm& arm : spec.arms) {
      for (double scale : spec.violation_scales) {
        for (std::uint64_t seed : spec.seeds) runs.push_back({file, name, arm, scale, seed});
      }
    }
  }
  std::sort(runs.begin(), runs.end(), [](const SweepRun& a, const SweepRun& b) { return a.key() < b.key(); });
  for (std::size_t i = 1; i < runs.size(); ++i) {
    if (runs[i].key() == runs[i - 1].key()) throw ScenarioError(spec.source.string() + ": two runs share the key " + runs[i].key());
  }
  return runs;
}

std::pair<int, int> parse_shard(const std::string& text) {
  const auto slash = text.find('/');
  try {
    if (slash != std::string::npos) {
      const int i = std::stoi(text.substr(0, slash)), n = std::stoi(text.substr(slash + 1));
      if (n >= 1 && i >= 1 && i <= n) return {i, n};
    }
  } catch (const std::exception&) {
  }
  throw std::invalid_argument("--shard '" + text + "' is not i/N with 1 <= i <= N");
}

std::vector<SweepRun> shard_of(const std::vector<SweepRun>& runs, int index, int count) {
  std::vector<SweepRun> out;
  for (std::size_t i = static_cast<std::size_t>(index - 1); i < runs.size(); i += static_cast<std::size_t>(count)) out.push_back(runs[i]);
  return out;
}

namespace {

using Clock = std::chrono::steady_clock;

struct Running {
  SweepRun run;
  std::filesystem::path temp;
  std::unique_ptr<BackgroundProcess> process;
  Clock::time_point started;
};

std::vector<std::string> drive_command(const SweepSpec& spec, const SweepRun& r, const SweepOptions& o, const std::filesystem::path& out) {
  std::vector<std::string> argv = {o.intentloop_binary.string(), "drive", r.scenario_file.string(), "--predictor", r.arm.predictor,
                                   "--intents", r.arm.intents, "--seeds", std::to_string(r.seed), "--violation-scale",
                                   scale_text(r.violation_scale), "--cache", o.cache_dir.string(), "-q", "-o", out.string()};
  if (spec.duration_s > 0.0) argv.insert(argv.end(), {"--duration", scale_text(spec.duration_s)});
  return argv;
}

// The end of a run's log; empty if it has none.
std::string tail_of(const std::filesystem::path& file, std::size_t bytes) {
  std::string text;
  try {
    text = read_file_bytes(file);
  } catch (const std::runtime_error&) {
    return "";
  }
  return text.size() > bytes ? text.substr(text.size() - bytes) : text;
}

// "sweep NAME: 3/30 done ..., ETA": on a terminal every 0.5 s, into a log when a run starts or ends.
class ProgressLine {
 public:
  ProgressLine(std::string name, std::size_t total, bool enabled)
      : name_(std::move(name)), total_(total), line_(enabled, std::chrono::milliseconds(500)) {}
  void draw(const SweepTally& t, std::size_t running, double mean_run_s, int jobs, bool final = false) {
    const std::size_t left = total_ - t.skipped - t.done - t.failed;
    std::string eta = "?";
    if (mean_run_s > 0.0) eta = std::to_string(static_cast<long>(mean_run_s * static_cast<double>(left) / std::max(1, jobs))) + " s";
    char text[512];
    std::snprintf(text, sizeof text, "sweep %s: %zu/%zu done (%zu skipped as finished), %zu running, %zu failed, ETA %s", name_.c_str(),
                  t.done + t.skipped, total_, t.skipped, running, t.failed, final ? "-" : eta.c_str());
    const std::uint64_t news = (std::uint64_t{t.done} << 40) ^ (std::uint64_t{t.failed} << 20) ^ running;
    line_.show(text, news, final);
  }

 private:
  std::string name_;
  std::size_t total_;
  StatusLine line_;
};

// Moves a finished run into place, or records why it failed.
void settle(Running& r, int exit_code, const std::filesystem::path& out_dir, SweepTally& tally) {
  const std::string f = flat(r.run.key());
  const auto failure = out_dir / "failed" / (f + ".txt");
  const auto log = out_dir / "logs" / (f + ".err");
  if (exit_code == 0 && std::filesystem::exists(r.temp / "closed_loop.json")) {
    const auto final_dir = out_dir / "runs" / r.run.key();
    std::filesystem::create_directories(final_dir.parent_path());
    std::filesystem::rename(r.temp, final_dir);
    std::filesystem::remove(failure);
    ++tally.done;
    return;
  }
  std::filesystem::remove_all(r.temp);
  write_file_atomically(failure, "run " + r.run.key() + " failed with exit code " + std::to_string(exit_code) + ":\n" + tail_of(log, 4000));
  ++tally.failed;
}

}  // namespace

SweepTally run_sweep(const SweepSpec& spec, const std::filesystem::path& out_dir, const SweepOptions& options) {
  std::vector<SweepRun> runs = expand_sweep(spec);
  if (options.shard) runs = shard_of(runs, options.shard->first, options.shard->second);
  for (const char* sub : {"runs", "failed", "logs", "tmp"}) std::filesystem::create_directories(out_dir / sub);
  SweepTally tally;
  tally.total = runs.size();
  std::list<SweepRun> pending;
  for (const SweepRun& r : runs) {
    if (std::filesystem::exists(out_dir / "runs" / r.key() / "closed_loop.json")) ++tally.skipped;
    else pending.push_back(r);
  }
  std::list<Running> running;
  ProgressLine progress(spec.name + (options.shard ? " shard " + std::to_string(options.shard->first) + "/" +
                                                         std::to_string(options.shard->second) : ""),
                        runs.size(), options.progress);
  double finished_s = 0.0;
  while (!pending.empty() || !running.empty()) {
    while (!pending.empty() && static_cast<int>(running.size()) < std::max(1, options.jobs)) {
      const SweepRun r = pending.front();
      pending.pop_front();
      // Each attempt its own temporary folder: a killed sweep's leftovers never mix with a new attempt.
      const auto temp = out_dir / "tmp" / (flat(r.key()) + "." + std::to_string(::getpid()));
      std::filesystem::remove_all(temp);
      const auto logs = out_dir / "logs" / flat(r.key());
      running.push_back({r, temp,
                         std::make_unique<BackgroundProcess>(drive_command(spec, r, options, temp), logs.string() + ".out",
                                                             logs.string() + ".err"),
                         Clock::now()});
    }
    for (auto it = running.begin(); it != running.end();) {
      const auto code = it->process->poll();
      if (!code) {
        ++it;
        continue;
      }
      finished_s += std::chrono::duration<double>(Clock::now() - it->started).count();
      settle(*it, *code, out_dir, tally);
      it = running.erase(it);
    }
    const std::size_t finished = tally.done + tally.failed;
    progress.draw(tally, running.size(), finished > 0 ? finished_s / static_cast<double>(finished) : 0.0, options.jobs);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  progress.draw(tally, 0, 0.0, options.jobs, true);
  return tally;
}

}  // namespace intentloop

namespace intentloop {
namespace {

std::string sbatch_script(const SweepSpec& spec, const std::filesystem::path& out_dir, const SweepOptions& o, const SlurmOptions& slurm,
                          int tasks) {
  const auto abs = [](const std::filesystem::path& p) { return std::filesystem::absolute(p).lexically_normal().string(); };
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# intentloop sweep '" << spec.name << "' as a job array: task i runs shard i+1 of " << tasks << ".\n"
    << "#SBATCH --job-name=intentloop-" << spec.name << "\n"
    << "#SBATCH --array=0-" << tasks - 1 << "\n"
    << "#SBATCH --cpus-per-task=1\n"
    << "#SBATCH --output=" << abs(out_dir / "logs") << "/slurm-%A_%a.out\n";
  if (!slurm.partition.empty()) s << "#SBATCH --partition=" << slurm.partition << "\n";
  s << "set -euo pipefail\n"
    << "cd " << abs(std::filesystem::current_path()) << "\n"
    << "exec " << abs(o.intentloop_binary) << " sweep " << abs(spec.source) << " -o " << abs(out_dir)
    << " --shard $((SLURM_ARRAY_TASK_ID + 1))/" << tasks << " -j 1 --cache " << abs(o.cache_dir) << " -q\n";
  return s.str();
}

}  // namespace

std::string run_sweep_on_slurm(const SweepSpec& spec, const std::filesystem::path& out_dir, const SweepOptions& options,
                               const SlurmOptions& slurm) {
  const std::vector<SweepRun> all = expand_sweep(spec);
  const std::size_t runs = all.size();
  const int tasks = slurm.tasks > 0 ? slurm.tasks : static_cast<int>(std::min<std::size_t>(runs, 100));
  for (const char* sub : {"runs", "failed", "logs", "tmp"}) std::filesystem::create_directories(out_dir / sub);
  const auto script = out_dir / "sweep.sbatch";
  write_file_atomically(script, sbatch_script(spec, out_dir, options, slurm, tasks));
  const ProcessResult submitted = run_process({"sbatch", "--parsable", script.string()});
  std::string job = submitted.stdout_text.substr(0, submitted.stdout_text.find_first_of(";\n"));
  if (job.empty()) throw ProcessError("sbatch printed no job id for " + script.string());
  if (options.progress) std::fprintf(stderr, "sweep %s: submitted job array %s (%d tasks)\n", spec.name.c_str(), job.c_str(), tasks);
  // Polled quickly: `sbatch --wait` polls every ~10 s.
  for (;;) {
    const ProcessResult q = run_process({"squeue", "-h", "-j", job, "-o", "%i %t"}, {.check = false});
    if (q.exit_code == 0 && q.stdout_text.find_first_not_of(" \n") == std::string::npos) break;
    if (q.exit_code != 0 && q.stderr_text.find("Invalid job id") != std::string::npos) break;  // already purged
    std::this_thread::sleep_for(std::chrono::duration<double>(slurm.poll_s));
  }
  // What the tasks left: every run finished, or recorded as failed.
  std::vector<std::string> missing;
  for (const SweepRun& r : all) {
    if (!std::filesystem::exists(out_dir / "runs" / r.key() / "closed_loop.json")) missing.push_back(r.key());
  }
  if (!missing.empty()) {
    throw std::runtime_error("Slurm job " + job + " finished with " + std::to_string(missing.size()) + " of " + std::to_string(runs) +
                             " runs not done (first: " + missing.front() + "; see " + (out_dir / "failed").string() + " and " +
                             (out_dir / "logs").string() + "/slurm-" + job + "_*.out)");
  }
  return job;
}

}  // namespace intentloop
