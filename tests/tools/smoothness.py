#!/usr/bin/env python3
"""Independent smoothness check of a recorded dataset (h5py + numpy only).

For every sample's target, over its history and its valid future, counts the
0.1 s steps in which a vehicle
  - moves sideways (relative to its own heading at the step's start) by more
    than --max-sideways-m (issue: lane changes are teleports), and
  - moving faster than --min-speed-mps, turns its heading by more than
    --max-heading-step-deg or exceeds --max-lateral-accel-mps2 (yaw rate x speed).
Prints JSON; with --fail, exits 1 when any limit is exceeded.
"""
import argparse, json, sys
import h5py
import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset")
    ap.add_argument("--max-sideways-m", type=float, default=1.0)
    ap.add_argument("--max-heading-step-deg", type=float, default=10.0)
    ap.add_argument("--max-lateral-accel-mps2", type=float, default=8.0)
    ap.add_argument("--min-speed-mps", type=float, default=2.0)
    ap.add_argument("--exclude-violations", action="store_true", help="skip samples with a violation label")
    ap.add_argument("--fail", action="store_true")
    a = ap.parse_args()
    f = h5py.File(a.dataset, "r")
    s = f["samples"]
    cls = s["class"][:]
    keep = cls == 0
    if a.exclude_violations and "violation" in s:
        keep &= s["violation"][:] == 0
    hist, fut, fv = s["history"][:][keep], s["future"][:][keep], s["future_valid"][:][keep].astype(bool)
    states = np.concatenate([hist, fut], axis=1)           # (N, 91, 9)
    valid = np.concatenate([np.ones(hist.shape[:2], bool), fv], axis=1)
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
    }
    print(json.dumps(out, indent=1))
    if a.fail and (out["sideways_jump_steps"] or out["heading_jump_steps"] or out["lateral_accel_steps"]):
        sys.exit(1)


if __name__ == "__main__":
    main()
