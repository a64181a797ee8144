"""Common pieces of the three control laws: the estimate exchanged between arms, and the
per-step result. Each law lives in its own module (annr.py, pid.py, erc.py)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coop_common.contract import DELAY_MARGIN_S


@dataclass
class Estimate:
    """What an arm tells its peer each step (coop_msgs/ArmEstimate)."""
    arm: int
    step: int
    pose: np.ndarray        # x_hat_i (Eq. 3)
    pose_rate: np.ndarray   # x_hat_dot_i (Eq. 4)
    base: np.ndarray        # [B_x, B_y] estimate
    yaw: float = 0.0        # the base-yaw estimate the pose was computed with (D9)


@dataclass
class StepResult:
    """Torque plus the internals recorded in coop_msgs/ControllerStatus."""
    tau: np.ndarray
    x_desired: np.ndarray
    x_estimate: np.ndarray
    e: np.ndarray
    e_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    varsigma: np.ndarray = field(default_factory=lambda: np.zeros(3))
    s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    nn_weight_norm: float = 0.0
    base: np.ndarray = field(default_factory=lambda: np.zeros(2))
    yaw: float = 0.0                # the base-yaw estimate (D9)


class Elapsed:
    """The time a law integrates over at a step (explicit Euler): the periods since the step it answered last.

    In lockstep that is always one period. In realtime a controller answers only the newest state, so its answer
    after a skipped state covers both periods, over which the plant applied its last command (docs/control.md D5b;
    realtime ANNR integrates its consensus terms per estimate pair instead, D5c). At most the delay margin: a longer
    gap is one the sim held the arm for. A law restarted from a checkpoint integrates one period at its first step."""

    def __init__(self, dt: float):
        self.dt = float(dt)
        self.max_periods = max(1, int(DELAY_MARGIN_S / self.dt + 1e-9))
        self.last = None

    def __call__(self, step: int) -> float:
        periods = 1 if self.last is None else min(max(step - self.last, 1), self.max_periods)
        self.last = step
        return self.dt * periods


def kinematic_estimate(model, arm: int, step: int, q, qd, theta):
    """Eqs. 3-4: x_hat = Y(q) theta, x_hat_dot = J_hat(q) q_dot. Returns (Estimate, J_hat)."""
    J = model.jacobian(q, theta)
    return Estimate(arm, step, model.regressor(q) @ theta, J @ qd, theta[:2].copy(), model.yaw), J


def as_peers(peer) -> tuple:
    """The peer estimates a step is given: None, one Estimate (the paper's two arms), or a sequence/dict of them."""
    if peer is None:
        return ()
    if isinstance(peer, Estimate):
        return (peer,)
    return tuple(peer.values()) if isinstance(peer, dict) else tuple(peer)


def sync_error(peers, own_at):
    """Eq. 12 on a communication graph (docs/control.md D7): the degree-normalised Laplacian form
        e_s,i = (1/d_i) sum_{j in N(i)} (x_hat_i - x_hat_j),   e_s,i_dot likewise,
    each term time-aligned: x_hat_i of the step of x_hat_j (`own_at(step)`, D5). With one peer (d_i = 1) it is
    Eq. 12 bit-exactly. Returns (e_s, e_s_dot); zeros without peers."""
    if not peers:
        return np.zeros(3), np.zeros(3)
    e_s = e_s_d = None
    for p in peers:
        mine = own_at(p.step)
        dp, dv = mine.pose - p.pose, mine.pose_rate - p.pose_rate
        e_s, e_s_d = (dp, dv) if e_s is None else (e_s + dp, e_s_d + dv)
    if len(peers) > 1:
        e_s, e_s_d = e_s / len(peers), e_s_d / len(peers)
    return e_s, e_s_d


def get_state(ctrl) -> dict:
    """A copy of what a law adapts or integrates (`ctrl.STATE`): to checkpoint it, or to undo a step."""
    return {k: np.array(getattr(ctrl, k), dtype=float, copy=True) for k in ctrl.STATE}


def set_state(ctrl, state: dict):
    """Restore `get_state`'s output (scalars stay Python floats, arrays keep their shape)."""
    for k in ctrl.STATE:
        cur, v = getattr(ctrl, k), np.asarray(state[k], dtype=float)
        if v.shape != np.shape(cur):
            raise ValueError(f"state '{k}' has shape {v.shape}, the law's is {np.shape(cur)}")
        setattr(ctrl, k, float(v) if np.ndim(cur) == 0 else v.copy())
