"""Unit tests of the control core, one or more per equation."""
import math

import numpy as np
import pytest

from coop_annr_controller import trajectory as tr
from coop_annr_controller.annr import AnnrGains, Y_B
from coop_annr_controller.factory import make_controller
from coop_annr_controller.kinematics import ADAPTED, ArmModel, solve3, theta_B
from coop_annr_controller.laws import Estimate, peer_step_for

RNG = np.random.default_rng(3)


def plant_object_pose(q, base, lengths=(0.6, 0.6, 0.2), r=0.2, psi=0.0):
    """Independent FK (written from scratch): tip + r along the gripper; R = gripper angle - psi."""
    p = np.cumsum(q)
    tip = np.array(base, float) + sum(L * np.array([math.cos(a), math.sin(a)]) for L, a in zip(lengths, p))
    ctr = tip + r * np.array([math.cos(p[2]), math.sin(p[2])])
    return np.array([ctr[0], ctr[1], p[2] - psi])


@pytest.mark.parametrize("psi", [0.0, math.pi])
def test_regressor_reproduces_forward_kinematics(psi):
    m = ArmModel(0.2, psi)
    th = theta_B((0.4, -0.1))
    for _ in range(20):
        q = RNG.uniform(-3, 3, 3)
        assert np.allclose(m.regressor(q) @ th, plant_object_pose(q, (0.4, -0.1), psi=psi), atol=1e-14)


def test_velocity_regressor_and_jacobian():
    m = ArmModel(0.2, math.pi)
    th = theta_B((-0.39, 0.01))
    for _ in range(20):
        q, qd = RNG.uniform(-3, 3, 3), RNG.uniform(-1, 1, 3)
        h = 1e-6
        num = (m.regressor(q + h * qd) @ th - m.regressor(q - h * qd) @ th) / (2 * h)
        assert np.allclose(m.velocity_regressor(q, qd) @ th, num, atol=1e-8)        # Eq. 4
        assert np.allclose(m.jacobian(q, th) @ qd, num, atol=1e-8)
        assert np.all(m.velocity_regressor(q, qd)[:, :2] == 0)                       # base has no velocity
    assert ADAPTED.tolist() == [True, True] + [False] * 7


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


def test_trajectories_match_paper_and_derivatives():
    c, s = tr.circle(), tr.straight()
    assert np.allclose(c(0)[0], [0.2, 0.8, 0]) and np.allclose(s(0)[0], [0.0, 0.6, 0])
    for traj in (c, s, tr.hold()):
        for t in (0.3, 2.0, 7.7):
            x, v, a = traj(t)
            h = 1e-5
            assert np.allclose(v, (traj(t + h)[0] - traj(t - h)[0]) / (2 * h), atol=1e-8)
            assert np.allclose(a, (traj(t + h)[1] - traj(t - h)[1]) / (2 * h), atol=1e-6)
    t = 3.1
    assert np.allclose(c(t)[0], [0.2 * math.cos(0.2 * math.pi * t), 0.2 * math.sin(0.2 * math.pi * t) + 0.8, 0])
    assert np.allclose(s(t)[0], [0, 0.8 - 0.2 * math.cos(0.2 * math.pi * t), 0])
    user = tr.make({"type": "sinusoid", "offset": [0, 0.7, 0], "amplitude": [0.1, 0, 0], "frequency": [1, 0, 0]})
    assert np.isclose(user(math.pi / 2)[0][0], 0.1)
    with pytest.raises(ValueError):
        tr.make("spiral")


def _pair(variant, base1=(-0.39, 0.01), base2=(0.39, 0.0)):
    return [make_controller(i, "annr", variant, {}, b, "hold", psi=(0.0, math.pi)[i - 1])
            for i, b in ((1, base1), (2, base2))]


def _static_joint_states():
    from coop_plant_sim.params import PlantParams
    from coop_plant_sim.plant import Plant
    pl = Plant(PlantParams(), (0.2, 0.8, 0.0))
    return [pl.joint_state(1)[0], pl.joint_state(2)[0]]


def test_sync_error_is_antisymmetric_bit_exactly():
    ctrls = _pair("working")
    qs = _static_joint_states()
    prev = None
    for k in range(5):
        own = [c.estimate(k, q, np.zeros(3)) for c, q in zip(ctrls, qs)]
        j = peer_step_for(k)
        peers = [own[1], own[0]] if j == k else [prev[1], prev[0]]
        r = [c.step(k / 250, q, np.zeros(3), o, p) for c, q, o, p in zip(ctrls, qs, own, peers)]
        assert np.array_equal(r[0].e_s, -r[1].e_s)                                  # Eq. 12
        prev = own


def _run_static(variant, steps=250):
    """Toy closed chain: both arms frozen at a consistent grasp; only the estimators/adaptation run."""
    ctrls = _pair(variant)
    qs = _static_joint_states()
    prev = None
    rel = []
    for k in range(steps):
        own = [c.estimate(k, q, np.zeros(3)) for c, q in zip(ctrls, qs)]
        peers = [own[1], own[0]] if k == 0 else [prev[1], prev[0]]
        for c, q, o, p in zip(ctrls, qs, own, peers):
            c.step(k / 250, q, np.zeros(3), o, p)
        prev = own
        rel.append(ctrls[1].theta[:2] - ctrls[0].theta[:2])
    return np.array(rel), ctrls


