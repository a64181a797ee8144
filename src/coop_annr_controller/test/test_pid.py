"""pid.py, Eq. 39: a golden one-step test and the zero-error equilibrium."""
import numpy as np

from coop_annr_controller import trajectory as tr
from coop_annr_controller.factory import make_controller

DT = 1 / 250


def test_one_step_matches_eq_39(ref):
    base = (-0.39, 0.01)
    c = make_controller(1, "pid", "", {"K_P": [3000.0, 2000.0, 1000.0], "K_I": [190.0, 150.0, 100.0],
                                       "K_D": [80.0, 60.0, 40.0]}, base, "circle", psi=0.0)
    rng = np.random.default_rng(11)
    q = ref.static_grasp()[0] + rng.normal(0, 0.02, 3)
    qd = rng.normal(0, 0.3, 3)
    int0 = np.array([0.01, -0.02, 0.005])
    c.int_q = int0.copy()
    t = 2.1
    r = c.step(t, q, qd, c.estimate(0, q, qd), None)
    xd, xd_d, _ = ref.circle(t)
    q_d = ref.ik(xd, base, 0.0, -1)                        # IK with the BELIEVED base (Sec. 4.2 (1))
    qd_d = np.linalg.solve(ref.jac(q_d), xd_d)
    want = (np.array([3000.0, 2000.0, 1000.0]) * (q_d - q) + np.array([190.0, 150.0, 100.0]) * int0
            + np.array([80.0, 60.0, 40.0]) * (qd_d - qd))
    assert np.abs(want).max() > 10
    assert np.allclose(r.tau, want, rtol=1e-10, atol=1e-9)
    assert np.allclose(c.int_q, int0 + DT * (q_d - q), atol=1e-15)
    assert np.allclose(r.e, ref.fk(q, base) - xd, atol=1e-13)
    assert np.array_equal(r.e_s, np.zeros(3))              # no peer: no e_s


def test_zero_error_at_believed_pose():
    c = make_controller(1, "pid", "", {}, (-0.39, 0.01), "hold")
    q_d = c.model.inverse(tr.hold()(0)[0], c.theta, -1)
    own = c.estimate(0, q_d, np.zeros(3))
    r = c.step(0.0, q_d, np.zeros(3), own, None)
    assert np.allclose(r.tau, 0, atol=1e-9)
    assert np.allclose(r.e, 0, atol=1e-12)
    r = c.step(0.004, q_d + [0.001, 0, 0], np.zeros(3), own, None)
    assert np.isclose(r.tau[0], -3.0, atol=1e-9)                               # K_P q~ = 3000 * -0.001


def test_e_s_is_reported_against_the_peer(ref):
    from coop_annr_controller.laws import Estimate
    for law in ("pid", "erc"):
        c = make_controller(1, law, "", {}, (-0.39, 0.01), "circle")
        q = ref.static_grasp()[0]
        own = c.estimate(0, q, np.zeros(3))
        r = c.step(0.0, q, np.zeros(3), own, Estimate(2, 0, own.pose - [0.01, -0.02, 0.03], np.zeros(3), np.zeros(2)))
        assert np.allclose(r.e_s, [0.01, -0.02, 0.03], atol=1e-15), law
