#!/usr/bin/env python3
"""Independent cross-check of mAP: recomputes it with numpy from an eval's
samples.csv (its map_bucket_<h> and map_entries_<h> columns) and compares with
metrics.json, per class and horizon and overall, to 1e-6. Then resamples scenes
(run and sample time) as eval does, 1000 times with its own generator, and
checks that eval's 95% interval of the overall mAP is close to this one (each
bound within half the interval's width: the two use different draws).

Usage: check_map.py EVAL_DIR. Exit 0 when all agree, 1 otherwise."""
import csv
import json
import os
import sys

import warnings

import numpy as np

# A class or horizon whose buckets all lack ground truth under a resample is NaN, as in eval.
warnings.filterwarnings("ignore", "Mean of empty slice")

CLASSES = ("vehicle", "cyclist", "pedestrian")
HORIZONS = ("3s", "5s", "8s")


def scene_ids(rows):
    """Rows of one (run, time_s) share a scene; ids in order of first appearance."""
    keys = [(r["run"], r["time_s"]) for r in rows]
    index = {}
    return np.array([index.setdefault(k, len(index)) for k in keys])


class MapInputs:
    """mAP's precision-recall entries of one evaluation, from samples.csv, grouped
    by (class, horizon, bucket) and sorted once (score descending, false
    positives first on ties), each entry and ground truth tagged with its scene."""

    def __init__(self, rows, scenes):
        groups = {}
        for r, scene in zip(rows, scenes):
            for h in HORIZONS:
                bucket = r[f"map_bucket_{h}"]
                if bucket == "":
                    continue
                g = groups.setdefault((r["class"], h, bucket), ([], [], [], []))
                g[3].append(scene)
                for e in r[f"map_entries_{h}"].split():
                    score, tp = e.split(":")
                    g[0].append(float(score))
                    g[1].append(tp == "1")
                    g[2].append(scene)
        self.groups = {}
        for key, (score, tp, scene, truths) in groups.items():
            score, tp, scene = np.array(score), np.array(tp), np.array(scene)
            order = np.lexsort((tp, -score))  # by score descending, then false (0) before true (1)
            self.groups[key] = (tp[order], scene[order], np.array(truths))

    def cell_maps(self, weights):
        """mAP per (class, horizon) per row of weights (resamples x scenes): the
        mean over that cell's buckets of their APs."""
        weights = np.atleast_2d(weights)
        cell = {}
        for (cls, h, _), (tp, scene, truths) in self.groups.items():
            cell.setdefault((cls, h), []).append(weighted_ap(tp, weights[:, scene], weights[:, truths].sum(1)))
        return {k: np.nanmean(np.vstack(v), 0) for k, v in cell.items()}

    def overall(self, weights):
        """Overall mAP per row of weights: the cells' mAP averaged over horizons,
        then over classes."""
        cell = self.cell_maps(weights)
        classes = []
        for cls in CLASSES:
            per_h = [cell[(cls, h)] for h in HORIZONS if (cls, h) in cell]
            if per_h:
                classes.append(np.nanmean(np.vstack(per_h), 0))
        return np.nanmean(np.vstack(classes), 0)

    def cells(self, weights):
        """mAP per (class, horizon) for one weight vector."""
        return {k: float(v[0]) for k, v in self.cell_maps(weights).items()}


def weighted_ap(tp, w, truths):
    """PASCAL VOC all-points AP with entry weights w (resamples x entries): a
    weight of k counts as k copies of the entry. NaN without ground truth."""
    seen, hits = np.cumsum(w, 1), np.cumsum(w * tp, 1)
    precision = np.divide(hits, seen, out=np.zeros_like(hits), where=seen > 0)[:, tp]
    envelope = np.maximum.accumulate(precision[:, ::-1], 1)[:, ::-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        ap = (w[:, tp] * envelope).sum(1) / truths
    return np.where(truths > 0, ap, np.nan)


def main():
    eval_dir = sys.argv[1]
    with open(os.path.join(eval_dir, "metrics.json")) as f:
        metrics = json.load(f)
    with open(os.path.join(eval_dir, "samples.csv")) as f:
        rows = list(csv.DictReader(f))
    scenes = scene_ids(rows)
    inputs = MapInputs(rows, scenes)
    ones = np.ones(scenes.max() + 1)
    bad = []
    for (cls, h), ours in sorted(inputs.cells(ones).items()):
        theirs = metrics["classes"][cls][h]["map"]
        if theirs is None or abs(ours - theirs) > 1e-6:
            bad.append(f"{cls} {h}: numpy {ours}, metrics.json {theirs}")
    overall = float(inputs.overall(ones)[0])
    if abs(overall - metrics["overall"]["map"]) > 1e-6:
        bad.append(f"overall: numpy {overall}, metrics.json {metrics['overall']['map']}")
    rng = np.random.default_rng(2)
    draws = []
    for _ in range(0, 1000, 50):
        idx = rng.integers(0, len(ones), size=(50, len(ones)))
        w = np.zeros((50, len(ones)))
        np.add.at(w, (np.arange(50)[:, None], idx), 1.0)
        draws.append(inputs.overall(w))
    lo, hi = np.percentile(np.concatenate(draws), [2.5, 97.5])
    theirs = metrics["overall"].get("ci95", {}).get("map")
    if theirs is None:
        bad.append("metrics.json has no overall.ci95.map")
    else:
        width = theirs[1] - theirs[0]
        if not (width > 0 and abs(lo - theirs[0]) <= 0.5 * width and abs(hi - theirs[1]) <= 0.5 * width):
            bad.append(f"overall mAP interval: numpy [{lo:.4f}, {hi:.4f}], eval {theirs}")
    print(f"overall mAP {overall:.6f}, 95% interval numpy [{lo:.4f}, {hi:.4f}], eval {theirs}; "
          f"{len(inputs.groups)} (class, horizon, bucket) groups from {len(rows)} samples")
    if bad:
        print("\n".join(bad))
        sys.exit(1)
    print("ok")


if __name__ == "__main__":
    main()
