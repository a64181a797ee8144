"""Joint-space PID baseline, Eq. (39): tau = K_P q~ + K_I int q~ + K_D q~_dot, q~ = q_d - q.

q_d comes from inverse kinematics of x_d with the BELIEVED (inaccurate) base (Sec. 4.2 (1));
q_d_dot = J_hat(q_d)^-1 x_d_dot. No gravity model: the integral carries the load.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coop_common.spec import doc

from .kinematics import ArmModel, solve3, theta_B
from .laws import Elapsed, Estimate, StepResult, as_peers, kinematic_estimate, sync_error


@dataclass
class PidGains:
    """Eq. 39's gains; all three may change while running."""
    K_P: tuple = field(default=(3000.0, 3000.0, 3000.0), metadata=doc("proportional gain (Eq. 39)", "N m/rad",
                                                                       lo=0.0, hi=1e6, read_only=False))
    K_I: tuple = field(default=(190.0, 190.0, 190.0), metadata=doc("integral gain (Eq. 39)", "N m/(rad s)", lo=0.0,
                                                                    hi=1e5, read_only=False))
    K_D: tuple = field(default=(80.0, 80.0, 80.0), metadata=doc("derivative gain (Eq. 39)", "N m s/rad", lo=0.0,
                                                                 hi=1e4, read_only=False))


class PidController:
    law = "pid"
    STATE = ("int_q",)   # adapted or integrated (laws.get_state)
    needs_peer = False

    def __init__(self, arm: int, believed_base, gains: PidGains, trajectory, dt: float,
                 radius: float = 0.2, psi: float = 0.0, lengths=(0.6, 0.6, 0.2), elbow: int = -1,
                 variant: str = "paper", believed_yaw: float = 0.0):
        self.arm, self.dt, self.traj, self.elbow, self.variant = int(arm), float(dt), trajectory, int(elbow), variant
        self.model = ArmModel(radius, psi, believed_yaw)
        self.theta = theta_B(believed_base, lengths)
        self.set_gains(gains)
        self.int_q = np.zeros(3)
        self.elapsed = Elapsed(self.dt)

    def set_gains(self, gains: PidGains):
        """Use `gains` from the next step on."""
        self.g = gains
        self.KP, self.KI, self.KD = (np.asarray(v, float) for v in (gains.K_P, gains.K_I, gains.K_D))

    def estimate(self, step: int, q, qd) -> Estimate:
        return kinematic_estimate(self.model, self.arm, step, q, qd, self.theta)[0]     # Eqs. 3-4

    def step(self, t: float, q, qd, own: Estimate, peer=None) -> StepResult:
        xd, xd_d, _ = self.traj(t)
        q_d = self.model.inverse(xd, self.theta, self.elbow)            # IK with the believed base
        qd_d = solve3(self.model.jacobian(q_d, self.theta), xd_d)
        qe = q_d - q
        tau = self.KP * qe + self.KI * self.int_q + self.KD * (qd_d - qd)  # Eq. 39
        self.int_q = self.int_q + self.elapsed(own.step) * qe
        e = own.pose - xd
        e_s = sync_error(as_peers(peer), lambda j: own)[0]                # reported only (Eq. 12 / D7)
        return StepResult(tau=tau, x_desired=xd, x_estimate=own.pose, e=e, e_s=e_s, base=self.theta[:2].copy())
