#!/usr/bin/env python3
"""Independent cross-check of minADE, minFDE and miss rate: recomputes them with
numpy from an eval's predictions.h5 and compares with its metrics.json.
Exit 0 when every (class, horizon) value agrees to 1e-6, 1 otherwise."""
import json
import sys

import h5py
import numpy as np

HORIZONS = {"3s": (5, 1.0, 2.0), "5s": (9, 1.8, 3.6), "8s": (15, 3.0, 6.0)}
CLASSES = ["vehicle", "cyclist", "pedestrian"]


def main(pred_path, metrics_path):
    f = h5py.File(pred_path, "r")
    cls = f["class"][:]
    count = f["prediction_count"][:]
    pred = f["prediction_xy"][:]            # (N, 6, 16, 2)
    gt = f["gt_xy"][:]                      # (N, 80, 2)
    gt_heading = f["gt_heading"][:]
    valid = f["gt_valid"][:].astype(bool)
    cur = f["current"][:]
    speed = np.hypot(cur[:, 3], cur[:, 4])
    scale = np.clip(0.5 + 0.5 * (speed - 1.4) / (11.0 - 1.4), 0.5, 1.0)
    idx = np.arange(16) * 5 + 4             # 2 Hz step -> 10 Hz future index
    gt2, valid2, head2 = gt[:, idx], valid[:, idx], gt_heading[:, idx]
    metrics = json.load(open(metrics_path))
    bad = 0
    for c, name in enumerate(CLASSES):
        for h, (p, lat_t, lon_t) in HORIZONS.items():
            ades, fdes, misses = [], [], []
            for i in np.where(cls == c)[0]:
                k = count[i]
                if k == 0:
                    continue
                err = np.linalg.norm(pred[i, :k, :p + 1] - gt2[i, None, :p + 1], axis=-1)   # (k, p+1)
                v = valid2[i, :p + 1]
                if v.any():
                    ades.append(err[:, v].mean(axis=1).min())
                if not valid2[i, p]:
                    continue
                d = pred[i, :k, p] - gt2[i, p]
                ch, sh = np.cos(head2[i, p]), np.sin(head2[i, p])
                lon = d[:, 0] * ch + d[:, 1] * sh
                lat = -d[:, 0] * sh + d[:, 1] * ch
                fdes.append(np.linalg.norm(d, axis=-1).min())
                hit = ((np.abs(lat) / scale[i] <= lat_t) & (np.abs(lon) / scale[i] <= lon_t)).any()
                misses.append(0.0 if hit else 1.0)
            ours = metrics["classes"][name][h]
            for key, values in (("min_ade_m", ades), ("min_fde_m", fdes), ("miss_rate", misses)):
                expected = float(np.mean(values)) if values else None
                got = ours[key]
                if (expected is None) != (got is None) or (expected is not None and abs(expected - got) > 1e-6):
                    print("mismatch %s %s %s: numpy %s, intentloop %s" % (name, h, key, expected, got))
                    bad += 1
    print("checked %d objects: %s" % (len(cls), "ok" if bad == 0 else "%d mismatches" % bad))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
