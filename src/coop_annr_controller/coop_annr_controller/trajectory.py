"""Desired object trajectories x_d(t) = [X_d, Y_d, R_d] with velocity and acceleration.

Paper Sec. 4.1/4.2: circle X_d = 0.2 cos(0.2 pi t), Y_d = 0.2 sin(0.2 pi t) + 0.8, R_d = 0;
straight X_d = 0, Y_d = 0.8 - 0.2 cos(0.2 pi t), R_d = 0. Plus `hold` and a user-defined
sum-of-sinusoids form loadable from YAML:
    trajectory: {type: sinusoid, offset: [x, y, R], amplitude: [..], frequency: [..] (rad/s), phase: [..] (rad)}
"""
from __future__ import annotations

import math

import numpy as np


class Sinusoid:
    """Per axis: x_j(t) = o_j + a_j sin(w_j t + p_j)."""

    def __init__(self, offset, amplitude=(0, 0, 0), frequency=(0, 0, 0), phase=(0, 0, 0), name="sinusoid"):
        self.o, self.a, self.w, self.p = (np.asarray(v, float).reshape(3) for v in (offset, amplitude, frequency, phase))
        for label, v in (("offset", self.o), ("amplitude", self.a), ("frequency", self.w), ("phase", self.p)):
            if not np.all(np.isfinite(v)):
                raise ValueError(f"trajectory {label} must be finite, got {v.tolist()}")
        self.name = name

    def __call__(self, t: float):
        arg = self.w * t + self.p
        s, c = np.sin(arg), np.cos(arg)
        return self.o + self.a * s, self.a * self.w * c, -self.a * self.w ** 2 * s


W_PAPER = 0.2 * math.pi


def circle():
    # X = 0.2 cos(wt) = 0.2 sin(wt + pi/2); Y = 0.8 + 0.2 sin(wt)
    return Sinusoid((0.0, 0.8, 0.0), (0.2, 0.2, 0.0), (W_PAPER, W_PAPER, 0.0), (math.pi / 2, 0.0, 0.0), "circle")


def straight():
    # Y = 0.8 - 0.2 cos(wt) = 0.8 + 0.2 sin(wt - pi/2)
    return Sinusoid((0.0, 0.8, 0.0), (0.0, 0.2, 0.0), (0.0, W_PAPER, 0.0), (0.0, -math.pi / 2, 0.0), "straight")


def hold(pose=(0.2, 0.8, 0.0)):
    return Sinusoid(pose, name="hold")


def make(spec) -> Sinusoid:
    """Build from a name ('circle' | 'straight' | 'hold') or a dict (YAML form above)."""
    if isinstance(spec, str):
        table = {"circle": circle, "straight": straight, "hold": hold}
        if spec not in table:
            raise ValueError(f"unknown trajectory '{spec}', expected one of {sorted(table)} or a dict")
        return table[spec]()
    spec = dict(spec)
    kind = spec.pop("type", "sinusoid")
    if kind == "hold":
        return hold(spec.get("pose", (0.2, 0.8, 0.0)))
    if kind != "sinusoid":
        raise ValueError(f"unknown trajectory type '{kind}'")
    return Sinusoid(**spec)
