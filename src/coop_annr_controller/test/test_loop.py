"""loop.py: every rule of the controller's step protocol, with a fake law, a fake clock and no DDS (no rclpy)."""
import subprocess
import sys

import numpy as np
import pytest

from coop_annr_controller.laws import Estimate, StepResult
from coop_annr_controller.loop import Answered, CommandOut, ControlLoop, EstimateOut
from coop_annr_controller.supervision import Supervisor

RUN = "a" * 32
T = 4_000_000                     # 250 Hz
Q = np.array([2.1, -1.6, -0.5])
ZERO = np.zeros(3)


class FakeLaw:
    """Arm 1; its torque is [k, t, number of peers] and its estimate's pose [k, 0, 0]; `fail` makes a step raise."""
    STATE = ("count",)
    law, variant = "fake", ""

    def __init__(self, needs_peer=True, sensor=None):
        self.arm = 1
        self.needs_peer = needs_peer
        self.sensor = sensor
        self.count = np.array(0.0)
        self.fail = False
        self.calls = []
        self.pairs = []

    def estimate(self, k, q, qd):
        return Estimate(1, k, np.array([float(k), 0.0, 0.0]), ZERO.copy(), np.zeros(2))

    def step(self, t, q, qd, own, peers, pairs=None):
        self.calls.append((own.step, t, None if peers is None else {p: e.step for p, e in peers.items()}))
        self.pairs.append(None if pairs is None else [(a.step, b.arm, b.step) for a, b in pairs])
        if self.fail:
            raise ValueError("singular")
        self.count = self.count + 1.0
        return StepResult(tau=np.array([float(own.step), t, float(len(peers or {}))]), x_desired=ZERO,
                          x_estimate=ZERO, e=ZERO)


class FakeSensor:
    """Lockstep: a sample is due at every step in `due` and missing until put."""

    def __init__(self, due):
        self.due = set(due)

    def waiting(self, k):
        return k in self.due

    def put(self, k, pose, cov):
        if k < 0:
            return f"sample stamped at step {k}: off the grid"
        self.due.discard(k)
        return None


class Log:
    def __init__(self):
        self.lines = []

    def info(self, msg, **kw):
        self.lines.append(("info", msg))

    def warning(self, msg, **kw):
        self.lines.append(("warning", msg))

    def error(self, msg, **kw):
        self.lines.append(("error", msg))


def make(law=None, peers=(2,), realtime=False, ready=None, bound=True, checkpoint="", max_failures=3):
    law = law or FakeLaw()
    sup = Supervisor(law, 250.0, checkpoint, 0.2, Log(), max_failures)
    if bound:
        sup.run.bind(RUN)
        sup.on_run_state(RUN, 0, False, 0.0, 0)
    loop = ControlLoop(law, sup, peers, realtime=realtime, period_ns=T, graph_ready=ready, log=Log())
    return loop, law


def peer(k, arm=2):
    return Estimate(arm, k, np.array([0.0, float(k), 0.0]), ZERO.copy(), np.zeros(2))


def kinds(out):
    return [(type(o).__name__, o.k) for o in out]


def test_the_loop_imports_no_rclpy():
    code = "import sys, coop_annr_controller.loop, coop_annr_controller.supervision; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_nothing_is_answered_before_the_graph_and_the_run_are_ready():
    up = [False]
    loop, law = make(ready=lambda: up[0], bound=False)
    assert loop.on_state(0, "s0", Q, ZERO) == []                 # run not bound, graph not ready
    loop.sup.run.bind(RUN)
    assert loop.on_state(0, "s0", Q, ZERO) == []                 # graph not ready
    up[0] = True
    assert kinds(loop.on_state(0, "s0", Q, ZERO)) == [("EstimateOut", 0)]
    assert law.calls == [] and loop.started


def test_joining_after_step_0_waits_until_the_hold_is_known():
    law = FakeLaw()
    sup = Supervisor(law, 250.0)
    sup.run.bind(RUN)
    loop = ControlLoop(law, sup, (2,), period_ns=T)
    loop.on_peer(peer(99), RUN)
    assert loop.on_state(100 * T, "s", Q, ZERO) == []            # a restart: the RunState has not come yet
    sup.on_run_state(RUN, 90, False, 0.0, 0)
    assert kinds(loop.on_state(100 * T, "s", Q, ZERO)) == [("CommandOut", 100), ("EstimateOut", 100),
                                                            ("Answered", 100)]


