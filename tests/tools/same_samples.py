#!/usr/bin/env python3
"""Do two intentloop datasets (schema 5 or 6) hold the same samples? Compares,
sample by sample: ids, times, runs, labels, the target's 91 states and their
validity, and every neighbour's id and 91 states; and the events, signal
states and violations. Independent of the C++ reader.
Usage: same_samples.py A.h5 B.h5 (exits non-zero at the first difference)"""
import sys
import h5py
import numpy as np
from dataset_windows import windows


def agent_windows(f):
    n = f["agents/agent_id"].shape[0]
    if int(f.attrs["schema_version"]) == 5:
        h, hv = f["agents/history"][:], f["agents/history_valid"][:].astype(bool)
        fu, fv = f["agents/future"][:], f["agents/future_valid"][:].astype(bool)
        return np.concatenate([h, fu], 1), np.concatenate([hv, fv], 1)
    return windows(f, np.arange(n))


a, b = (h5py.File(p, "r") for p in sys.argv[1:3])
print("schemas", a.attrs["schema_version"], b.attrs["schema_version"])
for k in ["agent_id", "class", "vclass", "time_s", "run", "lane_id", "violation", "violation_phase", "agent_row",
          "neighbour_begin", "neighbour_count"]:
    x, y = a["samples/" + k][:], b["samples/" + k][:]
    assert x.shape == y.shape and (x == y).all(), k
for k in ["violation_start_s", "deviation_m"]:
    x, y = a["samples/" + k][:], b["samples/" + k][:]
    assert ((x == y) | (np.isnan(x) & np.isnan(y))).all(), k
assert (a["neighbour_rows"][:] == b["neighbour_rows"][:]).all()
for k in ["agent_id", "class", "vclass", "time_s", "run"]:
    assert (a["agents/" + k][:] == b["agents/" + k][:]).all(), k
for k in ["events/time_s", "events/type", "events/agent", "events/other", "events/run", "signal_states",
          "signal_times/time_s", "violations/agent", "violations/start_s", "violation_phases/start_s"]:
    x, y = a[k][:], b[k][:]
    assert x.shape == y.shape and (x == y).all(), k
sa, va = agent_windows(a)
sb, vb = agent_windows(b)
assert (va == vb).all(), "validity"
assert (np.where(va[..., None], sa, 0) == np.where(vb[..., None], sb, 0)).all(), "states"
print("same: %d samples, %d agent rows, %d neighbour refs, %d valid states, %d events compared" %
      (a["samples/time_s"].shape[0], sa.shape[0], a["neighbour_rows"].shape[0], int(va.sum()), a["events/time_s"].shape[0]))
