#!/usr/bin/env python3
"""Plots of an `intentloop eval` folder: the paper's deviation curve (vehicle
minFDE@8s against the ground-truth endpoint's distance from the road graph, as a
moving average, with the sample count beside it) and per-horizon bars.

Usage: plot_eval.py EVAL_DIR [--window N]   (run under /usr/bin/python3)
"""
import argparse
import csv
import json
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def save(fig, path):
    tmp = path + ".tmp.%d" % os.getpid()
    fig.savefig(tmp, dpi=110, format="png", metadata={"Software": None})
    plt.close(fig)
    os.replace(tmp, path)


def deviation_curve(rows, window, out):
    pts = []
    for r in rows:
        if r["class"] != "vehicle" or not r["deviation_m"] or not r["min_fde_8s_m"]:
            continue
        pts.append((float(r["deviation_m"]), float(r["min_fde_8s_m"])))
    pts.sort()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4))
    if len(pts) >= 2:
        w = max(1, min(window, len(pts)))
        xs, ys, run = [], [], 0.0
        for i, (_, f) in enumerate(pts):
            run += f
            if i >= w:
                run -= pts[i - w][1]
            if i >= w - 1:
                xs.append(sum(p[0] for p in pts[i - w + 1:i + 1]) / w)
                ys.append(run / w)
        ax.plot(xs, ys, color="tab:blue")
        bx.hist([p[0] for p in pts], bins=40, color="tab:gray")
    ax.set_xlabel("ground-truth endpoint deviation from the road graph (m)")
    ax.set_ylabel("vehicle minFDE @ 8 s (m), moving average of %d" % window)
    ax.set_title("minFDE against road-graph deviation")
    bx.set_xlabel("deviation (m)")
    bx.set_ylabel("samples")
    bx.set_title("sample count (%d vehicle samples)" % len(pts))
    fig.tight_layout()
    save(fig, out)


def horizon_bars(metrics, out):
    classes = ["vehicle", "cyclist", "pedestrian"]
    fields = [("min_ade_m", "minADE (m)"), ("min_fde_m", "minFDE (m)"), ("miss_rate", "miss rate"), ("map", "mAP")]
    fig, axes = plt.subplots(1, len(fields), figsize=(14, 3.6))
    for ax, (key, label) in zip(axes, fields):
        for k, h in enumerate(["3s", "5s", "8s"]):
            vals = [metrics["classes"][c][h][key] for c in classes]
            vals = [v if v is not None and not math.isnan(v) else 0.0 for v in vals]
            ax.bar([i + 0.27 * (k - 1) for i in range(len(classes))], vals, width=0.27, label=h)
        ax.set_xticks(range(len(classes)))
        ax.set_xticklabels(classes)
        ax.set_title(label)
    axes[0].legend()
    fig.suptitle("%s, %s intention points" % (metrics["predictor"], metrics["intents"]))
    fig.tight_layout()
    save(fig, out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("eval_dir")
    ap.add_argument("--window", type=int, default=7500)
    a = ap.parse_args()
    with open(os.path.join(a.eval_dir, "samples.csv")) as f:
        rows = list(csv.DictReader(f))
    with open(os.path.join(a.eval_dir, "metrics.json")) as f:
        metrics = json.load(f)
    deviation_curve(rows, a.window, os.path.join(a.eval_dir, "deviation_curve.png"))
    horizon_bars(metrics, os.path.join(a.eval_dir, "horizons.png"))


if __name__ == "__main__":
    main()