def test_working_base_law_reduces_relative_base_error():
    rel, ctrls = _run_static("working")
    err = np.abs(rel - [0.8, 0.0])
    assert err[0].max() > 0.009                    # starts at (0.78, 0.01): 2 cm / 1 cm off
    assert err[-1].max() < 1e-6                    # Eq. 25 (working): converges on e_s
    common = ctrls[0].theta[:2] + ctrls[1].theta[:2]
    assert np.allclose(common, [0.0, 0.01], atol=1e-12)   # common mode is unobservable and untouched


def test_literal_base_law_cannot_calibrate_a_static_error():
    rel, _ = _run_static("literal")
    # Eq. 25 as printed is driven by e_s_dot * (s^T sgn s): zero for a static relative error
    assert np.allclose(rel[-1], [0.78, -0.01], atol=1e-9)


def test_base_law_sign_convention():
    c = _pair("working")[0]
    q = _static_joint_states()[0]
    own = c.estimate(0, q, np.zeros(3))
    peer = Estimate(2, 0, own.pose - np.array([0.01, 0.0, 0.0]), np.zeros(3), np.zeros(2))   # e_s = +1 cm in x
    b0 = c.theta[0]
    c.step(0.0, q, np.zeros(3), own, peer)
    assert c.theta[0] < b0                                                     # B_hat_1x moves to cut e_s
    assert np.isclose(b0 - c.theta[0], c.dt * c.g.kappa * Y_B[0, 0] * 0.01)


def test_w1_pseudo_inverse_cancels_cross_term():
    """Eq. 22: s^T w1 E = (beta e_s_dot + beta K_I e)^T E exactly when (s^T)^+ = s/|s|^2."""
    s = RNG.normal(size=3)
    v = RNG.normal(size=3)
    E = RNG.normal(size=3)
    w1E = s * float(v @ E) / (s @ s)
    assert np.isclose(s @ w1E, v @ E)
    # ... and it is unbounded as s -> 0, which the working variant damps
    tiny = 1e-6 * s
    assert np.linalg.norm(tiny * float(v @ E) / (tiny @ tiny)) > 1e5
    damped = tiny * float(v @ E) / (tiny @ tiny + 0.05 ** 2)
    assert np.linalg.norm(damped) < 1e-2


def test_printed_rbf_activations_underflow():
    """With 27 inputs and width 0.2 the printed RBF network is numerically silent (docs/control.md G1)."""
    c = _pair("working")[0]
    q = _static_joint_states()[0]
    xi = np.concatenate((q, np.zeros(3), [0.2, 0.8, 0], np.zeros(3), np.zeros(3), np.zeros(3), c.theta))
    assert c.rbf(xi).max() < 1e-30


def test_variants_and_bad_gains():
    assert AnnrGains.variant("literal").base_law_uses_e_s is False
    assert AnnrGains.variant("working").base_law_uses_e_s is True
    with pytest.raises(ValueError):
        AnnrGains.variant("magic")
    with pytest.raises(ValueError):
        make_controller(1, "annr", "working", {"K_Q": 1})
    with pytest.raises(ValueError):
        make_controller(3)
    with pytest.raises(ValueError):
        make_controller(1, "lqr")


def test_pid_zero_error_at_believed_pose():
    c = make_controller(1, "pid", "", {}, (-0.39, 0.01), "hold")
    q_d = c.model.inverse(tr.hold()(0)[0], c.theta, -1)
    own = c.estimate(0, q_d, np.zeros(3))
    r = c.step(0.0, q_d, np.zeros(3), own, None)
    assert np.allclose(r.tau, 0, atol=1e-9)
    assert np.allclose(r.e, 0, atol=1e-12)
    r = c.step(0.004, q_d + [0.001, 0, 0], np.zeros(3), own, None)
    assert np.isclose(r.tau[0], -3.0, atol=1e-9)                               # K_P q~ = 3000 * -0.001


def test_nn_weight_law_sign_convention():
    """Eq. 24: Theta_dot = -eta (psi s^T + |s| Theta + ...): weights move against s where psi > 0."""
    c = make_controller(1, "annr", "working", {"rbf_width": 50.0, "nn_leak_term": False}, (-0.4, 0.0), "hold", psi=0.0)
    q = _static_joint_states()[0]
    qd = np.array([0.3, 0.0, 0.0])                      # moving: s != 0
    own = c.estimate(0, q, qd)
    peer = Estimate(2, 0, own.pose, own.pose_rate, np.zeros(2))
    r = c.step(0.0, q, qd, own, peer)
    psi = c.rbf(np.concatenate((q, qd, *tr.hold()(0.0), np.zeros(3), theta_B((-0.4, 0.0)))))
    assert psi.min() > 0.1                              # a wide kernel, so the NN is alive in this test
    expected = -c.g.eta * np.outer(psi, r.s) * c.dt     # from Theta = 0: the |s| Theta term vanishes
    assert np.allclose(c.Theta, expected, rtol=1e-9, atol=1e-15)
    assert np.all(np.sign(c.Theta[:, 0]) == -np.sign(r.s[0]))
