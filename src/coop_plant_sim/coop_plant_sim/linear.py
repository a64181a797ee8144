"""Linearised, sampled-data analysis of the plant under joint PD(I) control (docs/physics.md, "PID at 250 Hz").

The plant is linearised about its static hold (Plant.static_hold) by central differences, discretised
exactly for a zero-order hold (matrix exponential), and closed with the discrete joint PID of Eq. (39)
on both arms. The spectral radius of the closed loop decides sampled-data stability.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from .plant import Plant


def linearize(plant: Plant, y0, tau1, tau2, eps: float = 1e-6):
    n = 18
    A = np.zeros((n, n))
    B = np.zeros((n, 6))
    taus = np.concatenate((tau1, tau2))
    for i in range(n):
        dy = np.zeros(n); dy[i] = eps
        A[:, i] = (plant.rhs(0.0, y0 + dy, tau1, tau2) - plant.rhs(0.0, y0 - dy, tau1, tau2)) / (2 * eps)
    for i in range(6):
        dt = np.zeros(6); dt[i] = eps
        tp, tm = taus + dt, taus - dt
        B[:, i] = (plant.rhs(0.0, y0, tp[:3], tp[3:]) - plant.rhs(0.0, y0, tm[:3], tm[3:])) / (2 * eps)
    return A, B


def zoh(A, B, dt):
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * dt)
    return E[:n, :n], E[:n, n:]


def pid_spectral_radius(plant: Plant, kp=3000.0, ki=190.0, kd=80.0, rate_hz: float = 250.0, delay: int = 0) -> float:
    """Spectral radius of the sampled-data loop: v_k = -kp dq_k - ki I_k - kd dq_dot_k, I_{k+1} = I_k + T dq_k,
    applied over period k + `delay` (delay = 0: the lockstep graph; d: a command d periods late).
    Gains are scalars or (6, 1) arrays (one per joint, arm 1 then arm 2); ki = 0 is the PD loop alone."""
    p = plant.params
    saved = (p.friction_on, p.disturbance_on)
    y0, t1, t2 = plant.static_hold()
    A, B = linearize(plant, y0, t1, t2)
    p.friction_on, p.disturbance_on = saved
    Ad, Bd = zoh(A, B, 1.0 / rate_hz)
    T = 1.0 / rate_hz
    # joint position / velocity selectors for the 6 actuated joints
    Sq = np.zeros((6, 18)); Sq[:, :6] = np.eye(6)
    Sv = np.zeros((6, 18)); Sv[:, 9:15] = np.eye(6)
    K = -(kp * Sq + kd * Sv)
    integral = not np.all(np.asarray(ki) == 0)     # PD (the safe hold): no integrator states
    ni = 6 if integral else 0
    n = 18 + ni + 6 * delay                        # [x, I, v_{k-1} .. v_{k-d}]
    Acl = np.zeros((n, n))
    Kv = np.zeros((6, n))                          # the command computed at step k
    Kv[:, :18] = K
    if integral:
        Kv[:, 18:24] = -ki * np.eye(6)
        Acl[18:24, :18] = T * Sq
        Acl[18:24, 18:24] = np.eye(6)
    Acl[:18, :18] = Ad
    if delay == 0:
        Acl[:18] += Bd @ Kv
    else:
        o = 18 + ni
        Acl[:18, o + 6 * (delay - 1):o + 6 * delay] = Bd          # applied: v_{k-d}
        Acl[o:o + 6] = Kv                                         # v_{k-1}' = v_k
        for i in range(1, delay):
            Acl[o + 6 * i:o + 6 * (i + 1), o + 6 * (i - 1):o + 6 * i] = np.eye(6)
    return float(np.max(np.abs(np.linalg.eigvals(Acl))))


def delay_margin(plant: Plant, max_delay: int = 20, **gains) -> int:
    """The smallest extra command delay (periods) at which the linearised loop is unstable, or -1 if none up to
    `max_delay`."""
    for d in range(max_delay + 1):
        if pid_spectral_radius(plant, delay=d, **gains) >= 1.0:
            return d
    return -1
