"""The ANNR law's per-step arithmetic, Eqs. 13-25 of Xu et al. 2018, compiled with numba (no rclpy).

This is the one implementation of the law: `annr.AnnrController.step` does the bookkeeping (the trajectory,
e_s from the exchanged estimates, the sensor, the yaw) and calls `law_step` for everything between e_s and the
adapted parameters. Compiled once per
install (`cache=True`); a step of the 729-node learning network costs a few microseconds instead of ~50 of
numpy calls on 3-vectors (bench/beyond.py).

Gains are packed into one float vector by `pack_gains`, whose layout is the P_* indices below.
"""
from __future__ import annotations

import math

import numpy as np

from .kernels import KERNELS
from .kinematics import solve3

njit = KERNELS.njit          # numba's njit, or a pass-through when the ahead-of-time compiled kernels are loaded

# ---- packed gains (AnnrGains -> pack_gains), kept in one place -------------------------------------------------
P_KI, P_KV, P_KP = 0, 3, 6
(P_ALPHA, P_BETA, P_KAPPA, P_ETA, P_B0, P_B1, P_W1D, P_W1ON, P_SW, P_LEAK, P_BOUND, P_ESLAW, P_SCALE,
 P_INVB2, P_JOINTS) = range(9, 24)
P_SIZE = 24


def pack_gains(g, inv_b2: float) -> np.ndarray:
    """AnnrGains (+ the RBF's 1/b^2, per input kind) as the kernel's float vector."""
    P = np.zeros(P_SIZE)
    P[P_KI:P_KI + 3], P[P_KV:P_KV + 3], P[P_KP:P_KP + 3] = g.K_I, g.K_V, g.K_P
    P[P_ALPHA], P[P_BETA], P[P_KAPPA], P[P_ETA] = g.alpha, g.beta, g.kappa, g.eta
    P[P_B0], P[P_B1], P[P_W1D], P[P_W1ON] = g.b0, g.b1, g.w1_damping, float(g.w1_enabled)
    P[P_SW], P[P_LEAK], P[P_BOUND], P[P_ESLAW] = g.sign_width, float(g.nn_leak_term), g.nn_weight_bound, \
        float(g.base_law_uses_e_s)
    P[P_SCALE], P[P_INVB2], P[P_JOINTS] = g.rbf_output_scale, inv_b2, float(g.rbf_inputs == "joints")
    return P


@njit(cache=True)
def rbf_joints(xi, grid, inv_b2, scale):
    """Eq. 8 on the learning variant's grid (L1-L3): node (a, b, c) of grid^3 at (grid[a], grid[b], grid[c]); the
    Gaussian factors per joint, psi = scale f0[a] f1[b] f2[c]. Returns (psi, max(psi) / scale)."""
    n = grid.shape[0]
    f = np.empty((3, n))
    fmax = 1.0
    for k in range(3):
        m = 0.0
        for j in range(n):
            f[k, j] = math.exp(-((xi[k] - grid[j]) ** 2) * inv_b2)
            m = max(m, f[k, j])
        fmax *= m
    psi = np.empty(n * n * n)
    for a in range(n):
        for b in range(n):
            ab = f[0, a] * f[1, b]
            for c in range(n):
                psi[(a * n + b) * n + c] = scale * (ab * f[2, c])
    return psi, fmax


@njit(cache=True)
def rbf_centres(xi, centres, inv_b2):
    """Eq. 8 as printed: psi_j = exp(-||Xi - c_j||^2 / b^2), c_j the j-th column of `centres` (inputs x nodes)."""
    m = centres.shape[1]
    psi = np.empty(m)
    for j in range(m):
        d2 = 0.0
        for i in range(xi.shape[0]):
            d2 += (xi[i] - centres[i, j]) ** 2
        psi[j] = math.exp(-d2 * inv_b2)
    return psi


