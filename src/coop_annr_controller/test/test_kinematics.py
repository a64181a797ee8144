"""kinematics.py: the regressor (Eq. 3), its time derivative (Eq. 4), the Jacobian, IK and solve3,
against the from-scratch references of conftest.py."""
import math

import numpy as np
import pytest

from coop_annr_controller.kinematics import ADAPTED, ArmModel, solve3, theta_B

RNG = np.random.default_rng(3)


@pytest.mark.parametrize("psi", [0.0, math.pi])
def test_regressor_reproduces_forward_kinematics(ref, psi):
    m = ArmModel(0.2, psi)
    th = theta_B((0.4, -0.1))
    for _ in range(20):
        q = RNG.uniform(-3, 3, 3)
        assert np.allclose(m.regressor(q) @ th, ref.fk(q, (0.4, -0.1), psi), atol=1e-14)


def test_velocity_regressor_and_jacobian(ref):
    m = ArmModel(0.2, math.pi)
    th = theta_B((-0.39, 0.01))
    for _ in range(20):
        q, qd = RNG.uniform(-3, 3, 3), RNG.uniform(-1, 1, 3)
        assert np.allclose(m.jacobian(q, th), ref.jac(q), atol=1e-14)
        assert np.allclose(m.velocity_regressor(q, qd) @ th, ref.jac(q) @ qd, atol=1e-14)     # Eq. 4
        assert np.all(m.velocity_regressor(q, qd)[:, :2] == 0)                               # base has no velocity
    assert ADAPTED.tolist() == [True, True] + [False] * 7


@pytest.mark.parametrize("psi,elbow", [(0.0, -1), (math.pi, 1)])
def test_inverse_kinematics_round_trip(ref, psi, elbow):
    m = ArmModel(0.2, psi)
    base = (-0.4, 0.0) if elbow < 0 else (0.4, 0.0)
    for pose in ((0.2, 0.8, 0.0), (0.0, 0.6, 0.1), (-0.1, 0.9, -0.2)):
        q = m.inverse(np.array(pose), theta_B(base), elbow)
        assert np.allclose(q, ref.ik(pose, base, psi, elbow), atol=1e-12)
        assert np.allclose(ref.fk(q, base, psi), pose, atol=1e-12)
        assert np.sign(q[1]) == elbow


def test_solve3_matches_numpy_and_refuses_singular_matrices():
    m = ArmModel(0.2, 0.0)
    for _ in range(200):
        A = RNG.normal(size=(3, 3)) * 10.0 ** RNG.uniform(-3, 3)
        b = RNG.normal(size=3)
        x = solve3(A, b)
        assert np.allclose(A @ x, b, rtol=1e-9, atol=1e-9 * np.abs(A).max() * np.abs(x).max())
        assert np.allclose(x, np.linalg.solve(A, b), rtol=1e-7, atol=1e-12)
    J = m.jacobian(np.array([0.3, 0.0, 0.2]), theta_B((0.0, 0.0)))          # elbow straight: rank 2 in xy
    J[2] = J[0] + J[1]                                                        # make it exactly singular
    with pytest.raises(np.linalg.LinAlgError):
        solve3(J, np.ones(3))
    with pytest.raises(np.linalg.LinAlgError):
        solve3(np.full((3, 3), np.nan), np.ones(3))


def test_a_believed_yaw_rotates_the_estimate_about_the_base(ref):
    """D9: link 1's absolute angle is yaw + q1, so the estimate rotates about the base by the yaw, its angle
    grows by the yaw, the Jacobian is the rotated one, and the inverse returns encoder angles."""
    th = theta_B((-0.4, 0.0))
    m0, m = ArmModel(0.2, 0.0), ArmModel(0.2, 0.0, yaw=0.05)
    q = np.array([2.3, -1.6, -0.7])
    x0, x = m0.regressor(q) @ th, m.regressor(q) @ th
    c, s = math.cos(0.05), math.sin(0.05)
    rot = np.array([[c, -s], [s, c]])
    assert np.allclose(x[:2] - th[:2], rot @ (x0[:2] - th[:2]), atol=1e-14) and np.isclose(x[2], x0[2] + 0.05)
    assert np.allclose(m.jacobian(q, th)[:2], rot @ m0.jacobian(q, th)[:2], atol=1e-14)
    assert np.allclose(m.inverse(x, th, -1), q, atol=1e-12)
    assert m0.absolute(q) is q                                    # yaw 0: untouched (the paper's path)
