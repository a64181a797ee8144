"""Efficient robust control (ERC) baseline, Eq. (40), after Gueaieb et al. (2007a):

    tau = -K_d s_r - J_hat^T (f_d - K_f f~)                                         (Eq. 40)
    s   = J_hat^+ (x~_dot + gamma x~),   x~ = x_hat - x_d  (believed base)
    s_d = s(t0) exp(-k (t - t0)),  s_q = s - s_d,  s_r = s_q + alpha sigma,
    sigma = int_0^t sgn(s_q) dt   (the dynamic-sliding integral of Parra-Vega et al. 2003)

Gaps filled (docs/control.md, ERC): sigma as above; f_d = the arm's share of the disc weight as
the reaction on the arm, [0, -m_o g / 2, 0]; with K_f = 0 the force error f~ is not needed.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coop_common.defaults import load_share
from coop_common.spec import doc

from .kinematics import ArmModel, solve3, theta_B
from .laws import Elapsed, Estimate, StepResult, as_peers, kinematic_estimate, sync_error


@dataclass
class ErcGains:
    """Eq. 40's gains: K_d, alpha, gamma and k may change while running; K_f (0 only) and f_d (the load share) not."""
    K_d: float = field(default=2.0, metadata=doc("sliding gain K_d (Eq. 40)", "N m s/rad", lo=0.0, hi=1e3,
                                                 read_only=False))
    K_f: float = field(default=0.0, metadata=doc("force-error gain K_f (Eq. 40); needs a force sensor, so only 0",
                                                 lo=0.0, hi=0.0))
    alpha: float = field(default=10.0, metadata=doc("weight of the sliding integral sigma in s_r", "1/s", lo=0.0, hi=1e3,
                                                    read_only=False))
    gamma: tuple = field(default=(70.0, 70.0, 70.0), metadata=doc("task-space error gain in s", "1/s", lo=0.0, hi=1e4,
                                                                  read_only=False))
    k: float = field(default=5.0, metadata=doc("decay rate k of s_d = s(t0) exp(-k (t - t0))", "1/s", lo=0.0, hi=1e3,
                                               read_only=False))
    f_d: tuple = field(default=load_share(), metadata=doc("desired force on the arm: its share of the disc weight",
                                                          "N, N, N m"))


class ErcController:
    law = "erc"
    STATE = ("sigma",)   # adapted or integrated (laws.get_state)
    needs_peer = False

    def __init__(self, arm: int, believed_base, gains: ErcGains, trajectory, dt: float,
                 radius: float = 0.2, psi: float = 0.0, lengths=(0.6, 0.6, 0.2), variant: str = "paper",
                 believed_yaw: float = 0.0):
        if gains.K_f != 0.0:
            raise ValueError("ERC with K_f != 0 needs a measured contact force, which this graph does not provide")
        self.arm, self.dt, self.traj, self.variant = int(arm), float(dt), trajectory, variant
        self.model = ArmModel(radius, psi, believed_yaw)
        self.theta = theta_B(believed_base, lengths)
        self.set_gains(gains)
        self.sigma = np.zeros(3)
        self.elapsed = Elapsed(self.dt)
        self.s0 = None

    def set_gains(self, gains: ErcGains):
        """Use `gains` from the next step on (factory.retune checks which may change while running)."""
        self.g = gains
        self.gamma = np.asarray(gains.gamma, float)
        self.f_d = np.asarray(gains.f_d, float)

    def estimate(self, step: int, q, qd) -> Estimate:
        return kinematic_estimate(self.model, self.arm, step, q, qd, self.theta)[0]     # Eqs. 3-4

    def step(self, t: float, q, qd, own: Estimate, peer=None) -> StepResult:
        xd, xd_d, _ = self.traj(t)
        J = self.model.jacobian(q, self.theta)
        xe = own.pose - xd
        s = solve3(J, own.pose_rate - xd_d + self.gamma * xe)
        if self.s0 is None:
            self.s0 = (t, s.copy())
        t0, s_init = self.s0
        s_q = s - s_init * np.exp(-self.g.k * (t - t0))
        s_r = s_q + self.g.alpha * self.sigma
        tau = -self.g.K_d * s_r - J.T @ self.f_d                          # Eq. 40 with K_f = 0
        self.sigma = self.sigma + self.elapsed(own.step) * np.sign(s_q)
        e_s = sync_error(as_peers(peer), lambda j: own)[0]                # reported only (Eq. 12 / D7)
        return StepResult(tau=tau, x_desired=xd, x_estimate=own.pose, e=xe, e_s=e_s, s=s_q,
                          base=self.theta[:2].copy())
