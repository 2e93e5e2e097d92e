#!/usr/bin/env python3
"""Paired differences between evaluations of the same samples.

Usage: paired.py EVAL_A EVAL_B [EVAL_A EVAL_B ...]

Each EVAL is an `intentloop eval` folder (samples.csv) on the same dataset with
the same --scene-stride. For each pair: vehicle mAP at 8 s, overall mAP and
vehicle minFDE at 8 s of A minus B, recomputed from samples.csv with numpy
(tests/tools/check_map.py), with 95% intervals from 1,000 paired resamples of
scenes (seed 1).
"""
import csv
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "tests", "tools"))
from check_map import MapInputs, scene_ids  # noqa: E402

RESAMPLES = 1000


def rows_of(folder):
    with open(os.path.join(folder, "samples.csv")) as f:
        return list(csv.DictReader(f))


def vehicle_fde(rows):
    return np.array([float(r["min_fde_8s_m"]) if r["class"] == "vehicle" and r["min_fde_8s_m"] else np.nan for r in rows])


def interval(draws):
    return np.percentile(draws, 2.5), np.percentile(draws, 97.5)


def main():
    if len(sys.argv) < 3 or len(sys.argv) % 2 == 0:
        sys.exit(__doc__)
    rng = np.random.default_rng(1)
    for a_dir, b_dir in zip(sys.argv[1::2], sys.argv[2::2]):
        a_rows, b_rows = rows_of(a_dir), rows_of(b_dir)
        if [(r["agent_id"], r["time_s"]) for r in a_rows] != [(r["agent_id"], r["time_s"]) for r in b_rows]:
            sys.exit(f"{a_dir} and {b_dir} are not of the same samples")
        scenes = scene_ids(a_rows)
        n = scenes.max() + 1
        a, b = MapInputs(a_rows, scenes), MapInputs(b_rows, scenes)
        drawn = rng.integers(0, n, size=(RESAMPLES, n))
        w = np.zeros((RESAMPLES, n))
        np.add.at(w, (np.arange(RESAMPLES)[:, None], drawn), 1.0)
        ones = np.ones(n)
        veh = lambda m, weights: m.cell_maps(weights)[("vehicle", "8s")]  # noqa: E731
        chunks = range(0, RESAMPLES, 100)
        veh_d = np.concatenate([veh(a, w[i:i + 100]) - veh(b, w[i:i + 100]) for i in chunks])
        all_d = np.concatenate([a.overall(w[i:i + 100]) - b.overall(w[i:i + 100]) for i in chunks])
        x = vehicle_fde(a_rows) - vehicle_fde(b_rows)
        ok = np.isfinite(x)
        sums, counts = np.bincount(scenes[ok], weights=x[ok], minlength=n), np.bincount(scenes[ok], minlength=n)
        fde_d = (w @ sums) / (w @ counts)
        print(f"{a_dir} - {b_dir}:")
        print("  vehicle mAP 8 s %+.4f [%+.4f, %+.4f]" % ((veh(a, ones) - veh(b, ones))[0], *interval(veh_d)))
        print("  overall mAP     %+.4f [%+.4f, %+.4f]" % ((a.overall(ones) - b.overall(ones))[0], *interval(all_d)))
        print("  vehicle minFDE 8 s %+.3f m [%+.3f, %+.3f]" % (x[ok].mean(), *interval(fde_d)))


if __name__ == "__main__":
    main()
