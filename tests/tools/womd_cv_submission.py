#!/usr/bin/env python3
"""Writes a WOMD MotionChallengeSubmission holding constant-velocity predictions
for every scenario of an `intentloop export womd` folder, computed here in plain
Python from the exported states, so `eval --predictions` can be checked against
`eval --predictor cv` by code that shares nothing with ours but the .proto.

    /usr/bin/python3 tests/tools/womd_cv_submission.py DIR OUT.bin [--modes N] [--drop-object]
--modes N writes N modes per target (the first constant velocity, the others
slower, at lower confidence); --drop-object leaves out the first target of the
first scenario (eval must refuse the file, naming it).
"""
import argparse
import glob
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from check_womd import proto_module, records  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("folder")
    ap.add_argument("output")
    ap.add_argument("--modes", type=int, default=1)
    ap.add_argument("--drop-object", action="store_true")
    args = ap.parse_args()
    pb = proto_module()
    sub = pb.MotionChallengeSubmission()
    sub.submission_type = pb.MotionChallengeSubmission.MOTION_PREDICTION
    sub.unique_method_name = "python-cv"
    first = True
    for path in sorted(glob.glob(os.path.join(args.folder, "womd.tfrecord-*"))):
        for body in records(path):
            s = pb.Scenario()
            s.ParseFromString(body)
            out = sub.scenario_predictions.add()
            out.scenario_id = s.scenario_id
            for k, req in enumerate(s.tracks_to_predict):
                if first and k == 0 and args.drop_object:
                    continue
                track = s.tracks[req.track_index]
                now = track.states[s.current_time_index]
                p = out.single_predictions.predictions.add()
                p.object_id = track.id
                for m in range(args.modes):
                    slow = 1.0 - 0.3 * m  # mode 0 is constant velocity
                    t = p.trajectories.add()
                    t.confidence = 1.0 / (1 + m)
                    for j in range(16):  # steps 15, 20, ..., 90: t + 0.5 s ... t + 8 s
                        tau = 0.5 * (j + 1)
                        t.trajectory.center_x.append(now.center_x + slow * now.velocity_x * tau)
                        t.trajectory.center_y.append(now.center_y + slow * now.velocity_y * tau)
            first = False
    with open(args.output, "wb") as f:
        f.write(sub.SerializeToString())
    print(f"{len(sub.scenario_predictions)} scenarios")


if __name__ == "__main__":
    main()
