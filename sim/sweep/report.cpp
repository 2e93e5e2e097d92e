#include "sim/sweep/report.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <iomanip>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>

#include "bridge/sumo/process.hpp"
#include "common/atomic_file.hpp"
#include "common/content_hash.hpp"
#include "sim/ego/closed_loop_metrics.hpp"
#include "sim/ego/drive.hpp"
#include "common/read_file.hpp"

namespace intentloop {
namespace {

// Student's t at 0.975 for n − 1 degrees of freedom (1 … 30), then the normal's.
double t975(std::size_t dof) {
  static const double table[] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
                                 2.201,  2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
                                 2.080,  2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042};
  return dof >= 1 && dof <= 30 ? table[dof - 1] : 1.960;
}

MetricSummary summarise(const std::vector<double>& values, bool unit) {
  MetricSummary m;
  m.n = values.size();
  if (m.n == 0) return m;
  for (double v : values) m.mean += v;
  m.mean /= static_cast<double>(m.n);
  m.lo = m.hi = m.mean;
  if (m.n < 2) return m;
  double ss = 0.0;
  for (double v : values) ss += (v - m.mean) * (v - m.mean);
  m.ci95 = t975(m.n - 1) * std::sqrt(ss / static_cast<double>(m.n - 1)) / std::sqrt(static_cast<double>(m.n));
  m.lo = std::max(0.0, m.mean - m.ci95);
  m.hi = unit ? std::min(1.0, m.mean + m.ci95) : m.mean + m.ci95;
  return m;
}

// The open-loop WOMD metrics of a run's predictions (closed_loop.json's `womd`) have this prefix.
constexpr const char* kWomdPrefix = "womd_";

bool is_womd(const std::string& metric) { return metric.rfind(kWomdPrefix, 0) == 0; }

// A metric's value in one run's closed_loop.json; NaN where it has none.
double value_of(const nlohmann::json& run, const std::string& metric) {
  if (metric == "distance_m") return run["ego"]["distance_m"].get<double>();
  if (metric == "arrived") return run["ego"]["arrived"].get<bool>() ? 1.0 : 0.0;
  if (metric.rfind(kWomdPrefix, 0) == 0) {
    const nlohmann::json& w = run.contains("womd") ? run["womd"] : nlohmann::json();
    const std::string name = metric.substr(std::string(kWomdPrefix).size());
    return w.is_object() && w.contains(name) && w[name].is_number() ? w[name].get<double>() : std::nan("");
  }
  const nlohmann::json& metrics = run["metrics"];
  if (!metrics.contains(metric)) return std::nan("");  // score and progress: from the reference run, if any
  const nlohmann::json& v = metrics[metric];
  return v.is_number() ? v.get<double>() : std::nan("");
}

std::string cell(const MetricSummary& m) {
  if (m.n == 0) return "–";
  std::ostringstream s;
  s << std::fixed << std::setprecision(std::abs(m.mean) >= 100 ? 0 : 2) << m.mean;
  if (m.n > 1) s << " [" << m.lo << ", " << m.hi << "]";
  return s.str();
}

nlohmann::json summary_json(const MetricSummary& s) {
  return {{"n", s.n}, {"mean", s.mean}, {"ci95", s.ci95}, {"lo", s.lo}, {"hi", s.hi}};
}

std::string section_of(const ReportGroup& g) { return g.scenario + ", " + g.violations; }

// A table's header: "| arm | <second> | <metric> | ... |" and its rule.
void table_header(std::ostringstream& md, const char* second, const std::vector<std::string>& metrics) {
  md << "| arm | " << second << " |";
  for (const std::string& m : metrics) md << ' ' << m << " |";
  md << "\n|---|---|";
  for (std::size_t i = 0; i < metrics.size(); ++i) md << "---|";
  md << '\n';
}

// Per scenario and violation scale, one row per arm and event type.
std::string event_tables(const std::vector<ReportGroup>& groups) {
  std::ostringstream md;
  std::string section;
  for (const ReportGroup& g : groups) {
    if (g.by_event.empty()) continue;
    const std::string here = section_of(g);
    if (here != section) {
      section = here;
      md << "\n## Per stress event: " << here << "\n\nMetrics within each event's window, over the runs in which it "
            "happened (count: over every run).\n\n";
      table_header(md, "event", event_metrics());
    }
    for (const auto& [type, by_metric] : g.by_event) {
      md << "| " << g.arm << " | " << type << " |";
      for (const std::string& m : event_metrics()) md << ' ' << cell(by_metric.at(m)) << " |";
      md << '\n';
    }
  }
  return md.str();
}

// Each arm's worst run, with its replay where `sweep --replays` made one, and the command that makes it.
std::string worst_runs(const std::vector<ReportGroup>& groups, const std::filesystem::path& out_dir) {
  std::ostringstream md;
  md << "\n## The worst run of each arm\n\nThe run with the lowest score (`score_without_progress` without a reference run); "
        "`intentloop replay RUN -o FILE.mp4` draws it (`sweep --replays` does it for every arm).\n\n"
        "| scenario | arm | violations | worst score | run | replay |\n|---|---|---|---|---|---|\n";
  for (const ReportGroup& g : groups) {
    if (g.worst_run.empty()) continue;
    const std::filesystem::path video = worst_run_replay(out_dir, g);
    const std::string shown = std::filesystem::exists(video) ? "[" + video.filename().string() + "](replays/" + video.filename().string() + ")" : "–";
    char score[32];
    std::snprintf(score, sizeof score, "%.3f", g.worst_score);
    md << "| " << g.scenario << " | " << g.arm << " | " << g.violations << " | " << score << " | `"
       << g.worst_run_key << "` | " << shown << " |\n";
  }
  return md.str();
}

}  // namespace

