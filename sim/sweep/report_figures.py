"""One figure per closed-loop metric from a sweep's report.json: bars per
predictor arm, grouped by scenario and violation scale, with 95% CI whiskers;
and one per stress-event metric (by_event_<metric>.png), grouped by scenario
and event type.

    /usr/bin/python3 sim/sweep/report_figures.py REPORT.json OUT_DIR
"""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def arms_with_data(groups, arms, cells, summary):
    """The arms that have a value in at least one cell."""
    return [arm for arm in arms
            if any(g["arm"] == arm and (summary(g, cell) or {}).get("n", 0) > 0 for g in groups for cell in cells)]


def draw_bars(ax, groups, arms, colour, cells, summary):
    """Bars per arm over `cells` with 95% CI whiskers; summary(group, cell) is
    that group's {n, mean, ci95} in the cell, or None. Each arm keeps its
    colour (`colour[arm]`) from figure to figure."""
    width = 0.8 / max(1, len(arms))
    for a, arm in enumerate(arms):
        xs, means, below, above = [], [], [], []
        for c, cell in enumerate(cells):
            for g in groups:
                m = summary(g, cell) if g["arm"] == arm else None
                if m and m["n"] > 0:
                    xs.append(c + (a - (len(arms) - 1) / 2) * width)
                    means.append(m["mean"])
                    # The interval as the report clips it to the metric's range (older reports: mean ± ci95).
                    below.append(m["mean"] - m.get("lo", m["mean"] - m["ci95"]))
                    above.append(m.get("hi", m["mean"] + m["ci95"]) - m["mean"])
        ax.bar(xs, means, width, yerr=[below, above], capsize=3, label=arm, color=colour[arm])
    ax.set_xticks(range(len(cells)))


def save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(fig)


def main(report_path, out_dir):
    groups = json.load(open(report_path))
    sections = sorted({(g["scenario"], g["violations"]) for g in groups})
    arms = sorted({g["arm"] for g in groups})
    metrics = list(groups[0]["metrics"].keys())
    colour = {arm: f"C{i % 10}" for i, arm in enumerate(arms)}
    for metric in metrics:
        def summary(g, section):
            return g["metrics"][metric] if (g["scenario"], g["violations"]) == section else None
        shown = arms_with_data(groups, arms, sections, summary)
        if not shown:
            continue  # no run has it (e.g. progress without an oracle arm)
        fig, ax = plt.subplots(figsize=(max(6, 1.6 * len(sections) * len(shown) / 2), 4))
        draw_bars(ax, groups, shown, colour, sections, summary)
        ax.set_xticklabels([f"{s}\n{v}" for s, v in sections])
        ax.set_ylabel(metric)
        ax.set_title(f"{metric}: mean over seeds, 95% CI")
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))  # beside the axes, off the bars
        save(fig, os.path.join(out_dir, f"{metric}.png"))
    event_figures(groups, arms, colour, out_dir)


def event_figures(groups, arms, colour, out_dir):
    """Per event metric: bars per arm, grouped by (scenario, violations, event type)."""
    cells = sorted({(g["scenario"], g["violations"], t) for g in groups for t in g.get("events", {})})
    if not cells:
        return
    metrics = list(next(g["events"][t] for g in groups for t in g.get("events", {})).keys())
    for metric in metrics:
        def summary(g, cell):
            return g.get("events", {}).get(cell[2], {}).get(metric) if (g["scenario"], g["violations"]) == cell[:2] else None
        shown = arms_with_data(groups, arms, cells, summary)
        if not shown:
            continue
        fig, ax = plt.subplots(figsize=(max(7.5, 1.6 * len(cells) * len(shown) / 2 + 1.5), 4))
        draw_bars(ax, groups, shown, colour, cells, summary)
        ax.set_xticklabels([f"{s}\n{e}" for s, _, e in cells])
        over = "every run" if metric == "count" else "runs with the event"
        ax.set_ylabel(f"{metric}\n(mean over {over})")
        ax.set_title(f"Per stress event: {metric}, 95% CI over seeds")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
        save(fig, os.path.join(out_dir, f"by_event_{metric}.png"))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
