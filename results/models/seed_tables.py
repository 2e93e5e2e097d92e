#!/usr/bin/env python3
"""The campaign's tables (issue 33, item 4): per test set and intent mode, the
mean over the training seeds, the spread between them, and a 95% interval from
resampling scenes; vehicle minFDE at 8 s by violation label and in 0.5 m
deviation bins; paired differences against static; which of the paper's
findings hold.

Usage: seed_tables.py EVAL_DIR OUT_DIR

EVAL_DIR holds `intentloop eval` folders (results/models/evaluate_campaign.sh):
<set>_<mode>_seed<N> for mode static, dynamic and mixed, <set>_adaptive and
<set>_cv; every folder of a set must score the same samples. Every number is
recomputed from samples.csv with numpy (each csv checked against its
metrics.json first). Writes OUT_DIR/seed_tables.md and seed_findings.json.

A seed-mean's interval: each resample of scenes scores every seed of the mode
on the same scenes and averages them, so the interval holds the scene
variance of the seed-mean; the spread (largest minus smallest seed, on all
scenes) is the training-seed variance, which two seeds only hint at.
"""
import glob
import json
import math
import os
import re
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tables import check_against_metrics, column, fmt, load  # noqa: E402
from check_map import CLASSES, HORIZONS, scene_ids  # noqa: E402  (tables.py put tests/tools on the path)

SETS = [("grid_urban", "grid_urban, seed 21"), ("berlin", "Berlin, seed 21"), ("acosta", "Bologna Acosta, seed 21"),
        ("pasubio", "Bologna Pasubio (unseen net)")]
MODES = ("static", "dynamic", "mixed")
RESAMPLES = 1000
CHUNK = 100
BIN_M = 0.5
MIN_BIN_SAMPLES = 20
LEGAL_DEVIATION_M = 0.5  # "map-conform" as in tables.py: label none and the endpoint this near the road graph
ROBUST_DEVIATION_M = 3.0  # finding (c): mixed no worse than static up to this deviation


class Eval:
    """One evaluation's per-sample columns and mAP inputs."""

    def __init__(self, eval_dir, name):
        metrics, rows = load(eval_dir, name)
        self.name = name
        self.keys = [(r["agent_id"], r["time_s"], r["run"]) for r in rows]
        self.map = check_against_metrics(metrics, rows, os.path.join(eval_dir, name))
        self.cls = np.array([r["class"] for r in rows])
        self.label = np.array([r["violation"] for r in rows])
        self.deviation = column(rows, "deviation_m")
        self.fde8 = column(rows, "min_fde_8s_m")
        self.scene = scene_ids(rows)


def weights(scenes, rng):
    """RESAMPLES x scenes: how often each scene is drawn; row 0 is all scenes once."""
    drawn = rng.integers(0, scenes, size=(RESAMPLES, scenes))
    w = np.zeros((RESAMPLES + 1, scenes))
    w[0] = 1.0
    np.add.at(w[1:], (np.arange(RESAMPLES)[:, None], drawn), 1.0)
    return w


