#pragma once
// `intentloop report`: the closed-loop runs of one or more sweep folders (or
// shards of one) merged into one comparison: per scenario, violation scale and
// predictor arm, the mean of every metric over seeds with its 95% confidence
// interval, as report.md and report.json, and a figure per metric.

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace intentloop {

struct MetricSummary {
  std::size_t n = 0;        ///< Runs with a value.
  double mean = 0.0;
  double ci95 = 0.0;        ///< Half-width: t(0.975, n − 1) · sd / √n; 0 for n < 2.
};

struct ReportGroup {
  std::string scenario, arm, violations;            ///< From the run's key.
  std::vector<std::string> seeds;
  std::map<std::string, MetricSummary> metrics;     ///< By metric name (kReportMetrics).
};

/// The metrics a report summarises, in table order.
const std::vector<std::string>& report_metrics();

/// Reads every runs/<scenario>/<arm>/violations-<x>/seed-<n>/closed_loop.json
/// under the folders. The same run in two folders must be byte-identical
/// (shards of one sweep); otherwise std::runtime_error names both files.
std::vector<ReportGroup> collect_report(const std::vector<std::filesystem::path>& sweep_dirs);

/// Writes report.md and report.json (atomically) and, with `figures`, one
/// PNG per metric (sim/sweep/report_figures.py, matplotlib) into out_dir;
/// returns the markdown table.
std::string write_report(const std::vector<ReportGroup>& groups, const std::filesystem::path& out_dir, bool figures);

}  // namespace intentloop
