"""Checks intentloop.read_samples (the Python module) against an independent
reading of the same .h5 with h5py: every sample's past and future positions,
validity, time and label, rebuilt from /samples, /agents, /tracks and /states
as bridge/data/DATASET.md describes them.
    PYTHONPATH=build/python /usr/bin/python3 tests/tools/check_python_reader.py DATA.h5"""
import sys

import h5py
import numpy as np

import intentloop

path = sys.argv[1]
mine = intentloop.read_samples(path)
f = h5py.File(path, 'r')
rows = f['samples/agent_row'][:]
steps = f['agents/step'][:][rows].astype(np.int64)
tracks = f['agents/track'][:][rows]
first = f['tracks/first_step'][:][tracks].astype(np.int64)
begin = f['tracks/state_begin'][:][tracks].astype(np.int64)
count = f['tracks/state_count'][:][tracks].astype(np.int64)
states, valid = f['states'][:], f['state_valid'][:]
problems = 0
n = len(rows)
assert len(mine['time_s']) == n, (len(mine['time_s']), n)
assert np.array_equal(mine['time_s'], f['samples/time_s'][:])
assert np.array_equal(mine['violation'], f['samples/violation'][:].astype(np.int8))
assert [a.decode() for a in f['samples/agent_id'][:]] == mine['agent_id']
for i in range(n):
    for name, offsets in (('past', range(-10, 1)), ('future', range(1, 81))):
        xy = np.zeros((len(offsets), 2))
        ok = np.zeros(len(offsets), bool)
        for k, o in enumerate(offsets):
            j = steps[i] + o - first[i]
            if 0 <= j < count[i] and valid[begin[i] + j]:
                ok[k] = True
                xy[k] = states[begin[i] + j, :2]
        if not np.array_equal(ok, mine[name + '_valid'][i]) or not np.array_equal(xy[ok], mine[name + '_xy'][i][ok]):
            problems += 1
            print(f'sample {i} ({mine["agent_id"][i]}): {name} differs', file=sys.stderr)
print(f'{n} samples, {problems} differ')
sys.exit(1 if problems else 0)