std::filesystem::path worst_run_replay(const std::filesystem::path& sweep_dir, const ReportGroup& g) {
  return sweep_dir / "replays" / (g.scenario + "-" + g.arm + "-" + g.violations + ".mp4");
}

bool is_unit_metric(const std::string& metric) {
  static const std::vector<std::string> unit = {"score", "progress", "score_without_progress", "ttc_within_bound", "comfort", "speed_limit",
                                                "arrived", "arrived_in_time", "womd_miss_rate", "womd_map"};
  return std::find(unit.begin(), unit.end(), metric) != unit.end();
}

const std::vector<std::string>& report_metrics() {
  static const std::vector<std::string> names = {"score", "progress", "score_without_progress", "at_fault_collisions", "collisions", "min_ttc_s", "ttc_within_bound",
                                                 "hard_brakes", "conflict_brakes", "false_alarm_brakes", "comfort", "speed_limit",
                                                 "distance_m", "arrived", "arrived_in_time", "standing_free_s", "longest_junction_standstill_s", "deadlocks",
                                                 "events", "event_at_fault_collisions",
                                                 "event_min_ttc_s", "event_hard_brakes", "womd_min_ade_m", "womd_min_fde_m",
                                                 "womd_miss_rate", "womd_map"};
  return names;
}

const std::vector<std::string>& event_metrics() {
  static const std::vector<std::string> names = {"count", "at_fault_collisions", "min_ttc_s", "hard_brakes", "conflict_brakes",
                                                 "false_alarm_brakes"};
  return names;
}

namespace {

// One run's events of each type: their count, the sums of their counts and the
// smallest TTC (absent when no window had one).
std::map<std::string, std::map<std::string, double>> events_by_type(const nlohmann::json& run) {
  std::map<std::string, std::map<std::string, double>> out;
  if (!run.contains("events")) return out;
  for (const nlohmann::json& e : run["events"]) {
    std::map<std::string, double>& m = out[e["type"].get<std::string>()];
    m["count"] += 1.0;
    for (const char* k : {"at_fault_collisions", "hard_brakes", "conflict_brakes", "false_alarm_brakes"}) m[k] += e[k].get<double>();
    if (e["min_ttc_s"].is_number()) {
      const double ttc = e["min_ttc_s"].get<double>();
      m["min_ttc_s"] = m.contains("min_ttc_s") ? std::min(m["min_ttc_s"], ttc) : ttc;
    }
  }
  return out;
}

// The ego's distance driven within its first `driven_s` seconds, from the
// run's ego.csv (one row per tick: time_s, x_m, y_m first).
double distance_within_m(const std::filesystem::path& ego_csv, double driven_s) {
  std::istringstream in(read_file_bytes(ego_csv));
  std::string line;
  if (!std::getline(in, line) || line.rfind("time_s,x_m,y_m,", 0) != 0) {
    throw std::runtime_error(ego_csv.string() + ": not an ego.csv (its header must start time_s,x_m,y_m)");
  }
  double distance_m = 0.0, t0 = 0.0, x0 = 0.0, y0 = 0.0;
  bool first = true;
  while (std::getline(in, line)) {
    double t = 0.0, x = 0.0, y = 0.0;
    char c1 = 0, c2 = 0;
    std::istringstream row(line);
    if (!(row >> t >> c1 >> x >> c2 >> y)) throw std::runtime_error(ego_csv.string() + ": unreadable row '" + line + "'");
    if (first) {
      t0 = t;
      first = false;
    } else if (t - t0 > driven_s + 1e-6) {
      break;
    } else {
      distance_m += std::hypot(x - x0, y - y0);
    }
    x0 = x;
    y0 = y;
  }
  return distance_m;
}

// nuPlan's progress of a run against the reference ego of the same scenario,
// violation scale and seed: its distance within the reference's driving time
// over the reference's distance. The reference is the expert (SUMO's own
// driver, nuPlan's expert route progress), else the oracle; empty without either.
using RunIndex = std::map<std::string, std::pair<std::filesystem::path, nlohmann::json>>;

const nlohmann::json* reference_of(const std::vector<std::string>& key, const RunIndex& runs, const char* arm) {
  const auto it = runs.find(key[0] + "/" + arm + "/" + key[2] + "/" + key[3]);
  return it == runs.end() ? nullptr : &it->second.second;
}

std::optional<double> progress_against_reference(const std::vector<std::string>& key, const std::filesystem::path& file,
                                                 const RunIndex& runs) {
  const nlohmann::json* reference = reference_of(key, runs, kExpertPredictor);
  if (!reference) reference = reference_of(key, runs, kOraclePredictor);
  if (!reference) return std::nullopt;
  const nlohmann::json& o = (*reference)["ego"];
  const double driven_s = o["driven_s"].get<double>();
  return ego_progress(distance_within_m(file.parent_path() / "ego.csv", driven_s), o["distance_m"].get<double>());
}

// The run's score parts as written by `drive`.
ClosedLoopScore parts_of(const nlohmann::json& run) {
  const nlohmann::json& m = run["metrics"];
  ClosedLoopScore p;
  p.no_at_fault_collisions = m["no_at_fault_collisions"].get<double>();
  p.drivable_area = m["drivable_area"].get<double>();
  p.driving_direction = m["driving_direction"].get<double>();
  p.ttc_within_bound = m["ttc_within_bound"].get<double>();
  p.speed_limit = m["speed_limit"].get<double>();
  p.comfort = m["comfort"].get<double>();
  return p;
}

}  // namespace