def test_step_0_sends_the_estimate_first_and_waits_for_the_peer_estimate_0():
    loop, law = make()
    out = loop.on_state(0, "s0", Q, ZERO)
    assert kinds(out) == [("EstimateOut", 0)] and out[0].stamp == "s0" and out[0].estimate.pose[0] == 0.0
    out = loop.on_peer(peer(0), RUN)
    assert kinds(out) == [("CommandOut", 0), ("Answered", 0)]
    assert out[0].stamp == "s0" and law.calls == [(0, 0.0, {2: 0})] and out[1].peer_step == 0


def test_step_k_uses_the_peer_estimate_of_k_minus_1_and_sends_the_command_before_the_estimate():
    loop, law = make()
    loop.on_state(0, "s0", Q, ZERO)
    loop.on_peer(peer(0), RUN)
    out = loop.on_state(T, "s1", Q, ZERO)                        # the peer's estimate 0 is in: answer at once
    assert kinds(out) == [("CommandOut", 1), ("EstimateOut", 1), ("Answered", 1)]
    assert law.calls[-1] == (1, 0.004, {2: 0}) and out[2].peer_step == 0
    out = loop.on_state(2 * T, "s2", Q, ZERO)                    # lockstep: estimate 1 of the peer is missing;
    assert kinds(out) == [("EstimateOut", 2)] and law.calls[-1][0] == 1     # ours is sent while we wait
    out = loop.on_peer(peer(1), RUN)
    assert kinds(out) == [("CommandOut", 2), ("Answered", 2)]
    assert np.array_equal(out[0].tau, [2.0, 0.008, 1.0]) and loop.steps == 3


def test_a_re_sent_state_is_answered_again_with_the_same_command_and_the_last_two_estimates():
    loop, law = make()
    loop.on_state(0, "s0", Q, ZERO)
    loop.on_peer(peer(0), RUN)
    loop.on_state(T, "s1", Q, ZERO)
    calls = len(law.calls)
    out = loop.on_state(T, "s1", Q, ZERO)
    assert kinds(out) == [("CommandOut", 1), ("EstimateOut", 0), ("EstimateOut", 1)]
    assert out[0] is loop.last_answer and len(law.calls) == calls       # not computed again
    assert loop.on_state(0, "s0", Q, ZERO) == []                        # an older state: ignored


def test_a_re_sent_state_still_waiting_for_the_peer_re_sends_the_estimates_only():
    loop, law = make()
    loop.on_state(0, "s0", Q, ZERO)
    loop.on_peer(peer(0), RUN)
    loop.on_state(T, "s1", Q, ZERO)
    loop.on_state(2 * T, "s2", Q, ZERO)                                 # waits for the peer's estimate 1
    out = loop.on_state(2 * T, "s2", Q, ZERO)
    assert kinds(out) == [("EstimateOut", 1), ("EstimateOut", 2)]       # our estimate 2 was not held back


def test_a_law_without_peers_answers_at_once_and_sends_its_estimate_first():
    loop, law = make(FakeLaw(needs_peer=False))
    out = loop.on_state(0, "s0", Q, ZERO)
    assert kinds(out) == [("EstimateOut", 0), ("CommandOut", 0), ("Answered", 0)]
    assert law.calls == [(0, 0.0, None)] and out[2].peer_step == 0


def test_lockstep_takes_a_newer_estimate_of_a_restarted_peer_that_skipped_a_step():
    loop, law = make()
    loop.on_state(0, "s0", Q, ZERO)
    loop.on_peer(peer(0), RUN)
    loop.on_state(T, "s1", Q, ZERO)
    loop.on_state(2 * T, "s2", Q, ZERO)                                 # wants the peer's 1, which never comes
    out = loop.on_peer(peer(2), RUN)
    assert kinds(out)[0] == ("CommandOut", 2) and law.calls[-1][2] == {2: 2} and loop.exchange.skipped == 1


