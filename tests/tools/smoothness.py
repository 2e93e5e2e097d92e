#!/usr/bin/env python3
"""Independent smoothness check of a recorded dataset (h5py + numpy only).

For every sample's target, over its history and its valid future, counts the
0.1 s steps in which a vehicle
  - moves sideways (relative to its own heading at the step's start) by more
    than --max-sideways-m (issue: lane changes are teleports), and
  - moving faster than --min-speed-mps, turns its heading by more than
    --max-heading-step-deg or exceeds --max-lateral-accel-mps2 (yaw rate x speed),
and, from the positions alone (whatever the headings say), the steps whose
path is bent beyond --max-lateral-accel-mps2: v x a / |v| from central
differences over +-0.2 s ("path_lateral_accel_steps", reported, not failed on),
and the steps between two valid states faster than --max-step-speed-mps in
any direction (a SUMO jam teleport left in a track). The path's lateral
acceleration is also reported as a distribution over the moving steps of
the samples (99th, 99.9th percentile, largest) and as the samples with a
step beyond 10 m/s2. With --outside-violations the steps of an injected
violator from 1 s before its violation starts to 1 s after it ends are left
out of the path columns: those manoeuvres keep their own kinematic limits
(sim/traffic/violations/VIOLATIONS.md).
Prints JSON; with --fail, exits 1 when any limit is exceeded.
"""
import argparse, json, sys
import h5py
import numpy as np
from dataset_windows import sample_windows


def violation_steps(f, keep, dt, steps):
    """(N, steps) bool: the window steps of the kept samples that fall within
    1 s of one of their agent's injected violations."""
    n = int(np.count_nonzero(keep)) if np.asarray(keep).dtype == bool else len(keep)
    out = np.zeros((n, steps), dtype=bool)
    if "violations" not in f or len(f["violations/agent"]) == 0:
        return out
    spans = {}
    for r, agent, s0, s1 in zip(f["violations/run"][:], f["violations/agent"][:], f["violations/start_s"][:], f["violations/end_s"][:]):
        spans.setdefault((int(r), agent), []).append((s0 - 1.0, s1 + 1.0))
    s = f["samples"]
    runs, agents, times = s["run"][:][keep], s["agent_id"][:][keep], s["time_s"][:][keep]
    history = int(f.attrs["history_steps"])
    offsets = (np.arange(steps) - (history - 1)) * dt
    for i in range(n):
        for lo, hi in spans.get((int(runs[i]), agents[i]), ()):
            t = times[i] + offsets
            out[i] |= (t >= lo) & (t <= hi)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset")
    ap.add_argument("--max-sideways-m", type=float, default=1.0)
    ap.add_argument("--max-heading-step-deg", type=float, default=10.0)
    ap.add_argument("--max-lateral-accel-mps2", type=float, default=8.0)
    ap.add_argument("--min-speed-mps", type=float, default=2.0)
    ap.add_argument("--max-step-speed-mps", type=float, default=60.0)
    ap.add_argument("--exclude-violations", action="store_true", help="skip samples with a violation label")
    ap.add_argument("--outside-violations", action="store_true",
                    help="leave the steps of injected violators within 1 s of their violations out of the path columns")
    ap.add_argument("--fail", action="store_true")
    a = ap.parse_args()
    f = h5py.File(a.dataset, "r")
    s = f["samples"]
    cls = s["class"][:]
    keep = cls == 0
    if a.exclude_violations and "violation" in s:
        keep &= s["violation"][:] == 0
    # A sample's states are its /agents row's window (bridge/data/DATASET.md).
    states, valid = sample_windows(f, keep)               # (N, 91, 9), (N, 91)
    dt = float(f.attrs["step_length_s"])
    pair = valid[:, 1:] & valid[:, :-1]
    x, y, h = states[..., 0], states[..., 1], states[..., 2]
    dx, dy = np.diff(x, axis=1), np.diff(y, axis=1)
    h0 = h[:, :-1]
    sideways = np.abs(-np.sin(h0) * dx + np.cos(h0) * dy)
    dh = np.abs((np.diff(h, axis=1) + np.pi) % (2 * np.pi) - np.pi)
    speed = np.hypot(dx, dy) / dt
    moving = speed > a.min_speed_mps
    lat = dh / dt * speed
    side_bad = pair & (sideways > a.max_sideways_m)
    head_bad = pair & moving & (dh > np.radians(a.max_heading_step_deg))
    lat_bad = pair & moving & (lat > a.max_lateral_accel_mps2)
    corner = head_bad | lat_bad
    jump_bad = pair & (speed > a.max_step_speed_mps)
    # Path curvature from positions: central differences over 2 steps each side.
    k = 2
    ok = valid[:, 2 * k:] & valid[:, k:-k] & valid[:, :-2 * k]
    vx_c = (x[:, 2 * k:] - x[:, :-2 * k]) / (2 * k * dt)
    vy_c = (y[:, 2 * k:] - y[:, :-2 * k]) / (2 * k * dt)
    ax_c = (x[:, 2 * k:] - 2 * x[:, k:-k] + x[:, :-2 * k]) / (k * dt) ** 2
    ay_c = (y[:, 2 * k:] - 2 * y[:, k:-k] + y[:, :-2 * k]) / (k * dt) ** 2
    v_c = np.hypot(vx_c, vy_c)
    path_lat = np.abs(vx_c * ay_c - vy_c * ax_c) / np.maximum(v_c, 1e-6)
    if a.outside_violations:
        ok &= ~violation_steps(f, keep, dt, states.shape[1])[:, k:-k]
    moving_path = ok & (v_c > a.min_speed_mps)
    path_bad = moving_path & (path_lat > a.max_lateral_accel_mps2)
    moving_lat = path_lat[moving_path]
    out = {
        "vehicle_samples": int(keep.sum()),
        "sideways_jump_samples": int(side_bad.any(axis=1).sum()),
        "sideways_jump_steps": int(side_bad.sum()),
        "largest_sideways_m": float(sideways[pair].max()) if pair.any() else 0.0,
        "heading_jump_samples": int(corner.any(axis=1).sum()),
        "heading_jump_steps": int(head_bad.sum()),
        "lateral_accel_steps": int(lat_bad.sum()),
        "largest_heading_step_deg": float(np.degrees(dh[pair & moving].max())) if (pair & moving).any() else 0.0,
        "median_heading_jump_deg": float(np.degrees(np.median(dh[head_bad]))) if head_bad.any() else 0.0,
        "position_jump_samples": int(jump_bad.any(axis=1).sum()),
        "largest_step_m": float((speed[pair] * dt).max()) if pair.any() else 0.0,
        "path_lateral_accel_samples": int(path_bad.any(axis=1).sum()),
        "path_lateral_accel_steps": int(path_bad.sum()),
        "path_lateral_accel_share": float(path_bad.any(axis=1).mean()) if len(path_bad) else 0.0,
        "path_lateral_accel_over_10_samples": int((moving_path & (path_lat > 10.0)).any(axis=1).sum()),
        "path_lateral_accel_p99_mps2": float(np.percentile(moving_lat, 99)) if moving_lat.size else 0.0,
        "path_lateral_accel_p999_mps2": float(np.percentile(moving_lat, 99.9)) if moving_lat.size else 0.0,
        "path_lateral_accel_max_mps2": float(moving_lat.max()) if moving_lat.size else 0.0,
    }
    print(json.dumps(out, indent=1))
    if a.fail and (out["sideways_jump_steps"] or out["heading_jump_steps"] or out["lateral_accel_steps"] or out["position_jump_samples"]):
        sys.exit(1)


if __name__ == "__main__":
    main()
