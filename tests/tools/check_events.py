#!/usr/bin/env python3
"""Independent check of a dataset's event causes and sumo_contact flags
(h5py + numpy only, bridge/data/DATASET.md).

Recomputes, from /violations and /events alone:
  - each event's cause: "violation" when its agent or the other one has an
    injected violation that started by the event's time, else "sumo";
  - each sample's sumo_contact: its target is in a "sumo" collision at a step
    of its window, t - 1.0 s ... t + 8.0 s;
and compares them with what the file holds. Prints JSON with the counts and
the mismatches; exits 1 on any mismatch.
"""
import json, sys
from collections import defaultdict
import h5py
import numpy as np


def main():
    f = h5py.File(sys.argv[1], "r")
    dt = float(f.attrs["step_length_s"])
    history, future = int(f.attrs["history_steps"]), int(f.attrs["future_steps"])
    started = defaultdict(list)
    for run, agent, start in zip(f["violations/run"][:], f["violations/agent"][:], f["violations/start_s"][:]):
        started[(int(run), agent)].append(float(start))
    e = f["events"]
    runs, times = e["run"][:], e["time_s"][:]
    types, agents, others, causes = e["type"][:], e["agent"][:], e["other"][:], e["cause"][:]

    def violator(run, agent, t):
        return any(s <= t + 1e-6 for s in started.get((run, agent), ()))

    cause_mismatches = 0
    contacts = defaultdict(list)
    for i in range(len(times)):
        run, t = int(runs[i]), float(times[i])
        injected = violator(run, agents[i], t) or (others[i] != b"" and violator(run, others[i], t))
        expected = b"violation" if injected else b"sumo"
        cause_mismatches += int(causes[i] != expected)
        if types[i] == b"collision" and not injected:
            contacts[(run, agents[i])].append(t)
            contacts[(run, others[i])].append(t)
    s = f["samples"]
    s_runs, s_agents, s_times, flags = s["run"][:], s["agent_id"][:], s["time_s"][:], s["sumo_contact"][:]
    flag_mismatches = 0
    for i in range(len(s_times)):
        lo, hi = s_times[i] - (history - 1) * dt - 1e-6, s_times[i] + future * dt + 1e-6
        hit = any(lo <= t <= hi for t in contacts.get((int(s_runs[i]), s_agents[i]), ()))
        flag_mismatches += int(bool(flags[i]) != hit)
    out = {
        "events": int(len(times)),
        "collisions_violation": int(np.sum((types == b"collision") & (causes == b"violation"))),
        "collisions_sumo": int(np.sum((types == b"collision") & (causes == b"sumo"))),
        "samples_with_sumo_contact": int(flags.sum()),
        "cause_mismatches": cause_mismatches,
        "flag_mismatches": flag_mismatches,
    }
    print(json.dumps(out))
    sys.exit(1 if cause_mismatches or flag_mismatches else 0)


if __name__ == "__main__":
    main()
