"""Rigid-body dynamics of N planar 3R arms (N >= 2) holding a disc through stiff grasp springs.

Plain numpy + numba, no rclpy. Notation follows docs/physics.md:

* joint angles q (absolute link angles phi_j = q_1 + ... + q_j), gravity g along -y;
* Eq. (5) of the paper, with friction opposing motion (see docs/physics.md, "sign of tau_f"):
      M(q) q_dd + C(q, q_d) q_d + G(q) + tau_f(q_d) = tau + d(t) + J_tip^T w_grasp
* object (Sec. 4.1):  diag(m_o, m_o, I_o) x_o_dd + [0, m_o g, 0] = sum of grasp wrenches on it
* grasp i: spring-damper (its own k_i, k_r,i, c_i, c_r,i) between the arm tip p_i, phi_i and the rim point
      g_i = x_o + r u_i,  u_i = (cos(R + theta_i), sin(R + theta_i))   (P6, theta_i the grasp angle:
  the paper's arm 1 grasps at theta = pi (left), arm 2 at 0 (right)), with the gripper angle target
  R + psi_i (psi_i fixed by the initial inverse kinematics). u_i is expanded with (cos, sin) theta_i
  stored exactly, so for N = 2 they are exactly -1 and +1 (cos pi, cos 0).

State vector y (6N + 6): [q_1 .. q_N (3 each), x_o (3: x, y, R), q_1_d .. q_N_d (3 each), x_o_d (3)].
Arm parameters are the rows of `aps` (N x ARM_SIZE), torques the rows of `taus` (N x 3).
"""
from __future__ import annotations

import numpy as np

from .kernels import KERNELS

njit = KERNELS.njit          # numba's njit, or a pass-through when the ahead-of-time compiled kernels are loaded

# ---- packed parameter layout (kept in one place) -------------------------------------------
# per arm: base(2) lengths(3) masses(3) com(3) inertias(3) rotor(3) viscous(3) coulomb(3) psi(1)
#          cos/sin of the grasp angle theta(2), grasp k, k_r, c, c_r (4)
A_BASE, A_L, A_M, A_RC, A_I, A_IR, A_FV, A_FC, A_PSI = 0, 2, 5, 8, 11, 14, 17, 20, 23
A_CTH, A_STH, A_K, A_KR, A_C, A_CR = 24, 25, 26, 27, 28, 29
ARM_SIZE = 30
# global: g, m_o, I_o, r, k, k_r, c, c_r (defaults of the per-arm grasp values), eps, dist_amp(3), dist_off(3),
#         dist_w, friction_on, dist_on
G_G, G_MO, G_IO, G_R, G_K, G_KR, G_C, G_CR, G_EPS, G_DA, G_DO, G_DW, G_FON, G_DON = \
    0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 12, 15, 16, 17
GLOBAL_SIZE = 18


def n_arms(y) -> int:
    """N from the state length 6N + 6."""
    return (len(y) - 6) // 6


@njit(cache=True)
def arm_dynamics(q, qd, ap, g):
    """M(q), C(q, q_d) and G(q) of one planar 3R arm (docs/physics.md, Eqs. P1-P4).

    C = sum_i m_i Jv_i^T dJv_i/dt  (P3), which makes dM/dt - 2C skew-symmetric.
    """
    L = ap[A_L:A_L + 3]
    m = ap[A_M:A_M + 3]
    rc = ap[A_RC:A_RC + 3]
    Ic = ap[A_I:A_I + 3]
    phi = np.empty(3)
    phid = np.empty(3)
    acc = 0.0
    accd = 0.0
    for j in range(3):
        acc += q[j]
        accd += qd[j]
        phi[j] = acc
        phid[j] = accd
    c = np.cos(phi)
    s = np.sin(phi)
    M = np.zeros((3, 3))
    C = np.zeros((3, 3))
    G = np.zeros(3)
    for i in range(3):
        Jv = np.zeros((2, 3))
        Jvd = np.zeros((2, 3))
        for k in range(i + 1):
            for j in range(k, i):
                Jv[0, k] += -L[j] * s[j]
                Jv[1, k] += L[j] * c[j]
                Jvd[0, k] += -L[j] * c[j] * phid[j]
                Jvd[1, k] += -L[j] * s[j] * phid[j]
            Jv[0, k] += -rc[i] * s[i]
            Jv[1, k] += rc[i] * c[i]
            Jvd[0, k] += -rc[i] * c[i] * phid[i]
            Jvd[1, k] += -rc[i] * s[i] * phid[i]
        for a in range(3):
            for b in range(3):
                M[a, b] += m[i] * (Jv[0, a] * Jv[0, b] + Jv[1, a] * Jv[1, b])   # (P1) translational
                if a <= i and b <= i:
                    M[a, b] += Ic[i]                                              # (P1) rotational, Jw = [1..1,0..]
                C[a, b] += m[i] * (Jv[0, a] * Jvd[0, b] + Jv[1, a] * Jvd[1, b])  # (P3)
            G[a] += m[i] * g * Jv[1, a]                                           # (P4) dV/dq
    for j in range(3):
        M[j, j] += ap[A_IR + j]                                                   # (P2) reflected rotor inertia
    return M, C, G


