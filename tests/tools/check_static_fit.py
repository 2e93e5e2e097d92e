#!/usr/bin/env python3
"""Independent check of `intents fit-static DATA.h5`: recomputes the 8 s
ground-truth endpoints in the agent frame from the dataset with numpy, and
checks that the fitted centres cluster them about as well as scikit-learn's
k-means (inertia within 1.5x of the median of its single seedings: on a few
dozen points one seeding varies by a third, while a wrong frame or sign is off
by far more) and that the counts in the provenance match.
Prints ours / sklearn inertia per class.
Usage: check_static_fit.py DATA.h5 [DATA.h5 ...] STATIC.json"""
import json, sys
import h5py
import numpy as np
from sklearn.cluster import KMeans
from dataset_windows import sample_windows

fit = json.load(open(sys.argv[-1]))
files = [h5py.File(p, "r") for p in sys.argv[1:-1]]
# A sample's states are its target's /agents row's window (bridge/data/DATASET.md).
windows = [sample_windows(f) for f in files]
hist = np.concatenate([w[:, :11] for w, _ in windows])
fut = np.concatenate([w[:, 11:] for w, _ in windows])
ok = np.concatenate([v[:, 11:] for _, v in windows]).astype(np.uint8)
cls = np.concatenate([f["samples/class"][:] for f in files])
keep = ok[:, -1] == 1
now, end = hist[keep, -1], fut[keep, -1]
c, sn = np.cos(now[:, 2]), np.sin(now[:, 2])
dx, dy = end[:, 0] - now[:, 0], end[:, 1] - now[:, 1]
pts = np.stack([c * dx + sn * dy, -sn * dx + c * dy], 1).astype(np.float64)
cls = cls[keep]
for i, name in enumerate(["vehicle", "cyclist", "pedestrian"]):
    p = pts[cls == i]
    centres = np.array(fit["classes"][name])
    assert f"{name} {len(p)}" in fit["provenance"], (name, len(p), fit["provenance"])
    ours = ((p[:, None, :] - centres[None]) ** 2).sum(-1).min(1).sum()
    ref = np.median([KMeans(n_clusters=len(centres), n_init=1, random_state=r).fit(p).inertia_ for r in range(8)])
    assert ours <= 1.5 * ref + 1e-6, (name, ours, ref)
    print("%s: %d endpoints, inertia ours / sklearn (median of 8 seedings) = %.3f" % (name, len(p), ours / ref))
    assert p[:, 0].min() - 1e-6 <= centres[:, 0].min() and centres[:, 0].max() <= p[:, 0].max() + 1e-6, name
print("ok")