std::vector<ReportGroup> collect_report(const std::vector<std::filesystem::path>& sweep_dirs) {
  // key (scenario/arm/violations/seed) -> file; the same key twice must be the same bytes.
  std::map<std::string, std::filesystem::path> files;
  for (const auto& dir : sweep_dirs) {
    const auto runs = dir / "runs";
    if (!std::filesystem::is_directory(runs)) throw std::runtime_error(dir.string() + ": no runs/ folder (not a sweep output)");
    for (const auto& e : std::filesystem::recursive_directory_iterator(runs)) {
      if (e.path().filename() != "closed_loop.json") continue;
      const std::string key = std::filesystem::relative(e.path().parent_path(), runs).generic_string();
      const auto [it, inserted] = files.emplace(key, e.path());
      if (!inserted && read_file_bytes(it->second) != read_file_bytes(e.path())) {
        throw std::runtime_error("run " + key + " differs between " + it->second.string() + " and " + e.path().string());
      }
    }
  }
  std::map<std::string, ReportGroup> groups;
  std::map<std::string, std::pair<std::filesystem::path, nlohmann::json>> runs;
  for (const auto& [key, file] : files) runs[key] = {file, nlohmann::json::parse(read_file_bytes(file))};
  std::map<std::string, std::map<std::string, std::vector<double>>> values;
  // group -> runs' events by type (one entry per run, empty where none happened)
  std::map<std::string, std::vector<std::map<std::string, std::map<std::string, double>>>> run_events;
  for (const auto& [key, entry] : runs) {
    const auto& [file, run] = entry;
    std::vector<std::string> parts;
    for (const auto& p : std::filesystem::path(key)) parts.push_back(p.string());
    if (parts.size() != 4) throw std::runtime_error(file.string() + ": not at runs/<scenario>/<arm>/<violations>/<seed>/");
    const std::string group_key = parts[0] + "/" + parts[1] + "/" + parts[2];
    ReportGroup& g = groups[group_key];
    g.scenario = parts[0];
    g.arm = parts[1];
    g.violations = parts[2];
    g.seeds.push_back(parts[3]);
    for (const std::string& m : report_metrics()) {
      const double v = value_of(run, m);
      if (!std::isnan(v)) values[group_key][m].push_back(v);
    }
    // Arrived within arrival_time_factor x the expert's driving time (when the expert arrived).
    if (const nlohmann::json* expert = reference_of(parts, runs, kExpertPredictor); expert && (*expert)["ego"]["arrived"].get<bool>()) {
      const double limit_s = ClosedLoopThresholds{}.arrival_time_factor * (*expert)["ego"]["driven_s"].get<double>();
      values[group_key]["arrived_in_time"].push_back(run["ego"]["arrived"].get<bool>() && run["ego"]["driven_s"].get<double>() <= limit_s ? 1.0 : 0.0);
    }
    double score = value_of(run, "score_without_progress");
    if (const auto progress = progress_against_reference(parts, file, runs)) {
      values[group_key]["progress"].push_back(*progress);
      score = with_progress(parts_of(run), *progress).score;
      values[group_key]["score"].push_back(score);
    }
    if (!std::isnan(score) && (score < g.worst_score || (score == g.worst_score && "runs/" + key < g.worst_run_key))) {
      g.worst_score = score;
      g.worst_run = file.parent_path();
      g.worst_run_key = "runs/" + key;
    }
    run_events[group_key].push_back(events_by_type(run));
  }
  std::vector<ReportGroup> out;
  for (auto& [k, g] : groups) {
    for (const std::string& m : report_metrics()) g.metrics[m] = summarise(values[k][m], is_unit_metric(m));
    std::set<std::string> types;
    for (const auto& run : run_events[k]) {
      for (const auto& [type, m] : run) types.insert(type);
    }
    for (const std::string& type : types) {
      for (const std::string& metric : event_metrics()) {
        std::vector<double> v;
        for (const auto& run : run_events[k]) {
          const auto it = run.find(type);
          if (it == run.end()) {
            if (metric == "count") v.push_back(0.0);
          } else if (it->second.contains(metric)) {
            v.push_back(it->second.at(metric));
          }
        }
        g.by_event[type][metric] = summarise(v, false);
      }
    }
    out.push_back(std::move(g));
  }
  return out;
}