def mean_fde(e, mask, w):
    """Vehicle-sample mean of minFDE at 8 s under each row of scene weights."""
    ok = mask & np.isfinite(e.fde8)
    n = w.shape[1]
    sums = np.bincount(e.scene[ok], weights=e.fde8[ok], minlength=n)
    counts = np.bincount(e.scene[ok], minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (w @ sums) / (w @ counts)


def map_draws(e, w):
    """Vehicle mAP at 8 s and overall mAP (MapInputs.overall's averaging: over
    horizons, then classes) under each row of scene weights, from one pass."""
    vehicle8, overall = [], []
    for i in range(0, len(w), CHUNK):
        cells = e.map.cell_maps(w[i:i + CHUNK])
        vehicle8.append(cells[("vehicle", "8s")])
        per_class = [np.nanmean(np.vstack([cells[(c, h)] for h in HORIZONS if (c, h) in cells]), 0)
                     for c in CLASSES if any((c, h) in cells for h in HORIZONS)]
        overall.append(np.nanmean(np.vstack(per_class), 0))
    return np.concatenate(vehicle8), np.concatenate(overall)


def summary(per_seed):
    """per_seed: seeds x (1 + RESAMPLES). Seed-mean, its interval, the seeds' spread."""
    mean = per_seed.mean(0)
    lo, hi = np.nanpercentile(mean[1:], [2.5, 97.5])
    spread = float(np.nanmax(per_seed[:, 0]) - np.nanmin(per_seed[:, 0])) if len(per_seed) > 1 else math.nan
    return {"mean": float(mean[0]), "ci95": [float(lo), float(hi)], "spread": spread, "seeds": len(per_seed),
            "per_seed": [float(v) for v in per_seed[:, 0]]}


def cell(s, digits=2):
    text = fmt(s["mean"], s["ci95"], digits)
    return text + (f" ± {s['spread'] / 2:.{digits}f}" if not math.isnan(s["spread"]) else "")


def load_set(eval_dir, name):
    """{predictor: [Eval per seed]} of one test set; None without a static model."""
    found = {}
    for mode in MODES:
        dirs = sorted(glob.glob(os.path.join(eval_dir, f"{name}_{mode}_seed*")))
        seeds = [d for d in dirs if re.fullmatch(rf"{name}_{mode}_seed\d+", os.path.basename(d))]
        if seeds:
            found[mode] = [Eval(eval_dir, os.path.basename(d)) for d in seeds]
    for single in ("adaptive", "cv"):
        if os.path.isdir(os.path.join(eval_dir, f"{name}_{single}")):
            found[single] = [Eval(eval_dir, f"{name}_{single}")]
    if "static" not in found:
        return None
    keys = found["static"][0].keys
    for pred, evals in found.items():
        for e in evals:
            if e.keys != keys:
                sys.exit(f"{e.name} does not score the samples {found['static'][0].name} scores")
    return found


def set_report(title, found, rng):
    """The set's markdown and its numbers."""
    base = found["static"][0]
    w = weights(int(base.scene.max()) + 1, rng)
    veh = base.cls == "vehicle"
    metrics = ("vehicle minFDE 8 s (m)", "vehicle mAP 8 s", "mAP (all)")
    draws = {}
    for p, evals in found.items():
        maps = [map_draws(e, w) for e in evals]
        draws[p] = {metrics[0]: np.vstack([mean_fde(e, veh, w) for e in evals]),
                    metrics[1]: np.vstack([m[0] for m in maps]), metrics[2]: np.vstack([m[1] for m in maps])}
    out = {"predictors": {p: {m: summary(d) for m, d in ms.items()} for p, ms in draws.items()}}
    md = [f"### {title}\n", "Seed-mean [95% scene-bootstrap interval] ± half the spread between the training seeds.\n",
          "| predictor | seeds | " + " | ".join(metrics) + " |", "|---|---|" + "---|" * len(metrics)]
    for p in found:
        s = out["predictors"][p]
        md.append(f"| {p} | {len(found[p])} | " + " | ".join(cell(s[m], 2 if "FDE" in m else 3) for m in metrics) + " |")

    def paired(p, mask, metric="fde"):
        """Seed-mean of p minus seed-mean of static, on the same resamples."""
        if metric == "fde":
            a = np.vstack([mean_fde(e, mask, w) for e in found[p]]).mean(0)
            b = np.vstack([mean_fde(e, mask, w) for e in found["static"]]).mean(0)
        else:
            a, b = draws[p][metric].mean(0), draws["static"][metric].mean(0)
        d = a - b
        lo, hi = np.nanpercentile(d[1:], [2.5, 97.5])
        n = int((mask & np.isfinite(base.fde8)).sum())
        return {"mean": float(d[0]), "ci95": [float(lo), float(hi)], "n": n}

    legal = veh & (base.label == "none") & (base.deviation < LEGAL_DEVIATION_M)
    illegal = veh & (base.label != "none")
    groups = [("vehicles", veh), ("map-conform vehicles (label none, deviation < 0.5 m)", legal),
              ("vehicles in a labelled violation", illegal)]
    out["paired_vs_static"] = {}
    md += ["", "Paired against static (seed-means; negative: better than static), vehicle minFDE at 8 s (m):\n",
           "| predictor | " + " | ".join(g for g, _ in groups) + " | vehicle mAP 8 s |", "|---|" + "---|" * (len(groups) + 1)]
    for p in found:
        if p == "static":
            continue
        rows = {g: paired(p, m) for g, m in groups}
        rows["vehicle mAP 8 s"] = paired(p, veh, "vehicle mAP 8 s")
        out["paired_vs_static"][p] = rows
        md.append(f"| {p} − static | " + " | ".join(fmt(r["mean"], r["ci95"], 3 if "mAP" in g else 2) + f" (n {r['n']})"
                                                 for g, r in rows.items()) + " |")

    labels = sorted(set(base.label[veh]))
    out["by_label"] = {}
    md += ["", "Vehicle minFDE at 8 s by violation label (seed-mean [95% CI]):\n",
           "| label | n | " + " | ".join(found) + " |", "|---|---|" + "---|" * len(found)]
    for lab in labels:
        mask = veh & (base.label == lab)
        row = {p: summary(np.vstack([mean_fde(e, mask, w) for e in evals])) for p, evals in found.items()}
        out["by_label"][lab] = row
        n = int((mask & np.isfinite(base.fde8)).sum())
        md.append(f"| {lab} | {n} | " + " | ".join(fmt(row[p]["mean"], row[p]["ci95"], 1) for p in found) + " |")

    out["by_deviation"] = []
    md += ["", f"Vehicle minFDE at 8 s by deviation of the ground-truth endpoint from the road graph ({BIN_M} m bins; seed-mean [95% CI]):\n",
           "| deviation (m) | n | " + " | ".join(found) + " | mixed − static |", "|---|---|" + "---|" * (len(found) + 1)]
    edges = np.arange(0.0, 6.0 + 1e-9, BIN_M)
    for b0, b1 in zip(edges[:-1], edges[1:]):
        top = b1 >= edges[-1]
        mask = veh & (base.deviation >= b0) & ((base.deviation < b1) | top)
        n = int((mask & np.isfinite(base.fde8)).sum())
        if n < MIN_BIN_SAMPLES:
            continue
        row = {p: summary(np.vstack([mean_fde(e, mask, w) for e in evals])) for p, evals in found.items()}
        d = paired("mixed", mask) if "mixed" in found else None
        out["by_deviation"].append({"from_m": float(b0), "to_m": None if top else float(b1), "n": n, "predictors": row,
                                    "mixed_minus_static": d})
        span = f"≥ {b0:.1f}" if top else f"{b0:.1f}–{b1:.1f}"
        md.append(f"| {span} | {n} | " + " | ".join(fmt(row[p]["mean"], row[p]["ci95"], 1) for p in found) + " | " +
                  (fmt(d["mean"], d["ci95"]) if d else "–") + " |")
    out["findings"] = findings(out, found)
    md += ["", "Findings: " + "; ".join(f"({k}) {v['says']}" for k, v in out["findings"].items()) + ".\n"]
    return "\n".join(md) + "\n", out


def verdict(d, better_is_negative=True):
    """holds / reversed / not shown, from a paired difference's interval."""
    lo, hi = d["ci95"]
    if (hi < 0) if better_is_negative else (lo > 0):
        return "holds"
    if (lo > 0) if better_is_negative else (hi < 0):
        return "reversed"
    return "not shown (the interval includes zero)"


def findings(out, found):
    p = out["paired_vs_static"]
    f = {}
    legal = "map-conform vehicles (label none, deviation < 0.5 m)"
    if "dynamic" in p and "mixed" in p:
        a_dyn, a_mix = verdict(p["dynamic"][legal]), verdict(p["mixed"][legal])
        f["a"] = {"dynamic": a_dyn, "mixed": a_mix,
                  "says": f"dynamic beats static on legal driving at 8 s: {a_dyn}; mixed: {a_mix}"}
    if "dynamic" in p:
        b = verdict(p["dynamic"]["vehicles in a labelled violation"], better_is_negative=False)
        f["b"] = {"verdict": b, "says": f"dynamic loses to static on illegal manoeuvres: {b}"}
    if "mixed" in found:
        worse = [r for r in out["by_deviation"] if r["to_m"] is not None and r["to_m"] <= ROBUST_DEVIATION_M
                 and r["mixed_minus_static"]["ci95"][0] > 0]
        c = "holds" if not worse else "fails in " + ", ".join(f"{r['from_m']:.1f}–{r['to_m']:.1f} m" for r in worse)
        f["c"] = {"verdict": c, "says": f"mixed no worse than static up to {ROBUST_DEVIATION_M:.0f} m deviation: {c}"}
    if "adaptive" in p:
        v = p["adaptive"]["vehicles"]
        f["adaptive"] = {"says": f"adaptive − static, vehicle minFDE 8 s {fmt(v['mean'], v['ci95'])} m, "
                                 f"vehicle mAP 8 s {fmt(p['adaptive']['vehicle mAP 8 s']['mean'], p['adaptive']['vehicle mAP 8 s']['ci95'], 3)}"}
    return f


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    eval_dir, out_dir = sys.argv[1], sys.argv[2]
    rng = np.random.default_rng(1)
    md = ["## The campaign's models per test set\n"]
    report = {}
    for name, title in SETS:
        found = load_set(eval_dir, name)
        if found is None:
            continue
        text, numbers = set_report(title, found, rng)
        md.append(text)
        report[name] = numbers
    if not report:
        sys.exit(f"{eval_dir}: no <set>_static_seed<N> evaluation")
    os.makedirs(out_dir, exist_ok=True)
    for fname, content in (("seed_tables.md", "\n".join(md)), ("seed_findings.json", json.dumps(report, indent=1))):
        tmp = os.path.join(out_dir, fname + ".tmp")
        with open(tmp, "w") as f:
            f.write(content + "\n")
        os.replace(tmp, os.path.join(out_dir, fname))
    print(f"wrote {out_dir}/seed_tables.md and seed_findings.json ({', '.join(report)})")


if __name__ == "__main__":
    main()
