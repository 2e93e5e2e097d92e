"""A small multimodal PyTorch predictor, trained in Python on a recording.

Each target's last second (11 states) in its own frame at t goes through a
two-layer MLP to 6 trajectories of 80 steps (10 Hz, 8 s) and their scores,
learnt winner-takes-all as MTR and MultiPath do: the mode nearest the ground
truth is pulled towards it, and the scores learn which mode that was.

Train (the dataset reader is the `intentloop` module in build/python):

    PYTHONPATH=build/python /usr/bin/python3 predictor/python/examples/torch_mlp.py \\
        train DATA.h5 -o mlp.pt --epochs 30

Predict with it, wherever a predictor is named (options are keyword arguments
of the constructor; a relative path is taken from the working folder):

    intentloop eval DATA.h5 --predictor py:predictor/python/examples/torch_mlp.py:TorchMlp:weights=mlp.pt -o OUT
    intentloop drive scenarios/closed_loop/grid_small_ego.yaml \\
        --predictor py:predictor/python/examples/torch_mlp.py:TorchMlp:weights=mlp.pt -o OUT

Same data, seed and options: the same weights, byte for byte (one thread,
a fixed shuffle).
"""
import argparse
import io
import os
import sys

import numpy as np
import torch

MODES = 6
HISTORY = 11
FUTURE = 80
POSITION_SCALE_M = 10.0   # features and outputs in tens of metres: inputs of order 1
SPEED_SCALE_MPS = 10.0
FEATURES = HISTORY * 6 + 3 + 2


def agent_frame_features(xy, heading, speed, valid, agent_class, length_m, width_m):
    """(N, FEATURES) float32: the history in each agent's frame at t (the last step).

    xy (N, 11, 2), heading/speed/valid (N, 11), agent_class (N,), length/width (N,).
    Returns the features and each agent's pose at t (origin (N, 2), heading (N,)).
    """
    # Invalid steps may hold anything (NaN in a live scene): zeros, flagged by the validity feature.
    xy = np.where(valid[..., None], xy, xy[:, -1:, :])
    heading = np.where(valid, heading, heading[:, -1:])
    speed = np.where(valid, speed, 0.0)
    origin = xy[:, -1, :]
    h0 = heading[:, -1]
    c, s = np.cos(h0)[:, None], np.sin(h0)[:, None]
    d = xy - origin[:, None, :]
    local_x = c * d[..., 0] + s * d[..., 1]
    local_y = -s * d[..., 0] + c * d[..., 1]
    dh = heading - h0[:, None]
    ok = valid.astype(np.float64)
    steps = np.stack([local_x / POSITION_SCALE_M * ok, local_y / POSITION_SCALE_M * ok, np.cos(dh) * ok, np.sin(dh) * ok,
                      speed / SPEED_SCALE_MPS * ok, ok], axis=-1)
    one_hot = np.eye(3)[np.clip(agent_class.astype(np.int64), 0, 2)]
    size = np.stack([length_m, width_m], axis=-1) / 5.0
    features = np.concatenate([steps.reshape(len(xy), -1), one_hot, size], axis=1)
    return features.astype(np.float32), origin, h0


class Net(torch.nn.Module):
    def __init__(self, hidden=256):
        super().__init__()
        self.body = torch.nn.Sequential(torch.nn.Linear(FEATURES, hidden), torch.nn.ReLU(), torch.nn.Linear(hidden, hidden),
                                        torch.nn.ReLU())
        self.trajectories = torch.nn.Linear(hidden, MODES * FUTURE * 2)
        self.scores = torch.nn.Linear(hidden, MODES)

    def forward(self, features):
        z = self.body(features)
        return self.trajectories(z).view(-1, MODES, FUTURE, 2), self.scores(z)


def winner_takes_all_loss(trajectories, logits, future, future_valid):
    """Smooth L1 of the nearest mode (mean displacement over the valid steps) plus the scores' cross-entropy."""
    w = future_valid[:, None, :].float()
    distance = torch.linalg.norm(trajectories - future[:, None], dim=-1)          # (N, MODES, FUTURE)
    ade = (distance * w).sum(-1) / w.sum(-1).clamp(min=1.0)
    best = ade.argmin(dim=1)
    chosen = trajectories[torch.arange(len(best)), best]
    regression = torch.nn.functional.smooth_l1_loss(chosen, future, reduction="none").sum(-1)
    regression = (regression * future_valid.float()).sum(-1) / future_valid.float().sum(-1).clamp(min=1.0)
    return regression.mean() + torch.nn.functional.cross_entropy(logits, best)


