"""Constant velocity in numpy, as intentloop's built-in `cv`: each target's
speed and heading at t, held for 8 s. Its metrics are byte-identical to
`--predictor cv` (tested), so it is also a template for your own model.

    intentloop eval DATA.h5 --predictor py:predictor/python/examples/constant_velocity.py:ConstantVelocity -o OUT
"""
import math

import numpy as np

import intentloop


class ConstantVelocity:
    name = "py-cv"

    def predict(self, scene):
        """One mode per target: (xy (T, 1, 80, 2), scores (T, 1))."""
        targets = scene.targets
        xy = np.empty((len(targets), 1, intentloop.FUTURE_STEPS, 2))
        for row, agent in enumerate(targets):
            x, y = scene.xy[agent, -1]
            heading = scene.heading_rad[agent, -1]
            speed = max(0.0, scene.speed_mps[agent, -1])
            # The same operations, in the same order, as the C++ roll-out (math.cos is the C library's).
            v_mid = 0.5 * (scene.speed_mps[agent, -1] + speed)
            dx = v_mid * intentloop.STEP_LENGTH_S * math.cos(heading)
            dy = v_mid * intentloop.STEP_LENGTH_S * math.sin(heading)
            for step in range(intentloop.FUTURE_STEPS):
                x += dx
                y += dy
                xy[row, 0, step] = (x, y)
        return xy, np.ones((len(targets), 1))
