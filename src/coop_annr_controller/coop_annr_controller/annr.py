"""Adaptive neural-network robust (ANNR) controller of one arm, Eqs. (11)-(25) of Xu et al. 2018.

Two variants share this one implementation (docs/control.md lists every difference):
* ``literal``: the equations as printed, with the OCR gaps resolved the least-invasive way;
* ``working``: the deviations that make the law work on a physically coupled stiff grasp,
  each switchable on its own through `AnnrGains` flags.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from coop_common.exchange import OWN_HISTORY, STALE_WINDOW
from coop_common.spec import doc

from . import annr_kernel as K
from .calibration import BaseCalibration
from .kinematics import ArmModel, ADAPTED, theta_B
from .laws import Elapsed, Estimate, StepResult, as_peers, kinematic_estimate, sync_error

# RBF centres as printed (32 rows x 5 nodes); the first N_INPUTS rows are used (docs/control.md, gap G1).
_R = lambda *v: list(v)  # noqa: E731
PRINTED_CENTRES = np.array(
    [_R(-0.5, -0.25, 0, 0.25, 0.5)] * 2 + [_R(-0.2, -0.1, 0, 0.1, 0.2)] * 9 + [_R(-0.1, -0.05, 0, 0.05, 0.1)] * 12
    + [_R(-0.4, -0.2, 0, 0.2, 0.4), _R(-0.6, -0.3, 0, 0.3, 0.6), _R(-0.4, -0.2, 0, 0.2, 1)]
    + [_R(-1, -0.5, 0, 0.5, 1)] * 6, dtype=float)
N_INPUTS = 27
Y_B = np.zeros((3, 9))
Y_B[0, 0], Y_B[1, 1] = 1200.0, 120.0      # Y_b as printed (Sec. 4.2)
LEARNING_SCALE = 40.0                     # learning variant: activation amplitude (L3), in N m
LEARNING_ALPHA = 1.0                      # learning variant: the position weight of s (Eq. 14), so Eq. 24 integrates (L5)
_NO_PULL = np.zeros(2)                    # no sensor: D8.3's term is zero
_NO_XI = np.zeros(15)                     # joints input: the printed inputs are not used


def joint_grid(n: int) -> tuple:
    """L2: the centres of one joint's input q / pi, evenly on [-1, 1], and their spacing (the RBF width)."""
    c = np.linspace(-1.0, 1.0, int(n))
    return c, float(c[1] - c[0])