namespace {

// One table row per arm of the section: its seeds and the metrics' cells.
void arm_rows(std::ostringstream& md, const std::vector<const ReportGroup*>& arms, const std::vector<std::string>& metrics) {
  table_header(md, "seeds", metrics);
  for (const ReportGroup* g : arms) {
    md << "| " << g->arm << " | " << g->seeds.size() << " |";
    for (const std::string& m : metrics) md << ' ' << cell(g->metrics.at(m)) << " |";
    md << '\n';
  }
}

// Per scenario and violation scale: the closed-loop table, then the open-loop
// WOMD metrics of the same predictions.
std::string metric_tables(const std::vector<ReportGroup>& groups) {
  std::vector<std::string> closed_loop, open_loop;
  for (const std::string& m : report_metrics()) (is_womd(m) ? open_loop : closed_loop).push_back(m);
  std::map<std::string, std::vector<const ReportGroup*>> sections;  // groups come sorted by scenario, arm, violations
  std::vector<std::string> order;
  for (const ReportGroup& g : groups) {
    if (!sections.contains(section_of(g))) order.push_back(section_of(g));
    sections[section_of(g)].push_back(&g);
  }
  std::ostringstream md;
  for (const std::string& here : order) {
    md << "\n## " << here << "\n\n";
    arm_rows(md, sections[here], closed_loop);
    md << "\nThe open-loop WOMD metrics of the same predictions, scored against what followed in the run (`womd/` of each "
          "run; mean over classes of the mean over 3, 5 and 8 s):\n\n";
    arm_rows(md, sections[here], open_loop);
  }
  return md.str();
}

nlohmann::json report_json(const std::vector<ReportGroup>& groups) {
  nlohmann::json j = nlohmann::json::array();
  for (const ReportGroup& g : groups) {
    nlohmann::json metrics;
    for (const std::string& m : report_metrics()) metrics[m] = summary_json(g.metrics.at(m));
    nlohmann::json events = nlohmann::json::object();
    for (const auto& [type, by_metric] : g.by_event) {
      for (const auto& [metric, s] : by_metric) events[type][metric] = summary_json(s);
    }
    j.push_back({{"scenario", g.scenario}, {"arm", g.arm}, {"violations", g.violations}, {"seeds", g.seeds}, {"metrics", metrics},
                 {"events", events}});
  }
  return j;
}

}  // namespace

std::string write_report(const std::vector<ReportGroup>& groups, const std::filesystem::path& out_dir, bool figures) {
  std::filesystem::create_directories(out_dir);
  std::ostringstream md;
  md << "# Closed-loop comparison\n\nMeans over seeds [the 95% confidence interval (Student's t), clipped to the metric's range]. `score` is nuPlan's "
        "closed-loop score with `progress`: the distance driven within the expert's driving time over the expert's (SUMO's own "
        "driver on the same ego; the oracle ego where a sweep has no expert), same scenario, violation scale and seed (– without "
        "either); `arrived_in_time`: arrived within 1.5 × the expert's driving time; `score_without_progress` counts progress as 1 "
        "(sim/ego/EGO.md).\n";
  md << metric_tables(groups) << event_tables(groups) << worst_runs(groups, out_dir);
  write_file_atomically(out_dir / "report.md", md.str());
  write_file_atomically(out_dir / "report.json", report_json(groups).dump(1) + "\n");
  if (figures && !groups.empty()) {
    const auto script = std::filesystem::path(INTENTLOOP_SOURCE_DIR) / "sim/sweep/report_figures.py";
    run_process({system_python(), script.string(), (out_dir / "report.json").string(), out_dir.string()});
  }
  return md.str();
}

}  // namespace intentloop
