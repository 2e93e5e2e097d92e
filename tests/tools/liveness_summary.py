"""Issue 37's liveness table for a sweep, recomputed from every run's ego.csv
and checked against its closed_loop.json: per scenario and arm, the runs,
arrivals, runs with a deadlock, runs with a standstill inside one junction
over 10 s, and the longest stretch the ego stood braking for one agent.

The junction standstill is recomputed from the ego's speeds and lanes alone
(standing: below 0.1 m/s; a junction: an internal lane, ':J_i_j'); the
deadlocks need the braked-for agent's speed, which ego.csv does not hold, so
they are read from closed_loop.json, and the csv's longest standing brake for
one agent bounds them from above (a deadlock needs that stretch >= 10 s).

    /usr/bin/python3 tests/tools/liveness_summary.py SWEEP_DIR

Prints a Markdown table; exits 1 if a run's junction standstill disagrees
with its closed_loop.json (naming the run).
"""
import collections
import csv
import glob
import json
import os
import sys

STANDING_MPS = 0.1  # ClosedLoopThresholds::standing_speed_mps
STEP_S = 0.1


def junction_of(lane_id):
    if not lane_id.startswith(":"):
        return ""
    return lane_id[1:].rsplit("_", 2)[0]


def stretches(rows, key):
    """Longest run of consecutive standing ticks sharing key(row) (non-empty)."""
    best, best_key, since, current = 0.0, "", None, None
    for r in rows:
        k = key(r) if float(r["speed_mps"]) < STANDING_MPS else ""
        if not k:
            since, current = None, None
            continue
        if k != current:
            since, current = float(r["time_s"]), k
        length = float(r["time_s"]) + STEP_S - since
        if length > best:
            best, best_key = length, k
    return best, best_key


def run_facts(run):
    rows = list(csv.DictReader(open(os.path.join(run, "ego.csv"))))
    j = json.load(open(os.path.join(run, "closed_loop.json")))
    junction_s, junction = stretches(rows, lambda r: junction_of(r["lane_id"]))
    braking_s, agent = stretches(rows, lambda r: r["conflict_agent"] if r["braking_for_conflict"] == "1" else "")
    problem = None
    recorded = j["liveness"]["longest_junction_standstill_s"]
    if abs(recorded - junction_s) > STEP_S + 1e-6:
        problem = f"{run}: junction standstill {recorded:.1f} s in closed_loop.json, {junction_s:.1f} s from ego.csv"
    return {
        "arrived": bool(j["ego"]["arrived"]),
        "deadlocks": j["liveness"]["deadlocks"],
        "junction_s": junction_s,
        "junction": junction,
        "braking_s": braking_s,
        "braking_agent": agent,
        "distance_m": j["ego"]["distance_m"],
    }, problem


def main(sweep):
    table = collections.defaultdict(list)
    problems = []
    for f in sorted(glob.glob(os.path.join(sweep, "runs", "*", "*", "*", "seed-*", "closed_loop.json"))):
        run = os.path.dirname(f)
        parts = run.split(os.sep)
        facts, problem = run_facts(run)
        facts["seed"] = parts[-1]
        table[(parts[-4], parts[-3])].append(facts)
        if problem:
            problems.append(problem)
    print("| scenario | arm | runs | arrived | runs with a deadlock | junction standstill > 10 s | longest junction standstill (s) | longest standing brake for one agent (s) | mean distance (m) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (scenario, arm), runs in sorted(table.items()):
        dead = [r for r in runs if r["deadlocks"]]
        long_junction = [r for r in runs if r["junction_s"] > 10.0]
        worst_j = max(runs, key=lambda r: r["junction_s"])
        worst_b = max(runs, key=lambda r: r["braking_s"])
        dead_text = str(len(dead)) + ("" if not dead else " (" + ", ".join(
            f"{r['seed']}: {d['agent']} {d['end_s'] - d['start_s']:.0f} s" for r in dead for d in r["deadlocks"]) + ")")
        print(f"| {scenario} | {arm} | {len(runs)} | {sum(r['arrived'] for r in runs)} | {dead_text} | {len(long_junction)} | "
              f"{worst_j['junction_s']:.1f} ({worst_j['seed']}) | {worst_b['braking_s']:.1f} ({worst_b['seed']}, {worst_b['braking_agent'] or '-'}) | "
              f"{sum(r['distance_m'] for r in runs) / len(runs):.0f} |")
    for p in problems:
        print(p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1]))