@dataclass
class AnnrGains:
    """Paper gains (Sec. 4.2) and the switches of the working variant (docs/control.md, table D). The gains of
    Eqs. 13-14 and 21-25 may change while running (`read_only=False`, docs/control.md "Gains changed while
    running"); the network's shape and the variant's switches may not."""
    K_I: tuple = field(default=(0.005, 0.005, 0.005), metadata=doc("integral weight K_I in varsigma (Eq. 13)",
                                                                    "1/s", lo=0.0, hi=1.0, read_only=False))
    K_V: tuple = field(default=(80.0, 80.0, 20.0), metadata=doc("velocity gain K_V in E (Eq. 21)", "N m s/m",
                                                                 lo=0.0, hi=1e4, read_only=False))
    K_P: tuple = field(default=(8000.0, 8000.0, 3000.0), metadata=doc("position gain K_P in E (Eq. 21)", "N m/m",
                                                                       lo=0.0, hi=1e6, read_only=False))
    alpha: float = field(default=0.1, metadata=doc("reference-velocity gain alpha (Eq. 14)", "1/s", lo=0.0, hi=100.0,
                                                   read_only=False))
    beta: float = field(default=0.5, metadata=doc("synchronisation weight beta (Eq. 13)", lo=0.0, hi=100.0,
                                                  read_only=False))
    kappa: float = field(default=0.05, metadata=doc("base-estimate adaptation rate kappa (Eq. 25)", lo=0.0, hi=10.0,
                                                    read_only=False))
    eta: float = field(default=0.2, metadata=doc("NN weight adaptation rate eta (Eq. 24)", lo=0.0, hi=100.0,
                                                 read_only=False))
    b0: float = field(default=0.1, metadata=doc("robust gain b0 (Eq. 23)", lo=0.0, hi=100.0, read_only=False))
    b1: float = field(default=0.5, metadata=doc("robust gain b1 (Eq. 23)", lo=0.0, hi=100.0, read_only=False))
    rbf_width: float = field(default=0.2, metadata=doc("RBF width b (Eq. 8)", lo=0.0, lo_open=True, hi=1e3))
    # --- variant switches (literal values first in each comment) ---
    base_law_uses_e_s: bool = field(default=True, metadata=doc(     # Eq. 25: literal uses e_s_dot * (s^T sgn s)
        "Eq. 25 driven by e_s (working, D1) instead of e_s_dot s^T sgn(s) (literal)"))
    w1_damping: float = field(default=0.0, metadata=doc(            # Eq. 22: (s^T)^+ = s / (|s|^2 + w1_damping^2)
        "Eq. 22 damped pseudo-inverse (s^T)^+ = s / (|s|^2 + d^2); literal 0", lo=0.0))
    w1_enabled: bool = field(default=True, metadata=doc("apply w1 (Eq. 22; docs/control.md D3)"))
    sign_width: float = field(default=0.0, metadata=doc(            # Eqs. 23-25: sgn(s) -> tanh(s / width)
        "boundary layer of sgn in Eqs. 23-25: tanh(s / width); 0 = sgn (literal)", "rad/s", lo=0.0))
    nn_leak_term: bool = field(default=True, metadata=doc(          # Eq. 24 last term ||theta_B|| s^T sgn(s)
        "Eq. 24 last term ||theta_B|| s^T sgn(s) (broadcast, gap G4)"))
    nn_weight_bound: float = field(default=0.0, metadata=doc(       # projection of Theta_hat (not in the paper)
        "projection of the NN weights onto ||Theta_hat||_F <= bound after each update (D6); 0 = none (literal)",
        lo=0.0))
    kappa_yaw: float = field(default=0.0, metadata=doc(             # D9: the base yaw, not adapted in the paper
        "rate of the base-yaw estimate, d yaw_hat / dt = -kappa_yaw e_s,R (D9); 0 = not adapted (paper)", "1/s",
        lo=0.0, hi=100.0))
    rbf_inputs: str = field(default="paper", metadata=doc(         # Xi of Eqs. 6-8 (gap G1; learning: L1)
        "NN input: paper (the 27 printed inputs, printed centres) | joints (q / pi on a grid of centres, L1)",
        choices=("paper", "joints")))
    rbf_grid: int = field(default=9, metadata=doc(                  # L2: centres per joint on [-1, 1]
        "joints input: centres per joint, evenly on q / pi in [-1, 1] (grid^3 nodes; width = the spacing, L2)",
        lo=2, hi=25))
    rbf_output_scale: float = field(default=1.0, metadata=doc(      # L3: psi -> scale * psi (units of h_hat)
        "amplitude of every RBF activation (Eq. 8 times this; L3): sets the learning speed eta * scale^2", "N m",
        lo=0.0, lo_open=True))

    @classmethod
    def variant(cls, name: str) -> "AnnrGains":
        """The variant's gains; overrides are applied (and validated) by factory.make_controller."""
        if name == "literal":
            g = cls(base_law_uses_e_s=False, w1_damping=0.0, w1_enabled=True, sign_width=0.0, nn_leak_term=True)
        elif name == "working":
            g = cls(base_law_uses_e_s=True, w1_damping=0.05, w1_enabled=True, sign_width=0.0, nn_leak_term=True,
                    nn_weight_bound=1.0)
        elif name == "learning":    # working + a network that can learn (docs/control.md, table L)
            g = cls(base_law_uses_e_s=True, w1_damping=0.05, w1_enabled=True, sign_width=0.0, nn_leak_term=False,
                    nn_weight_bound=1.0, rbf_inputs="joints", rbf_grid=9,
                    rbf_output_scale=LEARNING_SCALE, alpha=LEARNING_ALPHA)
        else:
            raise ValueError(f"unknown ANNR variant '{name}', expected 'literal', 'working' or 'learning'")
        return g