@njit(cache=True)
def law_step(P, Y_B, adapted, centres, grid, q_abs, xi_paper, x_hat, x_hat_d, xd, xd_d, e_s, e_s_d, J, theta,
             Theta, int_e, theta_F, pull, dt, es_base, dt_base):
    """One control period of Eqs. 13-25 (docs/control.md maps each line). `q_abs`: the joint angles with the base
    yaw (L1's input); `xi_paper`: the printed 27 inputs without e_s and theta_B (q, q_d, x_d, x_d_dot, x_d_ddot);
    `pull`: D8.3's sensor term on B_x, B_y (zeros without a sensor); `dt`: the time integrated over (laws.Elapsed);
    `es_base`, `dt_base`: the e_s that working Eq. 25 integrates and over how long (lockstep: e_s and dt; realtime:
    the mean of the estimate pairs completed since the last step and their periods, D5c).
    Returns (tau, e, varsigma, s, theta, Theta, int_e, ||Theta||_F, max psi) with the adapted parameters after one
    explicit Euler step."""
    KI, KV, KP = P[P_KI:P_KI + 3], P[P_KV:P_KV + 3], P[P_KP:P_KP + 3]
    beta = P[P_BETA]
    e = x_hat - xd                                                     # Eq. 11
    e_d = x_hat_d - xd_d
    vs = e + beta * (e_s + KI * int_e)                                 # Eq. 13
    vs_d = e_d + beta * (e_s_d + KI * e)
    xr_d = xd_d - P[P_ALPHA] * vs                                      # Eq. 14
    s = solve3(J, x_hat_d - xr_d)                                      # Eqs. 15-16, J_hat^+ = J_hat^-1
    E = KV * vs_d + KP * vs                                            # E_i (Eq. 21)
    if P[P_JOINTS] != 0.0:                                             # L1: q / pi on a grid of centres
        psi, fmax = rbf_joints(q_abs / math.pi, grid, P[P_INVB2], P[P_SCALE])
        psi_max = fmax
    else:                                                              # gap G1: the 27 printed inputs
        xi = np.concatenate((xi_paper, e_s, theta))
        psi = rbf_centres(xi, centres, P[P_INVB2])
        psi_max = psi.max()
    n = psi.shape[0]
    h_hat = np.zeros(3)                                                # Eq. 10: Theta_hat^T psi
    for j in range(n):
        for k in range(3):
            h_hat[k] += Theta[j, k] * psi[j]
    sw = P[P_SW]
    sgn = np.sign(s) if sw <= 0.0 else np.tanh(s / sw)                 # sgn, or its boundary layer (D2)
    s_norm = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    w1E = np.zeros(3)                                                  # Eq. 22 (gap G5), damped (D3)
    if P[P_W1ON] != 0.0 and s_norm > 0.0:
        v = beta * e_s_d + beta * KI * e
        w1E = s * ((v[0] * E[0] + v[1] * E[1] + v[2] * E[2]) / (s_norm ** 2 + P[P_W1D] ** 2))
    YbT_esd = Y_B.T @ e_s_d
    w2 = -(P[P_B0] * theta_F * math.sqrt(np.sum(YbT_esd * YbT_esd)) + P[P_B1] * s_norm) * sgn   # Eq. 23
    tau = h_hat - J.T @ E - w1E + w2                                   # Eq. 21
    # ---- adaptation, explicit Euler over dt --------------------------------------------------------------------
    sTsgn = s[0] * sgn[0] + s[1] * sgn[1] + s[2] * sgn[2]
    rate = dt * P[P_ETA]
    decay = 1.0 - rate * s_norm
    leak = rate * math.sqrt(np.sum(theta * theta)) * sTsgn if P[P_LEAK] != 0.0 else 0.0
    Theta_new = np.empty_like(Theta)                                   # Eq. 24: -eta (psi s^T + |s| Theta
    sq = 0.0                                                           #   + ||theta_B|| s^T sgn s  (gap G4))
    for j in range(n):
        for k in range(3):
            w = Theta[j, k] * decay - psi[j] * (rate * s[k])
            if leak != 0.0:
                w -= leak
            Theta_new[j, k] = w
            sq += w * w
    if P[P_ESLAW] != 0.0:
        dtheta = -P[P_KAPPA] * (Y_B.T @ es_base)                       # Eq. 25, working (D1)
        h_base = dt_base
    else:
        dtheta = -P[P_KAPPA] * YbT_esd * sTsgn                         # Eq. 25 as printed
        h_base = dt
    # Eq. 25's kappa Y_k^T E term is zero in the base columns (Y_k = dY/dt), and only the base is adapted
    # (Assumption 2, `adapted`), so it drops out exactly.
    theta_new = theta.copy()
    for i in range(theta.shape[0]):
        if adapted[i]:
            theta_new[i] = theta[i] + h_base * dtheta[i]
    theta_new[0] += dt * pull[0]                                       # D8.3: the absolute base (sensor)
    theta_new[1] += dt * pull[1]
    int_e_new = int_e + dt * e
    theta_F_new = math.sqrt(sq)
    bound = P[P_BOUND]
    if 0.0 < bound < theta_F_new:                                      # D6: radial projection onto the ball
        Theta_new *= bound / theta_F_new                               # (Ioannou & Sun 1996, Sec. 8.5)
        theta_F_new = bound
    return tau, e, vs, s, theta_new, Theta_new, int_e_new, theta_F_new, psi_max


# Each kernel's argument types: coop_common.aot compiles these; numba's JIT types the calls itself.
SIGNATURES = {
    "rbf_joints": "(f8[::1], f8[::1], f8, f8)",
    "rbf_centres": "(f8[::1], f8[:,::1], f8)",
    "law_step": "(f8[::1], f8[:,::1], b1[::1], f8[:,::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], "
                "f8[::1], f8[::1], f8[::1], f8[:,::1], f8[::1], f8[:,::1], f8[::1], f8, f8[::1], f8, f8[::1], f8)",
}
KERNELS.bind(globals(), SIGNATURES)