def test_lockstep_never_answers_a_state_the_peer_has_passed_so_a_stalled_instance_does_not_diverge():
    """This instance was stopped while the sim rebound the arm to another one and stepped on. Resumed, it reads its
    backlog of old states next to the peer's newer estimates: those are no skipped step of the peer (its estimate of
    a step after k means the sim went past state k without this instance's command), so no state is answered and
    the law never runs with a peer step ahead of its own, where the real law has no own estimate to align e_s."""
    loop, law = make()
    loop.on_state(0, "s0", Q, ZERO)
    loop.on_peer(peer(0), RUN)
    loop.on_state(T, "s1", Q, ZERO)
    for j in range(7, 12):                                           # the peer, driven on with the other instance
        loop.on_peer(peer(j), RUN)
    for k in range(2, 6):                                            # this instance's backlog
        out = loop.on_state(k * T, f"s{k}", Q, ZERO)
        assert "CommandOut" not in [n for n, _ in kinds(out)], (k, kinds(out))
    assert [c[0] for c in law.calls] == [0, 1] and loop.answered == 1 and not loop.diverged
    assert all(p <= own for own, _, peers in law.calls for p in (peers or {}).values())
    assert loop.exchange.skipped == 0


def test_realtime_uses_the_newest_older_peer_estimate_and_counts_it_stale():
    loop, law = make(realtime=True)
    loop.on_state(0, "s0", Q, ZERO)
    loop.on_peer(peer(0), RUN)
    for k in (1, 2, 3):
        out = loop.on_state(k * T, f"s{k}", Q, ZERO)
        assert kinds(out)[0] == ("CommandOut", k)
    assert [c[2] for c in law.calls] == [{2: 0}, {2: 0}, {2: 0}, {2: 0}]
    assert loop.exchange.stale == 2                                     # steps 2 and 3 wanted 1 and 2
    # rule 9: the pair of step 0 is integrated once, at step 0, however often its peer estimate is answered with
    assert law.pairs == [[(0, 2, 0)], [], [], []]


def test_realtime_integrates_every_completed_estimate_pair_once_and_never_a_skipped_step():
    """Rule 9: the law is given each (own, peer) pair of one step once, when the later of the two is there: the
    peer's estimates of steps 1-2 come late, together; this arm skips state 4 and the peer skips step 5."""
    loop, law = make(realtime=True)
    loop.on_state(0, "s0", Q, ZERO)
    loop.on_peer(peer(0), RUN)
    for k in (1, 2, 3):
        loop.on_state(k * T, f"s{k}", Q, ZERO)
    loop.on_peer(peer(1), RUN)
    loop.on_peer(peer(2), RUN)
    loop.on_state(5 * T, "s5", Q, ZERO)                                  # state 4 skipped
    for j in (3, 4, 6):                                                  # the peer skipped its step 5
        loop.on_peer(peer(j), RUN)
    loop.on_state(6 * T, "s6", Q, ZERO)
    loop.on_state(7 * T, "s7", Q, ZERO)
    assert [c[0] for c in law.calls] == [0, 1, 2, 3, 5, 6, 7]
    assert law.pairs == [[(0, 2, 0)], [], [], [], [(1, 2, 1), (2, 2, 2)], [(3, 2, 3)], [(6, 2, 6)]]
    assert loop.ledger is not None and make()[0].ledger is None          # lockstep integrates each answer's e_s
    assert make(law=FakeLaw(needs_peer=False), realtime=True)[0].ledger is None   # a law without peers


def test_bad_peer_estimates_are_refused_and_counted():
    loop, law = make()
    loop.on_state(0, "s0", Q, ZERO)
    bad = [(peer(0, arm=3), RUN, 0), (Estimate(2, 0, np.array([np.nan, 0, 0]), ZERO, np.zeros(2)), RUN, 0),
           (peer(0), "b" * 32, 0)]
    for est, run, inst in bad:
        assert loop.on_peer(est, run, inst) == []
    assert loop.rejected == 3 and law.calls == []
    assert kinds(loop.on_peer(peer(0), RUN, 7))[0] == ("CommandOut", 0)   # binds instance 7
    assert loop.on_peer(peer(1), RUN, 8) == [] and loop.rejected == 4     # another instance of the peer


def test_bad_joint_states_are_refused_and_counted():
    loop, law = make()
    for stamp_ns, q, qd in ((0, [1.0, 2.0], ZERO), (0, [np.nan, 0, 0], ZERO), (0, Q, [np.inf, 0, 0]),
                            (T + 1, Q, ZERO), (-T, Q, ZERO)):
        assert loop.on_state(stamp_ns, "s", q, qd) == []
    assert loop.rejected == 5 and not loop.started


