"""annr.py, Eqs. 11-25: golden one-step tests against an independent evaluation of the printed
equations, plus the closed-chain properties (e_s antisymmetry, base calibration, sign conventions)."""
import math

import numpy as np
import pytest

from coop_annr_controller.annr import AnnrGains
from coop_annr_controller.factory import make_controller
from coop_annr_controller.laws import Estimate
from coop_common.exchange import peer_step_for

DT = 1 / 250


def expected_step(ref, g, q, qd, q_prev, qd_prev, peer, t, base, Theta, int_e, variant):
    """Eqs. 11-25 evaluated from the paper, for arm 1 (psi = 0). `peer` = (pose, rate) of step k-1;
    e_s uses this arm's own estimate of that same step (docs/control.md D5)."""
    KI, KV, KP = (np.array(v, float) for v in (g["K_I"], g["K_V"], g["K_P"]))
    x, xdot = ref.fk(q, base), ref.jac(q) @ qd                        # Eqs. 3-4
    xp, xpdot = ref.fk(q_prev, base), ref.jac(q_prev) @ qd_prev
    xd, xd_d, xd_dd = ref.circle(t)
    e, edot = x - xd, xdot - xd_d                                     # Eq. 11
    es, esdot = xp - peer[0], xpdot - peer[1]                         # Eq. 12
    vs = e + g["beta"] * (es + KI * int_e)                            # Eq. 13
    vsdot = edot + g["beta"] * (esdot + KI * e)
    s = np.linalg.inv(ref.jac(q)) @ (xdot - (xd_d - g["alpha"] * vs))  # Eqs. 14-16
    E = KV * vsdot + KP * vs                                          # Eq. 21
    xi = np.concatenate([q, qd, xd, xd_d, xd_dd, es, ref.theta(base)])
    psi = np.array([math.exp(-sum((xi[i] - ref.CENTRES[i, j]) ** 2 for i in range(27)) / g["rbf_width"] ** 2)
                    for j in range(5)])                               # Eq. 8
    sg = np.sign(s)
    v = g["beta"] * esdot + g["beta"] * KI * e
    w1 = s / (np.dot(s, s) + g["w1_damping"] ** 2) * np.dot(v, E)    # Eq. 22
    w2 = -(g["b0"] * np.linalg.norm(Theta) * np.linalg.norm(ref.YB.T @ esdot) + g["b1"] * np.linalg.norm(s)) * sg
    tau = Theta.T @ psi - ref.jac(q).T @ E - w1 + w2                  # Eq. 21, with w2 of Eq. 23
    dTheta = -g["eta"] * (np.outer(psi, s) + np.linalg.norm(s) * Theta
                          + np.linalg.norm(ref.theta(base)) * np.dot(s, sg))   # Eq. 24
    if variant == "working":
        dbase = -g["kappa"] * (ref.YB.T @ es)[:2]                     # Eq. 25, working (D1)
    else:
        dbase = -g["kappa"] * (ref.YB.T @ esdot)[:2] * np.dot(s, sg)  # Eq. 25 as printed
    Theta_new = Theta + DT * dTheta
    if 0.0 < g["nn_weight_bound"] < np.linalg.norm(Theta_new):         # D6 (working): back onto the ball
        Theta_new = Theta_new * g["nn_weight_bound"] / np.linalg.norm(Theta_new)
    return dict(tau=tau, e=e, e_s=es, varsigma=vs, s=s, x=x, Theta=Theta_new,
                base=np.array(base) + DT * dbase, int_e=int_e + DT * e)


CASES = {"working": {}, "literal": {}, "working-live-nn": {"rbf_width": 30.0}}


