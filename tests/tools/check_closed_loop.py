"""Recomputes what a closed-loop run's closed_loop.json says from its ego.csv
alone, with numpy: the distance driven, the hard brakes (stretches of
deceleration beyond 4 m/s^2 from the speeds), the longitudinal comfort bounds,
and each brake's agent and time against the ticks that braked for it. With
--report, also every arm's mean progress and score in the report's
report.json, from the runs' ego.csv and their oracle runs' (nuPlan's ego
progress within the oracle's driving time, and its combination).

    /usr/bin/python3 tests/tools/check_closed_loop.py RUN_DIR [RUN_DIR ...]
    /usr/bin/python3 tests/tools/check_closed_loop.py --sweep SWEEP_DIR [--report REPORT_DIR]

Exits 1 on any disagreement, naming the run and the figure.
"""
import csv
import glob
import json
import os
import sys

import numpy as np


def check(run):
    rows = list(csv.DictReader(open(os.path.join(run, "ego.csv"))))
    j = json.load(open(os.path.join(run, "closed_loop.json")))
    xy = np.array([[float(r["x_m"]), float(r["y_m"])] for r in rows])
    v = np.array([float(r["speed_mps"]) for r in rows])
    problems = []
    distance = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
    if abs(distance - j["ego"]["distance_m"]) > 1e-6 * max(1.0, distance):
        problems.append(f"distance_m {j['ego']['distance_m']} vs {distance}")
    hard = np.diff(v) / 0.1 < -4.0
    stretches = int(np.sum(hard[1:] & ~hard[:-1]) + (1 if hard.size and hard[0] else 0))
    if stretches != j["metrics"]["hard_brakes"]:
        problems.append(f"hard_brakes {j['metrics']['hard_brakes']} vs {stretches}")
    accel = (v[2:] - v[:-2]) / 0.2
    inner = accel[1:-1] if accel.size > 2 else accel
    lon_ok = inner.size == 0 or (inner.min() >= -4.05 and inner.max() <= 2.40)
    worst = j["metrics"]["comfort_worst"]
    if not lon_ok and not worst.startswith("lon_accel"):
        problems.append(f"comfort: longitudinal acceleration {inner.min():.2f}..{inner.max():.2f} out of bounds, json says '{worst}'")
    braking = {(round(float(r["time_s"]), 1), r["conflict_agent"]) for r in rows if r["braking_for_conflict"] == "1"}
    for b in j["conflict_brakes"]:
        if (round(b["time_s"], 1), b["agent"]) not in braking:
            problems.append(f"conflict brake at {b['time_s']} for {b['agent']} has no braking tick in ego.csv")
    return problems


def progress_and_score(run, oracle):
    """nuPlan's ego progress against the oracle run, and the whole score."""
    o = json.load(open(os.path.join(oracle, "closed_loop.json")))["ego"]
    rows = list(csv.DictReader(open(os.path.join(run, "ego.csv"))))
    t = np.array([float(r["time_s"]) for r in rows])
    xy = np.array([[float(r["x_m"]), float(r["y_m"])] for r in rows])
    within = t - t[0] <= o["driven_s"] + 1e-6
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    driven = float(np.sum(steps[within[1:]]))
    progress = 1.0 if o["distance_m"] < 0.1 else min(1.0, max(0.0, driven / o["distance_m"]))
    m = json.load(open(os.path.join(run, "closed_loop.json")))["metrics"]
    multipliers = m["no_at_fault_collisions"] * m["drivable_area"] * m["driving_direction"] * (1.0 if progress >= 0.2 else 0.0)
    score = multipliers * (5 * m["ttc_within_bound"] + 5 * progress + 4 * m["speed_limit"] + 2 * m["comfort"]) / 16
    return progress, score


def check_report(sweep, report):
    """Each arm's mean progress and score in report.json against our own."""
    problems = []
    groups = json.load(open(os.path.join(report, "report.json")))
    for g in groups:
        values = {"progress": [], "score": []}
        for seed in g["seeds"]:
            run = os.path.join(sweep, "runs", g["scenario"], g["arm"], g["violations"], seed)
            oracle = os.path.join(sweep, "runs", g["scenario"], "oracle", g["violations"], seed)
            if not os.path.exists(os.path.join(oracle, "closed_loop.json")):
                continue
            progress, score = progress_and_score(run, oracle)
            values["progress"].append(progress)
            values["score"].append(score)
        for name, v in values.items():
            got = g["metrics"][name]
            if got["n"] != len(v) or (v and abs(got["mean"] - float(np.mean(v))) > 1e-9):
                problems.append(f"{g['scenario']}/{g['arm']}/{g['violations']}: {name} {got['mean']} (n {got['n']}) vs "
                                f"{np.mean(v) if v else None} (n {len(v)})")
    return problems, len(groups)


def main(args):
    runs = args
    report = None
    if "--report" in args:
        report = args[args.index("--report") + 1]
    if args and args[0] == "--sweep":
        runs = sorted(os.path.dirname(p) for p in glob.glob(os.path.join(args[1], "runs", "**", "closed_loop.json"), recursive=True))
    bad = 0
    for run in runs:
        for p in check(run):
            print(f"{run}: {p}")
            bad += 1
    print(f"checked {len(runs)} runs: {bad} disagreements")
    if report:
        problems, groups = check_report(args[1], report)
        for p in problems:
            print(p)
        bad += len(problems)
        print(f"checked progress and score of {groups} arms in {report}: {len(problems)} disagreements")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
