#!/usr/bin/env python3
"""Tables and figures of results/models/README.md from eval folders.

Usage: tables.py EVAL_DIR OUT_DIR

EVAL_DIR holds <set>_<predictor> folders written by `intentloop eval`
(results/models/evaluate.sh). Writes OUT_DIR/tables.md, deviation_curve.png and
findings.json. Every number is recomputed from samples.csv with numpy and
checked against the eval's own metrics.json; intervals are 95% bootstrap
intervals over scenes (run and sample time), paired where two predictors are
compared on the same samples.
"""
import csv
import json
import math
import os
import sys

import numpy as np
import matplotlib

# mAP from samples.csv: the independent recomputation shared with the tests.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "tools"))
from check_map import MapInputs, scene_ids  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt

SETS = [("grid_urban", "grid_urban, seed 21"), ("berlin", "Berlin, seed 21"), ("acosta", "Bologna Acosta, seed 21"),
        ("pasubio", "Bologna Pasubio (unseen net)")]
PREDICTORS = [("mtr_static", "MTR static"), ("mtr_dynamic", "MTR dynamic"), ("mtr_mixed", "MTR mixed"),
              ("ik_static", "intent-kinematic static"), ("ik_dynamic", "intent-kinematic dynamic"),
              ("ik_mixed", "intent-kinematic mixed"), ("cv", "constant velocity")]
RESAMPLES = 1000
RNG = np.random.default_rng(1)


def load(eval_dir, name):
    d = os.path.join(eval_dir, name)
    with open(os.path.join(d, "metrics.json")) as f:
        metrics = json.load(f)
    with open(os.path.join(d, "samples.csv")) as f:
        rows = list(csv.DictReader(f))
    return metrics, rows


def column(rows, key):
    return np.array([float(r[key]) if r[key] != "" else math.nan for r in rows])


def boot_mean(values, scenes, mask):
    """Mean of values[mask] and its 95% interval, resampling scenes."""
    ok = mask & np.isfinite(values)
    if ok.sum() == 0:
        return math.nan, (math.nan, math.nan)
    v, s = values[ok], scenes[ok]
    uniq, inv = np.unique(s, return_inverse=True)
    sums, counts = np.bincount(inv, weights=v), np.bincount(inv)
    draws = RNG.integers(0, len(uniq), size=(RESAMPLES, len(uniq)))
    means = sums[draws].sum(1) / np.maximum(counts[draws].sum(1), 1)
    return v.mean(), tuple(np.percentile(means, [2.5, 97.5]))


def boot_diff(a, b, scenes, mask):
    """Mean of a - b on the samples both score (paired), with its interval."""
    return boot_mean(a - b, scenes, mask & np.isfinite(a) & np.isfinite(b))


def boot_map_diff(a, b, scenes_count):
    """Overall mAP of a minus b on the same scene resamples (paired), with its interval."""
    point = a.overall(np.ones(scenes_count))[0] - b.overall(np.ones(scenes_count))[0]
    draws = []
    for chunk in range(0, RESAMPLES, 50):
        idx = RNG.integers(0, scenes_count, size=(min(50, RESAMPLES - chunk), scenes_count))
        w = np.zeros((idx.shape[0], scenes_count))
        np.add.at(w, (np.arange(idx.shape[0])[:, None], idx), 1.0)
        draws.append(a.overall(w) - b.overall(w))
    return point, tuple(np.percentile(np.concatenate(draws), [2.5, 97.5]))


def fmt(m, ci=None, digits=2):
    if m is None or (isinstance(m, float) and math.isnan(m)):
        return "–"
    s = f"{m:.{digits}f}"
    if ci is not None and not math.isnan(ci[0]):
        s += f" [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"
    return s


def check_against_metrics(metrics, rows, label):
    """The csv's vehicle minFDE at 8 s and its overall mAP must equal metrics.json's
    (an outside recomputation). Returns the mAP inputs."""
    cls = np.array([r["class"] for r in rows])
    fde = column(rows, "min_fde_8s_m")
    ours = np.nanmean(fde[cls == "vehicle"])
    theirs = metrics["classes"]["vehicle"]["8s"]["min_fde_m"]
    if abs(ours - theirs) > 1e-6 * max(1.0, abs(theirs)):
        sys.exit(f"{label}: samples.csv gives vehicle minFDE@8s {ours}, metrics.json {theirs}")
    scenes = scene_ids(rows)
    inputs = MapInputs(rows, scenes)
    ours = inputs.overall(np.ones(scenes.max() + 1))[0]
    theirs = metrics["overall"]["map"]
    if abs(ours - theirs) > 1e-6:
        sys.exit(f"{label}: samples.csv gives overall mAP {ours}, metrics.json {theirs}")
    return inputs


