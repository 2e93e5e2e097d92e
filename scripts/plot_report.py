#!/usr/bin/env python3
"""Bar chart of several `intentloop eval` folders, by violation label: vehicle
minFDE and miss rate at 8 s for each eval (intent mode) side by side, with the
object counts under the labels. Written for `intentloop report`.

Usage: plot_report.py OUT.png EVAL_DIR...   (run under /usr/bin/python3)
"""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    out, dirs = sys.argv[1], sys.argv[2:]
    evals = []
    for d in dirs:
        with open(os.path.join(d, "metrics.json")) as f:
            evals.append((os.path.basename(os.path.normpath(d)), json.load(f)))
    labels = sorted({v for _, e in evals for v in e.get("by_violation", {})}, key=lambda v: (v != "none", v))

    def cell(e, label):
        c = e.get("by_violation", {}).get(label, {}).get("classes", {}).get("vehicle", {}).get("8s")
        return c if c and c.get("objects", 0) else None

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    width = 0.8 / max(1, len(evals))
    for ax, key, title in ((axes[0], "min_fde_m", "vehicle minFDE at 8 s (m)"), (axes[1], "miss_rate", "vehicle miss rate at 8 s")):
        for i, (name, e) in enumerate(evals):
            xs, ys = [], []
            for j, label in enumerate(labels):
                c = cell(e, label)
                if c is not None and c.get(key) is not None:
                    xs.append(j + (i - (len(evals) - 1) / 2) * width)
                    ys.append(c[key])
            ax.bar(xs, ys, width, label="%s / %s" % (e.get("intents", ""), name))
        counts = []
        for label in labels:
            c = next((cell(e, label) for _, e in evals if cell(e, label) is not None), None)
            counts.append(c.get("objects", 0) if c else 0)
        ax.set_xticks(range(len(labels)))
        ax.set_xticklabels(["%s\n(%d)" % (l, n) for l, n in zip(labels, counts)], fontsize=8)
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("by violation label (vehicle samples at 8 s)")
    fig.tight_layout()
    tmp = out + ".tmp.%d" % os.getpid()
    fig.savefig(tmp, dpi=110, format="png", metadata={"Software": None})
    os.replace(tmp, out)


if __name__ == "__main__":
    main()
