"""Rows of an intentloop dataset's /agents with their states, read with numpy
alone (bridge/data/DATASET.md, schema 6): a row at step t is a window of its
agent's track in /states, t - 1.0 s ... t + 8.0 s."""
import numpy as np


def windows(f, rows):
    """States (len(rows), 91, 9) and validity (len(rows), 91) of /agents `rows`.
    Index 10 is t: [:, :11] is the history, [:, 11:] the future."""
    history = int(f.attrs["history_steps"])
    future = int(f.attrs["future_steps"])
    rows = np.asarray(rows, dtype=np.int64)
    track = f["agents/track"][:].astype(np.int64)[rows]
    step = f["agents/step"][:].astype(np.int64)[rows]
    first = f["tracks/first_step"][:].astype(np.int64)[track]
    begin = f["tracks/state_begin"][:].astype(np.int64)[track]
    count = f["tracks/state_count"][:].astype(np.int64)[track]
    at = (step - first)[:, None] + np.arange(-(history - 1), future + 1)[None, :]
    inside = (at >= 0) & (at < count[:, None])
    index = begin[:, None] + np.where(inside, at, 0)
    states = np.where(inside[..., None], f["states"][:][index], 0).astype(np.float32)
    valid = inside & (f["state_valid"][:][index] == 1)
    return states, valid


def sample_windows(f, keep=slice(None)):
    """The windows of the samples' own rows (samples/agent_row), as windows()."""
    return windows(f, f["samples/agent_row"][:][keep])