class AnnrController:
    """One arm's ANNR law. Call `estimate()` first each step (publish it), then `step()`."""

    law = "annr"
    STATE = ("theta", "Theta", "int_e", "_theta_F", "yaw")   # adapted or integrated (laws.get_state)
    needs_peer = True

    def __init__(self, arm: int, believed_base, gains: AnnrGains, trajectory, dt: float,
                 radius: float = 0.2, psi: float = 0.0, lengths=(0.6, 0.6, 0.2), variant: str = "working",
                 sensor=None, believed_yaw: float = 0.0, realtime: bool = False):
        """`sensor`: calibration.CalibrationParams to calibrate the absolute base from an object-pose sensor (D8).
        `realtime`: this arm may skip states (it answers only the newest), so e_s may use a nearby own estimate (D5a)."""
        self.arm = int(arm)
        self.realtime = bool(realtime)
        self.variant = variant
        self.traj = trajectory
        self.dt = float(dt)
        self.model = ArmModel(radius, psi, believed_yaw)
        self.theta = theta_B(believed_base, lengths)           # theta_hat_Bi (Eq. 3)
        self.Theta = None                                      # NN weights Theta_hat_i (Eq. 10), set below
        self.int_e = np.zeros(3)                               # int_0^t e (Eq. 13)
        self.elapsed = Elapsed(self.dt)                        # the time each step integrates over
        self._theta_F = 0.0                                    # ||Theta_hat||_F, kept current
        self.centres = PRINTED_CENTRES[:N_INPUTS]
        self.joint_inputs = gains.rbf_inputs == "joints"
        if self.joint_inputs:                                  # L1-L2: q / pi on a grid^3 of centres
            self.grid, width = joint_grid(gains.rbf_grid)
            self._inv_b2_joint = 1.0 / width ** 2
        n_nodes = gains.rbf_grid ** 3 if self.joint_inputs else 5
        self.last_psi_max = 0.0
        self._own = {}                                         # own estimates by step (last OWN_HISTORY)
        self._J = None
        self._inv_b2 = 1.0 / gains.rbf_width ** 2
        self.Theta = np.zeros((n_nodes, 3))
        self._grid = self.grid if self.joint_inputs else np.zeros(1)
        self.set_gains(gains)
        self.sensor = None if sensor is None else BaseCalibration(sensor, 1.0 / self.dt, believed_base, believed_yaw)
        self._warm_up()

    def set_gains(self, gains: AnnrGains):
        """Use `gains` from the next step on: the kernel's packed vector is rebuilt (factory.retune checks that only
        the gains of Eqs. 13-14 and 21-25 change; the network's shape was fixed at construction)."""
        self.g = gains
        self.KI, self.KV, self.KP = (np.asarray(v, float) for v in (gains.K_I, gains.K_V, gains.K_P))
        self._P = K.pack_gains(gains, self._inv_b2_joint if self.joint_inputs else self._inv_b2)

    def _warm_up(self):
        """Load the compiled law (numba's cache: ~0.4 s, once per process) now, not inside the first control period:
        a realtime graph would otherwise hold at step 1 (the sim's deadline) while the first step loads it."""
        z3 = np.zeros(3)
        K.law_step(self._P, Y_B, ADAPTED, self.centres, self._grid, z3, _NO_XI, z3, z3, z3, z3, z3, z3, np.eye(3),
                   self.theta, self.Theta, self.int_e, 0.0, _NO_PULL, self.dt, z3, self.dt)

    @property
    def yaw(self) -> float:
        """The base-yaw estimate (D9; the believed yaw unless kappa_yaw > 0 or the sensor calibrates it)."""
        return self.model.yaw

    @yaw.setter
    def yaw(self, v):
        self.model.yaw = float(v)

    # -- Eqs. 3-4 ---------------------------------------------------------------------------
    def estimate(self, step: int, q, qd) -> Estimate:
        if self.sensor is not None:
            self.sensor.apply_due(step, self._own)                         # D8.1-D8.2: samples due by this step
        est, J = kinematic_estimate(self.model, self.arm, step, q, qd, self.theta)   # Eqs. 3-4
        self._J = (step, J)                                                # reused by step() (same q, theta)
        self._own[step] = est
        while next(iter(self._own)) < step - OWN_HISTORY:                   # steps arrive in order: drop the oldest
            del self._own[next(iter(self._own))]
        return est

    # -- Eqs. 6-8 ---------------------------------------------------------------------------
    def rbf(self, xi):
        """Eq. 8 (annr_kernel): printed, 5 nodes over the 27 inputs; joints (L1-L3), a grid^3 of nodes over q / pi."""
        xi = np.asarray(xi, float)
        if self.joint_inputs:
            return K.rbf_joints(xi, self.grid, self._inv_b2_joint, self.g.rbf_output_scale)[0]
        return K.rbf_centres(xi, self.centres, self._inv_b2)

    # -- Eqs. 11-25 -------------------------------------------------------------------------
    def own_at(self, step: int, own: Estimate) -> Estimate:
        """Our estimate of `step`, to time-align e_s with a peer estimate of that step (D5). In realtime this arm
        answers only the newest state, so after a late period it has no estimate of the steps it skipped: then the
        nearest one it has within STALE_WINDOW steps, carried to `step` along its own rate, stands in (D5a).
        Lockstep never skips a step: there a missing one is an error."""
        mine = self._own.get(step)
        if mine is None and len(self._own) == 1:
            mine = own               # a (re)start at step k > 0: no own estimate of k - 1 yet, for this one step
        if mine is None and self.realtime:
            near = min(self._own, key=lambda s: (abs(s - step), s))
            if abs(near - step) <= STALE_WINDOW:
                mine = self._own[near]
                moved = (step - near) * self.dt * np.asarray(mine.pose_rate, float)
                mine = dataclasses.replace(mine, step=step, pose=np.asarray(mine.pose, float) + moved)
        if mine is None:
            raise ValueError(f"arm {self.arm}: no own estimate for peer step {step} (own step {own.step})")
        return mine

    def paired(self, pairs, degree: int):
        """D5c: e_s of `pairs` as (their mean, the time they cover), so that the two multiply to the integral of
        Eq. 12 over them: each pair one period of (x_hat_i - x_hat_j) / degree (D7); (zeros, 0) for no pair."""
        if not pairs:
            return np.zeros(3), 0.0
        total = np.zeros(3)
        for mine, theirs in pairs:
            total += np.asarray(mine.pose, float) - np.asarray(theirs.pose, float)
        return total / len(pairs), self.dt * len(pairs) / max(degree, 1)

    def step(self, t: float, q, qd, own: Estimate, peer, pairs=None) -> StepResult:
        """`peer`: the estimate of the one peer (Eq. 12), or the estimates of every neighbour (D7). `pairs`
        (realtime): the (own, peer) estimate pairs completed since the last step (exchange.SyncLedger), which Eq. 25
        and D9 integrate instead of this step's e_s (D5c); None: this step's e_s over the elapsed time."""
        g = self.g
        xd, xd_d, xd_dd = self.traj(t)
        x_hat, x_hat_d = own.pose, own.pose_rate
        J = self._J[1] if self._J is not None and self._J[0] == own.step else self.model.jacobian(q, self.theta)
        # Eq. 12, time-aligned: both estimates of the peer's step j, so e_s1 = -e_s2 bit-exactly
        # (docs/control.md D5). j = k at step 0, k - 1 afterwards (the peer's newest estimate). N arms: D7.
        e_s, e_s_d = sync_error(as_peers(peer), lambda j: self.own_at(j, own))
        pull = self.sensor.pull(self.theta) if self.sensor is not None else _NO_PULL     # D8.3
        q_abs = np.asarray(self.model.absolute(q), float)
        h = self.elapsed(own.step)
        es_base, h_base = (e_s, h) if pairs is None else self.paired(pairs, len(as_peers(peer)))
        xi_paper = _NO_XI if self.joint_inputs else np.concatenate((q, qd, xd, xd_d, xd_dd))   # gap G1
        # Eqs. 11, 13-25 in annr_kernel.law_step (the one implementation of the law's arithmetic)
        tau, e, vs, s, self.theta, self.Theta, self.int_e, self._theta_F, self.last_psi_max = K.law_step(
            self._P, Y_B, ADAPTED, self.centres, self._grid, q_abs, xi_paper, np.asarray(x_hat, float),
            np.asarray(x_hat_d, float), np.asarray(xd, float), np.asarray(xd_d, float), e_s, e_s_d,
            np.ascontiguousarray(J, float), self.theta, np.ascontiguousarray(self.Theta, float), self.int_e,
            float(self._theta_F), pull, h, es_base, h_base)
        if g.kappa_yaw or self.sensor is not None and self.sensor.yaw:     # D9: the base yaw (relative, absolute)
            pull_yaw = self.sensor.pull_yaw(self.model.yaw) if self.sensor is not None else 0.0
            self.model.yaw += h_base * (-g.kappa_yaw * float(es_base[2])) + h * pull_yaw
        return StepResult(tau=tau, x_desired=xd, x_estimate=x_hat, e=e, e_s=e_s, varsigma=vs, s=s,
                          nn_weight_norm=self._theta_F, base=self.theta[:2].copy(), yaw=self.model.yaw)