def test_a_failing_law_sends_nothing_and_diverges_after_max_failures_in_a_row():
    loop, law = make(FakeLaw(needs_peer=False), max_failures=2)
    loop.on_state(0, "s0", Q, ZERO)
    law.fail = True
    assert kinds(loop.on_state(T, "s1", Q, ZERO)) == [("EstimateOut", 1)] and not loop.diverged   # no command
    assert kinds(loop.on_state(2 * T, "s2", Q, ZERO)) == [("EstimateOut", 2)] and loop.diverged
    assert loop.answered == 0


def test_lockstep_waits_for_a_due_sensor_sample_and_its_arrival_resumes_the_step():
    loop, law = make(FakeLaw(needs_peer=False, sensor=FakeSensor({5})))
    for k in range(5):
        loop.on_state(k * T, f"s{k}", Q, ZERO)
    assert loop.on_state(5 * T, "s5", Q, ZERO) == [] and loop.answered == 4
    assert loop.on_sample(-5, None, None) == [] and loop.rejected == 1
    out = loop.on_sample(5, np.zeros(3), np.eye(3))
    assert kinds(out) == [("EstimateOut", 5), ("CommandOut", 5), ("Answered", 5)] and out[0].stamp == "s5"


def test_realtime_never_waits_for_the_sensor():
    loop, law = make(FakeLaw(needs_peer=False, sensor=FakeSensor({0})), realtime=True)
    assert kinds(loop.on_state(0, "s0", Q, ZERO))[1] == ("CommandOut", 0)


def test_a_hold_freezes_the_trajectory_time_and_undoes_the_law_state():
    loop, law = make(FakeLaw(needs_peer=False))
    for k in range(3):
        loop.on_state(k * T, "s", Q, ZERO)
    loop.sup.on_run_state(RUN, 3, True, 0.0, 1)
    for k in (3, 4, 5):
        loop.on_state(k * T, "s", Q, ZERO)
    assert [c[1] for c in law.calls[3:]] == [0.012, 0.012, 0.012] and float(law.count) == 3.0
    loop.sup.on_run_state(RUN, 6, False, 0.012, 1)
    loop.on_state(6 * T, "s", Q, ZERO)
    assert law.calls[-1][1] == pytest.approx(0.012) and float(law.count) == 4.0


def test_a_restarted_controller_resumes_the_law_state_at_its_first_step(tmp_path):
    f = str(tmp_path / "arm1.npz")
    first, law1 = make(FakeLaw(needs_peer=False), checkpoint=f)
    for k in range(10):
        first.on_state(k * T, "s", Q, ZERO)
    first.sup.save_last(first.answered)
    again, law2 = make(FakeLaw(needs_peer=False), checkpoint=f)
    assert isinstance(again.on_state(10 * T, "s", Q, ZERO)[1], CommandOut)
    assert again.sup.resumed_from == 9 and float(law2.count) == 11.0


def test_the_outputs_carry_what_the_node_and_the_batch_runner_need():
    loop, law = make(FakeLaw(needs_peer=False))
    est, cmd, ans = loop.on_state(0, "s0", Q, ZERO)
    assert isinstance(est, EstimateOut) and isinstance(cmd, CommandOut) and isinstance(ans, Answered)
    assert ans.own is est.estimate and ans.result.tau is cmd.tau and ans.compute_s >= 0.0


def test_a_peer_restarted_between_its_command_and_its_estimate_does_not_deadlock_lockstep():
    """Arm 1 killed after its command for step k but before its estimate k: the sim moves to k+1 and arm 2 waits for
    estimate k, which never comes, while the restarted arm 1 waits for arm 2's estimate k, sent before it existed.
    A re-sent state that arm 2 is still waiting on makes it re-send its last estimates, and the restarted peer's
    newer estimate stands in for the step it skipped (counted)."""
    loop, law = make(FakeLaw(), peers=(1,))
    law.arm = 2
    now = [0.0]
    loop.exchange.gate.clock = lambda: now[0]              # the peer binding's clock
    ests = []
    cmds = []

    def sent(out):
        ests.extend(o.k for o in out if isinstance(o, EstimateOut))
        cmds.extend(o.k for o in out if isinstance(o, CommandOut))

    sent(loop.on_state(0, "s0", Q, ZERO))
    sent(loop.on_peer(peer(0, arm=1), RUN))
    sent(loop.on_state(T, "s1", Q, ZERO))                  # uses the peer's estimate 0: answered at once
    assert cmds == [0, 1] and ests == [0, 1]
    sent(loop.on_state(2 * T, "s2", Q, ZERO))              # needs the peer's estimate 1: arm 1 died before sending it
    assert cmds == [0, 1] and ests == [0, 1, 2]
    sent(loop.on_state(2 * T, "s2", Q, ZERO))              # the sim re-sends state 2: our last two estimates again
    assert cmds == [0, 1] and ests == [0, 1, 2, 1, 2]
    sent(loop.on_peer(peer(2, arm=1), RUN, 99))            # the restarted arm 1 answered 2 and sent its estimate 2
    assert cmds == [0, 1] and loop.rejected == 1           # ... from a new instance: refused while the old is fresh
    now[0] += loop.exchange.gate.rebind_after              # after rebind_after s of silence it is taken
    sent(loop.on_peer(peer(2, arm=1), RUN, 99))
    assert cmds == [0, 1, 2] and loop.exchange.skipped == 1
    sent(loop.on_state(2 * T, "s2", Q, ZERO))              # re-sent once more: the same answer again
    assert cmds == [0, 1, 2, 2]