@pytest.mark.parametrize("case", sorted(CASES))
def test_one_step_matches_the_equations(ref, case):
    variant = case.split("-")[0]
    base = (-0.39, 0.01)
    c = make_controller(1, "annr", variant, CASES[case], base, "circle", psi=0.0)
    g = {f: getattr(c.g, f) for f in ("K_I", "K_V", "K_P", "alpha", "beta", "kappa", "eta", "b0", "b1",
                                       "rbf_width", "w1_damping", "nn_weight_bound")}
    rng = np.random.default_rng(7)
    q0 = ref.static_grasp()[0]
    q_prev, qd_prev = q0 + rng.normal(0, 0.01, 3), rng.normal(0, 0.2, 3)
    q, qd = q0 + rng.normal(0, 0.01, 3), rng.normal(0, 0.2, 3)
    Theta0 = rng.normal(0, 0.5, (5, 3))
    int_e0 = np.array([0.3, -0.2, 0.1])
    c.Theta, c.int_e, c._theta_F = Theta0.copy(), int_e0.copy(), float(np.linalg.norm(Theta0))
    peer = (ref.fk(q_prev, base) - [0.004, -0.003, 0.002], np.array([0.01, 0.02, -0.03]))
    c.estimate(0, q_prev, qd_prev)
    own = c.estimate(1, q, qd)
    t = 1.3
    r = c.step(t, q, qd, own, Estimate(2, 0, peer[0], peer[1], np.zeros(2)))
    want = expected_step(ref, g, q, qd, q_prev, qd_prev, peer, t, base, Theta0, int_e0, variant)
    assert np.max(np.abs(want["s"])) > 0.05 and np.max(np.abs(want["tau"])) > 10   # every term is exercised
    for key in ("e", "e_s", "varsigma", "s"):
        assert np.allclose(getattr(r, key), want[key], rtol=1e-9, atol=1e-12), key
    assert np.allclose(own.pose, want["x"], atol=1e-13)
    assert np.allclose(r.tau, want["tau"], rtol=1e-9, atol=1e-9), (r.tau, want["tau"])
    assert np.allclose(c.Theta, want["Theta"], rtol=1e-9, atol=1e-13)
    assert np.allclose(c.theta[:2], want["base"], rtol=0, atol=1e-14)
    assert np.allclose(c.theta[2:], ref.theta(base)[2:])                  # only B_x, B_y adapt (Assumption 2)
    assert np.allclose(c.int_e, want["int_e"], atol=1e-15)
    if case == "working-live-nn":
        assert np.abs(c.Theta - Theta0).max() > 1e-4                      # the network really learned
    if variant == "working":
        assert np.linalg.norm(Theta0) > c.g.nn_weight_bound and np.linalg.norm(c.Theta) == pytest.approx(1.0)  # D6 acted


def _pair(variant, base1=(-0.39, 0.01), base2=(0.39, 0.0)):
    return [make_controller(i, "annr", variant, {}, b, "hold", psi=(0.0, math.pi)[i - 1])
            for i, b in ((1, base1), (2, base2))]


def test_sync_error_is_antisymmetric_bit_exactly(ref):
    ctrls = _pair("working")
    qs = ref.static_grasp()
    prev = None
    for k in range(5):
        own = [c.estimate(k, q, np.zeros(3)) for c, q in zip(ctrls, qs)]
        j = peer_step_for(k)
        peers = [own[1], own[0]] if j == k else [prev[1], prev[0]]
        r = [c.step(k / 250, q, np.zeros(3), o, p) for c, q, o, p in zip(ctrls, qs, own, peers)]
        assert np.array_equal(r[0].e_s, -r[1].e_s)                                  # Eq. 12
        prev = own


def test_own_estimate_of_a_skipped_step_is_the_nearest_one_carried_along_its_rate(ref):
    """D5a: a realtime arm that answered only states 0..3 and 10 time-aligns with a peer estimate of step 8 using
    its own estimate of step 10 (the nearest it has) moved back 2 periods along its rate, and refuses one beyond
    STALE_WINDOW."""
    from coop_common.exchange import STALE_WINDOW
    c = make_controller(1, "annr", "working", {}, (-0.39, 0.01), "hold", psi=0.0, realtime=True)
    lock = _pair("working")[0]
    q = ref.static_grasp()[0]
    qd = np.array([0.3, -0.2, 0.1])
    mine = {k: c.estimate(k, q + 1e-3 * k, qd) for k in (0, 1, 2, 3, 10)}
    locked = {k: lock.estimate(k, q + 1e-3 * k, qd) for k in (0, 1, 2, 3, 10)}
    with pytest.raises(ValueError, match="no own estimate for peer step"):
        lock.own_at(8, locked[10])                                # lockstep: a missing step is an error
    assert c.own_at(2, mine[10]) is mine[2]                       # the exact step when it has it

    def carried(src, step):
        got = c.own_at(step, mine[10])
        rate = np.asarray(mine[src].pose_rate)
        assert np.linalg.norm(rate) > 0.01
        assert got.step == step and np.array_equal(got.pose_rate, mine[src].pose_rate)
        assert np.allclose(got.pose, mine[src].pose + (step - src) * c.dt * rate, rtol=0, atol=1e-15)
    carried(10, 8)                                                # 8 <- 10 (2 away) rather than 3 (5 away)
    carried(3, 5)
    with pytest.raises(ValueError, match="no own estimate for peer step"):
        c.own_at(10 + STALE_WINDOW + 1, mine[10])
    late = make_controller(1, "annr", "working", {}, (-0.39, 0.01), "hold", psi=0.0, realtime=True)
    later = {k: late.estimate(k, q, np.zeros(3)) for k in (500, 505)}
    assert late.own_at(503, later[505]).step == 503               # the distance in steps, late in a run too
    assert np.array_equal(late.own_at(503, later[505]).pose, later[505].pose)   # at rest: the same pose


