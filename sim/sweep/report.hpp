#pragma once
// `intentloop report`: the closed-loop runs of one or more sweep folders (or
// shards of one) merged into one comparison: per scenario, violation scale and
// predictor arm, the mean of every metric over seeds with its 95% confidence
// interval, the same per stress-event type, as report.md and report.json, and
// a figure per metric (per event metric: arm x event type).

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace intentloop {

struct MetricSummary {
  std::size_t n = 0;        ///< Runs with a value.
  double mean = 0.0;
  double ci95 = 0.0;        ///< Half-width: t(0.975, n − 1) · sd / √n; 0 for n < 2.
  /// mean ± ci95 clipped to the metric's range (every metric is at least 0;
  /// rates and scores at most 1), as the report shows it.
  double lo = 0.0, hi = 0.0;
};

/// Whether a report metric is a rate or score in [0, 1] (else it is a count, a time or a distance, at least 0).
bool is_unit_metric(const std::string& metric);

struct ReportGroup {
  std::string scenario, arm, violations;            ///< From the run's key.
  std::vector<std::string> seeds;
  std::map<std::string, MetricSummary> metrics;     ///< By metric name (kReportMetrics).
  /// By stress-event type (cut_in, ...), then event_metrics(): over the runs in
  /// which that event happened (`count` over every run).
  std::map<std::string, std::map<std::string, MetricSummary>> by_event;
  /// The run with the lowest score (score_without_progress without a
  /// reference run): its folder and that score; a replay shows what went wrong.
  std::filesystem::path worst_run;
  std::string worst_run_key;  ///< The same run as runs/<scenario>/<arm>/<violations>/<seed>, whichever sweep folder holds it.
  double worst_score = 2.0;
};

/// Where the sweep's replays go (`sweep --replays`): DIR/replays/<scenario>-<arm>-<violations>.mp4.
std::filesystem::path worst_run_replay(const std::filesystem::path& sweep_dir, const ReportGroup& g);

/// The metrics a report summarises, in table order.
const std::vector<std::string>& report_metrics();
/// The per-event-type metrics: how many events of the type a run had, and
/// within their windows the at-fault collisions, the smallest TTC, the hard
/// brakes, the conflict brakes and the false alarms among them.
const std::vector<std::string>& event_metrics();

/// Reads every runs/<scenario>/<arm>/violations-<x>/seed-<n>/closed_loop.json
/// under the folders. The same run in two folders must be byte-identical
/// (shards of one sweep); otherwise std::runtime_error names both files.
std::vector<ReportGroup> collect_report(const std::vector<std::filesystem::path>& sweep_dirs);

/// Writes report.md and report.json (atomically) and, with `figures`, one
/// PNG per metric (sim/sweep/report_figures.py, matplotlib) into out_dir;
/// returns the markdown table.
std::string write_report(const std::vector<ReportGroup>& groups, const std::filesystem::path& out_dir, bool figures);

}  // namespace intentloop
