"""Recomputes what a closed-loop run's closed_loop.json says from its ego.csv
alone, with numpy: the distance driven, the hard brakes (stretches of
deceleration beyond 4 m/s^2 from the speeds), the longitudinal comfort bounds,
and each brake's agent and time against the ticks that braked for it.

    /usr/bin/python3 tests/tools/check_closed_loop.py RUN_DIR [RUN_DIR ...]
    /usr/bin/python3 tests/tools/check_closed_loop.py --sweep SWEEP_DIR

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


def main(args):
    runs = args
    if args and args[0] == "--sweep":
        runs = sorted(os.path.dirname(p) for p in glob.glob(os.path.join(args[1], "runs", "**", "closed_loop.json"), recursive=True))
    bad = 0
    for run in runs:
        for p in check(run):
            print(f"{run}: {p}")
            bad += 1
    print(f"checked {len(runs)} runs: {bad} disagreements")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