def _run_static(ref, variant, steps=250):
    """Toy closed chain: both arms frozen at a consistent grasp; only the estimators/adaptation run."""
    ctrls = _pair(variant)
    qs = ref.static_grasp()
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


def test_working_base_law_reduces_relative_base_error(ref):
    rel, ctrls = _run_static(ref, "working")
    err = np.abs(rel - [0.8, 0.0])
    assert err[0].max() > 0.009                    # starts at (0.78, 0.01): 2 cm / 1 cm off
    assert err[-1].max() < 1e-6                    # Eq. 25 (working): converges on e_s
    common = ctrls[0].theta[:2] + ctrls[1].theta[:2]
    assert np.allclose(common, [0.0, 0.01], atol=1e-12)   # common mode is unobservable and untouched


def test_elapsed_is_the_periods_since_the_last_answer_within_the_delay_margin():
    from coop_annr_controller.laws import Elapsed
    at_250, at_1k = Elapsed(0.004), Elapsed(0.001)
    assert [at_250(k) / 0.004 for k in (7, 8, 9, 11, 14, 30)] == [1, 1, 1, 2, 2, 2]      # 8 ms = 2 periods
    assert [round(at_1k(k) / 0.001) for k in (0, 1, 5, 40)] == [1, 1, 4, 8]               # 8 ms = 8 periods


def _realtime_pair(kappa):
    from coop_annr_controller.loop import ControlLoop, EstimateOut
    from coop_annr_controller.supervision import Supervisor
    loops = []
    for i, b in ((1, (-0.39, 0.01)), (2, (0.39, 0.0))):
        c = make_controller(i, "annr", "working", {"kappa": kappa}, b, "hold", psi=(0.0, math.pi)[i - 1], realtime=True)
        sup = Supervisor(c, 250.0)
        sup.run.bind("r" * 32)
        sup.on_run_state("r" * 32, 0, False, 0.0, 0)
        loops.append(ControlLoop(c, sup, (3 - i,), realtime=True, period_ns=4_000_000))
    return loops, EstimateOut