def test_with_a_run_key_an_unsigned_or_forged_peer_estimate_never_reaches_the_exchange(tmp_path):
    from coop_common import auth
    a = auth.from_file(auth.create_key(str(tmp_path / "run.key")))
    law = FakeLaw()
    sup = Supervisor(law, 250.0, "", 0.2, Log(), 3)
    sup.run.bind(RUN)
    sup.on_run_state(RUN, 0, False, 0.0, 0)
    loop = ControlLoop(law, sup, (2,), period_ns=T, log=Log(), auth=a)
    loop.on_state(0, "s0", Q, ZERO)
    e = peer(0)

    def mac(est, inst):
        return a.estimate_mac(RUN, inst, est.arm, est.step, est.pose, est.pose_rate, est.base)

    stray = Estimate(2, 0, np.array([5.0, 5.0, 0.0]), ZERO.copy(), np.zeros(2))
    assert loop.on_peer(stray, RUN, 9) == [] and loop.on_peer(stray, RUN, 9, mac(e, 9)) == []
    assert loop.rejected == 2 and loop.exchange.pick(0) is None and law.calls == []
    out = loop.on_peer(e, RUN, 7, mac(e, 7))
    assert kinds(out) == [("CommandOut", 0), ("Answered", 0)] and law.calls == [(0, 0.0, {2: 0})]


def test_a_torque_beyond_the_drive_limits_is_clipped_before_it_leaves_and_counted():
    law = FakeLaw(needs_peer=False)
    sup = Supervisor(law, 250.0, "", 0.2, Log(), 3)
    sup.run.bind(RUN)
    sup.on_run_state(RUN, 0, False, 0.0, 0)
    loop = ControlLoop(law, sup, (), period_ns=T, log=Log(), torque_limit=[2.0, 300.0, 0.5])
    out = loop.on_state(0, "s0", Q, ZERO)                     # tau = [0, 0, 0]: within
    assert np.array_equal(out[1].tau, [0.0, 0.0, 0.0]) and loop.clipped == 0
    out = loop.on_state(5 * T, "s5", Q, ZERO)                 # tau = [5, 0.02, 0]: joint 1 beyond 2 N m
    assert np.array_equal(out[1].tau, [2.0, 0.02, 0.0]) and loop.clipped == 1
    assert np.array_equal(out[2].result.tau, [2.0, 0.02, 0.0])   # the status shows what was sent
    law.needs_peer = False
    law.step = lambda t, q, qd, own, peers: StepResult(tau=np.array([-9.0, 0.0, 9.0]), x_desired=ZERO,
                                                       x_estimate=ZERO, e=ZERO)
    out = loop.on_state(6 * T, "s6", Q, ZERO)
    assert np.array_equal(out[1].tau, [-2.0, 0.0, 0.5]) and loop.clipped == 2
    assert sum("beyond the drive limits" in m for _, m in loop.log.lines) == 2


