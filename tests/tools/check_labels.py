#!/usr/bin/env python3
"""Independent check of a dataset's violation labels (schema 5 and later): recomputes
every sample's label from /violations and /violation_phases (the earliest
phase [start_s, end_s) of its target with a step in (t, t + 8 s]) and compares it with
samples/violation and samples/violation_phase. Also prints, for comparison,
the counts the schema-3 rule would give (any injection record overlapping the
window). Exits 1 on any mismatch. Usage: check_labels.py DATA.h5"""
import collections, json, sys
import h5py
import numpy as np

TYPES = ["none", "illegal_uturn", "lane_cut", "offroad", "speeding", "red_light"]
PHASES = ["none", "manoeuvre", "leave_road", "parked", "over_limit", "red_entry"]
f = h5py.File(sys.argv[1], "r")
s, v, p = f["samples"], f["violations"], f["violation_phases"]
step = float(f.attrs["step_length_s"])
horizon = 80 * step
dec = lambda a: [x.decode() if isinstance(x, bytes) else x for x in a]
v_run, v_agent, v_type = v["run"][:], dec(v["agent"][:]), dec(v["type"][:])
v_start, v_end = v["start_s"][:], v["end_s"][:]
phases_of = collections.defaultdict(list)   # (run, agent) -> [(start, end, type, phase)]
records_of = collections.defaultdict(list)  # (run, agent) -> [(start, end, type)]
for i in range(len(v_agent)):
    records_of[(v_run[i], v_agent[i])].append((v_start[i], v_end[i], v_type[i]))
for row, name, a, b in zip(p["violation"][:], dec(p["phase"][:]), p["start_s"][:], p["end_s"][:]):
    phases_of[(v_run[row], v_agent[row])].append((a, b, v_type[row], name))
ids, runs, times = dec(s["agent_id"][:]), s["run"][:], s["time_s"][:]
got_type, got_phase = s["violation"][:], s["violation_phase"][:]
mismatches, new, old = 0, collections.Counter(), collections.Counter()
for i in range(len(ids)):
    key, t = (runs[i], ids[i]), times[i]
    hits = [h for h in phases_of.get(key, []) if h[0] <= t + horizon + 1e-9 and h[1] > t + step + 1e-9]
    want = min(hits)[2:] if hits else ("none", "none")
    if (TYPES[got_type[i]], PHASES[got_phase[i]]) != want:
        mismatches += 1
        if mismatches <= 5: print("mismatch", ids[i], t, (TYPES[got_type[i]], PHASES[got_phase[i]]), want)
    new[want[0]] += 1
    rec = [r for r in records_of.get(key, []) if r[0] <= t + horizon + 1e-9 and r[1] > t]
    old[rec[0][2] if rec else "none"] += 1
print(json.dumps({"samples": len(ids), "mismatches": mismatches, "by_violation": dict(new),
                  "schema3_rule_by_violation": dict(old)}))
sys.exit(1 if mismatches else 0)
