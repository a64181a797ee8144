"""A simulated object-pose sensor (motion capture or a camera on the disc). No rclpy.

It measures the TRUE disc pose [x, y, R] every `1 / rate` s of sim time, on the control grid, with Gaussian
noise, bursts of dropouts and a fraction of outliers, and delivers each measurement `latency` s later (the stamp
stays the measurement time, as a real sensor's does). Everything is keyed to the step: the noise of the sample
taken at step k comes from a generator seeded with (seed, k), so a run is reproducible and the batch runner and
the tracker node give the same measurements whatever their timing.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from coop_common.contract import steps_per_sample
from coop_common.spec import check_all, doc, specs_of


@dataclass
class TrackerParams:
    rate: float = field(default=50.0, metadata=doc("measurement rate (sim time); must divide the control rate", "Hz",
                                                   lo=0.0, lo_open=True, hi=10_000.0))
    latency: float = field(default=0.02, metadata=doc("delivery delay after the measurement time (the stamp)", "s",
                                                      lo=0.0, hi=10.0))
    noise_position: float = field(default=1e-3, metadata=doc("standard deviation of x and y", "m", lo=0.0))
    noise_angle: float = field(default=1e-3, metadata=doc("standard deviation of R", "rad", lo=0.0))
    outlier_fraction: float = field(default=0.0, metadata=doc("fraction of samples replaced by an outlier", lo=0.0,
                                                              hi=1.0))
    outlier_size: float = field(default=0.05, metadata=doc("outlier offset: this far in a random direction", "m",
                                                           lo=0.0))
    dropout_start: list = field(default_factory=list, metadata=doc("start times of dropout bursts (sim time)", "s",
                                                                   length=-1, elem="float"))
    dropout_length: float = field(default=0.0, metadata=doc("length of each dropout burst", "s", lo=0.0))
    seed: int = field(default=1, metadata=doc("noise seed (with the step: reproducible)", lo=0, hi=2**31 - 1))

    def validate(self):
        check_all(specs_of(self), {k: getattr(self, k) for k in self.__dataclass_fields__})
        return self


@dataclass
class Measurement:
    step: int                 # the step the sample was taken at (its stamp: step * period)
    deliver_step: int         # the step at which it is delivered (step + latency)
    pose: np.ndarray          # measured [x, y, R]
    covariance: np.ndarray    # 3 x 3 (x, y, R) the sensor claims: noise_position^2, noise_angle^2
    outlier: bool = False     # for the record (a consumer never sees this)
    available: bool = True    # False: a sample lost in a dropout; still delivered, as a "no data" marker, so a
                              # lockstep consumer knows it will not come (covariance[0] = -1 on the topic)


class Tracker:
    """`sample(k, true_pose)` at every control step k; `deliver(k)` the measurements due at step k (including the
    "no data" markers of samples lost in a dropout: `available` False)."""

    def __init__(self, params: TrackerParams, control_rate_hz: float):
        self.p = params.validate()
        self.every = steps_per_sample(params.rate, control_rate_hz, "tracker")
        self.delay = int(round(params.latency * control_rate_hz))
        self.dt = 1.0 / control_rate_hz
        self.cov = np.diag([params.noise_position ** 2, params.noise_position ** 2, params.noise_angle ** 2])
        self.pending = []
        self.taken = self.dropped = self.outliers = 0

    def in_dropout(self, t: float) -> bool:
        return any(s <= t < s + self.p.dropout_length for s in self.p.dropout_start)

    def sample(self, k: int, true_pose) -> Measurement | None:
        if k % self.every:
            return None
        if self.in_dropout(k * self.dt):
            self.dropped += 1
            m = Measurement(k, k + self.delay, np.full(3, np.nan), np.full((3, 3), np.nan), available=False)
            self.pending.append(m)
            return m
        rng = np.random.default_rng([self.p.seed, k])
        noise = rng.normal(size=3) * [self.p.noise_position, self.p.noise_position, self.p.noise_angle]
        pose = np.asarray(true_pose, float)[:3] + noise
        outlier = bool(rng.uniform() < self.p.outlier_fraction)
        if outlier:
            a = rng.uniform(0.0, 2 * math.pi)
            pose[:2] += self.p.outlier_size * np.array([math.cos(a), math.sin(a)])
            self.outliers += 1
        m = Measurement(k, k + self.delay, pose, self.cov.copy(), outlier)
        self.taken += 1
        self.pending.append(m)
        return m

    def deliver(self, k: int) -> list:
        due = [m for m in self.pending if m.deliver_step <= k]
        self.pending = [m for m in self.pending if m.deliver_step > k]
        return due