@njit(cache=True)
def arm_tip(q, qd, ap):
    """Tip pose [x, y, phi], tip Jacobian J (3x3, rows x, y, phi) and tip velocity J q_d."""
    L = ap[A_L:A_L + 3]
    phi = np.empty(3)
    acc = 0.0
    for j in range(3):
        acc += q[j]
        phi[j] = acc
    c = np.cos(phi)
    s = np.sin(phi)
    pose = np.empty(3)
    pose[0] = ap[A_BASE] + L[0] * c[0] + L[1] * c[1] + L[2] * c[2]
    pose[1] = ap[A_BASE + 1] + L[0] * s[0] + L[1] * s[1] + L[2] * s[2]
    pose[2] = phi[2]
    J = np.zeros((3, 3))
    for k in range(3):
        for j in range(k, 3):
            J[0, k] += -L[j] * s[j]
            J[1, k] += L[j] * c[j]
        J[2, k] = 1.0
    vel = np.zeros(3)
    for r in range(3):
        for k in range(3):
            vel[r] += J[r, k] * qd[k]
    return pose, J, vel


@njit(cache=True)
def rim_direction(R, ap):
    """u_i = (cos(R + theta_i), sin(R + theta_i)) from the stored (cos, sin) theta_i (P6)."""
    cR = np.cos(R)
    sR = np.sin(R)
    return ap[A_CTH] * cR - ap[A_STH] * sR, ap[A_STH] * cR + ap[A_CTH] * sR


@njit(cache=True)
def grasp_wrench(arm_pose, arm_vel, xo, xod, ap, gp, damping_on):
    """Wrench [F_x, F_y, M] the grasp spring-damper applies to the ARM tip (docs/physics.md P6).

    The object receives the opposite force at the rim point and the opposite moment (Newton 3).
    Returns (w_arm, rim_point, rim_point_velocity).
    """
    r = gp[G_R]
    ux, uy = rim_direction(xo[2], ap)
    rim = np.empty(2)
    rim[0] = xo[0] + r * ux
    rim[1] = xo[1] + r * uy
    rimd = np.empty(2)
    rimd[0] = xod[0] - r * uy * xod[2]
    rimd[1] = xod[1] + r * ux * xod[2]
    cd = ap[A_C] if damping_on else 0.0
    crd = ap[A_CR] if damping_on else 0.0
    w = np.empty(3)
    w[0] = ap[A_K] * (rim[0] - arm_pose[0]) + cd * (rimd[0] - arm_vel[0])
    w[1] = ap[A_K] * (rim[1] - arm_pose[1]) + cd * (rimd[1] - arm_vel[1])
    w[2] = ap[A_KR] * (xo[2] + ap[A_PSI] - arm_pose[2]) + crd * (xod[2] - arm_vel[2])
    return w, rim, rimd


@njit(cache=True)
def joint_friction(qd, ap, gp):
    """tau_f = Fv q_d + Fc tanh(q_d / eps) (paper Sec. 4.1; sgn smoothed, docs/physics.md P7)."""
    out = np.empty(3)
    eps = gp[G_EPS]
    for j in range(3):
        out[j] = ap[A_FV + j] * qd[j] + ap[A_FC + j] * np.tanh(qd[j] / eps)
    return out


@njit(cache=True)
def disturbance(t, gp):
    """d(t) = a sin(w t) + o (paper Sec. 4.1)."""
    out = np.empty(3)
    sw = np.sin(gp[G_DW] * t)
    for j in range(3):
        out[j] = gp[G_DA + j] * sw + gp[G_DO + j]
    return out


@njit(cache=True)
def solve3(A, b):
    """x = A^-1 b for a 3x3 matrix by Cramer's rule (no LAPACK call; M is SPD, det > 0)."""
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    det = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    if not (abs(det) > 0.0) or det != det:
        raise np.linalg.LinAlgError("singular or non-finite mass matrix")
    x = np.empty(3)
    x[0] = (b[0] * c00 + A[0, 1] * (b[2] * A[1, 2] - b[1] * A[2, 2]) + A[0, 2] * (b[1] * A[2, 1] - b[2] * A[1, 1])) / det
    x[1] = (A[0, 0] * (b[1] * A[2, 2] - b[2] * A[1, 2]) + b[0] * c01 + A[0, 2] * (b[2] * A[1, 0] - b[1] * A[2, 0])) / det
    x[2] = (A[0, 0] * (b[2] * A[1, 1] - b[1] * A[2, 1]) + A[0, 1] * (b[1] * A[2, 0] - b[2] * A[1, 0]) + b[0] * c02) / det
    return x