def test_the_health_report_follows_the_loop_waiting_answering_rejecting_and_diverged():
    from coop_annr_controller.health import ControllerHealth
    from coop_common import diagnostics as D
    loop, law = make(ready=lambda: False)
    health = ControllerHealth(loop, "arm1/controller")
    loop.on_state(0, "s0", Q, ZERO)
    (r,) = health.reports()
    assert (r.name, r.hardware_id, r.level) == ("arm1/controller: loop", "arm1", D.WARN)
    assert r.message.startswith("waiting for the graph")
    loop.graph_ready = lambda: True
    loop.on_state(0, "s0", Q, ZERO)
    loop.on_peer(peer(0), RUN)
    loop.on_state(T, "s1", Q, ZERO)
    loop.on_peer(peer(1), RUN)
    (r,) = health.reports()
    values = dict(r.values)
    assert r.level == D.OK and values["answered_steps"] == "2" and values["last_answered_step"] == "1"
    assert values["law"] == "fake" and values["rejected_inputs"] == "0"
    loop.on_peer(peer(1, arm=3), RUN)                             # not a peer: rejected
    (r,) = health.reports()
    assert r.level == D.WARN and r.message == "1 rejected inputs since the last report"
    (r,) = health.reports()
    assert r.level == D.OK and dict(r.values)["rejected_inputs"] == "1"     # a WARN is about the last period
    loop.diverged = True
    assert health.reports()[0].level == D.ERROR


def test_the_health_report_counts_the_standard_interface_s_refused_joint_states():
    from coop_annr_controller.health import ControllerHealth
    from coop_annr_controller.standard_io import JointStateIn
    from coop_common import diagnostics as D
    loop, _ = make()
    stdio = JointStateIn(["arm1_joint1", "arm1_joint2", "arm1_joint3"], T)
    health = ControllerHealth(loop, "arm1/controller", lambda: stdio.rejected)
    loop.on_state(0, "s0", Q, ZERO)                                # started
    assert dict(health.reports()[0].values)["refused_joint_states"] == "0"
    stdio.take(0, ["arm1_joint1"], [0.0], [0.0])
    (r,) = health.reports()
    assert r.level == D.WARN and r.message == "1 refused joint states since the last report"
    assert dict(r.values)["refused_joint_states"] == "1" and health.reports()[0].level == D.OK


def test_a_gain_change_waits_for_the_next_new_state_and_is_logged_with_its_step():
    """Rule 8 with a real law (PID, no peer): the change queued after step 1 is used from state 2 on, never for a
    re-sent state 1, and the loop says at which step it applied it."""
    from coop_annr_controller.factory import make_controller
    law = make_controller(1, "pid", trajectory="hold")
    loop, _ = make(law=law, peers=())
    q = np.array([2.0, -1.5, -0.4])
    first = [o for o in loop.on_state(0, "s0", q, ZERO) + loop.on_state(T, "s1", q, ZERO) if isinstance(o, CommandOut)]
    loop.retune({"K_P": [1.0, 1.0, 1.0]})
    again = [o for o in loop.on_state(T, "s1", q, ZERO) if isinstance(o, CommandOut)]
    assert [c.tau.tolist() for c in again] == [first[1].tau.tolist()]      # a re-sent state: the same command
    assert np.array_equal(law.KP, [3000.0] * 3) and loop.retuned == []
    after = [o for o in loop.on_state(2 * T, "s2", q, ZERO) if isinstance(o, CommandOut)]
    assert np.array_equal(law.KP, [1.0, 1.0, 1.0]) and law.g.K_P == (1.0, 1.0, 1.0)
    assert loop.retuned == [(2, {"K_P": ((3000.0, 3000.0, 3000.0), (1.0, 1.0, 1.0))})]
    assert ("info", "step 2: gains.K_P = [1.0, 1.0, 1.0] (was [3000.0, 3000.0, 3000.0]), from this step on") \
        in loop.log.lines
    assert abs(after[0].tau[0]) < abs(first[1].tau[0]) / 100            # 3000x less proportional gain
    from coop_common.spec import ParameterError
    with pytest.raises(ParameterError, match="cannot change while running"):
        loop.retune({"zeta": 1.0})                                    # refused when queued, not at the next state
    assert loop.queued == {}


def test_only_the_gains_of_the_law_equations_change_while_running():
    from coop_annr_controller.factory import check_retune
    from coop_common.spec import ParameterError
    assert check_retune("annr", "working", {"kappa": 0.1, "K_P": [1.0, 2.0, 3.0]}) == {"kappa": 0.1,
                                                                                        "K_P": (1.0, 2.0, 3.0)}
    for law, name, value in (("annr", "rbf_grid", 5), ("annr", "w1_enabled", False), ("erc", "f_d", [0, 0, 0]),
                             ("pid", "zeta", 1.0)):
        with pytest.raises(ParameterError, match=f"gain '{name}' of {law} cannot change while running"):
            check_retune(law, "", {name: value})
    with pytest.raises(ParameterError, match="kappa"):
        check_retune("annr", "working", {"kappa": -1.0})                 # outside its range