@pytest.mark.parametrize("kappa", [0.05, 0.005])
def test_realtime_arms_that_skip_states_and_answer_with_old_estimates_keep_the_common_mode(ref, kappa):
    """Two realtime loops on a static grasp, 3000 steps: arm 1 skips 30 % of the states, and its peer's estimates
    reach it 0-3 periods late (in order), so most of its answers use an old estimate, some several times. Each arm
    integrates every estimate pair of one step once (D5c), so Eq. 25 keeps the sum of the base estimates, which e_s
    does not observe, where it started, and the relative base still converges. Integrating each answer's e_s over
    the elapsed time instead moves the sum 9.9 mm (the paper's kappa) and 1.6 mm (kappa / 10); over one period per
    answer, 12.3 and 4.6 mm."""
    loops, EstimateOut = _realtime_pair(kappa)
    qs = ref.static_grasp()
    rng = np.random.default_rng(3)
    late = []                                                     # arm 2's estimates in flight: (due step, estimate)

    def deliver(i, outs, k):
        for o in outs:
            if isinstance(o, EstimateOut) and i == 0:
                deliver(1, loops[1].on_peer(o.estimate, "r" * 32), k)        # arm 1 -> arm 2 at once
            elif isinstance(o, EstimateOut):
                due = max([d for d, _ in late] + [k + int(rng.integers(0, 4))])
                late.append((due, o.estimate))
    for k in range(3000):
        while late and late[0][0] <= k:
            deliver(0, loops[0].on_peer(late.pop(0)[1], "r" * 32), k)
        if k == 0 or rng.random() > 0.3:
            deliver(0, loops[0].on_state(k * 4_000_000, None, qs[0], np.zeros(3)), k)
        deliver(1, loops[1].on_state(k * 4_000_000, None, qs[1], np.zeros(3)), k)
    ctrls = [lp.ctrl for lp in loops]
    assert (loops[0].steps, loops[1].steps, loops[0].exchange.stale) == (2036, 3000, 1264)
    rel = ctrls[1].theta[:2] - ctrls[0].theta[:2]
    assert np.allclose(rel, [0.8, 0.0], atol=1e-6)                # still converged on e_s
    common = ctrls[0].theta[:2] + ctrls[1].theta[:2]
    # to the pairs still in flight at the end: 3 nm with kappa / 10
    assert np.allclose(common, [0.0, 0.01], rtol=0, atol=1e-8)


def test_literal_base_law_cannot_calibrate_a_static_error(ref):
    rel, _ = _run_static(ref, "literal")
    # Eq. 25 as printed is driven by e_s_dot * (s^T sgn s): zero for a static relative error
    assert np.allclose(rel[-1], [0.78, -0.01], atol=1e-9)


def test_base_law_sign_convention(ref):
    c = _pair("working")[0]
    q = ref.static_grasp()[0]
    own = c.estimate(0, q, np.zeros(3))
    peer = Estimate(2, 0, own.pose - np.array([0.01, 0.0, 0.0]), np.zeros(3), np.zeros(2))   # e_s = +1 cm in x
    b0 = c.theta[0]
    c.step(0.0, q, np.zeros(3), own, peer)
    assert c.theta[0] < b0                                                     # B_hat_1x moves to cut e_s
    assert np.isclose(b0 - c.theta[0], c.dt * c.g.kappa * 1200.0 * 0.01)      # Y_b[0, 0] = 1200 (Sec. 4.2)


def test_w1_cancels_the_cross_term_and_is_damped_near_s_zero(ref):
    """Eq. 22 through annr.py: s^T w1 E = (beta e_s_dot + beta K_I e)^T E when undamped; the working
    damping d bounds it as s -> 0. Read off tau with and without w1 (everything else identical)."""
    def w1_term(damping, qd):
        out = []
        for enabled in (True, False):
            c = make_controller(1, "annr", "literal", {"w1_damping": damping, "w1_enabled": enabled}, None, "circle")
            q = ref.static_grasp()[0]
            own = c.estimate(0, q, qd)
            peer = Estimate(2, 0, own.pose - [0.002, 0.001, 0.0], own.pose_rate - [0.01, -0.02, 0.0], np.zeros(2))
            r = c.step(0.0, q, qd, own, peer)
            out.append((r, own, peer, c))
        (r1, own, peer, c), (r0, _, _, _) = out
        return r0.tau - r1.tau, r1, own, peer, c          # = w1 E (tau has -w1 E)
    w1E, r, own, peer, c = w1_term(0.0, np.array([0.2, -0.1, 0.05]))
    e_s_dot = own.pose_rate - peer.pose_rate
    vs_d = (own.pose_rate - ref.circle(0.0)[1]) + c.g.beta * (e_s_dot + c.KI * r.e)
    E = c.KV * vs_d + c.KP * r.varsigma
    assert np.isclose(r.s @ w1E, (c.g.beta * e_s_dot + c.g.beta * c.KI * r.e) @ E, rtol=1e-9)
    assert np.isclose(abs(w1E @ r.s), np.linalg.norm(w1E) * np.linalg.norm(r.s), rtol=1e-12)   # along s
    damped, r_d, *_ = w1_term(0.05, np.zeros(3))
    undamped, *_ = w1_term(0.0, np.zeros(3))
    s2 = r_d.s @ r_d.s                                    # the damped inverse s / (|s|^2 + d^2)
    assert np.allclose(damped, undamped * s2 / (s2 + 0.05 ** 2), rtol=1e-9)


