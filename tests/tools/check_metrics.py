#!/usr/bin/env python3
"""Independent cross-check of minADE, minFDE, miss rate, overlap rate and the
top mode's calibration (hit rate, mean score, expected calibration error):
recomputes them with numpy from an eval's predictions.h5 and compares with its
metrics.json. Rows without predictions are scene context: never scored, but
the others' top predictions overlap them. Exit 0 when every (class, horizon)
value agrees to 1e-6, 1 otherwise."""
import json
import sys

import h5py
import numpy as np

HORIZONS = {"3s": (5, 1.0, 2.0), "5s": (9, 1.8, 3.6), "8s": (15, 3.0, 6.0)}
CLASSES = ["vehicle", "cyclist", "pedestrian"]


def predicted_headings(xy):
    """(16, 2) positions -> heading per step: forward difference first, backward
    last, the mean of both unit directions in between."""
    d = np.diff(xy, axis=0)
    unit = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)
    mid = unit[1:] + unit[:-1]
    dirs = np.concatenate([d[:1], mid, d[-1:]])
    return np.arctan2(dirs[:, 1], dirs[:, 0])


def boxes_overlap(ca, ha, la, wa, cb, hb, lb, wb):
    """Separating axes, vectorised over the others (cb, hb, lb, wb arrays)."""
    ua = np.array([np.cos(ha), np.sin(ha)])
    va = np.array([-np.sin(ha), np.cos(ha)])
    ub = np.stack([np.cos(hb), np.sin(hb)], axis=-1)
    vb = np.stack([-np.sin(hb), np.cos(hb)], axis=-1)
    d = cb - ca
    apart = np.zeros(len(cb), dtype=bool)
    for axis in (np.broadcast_to(ua, ub.shape), np.broadcast_to(va, ub.shape), ub, vb):
        ra = 0.5 * la * np.abs(axis @ ua) + 0.5 * wa * np.abs(axis @ va)
        rb = 0.5 * lb * np.abs((axis * ub).sum(-1)) + 0.5 * wb * np.abs((axis * vb).sum(-1))
        apart |= np.abs((d * axis).sum(-1)) >= ra + rb
    return ~apart


def first_overlap_step(i, top, pred, scene_rows, gt, valid, heading, size):
    """The first 2 Hz step at which object i's top prediction overlaps another
    object of its scene, or 99."""
    xy = pred[i, top]
    head = predicted_headings(xy)
    others = scene_rows[scene_rows != i]
    for s in range(16):
        f = s * 5 + 4
        o = others[valid[others, f]]
        if len(o) and boxes_overlap(xy[s], head[s], size[i, 0], size[i, 1], gt[o, f], heading[o, f],
                                    size[o, 0], size[o, 1]).any():
            return s
    return 99


def calibration(tops):
    """The top mode's hit rate, mean score and expected calibration error in ten score bins."""
    if not tops:
        return {"top_mode_hit_rate": None, "top_mode_confidence": None, "top_mode_ece": None}
    conf, hit = np.array(tops).T
    bins = np.minimum((conf * 10).astype(int), 9)
    ece = sum(abs(hit[bins == b].sum() - conf[bins == b].sum()) for b in range(10)) / len(conf)
    return {"top_mode_hit_rate": float(hit.mean()), "top_mode_confidence": float(conf.mean()), "top_mode_ece": float(ece)}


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
    scene, size, score = f["scene"][:], f["size"][:], f["prediction_score"][:]
    rows_of = {}
    for i, sc in enumerate(scene):
        rows_of.setdefault(sc, []).append(i)
    rows_of = {k: np.array(v) for k, v in rows_of.items()}
    first = np.full(len(cls), 99)
    for i in np.where(count > 0)[0]:
        k = count[i]
        raw = score[i, :k]
        norm = raw / raw.sum() if raw.sum() > 0 else np.full(k, 1.0 / k)
        if scene[i] >= 0:
            first[i] = first_overlap_step(i, int(np.argmax(norm)), pred, rows_of[scene[i]], gt, valid, gt_heading, size)
    bad = 0
    for c, name in enumerate(CLASSES):
        for h, (p, lat_t, lon_t) in HORIZONS.items():
            ades, fdes, misses, overlapped, tops = [], [], [], [], []
            for i in np.where(cls == c)[0]:
                k = count[i]
                if k == 0:
                    continue
                if scene[i] >= 0:
                    overlapped.append(1.0 if first[i] <= p else 0.0)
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
                match = (np.abs(lat) / scale[i] <= lat_t) & (np.abs(lon) / scale[i] <= lon_t)
                misses.append(0.0 if match.any() else 1.0)
                raw = score[i, :k]
                norm = raw / raw.sum() if raw.sum() > 0 else np.full(k, 1.0 / k)
                top = int(np.argmax(norm))  # the first of equal scores, as a stable sort ranks them
                tops.append((norm[top], 1.0 if match[top] else 0.0))
            ours = metrics["classes"][name][h]
            expected_of = {key: float(np.mean(values)) if values else None for key, values in (
                ("min_ade_m", ades), ("min_fde_m", fdes), ("miss_rate", misses), ("overlap_rate", overlapped))}
            expected_of.update(calibration(tops))
            for key, expected in expected_of.items():
                got = ours[key]
                if (expected is None) != (got is None) or (expected is not None and abs(expected - got) > 1e-6):
                    print("mismatch %s %s %s: numpy %s, intentloop %s" % (name, h, key, expected, got))
                    bad += 1
    print("checked %d objects (%d scored, %d overlapping at 8 s, %d context): %s" % (
        len(cls), (count > 0).sum(), (first <= 15).sum(), (count == 0).sum(), "ok" if bad == 0 else "%d mismatches" % bad))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