def class_cell(metrics, cls, h):
    return metrics["classes"].get(cls, {}).get(h, {})


def set_table(name, title, data):
    out = [f"### {title}\n", "| predictor | veh minFDE 3 s | veh minFDE 5 s | veh minFDE 8 s [95% CI] | veh MR 8 s [95% CI] | veh mAP | cyc minFDE 8 s | ped minFDE 8 s | mAP (all) [95% CI] |",
           "|---|---|---|---|---|---|---|---|---|"]
    for key, label in PREDICTORS:
        if (name, key) not in data:
            continue
        m = data[(name, key)][0]
        v8 = class_cell(m, "vehicle", "8s")
        ci = v8.get("ci95", {})
        out.append("| " + " | ".join([
            label, fmt(class_cell(m, "vehicle", "3s").get("min_fde_m")), fmt(class_cell(m, "vehicle", "5s").get("min_fde_m")),
            fmt(v8.get("min_fde_m"), ci.get("min_fde_m")), fmt(v8.get("miss_rate"), ci.get("miss_rate"), 3),
            fmt(m["classes"]["vehicle"]["mean"]["map"], None, 3), fmt(class_cell(m, "cyclist", "8s").get("min_fde_m")),
            fmt(class_cell(m, "pedestrian", "8s").get("min_fde_m")), fmt(m["overall"]["map"], m["overall"].get("ci95", {}).get("map"), 3)]) + " |")
    return "\n".join(out) + "\n"


def full_table(name, title, data):
    out = [f"#### {title}: every class and horizon (trained models)\n", "| predictor | class | horizon | minADE | minFDE | MR | mAP |", "|---|---|---|---|---|---|---|"]
    for key, label in PREDICTORS[:3]:
        if (name, key) not in data:
            continue
        m = data[(name, key)][0]
        for cls in ("vehicle", "cyclist", "pedestrian"):
            for h in ("3s", "5s", "8s"):
                c = class_cell(m, cls, h)
                out.append(f"| {label} | {cls} | {h} | {fmt(c.get('min_ade_m'))} | {fmt(c.get('min_fde_m'))} | {fmt(c.get('miss_rate'), None, 3)} | {fmt(c.get('map'), None, 3)} |")
    return "\n".join(out) + "\n"


def pooled(data, sets, key):
    """Rows of several sets under one predictor, with set-unique scene ids."""
    cols = {"class": [], "violation": [], "deviation": [], "fde": {h: [] for h in ("3s", "5s", "8s")}, "scene": [], "id": []}
    offset = 0
    for s in sets:
        if (s, key) not in data:
            continue
        rows = data[(s, key)][1]
        cols["class"] += [r["class"] for r in rows]
        cols["violation"] += [r["violation"] for r in rows]
        cols["id"] += [s + ":" + r["index"] for r in rows]
        cols["deviation"].append(column(rows, "deviation_m"))
        for h in ("3s", "5s", "8s"):
            cols["fde"][h].append(column(rows, f"min_fde_{h}_m"))
        ids = scene_ids(rows)
        cols["scene"].append(ids + offset)
        offset += ids.max() + 1
    if not cols["scene"]:
        return None
    return {"class": np.array(cols["class"]), "violation": np.array(cols["violation"]), "id": cols["id"],
            "deviation": np.concatenate(cols["deviation"]), "scene": np.concatenate(cols["scene"]),
            "fde": {h: np.concatenate(v) for h, v in cols["fde"].items()}}