def test_printed_rbf_activations_underflow(ref):
    """With 27 inputs and width 0.2 the printed RBF network is numerically silent (docs/control.md G1)."""
    c = _pair("working")[0]
    q = ref.static_grasp()[0]
    xi = np.concatenate((q, np.zeros(3), [0.2, 0.8, 0], np.zeros(3), np.zeros(3), np.zeros(3), c.theta))
    assert c.rbf(xi).max() < 1e-30
    assert np.array_equal(c.centres, ref.CENTRES)


def test_nn_weight_law_sign_convention(ref):
    """Eq. 24: Theta_dot = -eta (psi s^T + |s| Theta + ...): weights move against s where psi > 0."""
    c = make_controller(1, "annr", "working", {"rbf_width": 50.0, "nn_leak_term": False}, (-0.4, 0.0), "hold", psi=0.0)
    q = ref.static_grasp()[0]
    qd = np.array([0.3, 0.0, 0.0])                      # moving: s != 0
    own = c.estimate(0, q, qd)
    peer = Estimate(2, 0, own.pose, own.pose_rate, np.zeros(2))
    r = c.step(0.0, q, qd, own, peer)
    assert np.all(np.sign(c.Theta[:, 0]) == -np.sign(r.s[0]))
    assert np.abs(c.Theta).max() > 0


@pytest.mark.parametrize("variant, bound", [("working", 1.0), ("literal", None)])
def test_nn_weights_are_projected_onto_the_bound_in_working_only(ref, variant, bound):
    """D6: after Eq. 24's update the weights are scaled back onto ||Theta||_F <= nn_weight_bound (working: 1.0); the
    direction is kept (psi underflows at the printed width and the other terms of Eq. 24 act on every weight alike,
    so equal weights stay equal). Literal has no bound (0)."""
    c = make_controller(1, "annr", variant, {}, (-0.4, 0.0), "hold", psi=0.0)
    c.Theta = np.full((5, 3), 2.0)
    c._theta_F = float(np.linalg.norm(c.Theta))
    q = ref.static_grasp()[0]
    own = c.estimate(0, q, np.zeros(3))
    r = c.step(0.0, q, np.zeros(3), own, Estimate(2, 0, own.pose, own.pose_rate, np.zeros(2)))
    norm = float(np.linalg.norm(c.Theta))
    if bound is None:
        assert norm > 7.0 and r.nn_weight_norm == pytest.approx(norm)
    else:
        assert norm == pytest.approx(bound, rel=1e-12) and r.nn_weight_norm == pytest.approx(bound, rel=1e-12)
        assert np.allclose(c.Theta, bound / math.sqrt(15.0), rtol=1e-6)


def test_variants():
    assert AnnrGains.variant("working").nn_weight_bound == 1.0 and AnnrGains.variant("literal").nn_weight_bound == 0.0
    assert AnnrGains.variant("literal").base_law_uses_e_s is False
    assert AnnrGains.variant("working").base_law_uses_e_s is True
    assert AnnrGains.variant("working").w1_damping == 0.05 and AnnrGains.variant("literal").w1_damping == 0.0
    with pytest.raises(ValueError):
        AnnrGains.variant("magic")


def test_missing_own_estimate_for_the_peer_step_is_an_error(ref):
    c = _pair("working")[0]
    q = ref.static_grasp()[0]
    c.estimate(9, q, np.zeros(3))
    own = c.estimate(10, q, np.zeros(3))
    with pytest.raises(ValueError, match="no own estimate"):
        c.step(0.04, q, np.zeros(3), own, Estimate(2, 3, own.pose, own.pose_rate, np.zeros(2)))


def test_first_step_after_a_restart_uses_the_current_estimate_for_e_s(ref):
    """A controller (re)started at step k > 0 has no own estimate of k - 1: for that one step e_s is taken
    against its estimate k (docs/architecture.md, "Restart")."""
    c = _pair("working")[0]
    q = ref.static_grasp()[0]
    own = c.estimate(300, q, np.zeros(3))
    peer = Estimate(2, 299, own.pose - [0.003, 0.0, 0.0], np.zeros(3), np.zeros(2))
    r = c.step(1.2, q, np.zeros(3), own, peer)
    assert np.allclose(r.e_s, [0.003, 0.0, 0.0], atol=1e-15)