@njit(cache=True)
def rhs(t, y, taus, aps, gp, damping_on):
    """dy/dt of the coupled N-arm / disc system (docs/physics.md P5-P8)."""
    n = aps.shape[0]
    no = 3 * n                                       # x_o offset; velocities start at no + 3
    xo = y[no:no + 3]
    xod = y[2 * no + 3:2 * no + 6]
    dy = np.empty(6 * n + 6)
    Fo = np.zeros(3)
    Fo[1] = -gp[G_MO] * gp[G_G]                       # object gravity (Sec. 4.1 object model)
    for arm in range(n):
        ap = aps[arm]
        tau = taus[arm]
        q = y[3 * arm:3 * arm + 3]
        qd = y[no + 3 + 3 * arm:no + 3 + 3 * arm + 3]
        M, C, G = arm_dynamics(q, qd, ap, gp[G_G])
        pose, J, vel = arm_tip(q, qd, ap)
        w, rim, rimd = grasp_wrench(pose, vel, xo, xod, ap, gp, damping_on)
        rhs_arm = tau - C @ qd - G + J.T @ w           # Eq. (5) with tau_f, d added below
        if gp[G_FON] != 0.0:
            rhs_arm -= joint_friction(qd, ap, gp)
        if gp[G_DON] != 0.0:
            rhs_arm += disturbance(t, gp)
        qdd = solve3(M, rhs_arm)
        dy[3 * arm:3 * arm + 3] = qd
        dy[no + 3 + 3 * arm:no + 3 + 3 * arm + 3] = qdd
        # reaction on the object: -F at the rim point, -M (Newton's third law)
        Fo[0] -= w[0]
        Fo[1] -= w[1]
        Fo[2] -= w[2] + ((rim[0] - xo[0]) * w[1] - (rim[1] - xo[1]) * w[0])
    dy[no:no + 3] = xod
    dy[2 * no + 3] = Fo[0] / gp[G_MO]
    dy[2 * no + 4] = Fo[1] / gp[G_MO]
    dy[2 * no + 5] = Fo[2] / gp[G_IO]
    return dy


@njit(cache=True)
def rk4_step(y, taus, t0, dt, nsub, aps, gp, damping_on):
    """Advance y by one zero-order-hold control period dt with nsub classical RK4 sub-steps."""
    h = dt / nsub
    t = t0
    for _ in range(nsub):
        k1 = rhs(t, y, taus, aps, gp, damping_on)
        k2 = rhs(t + 0.5 * h, y + 0.5 * h * k1, taus, aps, gp, damping_on)
        k3 = rhs(t + 0.5 * h, y + 0.5 * h * k2, taus, aps, gp, damping_on)
        k4 = rhs(t + h, y + h * k3, taus, aps, gp, damping_on)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        t = t0 + h * (_ + 1)
    return y


@njit(cache=True)
def energy(y, aps, gp):
    """Total mechanical energy: arm and disc kinetic + gravity potential + grasp springs [J]."""
    n = aps.shape[0]
    no = 3 * n
    xo = y[no:no + 3]
    xod = y[2 * no + 3:2 * no + 6]
    g = gp[G_G]
    E = 0.5 * gp[G_MO] * (xod[0] ** 2 + xod[1] ** 2) + 0.5 * gp[G_IO] * xod[2] ** 2 + gp[G_MO] * g * xo[1]
    for arm in range(n):
        ap = aps[arm]
        q = y[3 * arm:3 * arm + 3]
        qd = y[no + 3 + 3 * arm:no + 3 + 3 * arm + 3]
        M, C, G = arm_dynamics(q, qd, ap, g)
        E += 0.5 * qd @ (M @ qd)
        L = ap[A_L:A_L + 3]
        acc = 0.0
        ybase = ap[A_BASE + 1]
        for i in range(3):
            acc += q[i]
            E += ap[A_M + i] * g * (ybase + ap[A_RC + i] * np.sin(acc))
            ybase += L[i] * np.sin(acc)
        pose, J, vel = arm_tip(q, qd, ap)
        r = gp[G_R]
        ux, uy = rim_direction(xo[2], ap)
        dx = xo[0] + r * ux - pose[0]
        dyy = xo[1] + r * uy - pose[1]
        dth = xo[2] + ap[A_PSI] - pose[2]
        E += 0.5 * ap[A_K] * (dx * dx + dyy * dyy) + 0.5 * ap[A_KR] * dth * dth
    return E


# Each kernel's argument types: coop_common.aot compiles these; numba's JIT types the calls itself.
SIGNATURES = {
    "arm_dynamics": "(f8[::1], f8[::1], f8[::1], f8)",
    "arm_tip": "(f8[::1], f8[::1], f8[::1])",
    "rim_direction": "(f8, f8[::1])",
    "grasp_wrench": "(f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], b1)",
    "joint_friction": "(f8[::1], f8[::1], f8[::1])",
    "disturbance": "(f8, f8[::1])",
    "solve3": "(f8[:,::1], f8[::1])",
    "rhs": "(f8, f8[::1], f8[:,::1], f8[:,::1], f8[::1], b1)",
    "rk4_step": "(f8[::1], f8[:,::1], f8, f8, i8, f8[:,::1], f8[::1], b1)",
    "energy": "(f8[::1], f8[:,::1], f8[::1])",
}
KERNELS.bind(globals(), SIGNATURES)