def main():
    eval_dir, out_dir = sys.argv[1], sys.argv[2]
    data = {}
    for s, _ in SETS:
        for key, _ in PREDICTORS:
            d = os.path.join(eval_dir, f"{s}_{key}")
            if os.path.isdir(d):
                metrics, rows = load(eval_dir, f"{s}_{key}")
                data[(s, key)] = (metrics, rows, check_against_metrics(metrics, rows, d))
    md = ["## Per test set\n", "Vehicle minFDE and miss rate with the eval's 95% scene-bootstrap interval; mAP is the mean over 3, 5 and 8 s (March 2024 buckets).\n"]
    present = [(s, t) for s, t in SETS if any((s, k) in data for k, _ in PREDICTORS)]
    for s, title in present:
        md.append(set_table(s, title, data))
    held_out = [s for s, _ in present if s != "pasubio"]
    held_out_title = "Held-out seeds (" + ", ".join(t for s, t in present if s in held_out) + (", pooled)" if len(held_out) > 1 else ")")
    P = {key: pooled(data, held_out, key) for key, _ in PREDICTORS}
    U = {key: pooled(data, ["pasubio"], key) for key, _ in PREDICTORS}
    for key in P:
        if P[key] is not None and P["mtr_static"] is not None:
            assert P[key]["id"] == P["mtr_static"]["id"], "evaluations of one set must score the same samples"
    findings = {}

    # By violation label (held-out seeds pooled).
    base = P["mtr_static"]
    if base is None:
        sys.exit("no mtr_static evaluation of a held-out set")
    labels = sorted(set(base["violation"]))
    md.append("## By violation label: " + held_out_title + "\n\nVehicle minFDE at 8 s [95% CI]; n = vehicle samples with a valid 8 s ground truth.\n")
    md.append("| label | n | " + " | ".join(l for _, l in PREDICTORS) + " |")
    md.append("|---|---|" + "---|" * len(PREDICTORS))
    veh = base["class"] == "vehicle"
    for lab in labels:
        mask = veh & (base["violation"] == lab)
        n = int((mask & np.isfinite(base["fde"]["8s"])).sum())
        cells = []
        for key, _ in PREDICTORS:
            if P[key] is None:
                cells.append("–")
                continue
            m, ci = boot_mean(P[key]["fde"]["8s"], P[key]["scene"], mask)
            cells.append(fmt(m, ci, 1))
        md.append(f"| {lab} | {n} | " + " | ".join(cells) + " |")
    md.append("")

    # Deviation curve (all four sets pooled).
    A = {key: pooled(data, [s for s, _ in present], key) for key, _ in PREDICTORS}
    edges = np.arange(0.0, 6.01, 0.5)
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    curve = {}
    styles = {"mtr_static": ("tab:blue", "-"), "mtr_dynamic": ("tab:orange", "-"), "mtr_mixed": ("tab:green", "-"),
              "ik_static": ("tab:blue", ":"), "ik_dynamic": ("tab:orange", ":"), "ik_mixed": ("tab:green", ":")}
    for key, label in PREDICTORS:
        if key not in styles or A[key] is None:
            continue
        a = A[key]
        mids, means, lo, hi = [], [], [], []
        for b0, b1 in zip(edges[:-1], edges[1:]):
            last = b1 >= edges[-1]
            mask = (a["class"] == "vehicle") & (a["deviation"] >= b0) & ((a["deviation"] < b1) | (last & (a["deviation"] >= b0)))
            m, ci = boot_mean(a["fde"]["8s"], a["scene"], mask)
            n = int((mask & np.isfinite(a["fde"]["8s"])).sum())
            if n < 20:
                continue
            mids.append((b0 + b1) / 2)
            means.append(m)
            lo.append(ci[0])
            hi.append(ci[1])
        curve[key] = {"bin_mid_m": mids, "min_fde_8s_m": means, "ci_low": lo, "ci_high": hi}
        color, style = styles[key]
        ax.plot(mids, means, style, color=color, label=label, marker="o" if style == "-" else None, ms=3)
        if style == "-":
            ax.fill_between(mids, lo, hi, color=color, alpha=0.15)
    ax.set_xlabel("deviation of the ground-truth endpoint from the road graph (m, 0.5 m bins; last bin ≥ 5.5 m)")
    ax.set_ylabel("vehicle minFDE at 8 s (m)")
    ax.set_title("Deviation curve, all test sets (bands: 95% CI, scene bootstrap)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "deviation_curve.png"), dpi=120)
    findings["deviation_curve"] = curve

    # The paper's findings, as paired differences (negative: the first is better).
    def diff_rows(title, G, cases):
        rows = [f"### {title}\n", "| comparison | samples | horizon | mean difference of minFDE (m) [95% CI] |", "|---|---|---|---|"]
        out = []
        for label, a, b, mask_fn, horizons in cases:
            if G[a] is None or G[b] is None:
                continue
            mask = mask_fn(G[a])
            for h in horizons:
                m, ci = boot_diff(G[a]["fde"][h], G[b]["fde"][h], G[a]["scene"], mask)
                n = int((mask & np.isfinite(G[a]["fde"][h]) & np.isfinite(G[b]["fde"][h])).sum())
                rows.append(f"| {label} | {n} | {h} | {fmt(m, ci)} |")
                out.append({"comparison": label, "horizon": h, "n": n, "mean_m": m, "ci95": list(ci)})
        return "\n".join(rows) + "\n", out

    vehicle = lambda g: g["class"] == "vehicle"
    conform = lambda g: vehicle(g) & (g["violation"] == "none") & (g["deviation"] < 0.5)
    dev = lambda lo, hi: (lambda g: vehicle(g) & (g["deviation"] >= lo) & (g["deviation"] < hi))
    cases = [
        ("dynamic − static, map-conform vehicles (label none, deviation < 0.5 m)", "mtr_dynamic", "mtr_static", conform, ("3s", "5s", "8s")),
        ("mixed − static, map-conform vehicles", "mtr_mixed", "mtr_static", conform, ("3s", "5s", "8s")),
        ("dynamic − static, deviation 1.5–3 m", "mtr_dynamic", "mtr_static", dev(1.5, 3.0), ("8s",)),
        ("dynamic − static, deviation ≥ 3 m", "mtr_dynamic", "mtr_static", dev(3.0, 1e9), ("8s",)),
        ("mixed − static, deviation 1.5–3 m", "mtr_mixed", "mtr_static", dev(1.5, 3.0), ("8s",)),
        ("mixed − static, deviation ≥ 3 m", "mtr_mixed", "mtr_static", dev(3.0, 1e9), ("8s",)),
        ("dynamic − static, cyclists", "mtr_dynamic", "mtr_static", lambda g: g["class"] == "cyclist", ("8s",)),
        ("mixed − static, cyclists", "mtr_mixed", "mtr_static", lambda g: g["class"] == "cyclist", ("8s",)),
        ("dynamic − static, pedestrians", "mtr_dynamic", "mtr_static", lambda g: g["class"] == "pedestrian", ("8s",)),
        ("mixed − static, pedestrians", "mtr_mixed", "mtr_static", lambda g: g["class"] == "pedestrian", ("8s",)),
    ]
    md.append("## The paper's findings, as paired differences\n")
    for title, G, key in ((held_out_title, P, "held_out"), ("Unseen net (Bologna Pasubio)", U, "unseen")):
        text, rows = diff_rows(title, G, cases)
        md.append(text)
        findings[key] = rows

    # Margins over the baselines (vehicle minFDE at 8 s and mAP, paired).
    md.append("## Margins over the baselines\n\nVehicle minFDE at 8 s and mAP (all classes), model minus baseline, paired over the same scene resamples [95% CI], per set.\n")
    md.append("| set | model | − intent-kinematic (same mode) | − constant velocity | ΔmAP vs intent-kinematic | ΔmAP vs cv |")
    md.append("|---|---|---|---|---|---|")
    margins = []
    for s, title in present:
        G = pooled(data, [s], "mtr_static") and {key: pooled(data, [s], key) for key, _ in PREDICTORS}
        if not G:
            continue
        for mode in ("static", "dynamic", "mixed"):
            a, ik = f"mtr_{mode}", f"ik_{mode}"
            if G[a] is None or G[ik] is None or G["cv"] is None:
                continue
            mask = vehicle(G[a])
            d_ik = boot_diff(G[a]["fde"]["8s"], G[ik]["fde"]["8s"], G[a]["scene"], mask)
            d_cv = boot_diff(G[a]["fde"]["8s"], G["cv"]["fde"]["8s"], G[a]["scene"], mask)
            scenes = int(G[a]["scene"].max()) + 1
            dm_ik = boot_map_diff(data[(s, a)][2], data[(s, ik)][2], scenes)
            dm_cv = boot_map_diff(data[(s, a)][2], data[(s, "cv")][2], scenes)
            md.append(f"| {title} | {mode} | {fmt(*d_ik)} | {fmt(*d_cv)} | {fmt(*dm_ik, 3)} | {fmt(*dm_cv, 3)} |")
            margins.append({"set": s, "mode": mode, "fde8_vs_ik": d_ik[0], "fde8_vs_ik_ci": list(d_ik[1]), "fde8_vs_cv": d_cv[0],
                            "fde8_vs_cv_ci": list(d_cv[1]), "map_vs_ik": dm_ik[0], "map_vs_ik_ci": list(dm_ik[1]),
                            "map_vs_cv": dm_cv[0], "map_vs_cv_ci": list(dm_cv[1])})
    findings["margins"] = margins
    md.append("")
    for s, title in present:
        md.append(full_table(s, title, data))
    with open(os.path.join(out_dir, "tables.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    with open(os.path.join(out_dir, "findings.json"), "w") as f:
        json.dump(findings, f, indent=1, default=float)
    print(f"wrote {out_dir}/tables.md, deviation_curve.png, findings.json ({len(data)} evaluations, each checked against its metrics.json)")


if __name__ == "__main__":
    main()
