"""Absolute base calibration from an object-pose sensor (docs/control.md, D8). No rclpy.

Encoders alone see only the RELATIVE base error (e_s, Eq. 12): the common mode is unobservable (docs/control.md).
A measurement z of the disc position [x, y] at step j (motion capture, a camera) closes that gap. The arm's own
object estimate of that step is x_hat(j) = Y(q_j) theta(j), and the base enters Y theta with an identity block
(Eq. 3), so every measurement is a direct observation of the true base b:

    y_j = b_hat(j) - (x_hat(j) - z_j) = b + v_j,   v_j ~ N(0, R_j)               (D8.1)

where b_hat(j) is the base estimate x_hat(j) was computed with (stored with it: `Estimate.base`). A Kalman filter
on the static b (P_0 = `initial_sigma`^2 I, process noise `process_noise`) fuses them:

    nu = y_j - b_kf,  S = P + R_j,  gate: nu^T S^-1 nu <= chi2_2(1 - gate_alpha) (outliers are rejected)
    K = P S^-1,  b_kf += K nu,  P = (I - K) P                                    (D8.2)

and the law's base estimate is pulled to b_kf with rate `gain` on top of Eq. 25 (working: -kappa Y_B^T e_s):

    d b_hat / dt = -kappa Y_B^T e_s - gain (b_hat - b_kf)                         (D8.3)

Timing (batch = DDS): a sample stamped j is applied at step j + `apply_delay` (>= the sensor's latency); in
lockstep the controller waits for every sample due by then (a dropout is delivered as a "no data" marker), at most
`wait_timeout` s of wall time each. Without samples (a dropout) b_kf holds and so does the absolute base.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
import time

import numpy as np

from coop_common.contract import steps_per_sample
from coop_common.spec import check_all, doc, specs_of


@dataclass
class CalibrationParams:
    rate: float = field(default=50.0, metadata=doc("the sensor's sample rate (a sample every 1/rate s of sim time, "
                                                   "from step 0)", "Hz", lo=0.0, lo_open=True, hi=10_000.0))
    apply_delay: float = field(default=0.04, metadata=doc("a sample is applied this long after its stamp (>= the "
                                                          "sensor's latency; lockstep waits for it)", "s", lo=0.0,
                                                          lo_open=True, hi=0.25))
    gain: float = field(default=5.0, metadata=doc("rate of the pull of the base estimate to the filter's (D8.3)", "1/s",
                                                  lo=0.0))
    initial_sigma: float = field(default=0.01, metadata=doc("standard deviation of the believed base (P_0)", "m",
                                                            lo=0.0, lo_open=True))
    process_noise: float = field(default=1e-8, metadata=doc("random-walk intensity of the true base", "m^2/s", lo=0.0))
    gate_alpha: float = field(default=0.001, metadata=doc("chi-square gate: a sample this improbable is an outlier",
                                                          lo=0.0, lo_open=True, hi=1.0))
    yaw: bool = field(default=False, metadata=doc("also calibrate the base yaw from the measured orientation (D9): "
                                                  "the filter's state is then [B_x, B_y, yaw]"))
    initial_sigma_yaw: float = field(default=0.05, metadata=doc("standard deviation of the believed yaw (P_0)", "rad",
                                                                lo=0.0, lo_open=True))
    wait_timeout: float = field(default=1.0, metadata=doc("lockstep: wait at most this long (wall) for a due sample, "
                                                          "then go on without it (counted)", "s", lo=0.0, lo_open=True))


class BaseCalibration:
    """One arm's absolute-base filter. `put()` every sample the sensor delivers (or its marker); the law calls
    `apply_due(k, own)` once per step; `pull(theta_base)` is D8.3's second term."""

    def __init__(self, params: CalibrationParams, control_rate_hz: float, believed_base, believed_yaw: float = 0.0,
                 clock=time.monotonic):
        check_all(specs_of(params), {k: getattr(params, k) for k in params.__dataclass_fields__})
        self.p, self.every, self.dt = params, steps_per_sample(params.rate, control_rate_hz), 1.0 / control_rate_hz
        self.delay = max(1, int(math.ceil(params.apply_delay * control_rate_hz - 1e-9)))
        self.yaw, n = bool(params.yaw), 3 if params.yaw else 2
        self.b = np.array([*np.asarray(believed_base, float)[:2], believed_yaw][:n])   # [B_x, B_y(, yaw)]
        self.P = np.diag([params.initial_sigma ** 2] * 2 + [params.initial_sigma_yaw ** 2] * (n - 2))
        self.Q = np.diag([params.process_noise] * 2 + [params.process_noise] * (n - 2))  # per second (yaw: rad^2/s)
        self.gate = chi2_quantile(n, 1.0 - params.gate_alpha)
        self.inbox, self.clock = {}, clock
        self.next_due = None                                     # oldest expected sample stamp not yet applied
        self.waiting_since = None
        self.applied = self.outliers = self.markers = self.missed = self.late = self.unusable = 0
        self.last_applied, self.last_used = -1, None
        self.first_due = math.inf                                # the step the oldest sample in the inbox is due at

    # -- inputs ---------------------------------------------------------------------------------
    def put(self, step: int, pose=None, cov=None):
        """A sample stamped `step`: pose [x, y, ...] and covariance (>= 2 x 2: x, y); None = a "no data" marker.
        Returns an error string for a sample that is refused (off the grid, non-finite, not positive definite)."""
        if step % self.every or step < 0:
            return f"sample stamped at step {step}: not on the sensor's {self.every}-step grid"
        if pose is not None:
            n = 3 if self.yaw else 2
            z, R = np.asarray(pose, float)[:n], np.asarray(cov, float)[:n, :n]
            if not (np.all(np.isfinite(z)) and np.all(np.isfinite(R)) and R[0, 0] > 0 and np.linalg.det(R) > 0):
                return f"sample stamped at step {step}: pose {z.tolist()}, covariance {R.tolist()} unusable"
            pose = (z, R)
        if step <= self.last_applied:
            self.late += 1                                       # realtime: after its step (counted, not applied)
            return None
        self.inbox[step] = pose
        self.first_due = min(self.first_due, step + self.delay)
        return None

    def start(self, k: int):
        """The first step this controller answers (0, or a restart's): samples from then on are expected."""
        if self.next_due is None:
            self.next_due = -(-k // self.every) * self.every

    def waiting(self, k: int) -> bool:
        """Lockstep: is a sample due by step k missing? (True for at most `wait_timeout` s per sample.)"""
        self.start(k)
        j = self.next_due
        if j + self.delay > k or j in self.inbox:
            self.waiting_since = None
            return False
        now = self.clock()
        if self.waiting_since is None:
            self.waiting_since = now
        if now - self.waiting_since < self.p.wait_timeout:
            return True
        last = (k - self.delay) // self.every * self.every        # given up: every due sample not in yet is missed
        self.missed += sum(1 for i in range(j, last + 1, self.every) if i not in self.inbox)
        self.next_due, self.waiting_since = last + self.every, None
        return False

    # -- the law's side ----------------------------------------------------------------------------
    def apply_due(self, k: int, own):
        """D8.1-D8.2 for every sample stamped j <= k - delay, in stamp order. `own`: the law's estimates by step."""
        if self.next_due is None:
            self.start(k)
        if k < self.first_due:                                   # the common case: nothing due (one compare)
            return
        for j in sorted(s for s in self.inbox if s + self.delay <= k):
            sample = self.inbox.pop(j)
            self.last_applied = max(self.last_applied, j)
            self.next_due = max(self.next_due, j + self.every)
            if sample is None:
                self.markers += 1
                continue
            est = own.get(j)
            if est is None:                                      # older than the law's history: unusable
                self.unusable += 1
                continue
            z, R = sample
            if self.last_used is not None:                                                 # random walk since
                self.P = self.P + self.Q * self.dt * (j - self.last_used)
            self.last_used = j
            pose = np.asarray(est.pose, float)
            if self.yaw:                                                                   # D9: linearised in yaw
                d = pose[:2] - est.base                                                    # base -> estimate
                H = np.array([[1.0, 0.0, -d[1]], [0.0, 1.0, d[0]], [0.0, 0.0, 1.0]])
                y = H @ np.array([*est.base, est.yaw]) - (pose - z)
                nu, S = y - H @ self.b, H @ self.P @ H.T + R
            else:
                H = None
                y = np.asarray(est.base, float) - (pose[:2] - z)                          # D8.1
                nu, S = y - self.b, self.P + R
            if float(nu @ np.linalg.solve(S, nu)) > self.gate:                             # chi-square gate
                self.outliers += 1
                continue
            PH = self.P if H is None else self.P @ H.T
            K = PH @ np.linalg.inv(S)                                                      # D8.2
            self.b = self.b + K @ nu
            self.P = self.P - K @ PH.T
            self.applied += 1
        self.first_due = min(self.inbox, default=math.inf) + self.delay

    def pull(self, base) -> np.ndarray:
        """D8.3's sensor term: d b_hat / dt contribution -gain (b_hat - b_kf), once a sample has been applied."""
        if self.applied == 0:
            return np.zeros(2)
        return -self.p.gain * (np.asarray(base, float)[:2] - self.b[:2])

    def pull_yaw(self, yaw: float) -> float:
        """D9's sensor term for the yaw estimate (0 unless the filter estimates the yaw)."""
        return -self.p.gain * (yaw - float(self.b[2])) if self.yaw and self.applied else 0.0

    def counters(self) -> dict:
        return dict(applied=self.applied, outliers=self.outliers, markers=self.markers, missed=self.missed,
                    late=self.late, unusable=self.unusable, sigma=float(math.sqrt(max(self.P[0, 0], self.P[1, 1]))),
                    **({"sigma_yaw": float(math.sqrt(self.P[2, 2]))} if self.yaw else {}))


def chi2_quantile(dof: int, p: float) -> float:
    """The chi-square quantile for 2 or 3 degrees of freedom (closed-form CDFs; bisection for 3)."""
    if dof == 2:
        return -2.0 * math.log(1.0 - p)
    cdf = lambda x: math.erf(math.sqrt(x / 2)) - math.sqrt(2 * x / math.pi) * math.exp(-x / 2)   # noqa: E731, 3 dof
    lo, hi = 0.0, 200.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cdf(mid) < p else (lo, mid)
    return 0.5 * (lo + hi)
