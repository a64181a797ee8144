"""erc.py, Eq. 40: a golden two-step test, the sliding surface, the sigma integral and the sign of
the load-carrying force term."""
import math

import numpy as np
import pytest

from coop_annr_controller.factory import make_controller

DT = 1 / 250
GAINS = dict(K_d=2.0, alpha=10.0, gamma=[70.0, 60.0, 50.0], k=5.0)


def _setup(ref, seed=5):
    rng = np.random.default_rng(seed)
    q0 = ref.static_grasp()[0]
    return [(q0 + rng.normal(0, 0.01, 3), rng.normal(0, 0.2, 3)) for _ in range(2)]


def expected_s(ref, q, qd, t, base):
    xd, xd_d, _ = ref.circle(t)
    x, xdot = ref.fk(q, base), ref.jac(q) @ qd
    return np.linalg.solve(ref.jac(q), xdot - xd_d + np.array(GAINS["gamma"]) * (x - xd))


def test_two_steps_match_eq_40(ref):
    base = (-0.39, 0.01)
    c = make_controller(1, "erc", "", GAINS, base, "circle", psi=0.0)
    (qa, qda), (qb, qdb) = _setup(ref)
    sigma0 = np.array([0.02, -0.01, 0.03])
    c.sigma = sigma0.copy()
    f_d = np.array([0.0, -1.5 * 9.8 / 2, 0.0])              # the arm's share of the disc weight
    ta, tb = 1.0, 1.0 + 5 * DT
    ra = c.step(ta, qa, qda, c.estimate(0, qa, qda), None)
    s_a = expected_s(ref, qa, qda, ta, base)
    # first step: s_d = s(t0), so s_q = 0 and only the sigma and force terms act
    assert np.allclose(ra.s, 0.0, atol=1e-15)
    assert np.allclose(ra.tau, -GAINS["K_d"] * GAINS["alpha"] * sigma0 - ref.jac(qa).T @ f_d, rtol=1e-12, atol=1e-12)
    assert np.allclose(c.sigma, sigma0 + DT * np.sign(np.zeros(3)))
    rb = c.step(tb, qb, qdb, c.estimate(5, qb, qdb), None)
    s_q = expected_s(ref, qb, qdb, tb, base) - s_a * math.exp(-GAINS["k"] * (tb - ta))
    assert np.allclose(rb.s, s_q, rtol=1e-9, atol=1e-12)
    s_r = s_q + GAINS["alpha"] * sigma0
    assert np.allclose(rb.tau, -GAINS["K_d"] * s_r - ref.jac(qb).T @ f_d, rtol=1e-9, atol=1e-9)
    # sigma = int sgn(s_q) dt: 5 periods after the first step, of which the delay margin's 2 are integrated
    assert c.elapsed.max_periods == 2
    assert np.allclose(c.sigma, sigma0 + 2 * DT * np.sign(s_q), atol=1e-15)
    assert np.abs(s_q).min() > 1e-6                                            # every sign is defined


def test_force_term_carries_the_load_upwards(ref):
    """With no motion error the ERC torque is -J^T f_d: the joint torques that push the grasp UP by half
    the disc weight (f_d is the reaction on the arm, pointing down)."""
    c = make_controller(1, "erc", "", {}, (-0.4, 0.0), "hold", psi=0.0)
    q = ref.static_grasp()[0]
    r = c.step(0.0, q, np.zeros(3), c.estimate(0, q, np.zeros(3)), None)
    lift = ref.jac(q).T @ np.array([0.0, 1.5 * 9.8 / 2, 0.0])
    assert np.allclose(r.tau, lift, atol=1e-12)
    assert lift[0] > 0                                   # the shoulder lifts (counter-clockwise for arm 1)


def test_sliding_surface_and_sigma_integral_over_steps(ref):
    base = (-0.39, 0.01)
    c = make_controller(1, "erc", "", GAINS, base, "circle", psi=0.0)
    (qa, qda), (qb, qdb) = _setup(ref, 9)
    s0 = None
    sig = np.zeros(3)
    for k in range(6):
        q, qd = (qa, qda) if k % 2 == 0 else (qb, qdb)
        t = k * DT
        r = c.step(t, q, qd, c.estimate(k, q, qd), None)
        s = expected_s(ref, q, qd, t, base)
        s0 = s if s0 is None else s0
        s_q = s - s0 * math.exp(-GAINS["k"] * t)
        assert np.allclose(r.s, s_q, rtol=1e-9, atol=1e-12)
        sig = sig + DT * np.sign(s_q)
        assert np.allclose(c.sigma, sig, atol=1e-15)


def test_force_gain_needs_a_sensor():
    with pytest.raises(ValueError):
        make_controller(1, "erc", "", {"K_f": 1.0})
