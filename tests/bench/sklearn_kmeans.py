#!/usr/bin/env python3
"""Peer for bench_intents: scikit-learn KMeans (k-means++, n_init=1) on the same
road-graph points. Input: a binary file of agents, each `uint32 n` then n (x, y)
float64 pairs. Output: one JSON line per agent with fit seconds and inertia
(null for fewer points than clusters)."""
import json
import struct
import sys
import time

import numpy as np
from sklearn.cluster import KMeans


def main(path, k):
    data = open(path, "rb").read()
    offset = 0
    # Warm-up so that first-call overheads (imports, thread pools) are not charged.
    KMeans(n_clusters=k, init="k-means++", n_init=1, random_state=0).fit(np.random.rand(500, 2))
    while offset < len(data):
        (n,) = struct.unpack_from("<I", data, offset)
        offset += 4
        x = np.frombuffer(data, dtype="<f8", count=2 * n, offset=offset).reshape(n, 2).copy()
        offset += 16 * n
        if n < k:  # scikit-learn refuses fewer points than clusters; ours pads
            print(json.dumps({"n": n, "seconds": None, "inertia": None}))
            continue
        best = float("inf")
        inertia = None
        for _ in range(3):
            t = time.perf_counter()
            km = KMeans(n_clusters=k, init="k-means++", n_init=1, random_state=0).fit(x)
            best = min(best, time.perf_counter() - t)
            inertia = km.inertia_
        print(json.dumps({"n": n, "seconds": best, "inertia": inertia}))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
