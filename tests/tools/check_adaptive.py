#!/usr/bin/env python3
"""Checks an adaptive evaluation against the evaluations of its two models.

Usage: check_adaptive.py ADAPTIVE_EVAL DYNAMIC_EVAL OTHER_EVAL

The three folders are `intentloop eval` outputs on the same dataset with the
same --scene-stride: the adaptive bundle, its dynamic model run with dynamic
points, and its other model run in its own mode. Every sample of the adaptive
evaluation must carry, field for field (to float rounding), the errors and mAP
entries of the evaluation whose model answered it (mode_used dynamic: the dynamic model;
anything else: the other one), and only vehicles may go to the dynamic model.
Prints the routing counts and the vehicle minFDE at 8 s of each part; exits 1
on the first disagreement.
"""
import csv
import sys

COMPARED = [f"{k}_{h}" for h in ("3s", "5s", "8s") for k in ("min_ade", "min_fde", "miss", "map_entries")]


def rows_of(folder):
    with open(f"{folder}/samples.csv") as f:
        return list(csv.DictReader(f))


# Float rounding only: the model's decoder batches differ in size between the
# two calls (positions within 1e-5 m, probabilities within 1e-7 in the tests).
TOLERANCE = 1e-4


def close(a, b):
    if a == b:
        return True
    if " " in a or ":" in a:  # mAP entries "score:true_positive ..."
        x, y = a.split(), b.split()
        return len(x) == len(y) and all(p.split(":")[1] == q.split(":")[1] and close(p.split(":")[0], q.split(":")[0])
                                        for p, q in zip(x, y))
    try:
        return abs(float(a) - float(b)) <= TOLERANCE
    except ValueError:
        return False


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    adaptive, dynamic, other = (rows_of(d) for d in sys.argv[1:])
    if not len(adaptive) == len(dynamic) == len(other):
        sys.exit(f"sample counts differ: {len(adaptive)}, {len(dynamic)}, {len(other)}")
    routed = {"dynamic": [], "other": []}
    for a, d, o in zip(adaptive, dynamic, other):
        if not a["agent_id"] == d["agent_id"] == o["agent_id"] or a["time_s"] != d["time_s"]:
            sys.exit(f"sample {a['index']}: the evaluations are not of the same samples")
        to_dynamic = a["mode_used"] == "dynamic"
        if to_dynamic and a["class"] != "vehicle":
            sys.exit(f"sample {a['index']}: a {a['class']} went to the dynamic model")
        if not to_dynamic and a["class"] == "vehicle" and a["fallback"] not in ("history_off_road_graph", "no_lane_within_5m",
                                                                                "heading_misaligned", "invalid_state"):
            sys.exit(f"sample {a['index']}: a vehicle went to the other model with fallback '{a['fallback']}'")
        source = d if to_dynamic else o
        for key in COMPARED:
            if key in a and not close(a[key], source[key]):
                sys.exit(f"sample {a['index']} ({a['agent_id']} at {a['time_s']} s): {key} {a[key]} != "
                         f"{'dynamic' if to_dynamic else 'other'} model's {source[key]}")
        if a["class"] == "vehicle":
            routed["dynamic" if to_dynamic else "other"].append(float(a["min_fde_8s_m"]) if a["min_fde_8s_m"] else None)
    for part, values in routed.items():
        v = [x for x in values if x is not None]
        mean = sum(v) / len(v) if v else float("nan")
        print(f"vehicles to the {part} model: {len(values)} (minFDE at 8 s {mean:.3f} m over {len(v)})")
    print(f"OK: {len(adaptive)} samples, each as its model's evaluation scored it")


if __name__ == "__main__":
    main()
