"""The controllers' kinematic model of an arm holding the disc (Eqs. 1-4), with BELIEVED bases.

Object pose from arm i (docs/control.md, "regressor"):
    x_hat_i = Y(q_bar_i) theta_Bi,   theta_B = [B_x, B_y, l1, l2, l3, 1, 1, 1, 1]     (Eq. 3)
    Y = [[1, 0, c1, c12, c123, r c123, 0, 0, 0],
         [0, 1, s1, s12, s123, r s123, 0, 0, 0],
         [0, 0, 0,  0,   0,    -psi_i, q1, q2, q3]]
with q_bar_i = [q_b, q_i] and the base joint angle q_b = 0 (no base rotation, Assumption 2);
the four unit parameters scale the grasp-offset column (disc radius r along the gripper, gripper
angle offset psi_i) and the three joint angles of the orientation row.
    x_hat_dot_i = J_hat_i q_dot_i = Y_k(q_bar_i, q_bar_dot_i) theta_Bi                (Eq. 4)
with Y_k = dY/dt: its base columns are identically zero (a constant base has no velocity).
"""
from __future__ import annotations

import math

import numpy as np

from .kernels import KERNELS

njit = KERNELS.njit          # numba's njit, or a pass-through when the ahead-of-time compiled kernels are loaded

ADAPTED = np.array([True, True, False, False, False, False, False, False, False])  # only B_x, B_y (Assumption 2)


@njit(cache=True)
def solve3(A, b) -> np.ndarray:
    """x with A x = b for a 3 x 3 A, by Cramer's rule: the same answer as np.linalg.solve to round-off without
    its call overhead (Eq. 16's J_hat^-1 every control step; compiled, so annr_kernel calls it too).
    Raises np.linalg.LinAlgError when A is singular to working precision (det <= 1e-14 max|A|^3, or not finite)."""
    a, b_, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    m1, m2, m3 = e * i - f * h, f * g - d * i, d * h - e * g          # cofactors of the first row
    det = a * m1 + b_ * m2 + c * m3
    scale = max(abs(a), abs(b_), abs(c), abs(d), abs(e), abs(f), abs(g), abs(h), abs(i))
    if not math.isfinite(det) or abs(det) <= 1e-14 * scale ** 3:
        raise np.linalg.LinAlgError("Singular matrix")
    inv = 1.0 / det
    x = np.empty(3)
    x[0] = (m1 * b[0] + (c * h - b_ * i) * b[1] + (b_ * f - c * e) * b[2]) * inv
    x[1] = (m2 * b[0] + (a * i - c * g) * b[1] + (c * d - a * f) * b[2]) * inv
    x[2] = (m3 * b[0] + (b_ * g - a * h) * b[1] + (a * e - b_ * d) * b[2]) * inv
    return x


def theta_B(base, lengths=(0.6, 0.6, 0.2)) -> np.ndarray:
    return np.array([base[0], base[1], lengths[0], lengths[1], lengths[2], 1.0, 1.0, 1.0, 1.0])


class ArmModel:
    """Kinematic regressor of one arm. `radius` is the disc radius, `psi` the gripper offset, `yaw` the believed
    (or estimated) yaw of the base frame: link 1's absolute angle is yaw + q1 (docs/control.md D9)."""

    def __init__(self, radius: float, psi: float, yaw: float = 0.0):
        self.r = float(radius)
        self.psi = float(psi)
        self.yaw = float(yaw)

    def absolute(self, q):
        """The joint angles with the base yaw added to q1 (the angles Eqs. 1-4 are written in)."""
        return q if self.yaw == 0.0 else (q[0] + self.yaw, q[1], q[2])

    def regressor(self, q):
        """Y(q_bar) (Eq. 3), 3 x 9."""
        q = self.absolute(q)
        p1 = q[0]; p2 = p1 + q[1]; p3 = p2 + q[2]
        c1, c2, c3 = math.cos(p1), math.cos(p2), math.cos(p3)
        s1, s2, s3 = math.sin(p1), math.sin(p2), math.sin(p3)
        return np.array([[1.0, 0.0, c1, c2, c3, self.r * c3, 0.0, 0.0, 0.0],
                         [0.0, 1.0, s1, s2, s3, self.r * s3, 0.0, 0.0, 0.0],
                         [0.0, 0.0, 0.0, 0.0, 0.0, -self.psi, q[0], q[1], q[2]]])

    def velocity_regressor(self, q, qd):
        """Y_k(q_bar, q_bar_dot) = dY/dt (Eq. 4), 3 x 9; zero in the base columns."""
        q = self.absolute(q)
        p1 = q[0]; p2 = p1 + q[1]; p3 = p2 + q[2]
        w1 = qd[0]; w2 = w1 + qd[1]; w3 = w2 + qd[2]
        c1, c2, c3 = math.cos(p1), math.cos(p2), math.cos(p3)
        s1, s2, s3 = math.sin(p1), math.sin(p2), math.sin(p3)
        return np.array([[0.0, 0.0, -s1 * w1, -s2 * w2, -s3 * w3, -self.r * s3 * w3, 0.0, 0.0, 0.0],
                         [0.0, 0.0, c1 * w1, c2 * w2, c3 * w3, self.r * c3 * w3, 0.0, 0.0, 0.0],
                         [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, qd[0], qd[1], qd[2]]])

    def jacobian(self, q, theta):
        """J_hat(q) = d(Y theta)/dq, 3 x 3 (independent of the base)."""
        l1, l2, l3 = theta[2], theta[3], theta[4] + self.r * theta[5]
        q = self.absolute(q)
        p1 = q[0]; p2 = p1 + q[1]; p3 = p2 + q[2]
        c1, c2, c3 = math.cos(p1), math.cos(p2), math.cos(p3)
        s1, s2, s3 = math.sin(p1), math.sin(p2), math.sin(p3)
        return np.array([[-l1 * s1 - l2 * s2 - l3 * s3, -l2 * s2 - l3 * s3, -l3 * s3],
                         [l1 * c1 + l2 * c2 + l3 * c3, l2 * c2 + l3 * c3, l3 * c3],
                         [theta[6], theta[7], theta[8]]])

    def inverse(self, pose, theta, elbow: int):
        """Joint angles that put the believed object pose at `pose` (used by PID and ERC)."""
        bx, by, l1, l2, l3 = theta[0], theta[1], theta[2], theta[3], theta[4] + self.r * theta[5]
        phi = pose[2] + self.psi
        wx = pose[0] - l3 * math.cos(phi) - bx
        wy = pose[1] - l3 * math.sin(phi) - by
        c2 = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        c2 = min(1.0, max(-1.0, c2))
        q2 = elbow * math.acos(c2)
        q1 = math.atan2(wy, wx) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
        return np.array([q1 - self.yaw, q2, phi - q1 - q2])           # encoder angles


# Each kernel's argument types: coop_common.aot compiles these; numba's JIT types the calls itself.
SIGNATURES = {"solve3": "(f8[:,::1], f8[::1])"}
KERNELS.bind(globals(), SIGNATURES)