def training_arrays(path):
    """Features, agent-frame futures (in tens of metres) and their validity of a recording's usable samples."""
    import intentloop  # build/python: the dataset reader
    d = intentloop.read_samples(path)
    keep = d["past_valid"][:, -1] & d["future_valid"].any(axis=1) & ~d["sumo_contact"]
    if not keep.any():
        raise SystemExit(f"{path}: no sample with a state at t and a valid future")
    features, origin, h0 = agent_frame_features(d["past_xy"][keep], d["past_heading_rad"][keep], d["past_speed_mps"][keep],
                                                d["past_valid"][keep], d["agent_class"][keep], d["length_m"][keep], d["width_m"][keep])
    c, s = np.cos(h0)[:, None], np.sin(h0)[:, None]
    f = d["future_xy"][keep] - origin[:, None, :]
    future = np.stack([c * f[..., 0] + s * f[..., 1], -s * f[..., 0] + c * f[..., 1]], axis=-1) / POSITION_SCALE_M
    return torch.from_numpy(features), torch.from_numpy(future.astype(np.float32)), torch.from_numpy(d["future_valid"][keep])


def train(args):
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    features, future, future_valid = training_arrays(args.dataset)
    net = Net(args.hidden)
    optimiser = torch.optim.Adam(net.parameters(), lr=args.lr)
    shuffle = torch.Generator().manual_seed(args.seed)
    n = len(features)
    for epoch in range(args.epochs):
        order = torch.randperm(n, generator=shuffle)
        total = 0.0
        for start in range(0, n, args.batch):
            batch = order[start:start + args.batch]
            trajectories, logits = net(features[batch])
            loss = winner_takes_all_loss(trajectories, logits, future[batch], future_valid[batch])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss) * len(batch)
        print(f"epoch {epoch + 1}/{args.epochs}: loss {total / n:.4f} over {n} samples", flush=True)
    state = {"format": "intentloop-torch-mlp", "hidden": args.hidden, "weights": net.state_dict()}
    # Saved through a buffer: a file name would be the archive's record prefix (other name, other bytes).
    buffer = io.BytesIO()
    torch.save(state, buffer)
    tmp = args.output + ".tmp"
    with open(tmp, "wb") as out:
        out.write(buffer.getvalue())
    os.replace(tmp, args.output)  # atomic: no half-written weights
    print(f"wrote {args.output}")


class TorchMlp:
    """intentloop's predictor interface (PYTHON.md): constructed once, predict(scene) per scene."""

    name = "py-torch-mlp"

    def __init__(self, weights, threads="1"):
        torch.set_num_threads(int(threads))
        if not os.path.isfile(weights):
            raise FileNotFoundError(f"weights={weights}: no such file (train one: torch_mlp.py train DATA.h5 -o {weights})")
        state = torch.load(weights, map_location="cpu")
        if not isinstance(state, dict) or state.get("format") != "intentloop-torch-mlp":
            raise ValueError(f"weights={weights}: not a torch_mlp.py checkpoint")
        self.net = Net(int(state["hidden"]))
        self.net.load_state_dict(state["weights"])
        self.net.eval()

    def predict(self, scene):
        import intentloop
        t = scene.targets
        agent_class = scene.agent_class[t]
        features, origin, h0 = agent_frame_features(scene.xy[t], scene.heading_rad[t], scene.speed_mps[t], scene.valid[t], agent_class,
                                                    scene.length_m[t], scene.width_m[t])
        with torch.no_grad():
            trajectories, logits = self.net(torch.from_numpy(features))
        local = trajectories.double().numpy() * POSITION_SCALE_M                  # (T, MODES, FUTURE, 2)
        c, s = np.cos(h0)[:, None, None], np.sin(h0)[:, None, None]
        xy = np.empty_like(local)
        xy[..., 0] = origin[:, None, None, 0] + c * local[..., 0] - s * local[..., 1]
        xy[..., 1] = origin[:, None, None, 1] + s * local[..., 0] + c * local[..., 1]
        scores = torch.softmax(logits.double(), dim=1).numpy()
        order = np.argsort(-scores, axis=1, kind="stable")                         # best first
        rows = np.arange(len(t))[:, None]
        scores = scores[rows, order]
        assert xy.shape[2] == intentloop.FUTURE_STEPS
        return xy[rows, order], scores / scores.sum(axis=1, keepdims=True)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train on a recording (intentloop record)")
    t.add_argument("dataset")
    t.add_argument("-o", "--output", required=True, help="the weights, e.g. mlp.pt")
    t.add_argument("--epochs", type=int, default=30)
    t.add_argument("--batch", type=int, default=256)
    t.add_argument("--lr", type=float, default=1e-3)
    t.add_argument("--hidden", type=int, default=256)
    t.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    train(args)


if __name__ == "__main__":
    main(sys.argv[1:])