def test_own_history_is_bounded_to_what_a_usable_peer_step_needs(ref):
    from coop_common.exchange import OWN_HISTORY
    c = _pair("working")[0]
    q = ref.static_grasp()[0]
    for k in range(300):
        c.estimate(k, q, np.zeros(3))
    assert sorted(c._own) == list(range(299 - OWN_HISTORY, 300))


def test_sync_error_on_a_graph_reduces_to_eq12_and_is_degree_normalised():
    from coop_annr_controller.laws import sync_error
    rng = np.random.default_rng(3)
    own = Estimate(1, 4, rng.normal(size=3), rng.normal(size=3), np.zeros(2))
    p2, p3 = (Estimate(a, 4, rng.normal(size=3), rng.normal(size=3), np.zeros(2)) for a in (2, 3))
    e, ed = sync_error([p2], lambda j: own)
    assert np.array_equal(e, own.pose - p2.pose) and np.array_equal(ed, own.pose_rate - p2.pose_rate)  # Eq. 12
    e, ed = sync_error([p2, p3], lambda j: own)
    assert np.allclose(e, ((own.pose - p2.pose) + (own.pose - p3.pose)) / 2)                           # (1/d) L
    assert np.array_equal(sync_error([], lambda j: own)[0], np.zeros(3))


def test_learning_network_has_live_activations_and_factored_centres(ref):
    """The learning variant's network (docs/control.md L1-L3): q / pi on a 9^3 grid, width = spacing, so every
    joint pose in [-pi, pi]^3 activates some node (the printed one: < 1e-30), and psi factors per joint."""
    c = make_controller(1, "annr", "learning", believed_base=(-0.4, 0.0), trajectory="hold", psi=0.0)
    assert c.Theta.shape == (729, 3) and c.g.nn_leak_term is False and c.g.rbf_output_scale == 40.0
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, size=(50, 3)):
        psi = c.rbf(q / np.pi) / c.g.rbf_output_scale
        assert psi.max() >= np.exp(-0.75)                          # worst: half a spacing from a node on each joint
        i = np.unravel_index(np.argmax(psi), (9, 9, 9))
        c_near = np.linspace(-1, 1, 9)[list(i)]
        assert np.isclose(psi.max(), np.exp(-np.sum((q / np.pi - c_near) ** 2) / 0.25 ** 2), rtol=1e-12)
    q = ref.static_grasp()[0]                                      # the printed network at the same pose: silent
    assert make_controller(1, "annr", "working", believed_base=(-0.4, 0.0), trajectory="hold", psi=0.0).rbf(
        np.concatenate((q, np.zeros(24)))).max() < 1e-30


def test_the_yaw_estimate_follows_e_s_and_the_sensor_pull(ref):
    """D9: d yaw_hat / dt = -kappa_yaw e_s,R + the sensor filter's pull -gain (yaw_hat - yaw_filter), one Euler step
    per period; both terms are checked apart (each with its own sign and size)."""
    c = make_controller(1, "annr", "working", {"kappa_yaw": 5.0}, (-0.39, 0.01), "hold", psi=0.0,
                        sensor={"yaw": True})
    c.sensor.b[2] = 0.01                       # the filter has estimated a yaw of 10 mrad from one sample
    c.sensor.applied = 1
    q = ref.static_grasp()[0]
    own = c.estimate(0, q, np.zeros(3))
    peer = Estimate(2, 0, own.pose + np.array([0.0, 0.0, 0.004]), np.zeros(3), np.zeros(2))   # e_s,R = -4 mrad (Eq. 12)
    yaw0 = c.model.yaw
    res = c.step(0.0, q, np.zeros(3), own, peer)
    pull = -c.sensor.p.gain * (yaw0 - 0.01)
    assert res.e_s[2] != 0.0 and pull != 0.0 and abs(5.0 * res.e_s[2]) != abs(pull)
    assert c.model.yaw - yaw0 == pytest.approx(c.dt * (-5.0 * res.e_s[2] + pull), rel=1e-12)
