"""Independent references for the controller tests, written from the paper and from scratch (never by
calling the code under test): forward kinematics, its Jacobian, inverse kinematics, the printed RBF
centres and Y_b, and the paper's trajectories. Tests get them through the `ref` fixture."""
import math

import numpy as np
import pytest

L = (0.6, 0.6, 0.2)
R_DISC = 0.2


class Ref:
    L, R = L, R_DISC
    W = 0.2 * math.pi
    # Sec. 4.2: RBF centres, 5 per input (first 27 rows of the printed table)
    CENTRES = np.array([[-0.5, -0.25, 0.0, 0.25, 0.5]] * 2 + [[-0.2, -0.1, 0.0, 0.1, 0.2]] * 9
                       + [[-0.1, -0.05, 0.0, 0.05, 0.1]] * 12
                       + [[-0.4, -0.2, 0.0, 0.2, 0.4], [-0.6, -0.3, 0.0, 0.3, 0.6], [-0.4, -0.2, 0.0, 0.2, 1.0],
                          [-1.0, -0.5, 0.0, 0.5, 1.0]])
    YB = np.zeros((3, 9))
    YB[0][0] = 1200.0
    YB[1][1] = 120.0

    @staticmethod
    def fk(q, base, psi=0.0):
        """Object pose: tip + r along the gripper; R = gripper angle - psi."""
        x, y, a = float(base[0]), float(base[1]), 0.0
        for qi, li in zip(q, L):
            a += qi
            x += li * math.cos(a)
            y += li * math.sin(a)
        return np.array([x + R_DISC * math.cos(a), y + R_DISC * math.sin(a), a - psi])

    @staticmethod
    def jac(q):
        """d fk / dq, by hand: column j sums the links from joint j outwards."""
        ang = np.cumsum(q)
        ext = [L[0], L[1], L[2] + R_DISC]
        J = np.zeros((3, 3))
        for j in range(3):
            for i in range(j, 3):
                J[0, j] -= ext[i] * math.sin(ang[i])
                J[1, j] += ext[i] * math.cos(ang[i])
            J[2, j] = 1.0
        return J

    @staticmethod
    def ik(pose, base, psi, elbow):
        """Joint angles putting the object at `pose` (wrist point, then the 2-link law of cosines)."""
        phi = pose[2] + psi
        ext = L[2] + R_DISC
        wx, wy = pose[0] - ext * math.cos(phi) - base[0], pose[1] - ext * math.sin(phi) - base[1]
        c2 = (wx ** 2 + wy ** 2 - L[0] ** 2 - L[1] ** 2) / (2 * L[0] * L[1])
        q2 = elbow * math.acos(c2)
        q1 = math.atan2(wy, wx) - math.atan2(L[1] * math.sin(q2), L[0] + L[1] * math.cos(q2))
        return np.array([q1, q2, phi - q1 - q2])

    @classmethod
    def circle(cls, t):
        w = cls.W
        return (np.array([0.2 * math.cos(w * t), 0.2 * math.sin(w * t) + 0.8, 0.0]),
                np.array([-0.2 * w * math.sin(w * t), 0.2 * w * math.cos(w * t), 0.0]),
                np.array([-0.2 * w * w * math.cos(w * t), -0.2 * w * w * math.sin(w * t), 0.0]))

    @staticmethod
    def theta(base):
        return np.array([base[0], base[1], *L, 1.0, 1.0, 1.0, 1.0])

    @classmethod
    def static_grasp(cls, pose=(0.2, 0.8, 0.0)):
        """Joint angles of both arms holding the disc at `pose` from their TRUE bases (+-0.4, 0)."""
        return [cls.ik(pose, (-0.4, 0.0), 0.0, -1), cls.ik(pose, (0.4, 0.0), math.pi, 1)]


@pytest.fixture
def ref():
    return Ref
