"""Checks intentloop.read_samples (the Python module) against an independent
reading of the same .h5 with h5py: every sample's past and future positions,
validity, time and label, rebuilt from /samples, /agents, /tracks and /states
as bridge/data/DATASET.md describes them; and with neighbours=True every
sample's neighbours (ids, classes, pasts) from /neighbour_rows.
    PYTHONPATH=build/python /usr/bin/python3 tests/tools/check_python_reader.py DATA.h5"""
import sys

import h5py
import numpy as np

import intentloop
from dataset_windows import windows

path = sys.argv[1]
mine = intentloop.read_samples(path, neighbours=True)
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
# Scenes: the samples of one run and time share one id, numbered in order.
runs_times = list(zip(f['samples/run'][:], f['samples/time_s'][:]))
want_scene = np.cumsum([0] + [int(a != b) for a, b in zip(runs_times[:-1], runs_times[1:])])
assert np.array_equal(mine['scene'], want_scene), 'scene ids differ'
assert mine['scene'][-1] + 1 == len(set(runs_times)), 'a scene split in two'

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
# Neighbours: /neighbour_rows slices, their windows' first 11 states.
nb_begin = f['samples/neighbour_begin'][:].astype(np.int64)
nb_count = f['samples/neighbour_count'][:].astype(np.int64)
offset = mine['neighbour_offset']
assert np.array_equal(np.diff(offset), nb_count), 'neighbour counts differ'
nb_rows = f['neighbour_rows'][:].astype(np.int64)
rows_all = np.concatenate([nb_rows[b:b + c] for b, c in zip(nb_begin, nb_count)]) if n else np.zeros(0, np.int64)
nb_states, nb_valid = windows(f, rows_all)
past_valid = nb_valid[:, :11]
neighbour_problems = 0
if not np.array_equal(past_valid, mine['neighbour_past_valid']):
    neighbour_problems += 1
    print('neighbour validity differs', file=sys.stderr)
if not np.array_equal(np.where(past_valid[..., None], nb_states[:, :11, :2], 0), np.where(past_valid[..., None], mine['neighbour_past_xy'], 0)):
    neighbour_problems += 1
    print('neighbour positions differ', file=sys.stderr)
if not np.array_equal(np.where(past_valid, nb_states[:, :11, 2], 0), np.where(past_valid, mine['neighbour_past_heading_rad'], 0)):
    neighbour_problems += 1
    print('neighbour headings differ', file=sys.stderr)
agent_ids = f['agents/agent_id'][:]
if [a.decode() for a in agent_ids[rows_all]] != mine['neighbour_id']:
    neighbour_problems += 1
    print('neighbour ids differ', file=sys.stderr)
if not np.array_equal(f['agents/class'][:][rows_all].astype(np.int8), mine['neighbour_class']):
    neighbour_problems += 1
    print('neighbour classes differ', file=sys.stderr)
problems += neighbour_problems
print(f'{n} samples, {len(rows_all)} neighbour rows, {problems} differ')
sys.exit(1 if problems else 0)
