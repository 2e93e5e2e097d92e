#!/usr/bin/env python3
"""Independent check of `intentloop export womd` (bridge/womd/WOMD.md).

Reads every TFRecord file of DIR in plain Python (checking both masked
CRC-32Cs of every record), parses each record with classes that protoc
generates from bridge/womd/womd.proto (Debian's python3-protobuf), and compares
every scenario with the dataset read by h5py: one scenario per (run, sample
time), its 91 timestamps, each target's 91 states and validity, the labels of
labels.json, each agent's object id (the same in every scene of its run), the
map's lane links and the signal steps.

    /usr/bin/python3 tests/tools/check_womd.py DATA.h5 DIR
Prints a summary; exits 1 when anything differs.
"""
import collections
import glob
import importlib
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile

import h5py
import numpy as np

from dataset_windows import sample_windows

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def crc32c(data):
    table = crc32c.table
    c = 0xFFFFFFFF
    for b in data:
        c = table[(c ^ b) & 0xFF] ^ (c >> 8)
    return c ^ 0xFFFFFFFF


def _table():
    t = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        t.append(c)
    return t


crc32c.table = _table()


def masked(crc):
    return (((crc >> 15) | (crc << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def records(path):
    """Every record's bytes; raises ValueError naming the file and record on a bad frame or CRC."""
    data = open(path, "rb").read()
    at, n = 0, 0
    while at < len(data):
        if at + 12 > len(data):
            raise ValueError(f"{path}: record {n}: truncated header")
        head = data[at:at + 8]
        (length,) = struct.unpack("<Q", head)
        (head_crc,) = struct.unpack("<I", data[at + 8:at + 12])
        if masked(crc32c(head)) != head_crc:
            raise ValueError(f"{path}: record {n}: length CRC mismatch")
        body = data[at + 12:at + 12 + length]
        if len(body) != length or at + 16 + length > len(data):
            raise ValueError(f"{path}: record {n}: truncated data")
        (body_crc,) = struct.unpack("<I", data[at + 12 + length:at + 16 + length])
        if masked(crc32c(body)) != body_crc:
            raise ValueError(f"{path}: record {n}: data CRC mismatch")
        yield body
        at += 16 + length
        n += 1


def side_problems(scenario, lane, side, width_m):
    """A lane's boundary is a road line or edge half the lane's width from its middle point."""
    if side is None or side.WhichOneof("feature_data") not in ("road_line", "road_edge"):
        return [f"{scenario}: lane {lane.id} names a boundary that is no road line or edge"]
    line = side.road_line.polyline if side.HasField("road_line") else side.road_edge.polyline
    mid = lane.lane.polyline[len(lane.lane.polyline) // 2]
    best = min(segment_distance(mid, a, b) for a, b in zip(line, line[1:]))
    if abs(best - width_m / 2) > 0.1 * width_m:
        return [f"{scenario}: lane {lane.id}'s boundary {side.id} is {best:.2f} m from it, half its width is {width_m / 2:.2f} m"]
    return []


def segment_distance(p, a, b):
    ax, ay, bx, by = a.x, a.y, b.x, b.y
    dx, dy = bx - ax, by - ay
    t = 0.0 if dx == dy == 0 else max(0.0, min(1.0, ((p.x - ax) * dx + (p.y - ay) * dy) / (dx * dx + dy * dy)))
    return ((p.x - ax - t * dx) ** 2 + (p.y - ay - t * dy) ** 2) ** 0.5


def proto_module():
    out = tempfile.mkdtemp(prefix="womd-proto-")
    subprocess.run(["protoc", f"--proto_path={ROOT}/bridge/womd", f"--python_out={out}", "womd.proto"], check=True)
    sys.path.insert(0, out)
    module = importlib.import_module("womd_pb2")
    sys.path.remove(out)
    shutil.rmtree(out)  # imported: the generated file is no longer needed
    return module


def main():
    dataset, folder = sys.argv[1], sys.argv[2]
    pb = proto_module()
    f = h5py.File(dataset, "r")
    everything = json.load(open(os.path.join(folder, "labels.json")))
    labels, nets = everything["scenarios"], everything["nets"]
    stats = collections.Counter()
    runs, times = f["samples/run"][:], f["samples/time_s"][:]
    ids = [a.decode() for a in f["samples/agent_id"][:]]
    states, valid = sample_windows(f)
    scen = [a.decode() for a in f["runs/scenario"][:]]
    seeds = f["runs/seed"][:]
    # The dataset's scenes, in sample order.
    scenes = {}
    for i, (r, t) in enumerate(zip(runs, times)):
        key = f"{scen[r]}-seed{seeds[r]}-t{int(round(t * 10))}"
        scenes.setdefault(key, []).append(i)
    problems, count, object_ids = [], 0, {}
    files = sorted(glob.glob(os.path.join(folder, "womd.tfrecord-*")))
    for path in files:
        for body in records(path):
            s = pb.Scenario()
            s.ParseFromString(body)
            count += 1
            members = scenes.get(s.scenario_id)
            if members is None:
                problems.append(f"{s.scenario_id}: no such scene in the dataset")
                continue
            t = times[members[0]]
            if len(s.timestamps_seconds) != 91 or s.current_time_index != 10 or abs(s.timestamps_seconds[10] - t) > 1e-9:
                problems.append(f"{s.scenario_id}: timestamps")
            if [p.track_index for p in s.tracks_to_predict] != list(range(len(members))):
                problems.append(f"{s.scenario_id}: tracks_to_predict")
            lab = labels[s.scenario_id]
            if [x["agent_id"] for x in lab["targets"]] != [ids[i] for i in members]:
                problems.append(f"{s.scenario_id}: labels' targets")
            # A track's id is its agent's rank among the run's agents: the same agent, the same id, in every scene.
            run = (lab["run"], lab["seed"])
            for tr, sumo_id in zip(s.tracks, lab["track_ids"]):
                if object_ids.setdefault((run, sumo_id), tr.id) != tr.id:
                    problems.append(f"{s.scenario_id}: {sumo_id} is object {tr.id} here, {object_ids[(run, sumo_id)]} before")
            if len({tr.id for tr in s.tracks}) != len(s.tracks):
                problems.append(f"{s.scenario_id}: two tracks share an id")
            for k, i in enumerate(members):
                tr = s.tracks[k]
                ok = np.array([st.valid for st in tr.states])
                if not np.array_equal(ok, valid[i]):
                    problems.append(f"{s.scenario_id}: validity of {ids[i]}")
                    continue
                xy = np.array([[st.center_x, st.center_y] for st in tr.states])
                if not np.array_equal(xy[ok], states[i][ok][:, :2].astype(np.float64)):
                    problems.append(f"{s.scenario_id}: positions of {ids[i]}")
            features = {m.id: m for m in s.map_features}
            widths = {row[0]: row[2] for row in nets[lab["net"]]["lanes"]}
            for m in s.map_features:
                kind = m.WhichOneof("feature_data")
                if kind == "lane":
                    for e in list(m.lane.entry_lanes) + list(m.lane.exit_lanes):
                        if e not in features:
                            problems.append(f"{s.scenario_id}: lane {m.id} links to {e}, not exported")
                    for b in list(m.lane.left_boundaries) + list(m.lane.right_boundaries):
                        problems += side_problems(s.scenario_id, m, features.get(b.boundary_feature_id), widths[m.id])
                elif kind == "stop_sign" and not all(features.get(x) and features[x].HasField("lane") for x in m.stop_sign.lane):
                    problems.append(f"{s.scenario_id}: stop sign {m.id} names a lane not exported")
                stats[kind] += 1
            if len(s.dynamic_map_states) != 91:
                problems.append(f"{s.scenario_id}: {len(s.dynamic_map_states)} signal steps")
            if not 0 <= s.sdc_track_index < len(s.tracks):
                problems.append(f"{s.scenario_id}: sdc_track_index {s.sdc_track_index}")
    if count != len(scenes):
        problems.append(f"{count} scenarios for {len(scenes)} scenes")
    for p in problems[:20]:
        print(p, file=sys.stderr)
    kinds = ", ".join(f"{stats[k]} {k}" for k in ("lane", "road_line", "road_edge", "crosswalk", "stop_sign"))
    print(f"{count} scenarios in {len(files)} files, every CRC checked, {len(problems)} problems; map features: {kinds}")
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
