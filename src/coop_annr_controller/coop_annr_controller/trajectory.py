"""Desired object trajectories x_d(t) = [X_d, Y_d, R_d] with velocity and acceleration.

Paper Sec. 4.1/4.2: circle X_d = 0.2 cos(0.2 pi t), Y_d = 0.2 sin(0.2 pi t) + 0.8, R_d = 0;
straight X_d = 0, Y_d = 0.8 - 0.2 cos(0.2 pi t), R_d = 0. Plus `hold` and a user-defined
sinusoid per axis, given as nested parameters (SPECS; YAML form):
    trajectory: {type: sinusoid, offset: [x, y, R], amplitude: [..], frequency: [..] (rad/s), phase: [..] (rad)}
`hold` holds `offset`. The same dict (or a name) is what `make` takes.
"""
from __future__ import annotations

import json
import math

import numpy as np

from coop_common.defaults import INITIAL_POSE
from coop_common.spec import ParameterError, Spec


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


def hold(pose=INITIAL_POSE):
    return Sinusoid(pose, name="hold")


TYPES = ("circle", "straight", "hold", "sinusoid")
SPECS = [
    Spec("trajectory.type", "circle", "desired object trajectory: circle, straight (the paper's), hold (offset), "
         "sinusoid", choices=TYPES),
    Spec("trajectory.offset", list(INITIAL_POSE), "sinusoid: offset o per axis; hold: the pose held", "m, m, rad"),
    Spec("trajectory.amplitude", [0.0, 0.0, 0.0], "sinusoid: amplitude a per axis", "m, m, rad"),
    Spec("trajectory.frequency", [0.0, 0.0, 0.0], "sinusoid: angular frequency w per axis", "rad/s"),
    Spec("trajectory.phase", [0.0, 0.0, 0.0], "sinusoid: phase p per axis", "rad"),
]
_FIELDS = ("offset", "amplitude", "frequency", "phase")


def parse(text: str):
    """A command line's trajectory: a name, or a JSON object (the YAML form above), checked by building it; raises
    ValueError with the reason."""
    spec = text
    if text.strip().startswith("{"):
        try:
            spec = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"trajectory: invalid JSON: {exc}") from None
    try:
        make(spec)
    except TypeError as exc:
        raise ValueError(f"trajectory {text}: {exc}") from None
    return spec


def make(spec) -> Sinusoid:
    """Build from a name ('circle' | 'straight' | 'hold') or a dict (YAML form above)."""
    if isinstance(spec, str):
        table = {"circle": circle, "straight": straight, "hold": hold}
        if spec not in table:
            raise ValueError(f"unknown trajectory '{spec}', expected one of {sorted(table)} or a dict")
        return table[spec]()
    spec = dict(spec)
    kind = spec.pop("type", "sinusoid")
    if kind in ("circle", "straight"):
        if spec:
            raise ValueError(f"trajectory '{kind}' takes no {sorted(spec)}: they are for sinusoid and hold")
        return make(kind)
    if kind == "hold":
        extra = set(spec) - {"pose", "offset"}
        if extra:
            raise ValueError(f"trajectory 'hold' takes only offset (the pose), not {sorted(extra)}")
        return hold(spec.get("offset", spec.get("pose", INITIAL_POSE)))
    if kind != "sinusoid":
        raise ValueError(f"unknown trajectory type '{kind}', expected one of {TYPES}")
    bad = set(spec) - set(_FIELDS)
    if bad:
        raise ValueError(f"sinusoid trajectory: unknown field(s) {sorted(bad)}, expected {list(_FIELDS)}")
    return Sinusoid(**spec)


START_TOL = 1e-9     # m, rad: how far a sim may start the disc from the trajectory's start


def start_mismatch(spec, pose) -> str | None:
    """Why a sim that starts the disc at `pose` [x, y, R] cannot run the trajectory `spec` (a name or dict), or None:
    the controllers would first pull the disc onto the trajectory, through grasp forces far beyond the run's."""
    x0 = [float(v) for v in make(spec)(0.0)[0]]
    pose = [float(v) for v in pose]
    err = max(abs(a - b) for a, b in zip(pose, x0))
    if err <= START_TOL:
        return None
    show = lambda v: "[" + ", ".join(f"{x:.9g}" for x in v) + "]"    # noqa: E731
    return (f"the sim starts the disc at {show(pose)} but the trajectory {describe(spec)} starts at {show(x0)} "
            f"({err:.3g} off)")


def describe(spec) -> str:
    """A trajectory spec in one line: its name (also for a dict that holds only the type), or its JSON form."""
    if isinstance(spec, str):
        return spec
    if set(spec) == {"type"}:
        return str(spec["type"])
    return json.dumps(spec, separators=(", ", ": "))


def from_params(values: dict) -> dict:
    """The nested `trajectory.*` parameters (validated by SPECS) -> the dict `make` takes. Fields left at
    their defaults are dropped, so a field set for the wrong type is refused instead of ignored."""
    defaults = {s.name: tuple(s.default) if isinstance(s.default, list) else s.default for s in SPECS}
    out = {"type": values.get("trajectory.type", "circle")}
    for f in _FIELDS:
        v = values.get(f"trajectory.{f}")
        if v is not None and tuple(v) != defaults[f"trajectory.{f}"]:
            out[f] = list(v)
    if out["type"] == "hold":
        out.setdefault("offset", list(INITIAL_POSE))
    try:
        make(out)
    except ValueError as exc:
        raise ParameterError(f"trajectory parameters: {exc}") from None
    return out


def to_params(spec) -> dict:
    """A name or dict -> the nested `trajectory.*` parameters (what the graph runner passes each node)."""
    d = {"type": spec} if isinstance(spec, str) else dict(spec)
    d.setdefault("type", "sinusoid")
    if "pose" in d:
        d["offset"] = d.pop("pose")
    make(d)
    return {f"trajectory.{k}": (list(map(float, v)) if k != "type" else v) for k, v in d.items()}
