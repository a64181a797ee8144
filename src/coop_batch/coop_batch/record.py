"""The typed record of a batch run, for N arms: what the plant and each arm's controller did at every step.

`RecordBuilder` collects the steps while the batch runner steps them; `Record` is the finished run, read by the bag
writer (batch_bag), the sweeps and the tests. `Record.to_run` gives the analysis `Run`, so a batch run and a bag of
the same run are scored by the one `metrics.summarize`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coop_analysis.metrics import Run


@dataclass
class ArmTrace:
    """One arm's columns, one row per recorded step."""
    q: np.ndarray                  # (n, 3) joint angles of state k (rad)
    qd: np.ndarray                 # (n, 3) joint velocities (rad/s)
    tau: np.ndarray                # (n, 3) the controller's command for state k (N m)
    applied: np.ndarray            # (n, 3) the effort that brought the plant to state k, after the drive limits
                                   # (what state k's JointState.effort carries)
    base: np.ndarray               # (n, 2) the controller's base estimate (m)
    wrench: np.ndarray             # (n, 3) the grasp wrench on the object (N, N, N m)
    results: list                  # the law's StepResult per step
    estimates: list                # the arm's own Estimate per step (what it sent its peers)
    clipped: int = 0               # commands the controller clipped at the source

    @property
    def yaw(self) -> np.ndarray:
        return np.array([r.yaw for r in self.results], float)


@dataclass
class Record:
    """A batch run: the shared columns, one ArmTrace per arm, and what describes the run."""
    t: np.ndarray                  # (n,) sim time of each step (s)
    pose: np.ndarray               # (n, 3) true object pose [x, y, R]
    twist: np.ndarray              # (n, 3) true object twist
    xd: np.ndarray                 # (n, 3) desired pose (the first arm's trajectory)
    internal: np.ndarray           # (n, 4) [squeeze, shear, moment, magnitude] of the internal force
    internal_norm: np.ndarray      # (n,) ||(I - G+ G) F|| (docs/physics.md P10)
    pair_squeeze: np.ndarray       # (n, pairs) the squeeze of each grasp pair
    peer_step: np.ndarray          # (n,) the oldest peer step any arm used
    arm: dict                      # arm id -> ArmTrace
    law: str
    variant: str
    edges: list                    # the communication graph [(i, j), ...]
    pairs: list                    # the grasp pairs (arm ids) of pair_squeeze
    true_base: dict                # arm id -> (x, y) true base (m)
    true_yaw: dict                 # arm id -> true base yaw (rad)
    rate_hz: float
    duration: float
    measured: list = field(default_factory=list)   # (delivery step, tracker Measurement)
    views: list = field(default_factory=list)      # (k, sim frames, sim marks, {arm: (frame, marks)})
    urdf: dict = field(default_factory=dict)       # arm id -> URDF text (recorded runs with views)

    @property
    def arms(self) -> tuple:
        return tuple(self.arm)

    @property
    def steps(self) -> int:
        return len(self.t)

    def to_run(self) -> Run:
        """The analysis Run of this record (what load_bag gives for its bag)."""
        internal = self.internal[:, 3] if self.steps else np.zeros(0)
        return Run(t=self.t, pose=self.pose, xd=self.xd, internal=internal,
                   q={a: tr.q for a, tr in self.arm.items()},
                   qd={a: tr.qd for a, tr in self.arm.items()},
                   tau={a: tr.tau for a, tr in self.arm.items()},
                   base={a: tr.base for a, tr in self.arm.items()},
                   yaw={a: tr.yaw for a, tr in self.arm.items()},
                   true_base={a: np.asarray(b) for a, b in self.true_base.items()},
                   period=1.0 / self.rate_hz, law=self.law, variant=self.variant, arms=self.arms,
                   edges=list(self.edges), internal_norm=self.internal_norm)


_SHARED = ("t", "pose", "twist", "xd", "internal", "internal_norm", "pair_squeeze", "peer_step")
_PER_ARM = ("q", "qd", "tau", "applied", "base", "wrench", "results", "estimates")
_OBJECTS = ("results", "estimates")          # per-arm columns kept as lists of objects


class RecordBuilder:
    """Rows appended step by step; `finish` turns them into a Record."""

    def __init__(self, arms):
        self.shared = {k: [] for k in _SHARED}
        self.per_arm = {a: {k: [] for k in _PER_ARM} for a in arms}
        self.views = []

    def add(self, **row):
        for k, v in row.items():
            self.shared[k].append(v)

    def add_arm(self, arm: int, **row):
        for k, v in row.items():
            self.per_arm[arm][k].append(v)

    def finish(self, clipped: dict, **meta) -> Record:
        shared = {k: np.asarray(v) for k, v in self.shared.items()}
        arm = {}
        for a, cols in self.per_arm.items():
            arrays = {k: (v if k in _OBJECTS else np.asarray(v).reshape(-1, 3 if k != "base" else 2))
                      for k, v in cols.items()}
            arm[a] = ArmTrace(**arrays, clipped=clipped[a])
        return Record(**shared, arm=arm, views=self.views, **meta)
