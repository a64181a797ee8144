"""The sim node in lockstep with stub command nodes, and with the real controller nodes, all in one
rclpy executor over real DDS."""
import math

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from graphutil import spin_until

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def params(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


class Stub:
    """A command node for one arm of the sim's run `run_id`: joint PD about the first state it sees; optional bad
    first command."""

    def __init__(self, rclpy, arm, run_id, bad_first=None, skip=lambda k: False, period_ns=4_000_000, kp=3000.0,
                 kd=80.0, instance=1):
        from sensor_msgs.msg import JointState
        from coop_msgs.msg import EffortCommand
        self.JS, self.cmd = JointState, EffortCommand
        self.node = rclpy.create_node(f"stub{arm}")
        self.arm, self.bad_first, self.q0, self.skip, self.period_ns = arm, bad_first, None, skip, period_ns
        self.kp, self.kd, self.run_id, self.instance = kp, kd, run_id, instance
        self.pub = self.node.create_publisher(EffortCommand, f"/arm{arm}/effort_command", QOS)
        self.node.create_subscription(JointState, f"/arm{arm}/joint_states", self.on_state, QOS)
        self.states = []

    def on_state(self, m):
        self.states.append((m.header.stamp.sec, m.header.stamp.nanosec, tuple(m.position), tuple(m.velocity)))
        if self.skip((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // self.period_ns):
            return
        q, qd = np.array(m.position), np.array(m.velocity)
        if self.q0 is None:
            self.q0 = q
        cmd = self.cmd(name=[f"arm{self.arm}_joint{j}" for j in (1, 2, 3)], run_id=self.run_id, instance=self.instance)
        cmd.header.stamp = m.header.stamp
        if self.bad_first is not None and len(self.states) == 3:      # a garbage answer to step 2
            bad, self.bad_first = self.bad_first, None
            for k, v in bad.items():
                setattr(cmd, k, v)
            self.pub.publish(cmd)
            return
        cmd.effort = (self.kp * (self.q0 - q) - self.kd * qd).tolist()
        self.pub.publish(cmd)


def run_stub_graph(rclpy, duration=0.2, bad_first=None):
    from rosgraph_msgs.msg import Clock
    from coop_plant_sim.sim_node import SimNode
    from coop_common.runtime import make_executor
    sim = SimNode(parameter_overrides=params(duration=duration, friction_on=True))
    stubs = [Stub(rclpy, 1, sim.run_id, bad_first), Stub(rclpy, 2, sim.run_id)]
    probe = rclpy.create_node("clock_probe")
    clocks = []
    probe.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), 100)
    ex = make_executor()
    for n in (sim, probe, *[s.node for s in stubs]):
        ex.add_node(n)
    assert spin_until(ex, lambda: sim.done, 60.0)
    spin_until(ex, lambda: len(clocks) >= sim.plant.k + 1, 5.0)
    ex.shutdown()
    out = dict(k=sim.plant.k, rejected=list(sim.rejected), kinds=dict(sim.reject_kinds), clocks=clocks,
               states=[s.states for s in stubs], y=sim.plant.y.copy())
    for n in (sim, probe, *[s.node for s in stubs]):
        n.destroy_node()
    return out


def test_lockstep_step_count_and_clock(rclpy_ctx):
    out = run_stub_graph(rclpy_ctx, 0.2)
    assert out["k"] == 50                                    # 0.2 s at 250 Hz
    assert out["rejected"] == [0, 0]
    for st in out["states"]:
        stamps = [s * 10**9 + ns for s, ns, _, _ in st]
        assert stamps == [k * 4_000_000 for k in range(51)]  # every state exactly once, in order
    assert out["clocks"] == [k * 4_000_000 for k in range(51)]


def test_two_lockstep_runs_are_identical(rclpy_ctx):
    a = run_stub_graph(rclpy_ctx, 0.2)
    b = run_stub_graph(rclpy_ctx, 0.2)
    assert np.array_equal(a["y"], b["y"])
    assert a["states"] == b["states"]
    assert np.max(np.abs(np.array(a["states"][0][-1][3]))) > 0    # something moved


@pytest.mark.parametrize("bad,kind", [({"effort": [math.nan, 0.0, 0.0]}, "non_finite"),
                                      ({"effort": [1.0, 2.0]}, "wrong_length"),
                                      ({"effort": [0.0, 0.0, 0.0], "name": ["arm2_joint1", "arm2_joint2", "arm2_joint3"]},
                                       "unknown_arm")])
def test_bad_commands_are_rejected_counted_and_the_run_continues(rclpy_ctx, bad, kind):
    out = run_stub_graph(rclpy_ctx, 0.1, bad_first=bad)
    assert out["k"] == 25                                     # the run went on (arm 1 held for one step)
    assert out["rejected"] == [1, 0]
    assert out["kinds"] == {(0, kind): 1}
    assert np.all(np.isfinite(out["y"]))
    clean = run_stub_graph(rclpy_ctx, 0.1)
    assert not np.array_equal(clean["y"], out["y"])           # the held command really was applied


@pytest.mark.parametrize("foreign,kind", [({"run_id": "0" * 32}, "foreign_run"), ({"instance": 2}, "foreign_instance")])
def test_a_foreign_answer_on_time_never_counts_and_the_run_is_unchanged(rclpy_ctx, foreign, kind):
    """A command of another run, or of another controller instance, sent first and on time with a huge torque:
    rejected and counted; the sim waits for the bound controller's answer (re-sent state), so the physics are
    bit-identical to a clean run."""
    out = run_stub_graph(rclpy_ctx, 0.1, bad_first=dict(foreign, effort=[300.0, -300.0, 150.0]))
    assert out["k"] == 25 and out["kinds"] == {(0, kind): 1}
    clean = run_stub_graph(rclpy_ctx, 0.1)
    assert np.array_equal(clean["y"], out["y"])


def test_invalid_sim_parameters_fail_at_startup(rclpy_ctx):
    from coop_plant_sim.params import ParameterError
    from coop_plant_sim.sim_node import SimNode
    for bad in (dict(object_mass=-1.0), dict(grasp_stiffness=0.0), {"arm1.base": [-3.0, 0.0]}, dict(mode="fast")):
        with pytest.raises((ParameterError, ValueError)):
            SimNode(parameter_overrides=params(**bad))


def run_controller_graph(rclpy, law="annr", duration=2.5, trajectory="circle", arms=2, topology="complete",
                         engine="builtin"):
    from coop_annr_controller.controller_node import ControllerNode
    from coop_common.topology import neighbours
    from coop_msgs.msg import ArmEstimate, ControllerStatus
    from geometry_msgs.msg import PoseStamped
    from coop_plant_sim.sim_node import SimNode
    from coop_common.runtime import make_executor
    sim = SimNode(parameter_overrides=params(duration=duration, n_arms=arms, engine=engine))
    nbrs = neighbours(arms, topology)
    ctrls = [ControllerNode(namespace=f"/arm{a}", parameter_overrides=params(
        arm=a, law=law, n_arms=arms, peers=list(nbrs[a]), **{"trajectory.type": trajectory})) for a in nbrs]
    probe = rclpy.create_node("probe")
    rec = {"pose": [], **{f"{k}{a}": [] for k in ("est", "st") for a in nbrs}}
    for a in nbrs:
        probe.create_subscription(ArmEstimate, f"/arm{a}/estimate", rec[f"est{a}"].append, QOS)
        probe.create_subscription(ControllerStatus, f"/arm{a}/status", rec[f"st{a}"].append, QOS)
    probe.create_subscription(PoseStamped, "/object/pose", rec["pose"].append, QOS)
    ex = make_executor()
    for n in (sim, probe, *ctrls):
        ex.add_node(n)
    assert spin_until(ex, lambda: sim.done, 120.0)
    spin_until(ex, lambda: all(len(rec[f"st{a}"]) >= sim.plant.k + 1 for a in nbrs), 5.0)
    ex.shutdown()
    k = sim.plant.k
    for n in (sim, probe, *ctrls):
        n.destroy_node()
    return k, rec


def test_annr_graph_exchanges_estimates_every_step_and_converges(rclpy_ctx):
    k, rec = run_controller_graph(rclpy_ctx, "annr", 2.5)
    assert k == 625
    for a in (1, 2):
        steps = [m.step for m in rec[f"est{a}"]]
        first = sorted(set(steps), key=steps.index)
        assert first == list(range(626))                                      # an estimate every step, in order;
        for i, s in enumerate(steps):                                         # a state the sim re-sent (a loaded
            assert s not in steps[:i] or s >= max(steps[:i]) - 1, (i, s)     # host) re-sends the last two only
        assert [m.peer_step for m in rec[f"st{a}"]] == [0] + list(range(625))  # the documented timing rule
    es = np.array([np.linalg.norm(m.e_s[:2]) for m in rec["st1"]])
    assert es[0] > 0.015                                                      # the 2 cm / 1 cm base error
    assert es[-50:].max() < 1e-4                                              # synchronised (Eq. 12 -> 0)
    xd = np.array([m.x_desired for m in rec["st1"]])
    pose = np.array([[m.pose.position.x, m.pose.position.y] for m in rec["pose"]])[:len(xd)]
    ex_true = np.abs(pose[:, 0] - xd[:, 0])
    assert np.all(np.isfinite(pose)) and np.max(np.abs(pose - xd[:, :2])) < 0.05   # bounded
    assert ex_true[-125:].max() < 1e-3                                        # |dX| < 1 mm over the last 0.5 s
    rel = np.array(rec["st2"][-1].base_estimate) - np.array(rec["st1"][-1].base_estimate)
    assert np.max(np.abs(rel - [0.8, 0.0])) < 1e-3


def test_batch_runner_matches_the_dds_graph_to_round_off(rclpy_ctx):
    from coop_batch.batch import Scenario, run
    k, rec = run_controller_graph(rclpy_ctx, "annr", 0.6)
    _, _, b = run(Scenario(law="annr", duration=0.6))
    dds_pose = np.array([[m.pose.position.x, m.pose.position.y] for m in rec["pose"]])[:b.steps]
    assert len(dds_pose) == b.steps == 150
    assert np.max(np.abs(dds_pose - b.pose[:, :2])) <= 1e-12
    tau = np.array([m.effort for m in rec["st1"]])[:150]
    assert np.max(np.abs(tau - b.arm[1].tau)) <= 1e-9


def test_the_mujoco_engine_over_dds_equals_the_batch_runner_on_it(rclpy_ctx):
    """The sim node on MuJoCo (engine:=mujoco) with two controller nodes over DDS: the batch runner on MuJoCo gives
    the same trajectory and torques to round-off, and it is not the builtin's."""
    from coop_batch.batch import Scenario, run
    k, rec = run_controller_graph(rclpy_ctx, "annr", 0.6, engine="mujoco")
    _, _, b = run(Scenario(law="annr", duration=0.6, engine="mujoco"))
    _, _, builtin = run(Scenario(law="annr", duration=0.6))
    dds_pose = np.array([[m.pose.position.x, m.pose.position.y] for m in rec["pose"]])[:b.steps]
    assert len(dds_pose) == b.steps == 150
    assert np.max(np.abs(dds_pose - b.pose[:, :2])) <= 1e-12
    assert np.max(np.abs(np.array([m.effort for m in rec["st1"]])[:150] - b.arm[1].tau)) <= 1e-9
    assert 1e-7 < np.max(np.abs(b.pose[:, :2] - builtin.pose[:, :2])) < 1e-3


def test_three_arms_on_a_ring_over_dds_equal_the_batch_runner(rclpy_ctx):
    """N = 3: three controller nodes, each waiting for both neighbours' estimates of step k - 1 over DDS,
    give the batch runner's trajectory to round-off, and every status names the arm's neighbours."""
    from coop_batch.batch import Scenario, run
    k, rec = run_controller_graph(rclpy_ctx, "annr", 0.6, arms=3, topology="ring")
    _, _, b = run(Scenario(law="annr", duration=0.6, arms=3, topology="ring"))
    dds_pose = np.array([[m.pose.position.x, m.pose.position.y] for m in rec["pose"]])[:b.steps]
    assert len(dds_pose) == b.steps == 150
    assert np.max(np.abs(dds_pose - b.pose[:, :2])) <= 1e-12
    for a in (1, 2, 3):
        assert np.max(np.abs(np.array([m.effort for m in rec[f"st{a}"]])[:150] - b.arm[a].tau)) <= 1e-9
        assert list(rec[f"st{a}"][0].peers) == sorted({1, 2, 3} - {a})
        assert [m.peer_step for m in rec[f"st{a}"]][:150] == [0] + list(range(149))


def test_a_controller_outside_the_sims_layout_refuses(rclpy_ctx):
    from coop_annr_controller.controller_node import ControllerNode
    from coop_plant_sim.sim_node import SimNode
    from coop_common.runtime import make_executor
    sim = SimNode(parameter_overrides=params(duration=0.1, n_arms=3))
    ctrls = [ControllerNode(namespace="/arm4", parameter_overrides=params(arm=4, n_arms=4, peers=[1])),
             ControllerNode(namespace="/arm1", parameter_overrides=params(arm=1, n_arms=4, peers=[2, 4]))]
    ex = make_executor()
    for n in (sim, *ctrls):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: all(c.refused for c in ctrls), 20.0)
    finally:
        ex.shutdown()
        for n in (sim, *ctrls):
            n.destroy_node()
    assert "the sim's layout has 3 arms [1, 2, 3], this controller was set n_arms = 4" in ctrls[0].refused
    with pytest.raises(Exception, match="distinct other arms of 1..3"):
        ControllerNode(namespace="/arm1", parameter_overrides=params(arm=1, n_arms=3, peers=[2, 5]))
    assert not any(c.sup.run.bound for c in ctrls)


@pytest.mark.parametrize("sim_set,ctrl_set,why", [
    (dict(rate=500.0), {}, "the sim runs at rate 500 Hz, this controller was set rate = 250 Hz"),
    ({}, dict(mode="realtime"), "the sim runs in mode 'lockstep', this controller was set mode = 'realtime'"),
    ({}, {"trajectory.type": "straight"}, "the sim starts the disc at [0.2, 0.8, 0] but the trajectory straight starts at "
     "[0, 0.6, 0] (0.2 off): start the sim with the trajectory's scenario file")])
def test_a_controller_at_another_rate_mode_or_start_than_the_sim_refuses(rclpy_ctx, sim_set, ctrl_set, why):
    """Hand-started nodes that disagree: the controller reads the sim's latched RunInfo and refuses in one line (the
    node then exits 2, BAD_INPUT) before it answers anything."""
    from coop_annr_controller.controller_node import ControllerNode
    from coop_common.runtime import make_executor
    from coop_plant_sim.sim_node import SimNode
    sim = SimNode(parameter_overrides=params(duration=0.1, **sim_set))
    ctrl = ControllerNode(namespace="/arm1", parameter_overrides=params(arm=1, peers=[2], **ctrl_set))
    ex = make_executor()
    for n in (sim, ctrl):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: ctrl.refused, 20.0)
    finally:
        ex.shutdown()
        for n in (sim, ctrl):
            n.destroy_node()
    assert ctrl.refused == why and ctrl.stop_now() and ctrl.exit_code() == 2
    assert ctrl.loop.steps == 0


def _absurd_torque_graph(rclpy_ctx, **sim_params):
    """Arm 1 answers every state with +-1e12 N m (finite, absurd); arm 2 is a sane stub."""
    from coop_plant_sim.sim_node import SimNode
    from coop_common.runtime import make_executor
    from sensor_msgs.msg import JointState
    from coop_msgs.msg import EffortCommand
    sim = SimNode(parameter_overrides=params(duration=1.0, **sim_params))
    stub2 = Stub(rclpy_ctx, 2, sim.run_id)
    n = rclpy_ctx.create_node("big")
    pub = n.create_publisher(EffortCommand, "/arm1/effort_command", QOS)
    n.create_subscription(JointState, "/arm1/joint_states", lambda m: pub.publish(
        EffortCommand(header=m.header, effort=[1e12, -1e12, 1e12], run_id=sim.run_id, instance=5)), QOS)
    ex = make_executor()
    for node in (sim, n, stub2.node):
        ex.add_node(node)
    assert spin_until(ex, lambda: sim.done, 60.0)
    ex.shutdown()
    out = dict(diverged=sim.diverged, k=sim.plant.k, saturated=list(sim.plant.saturated), y=sim.plant.y.copy(),
               tau=sim.plant.last_tau[0].tolist())
    for node in (sim, n, stub2.node):
        node.destroy_node()
    return out


def test_absurd_finite_torques_are_clipped_by_the_drives_and_the_run_completes(rclpy_ctx):
    out = _absurd_torque_graph(rclpy_ctx)
    assert not out["diverged"] and out["k"] == 250 and np.all(np.isfinite(out["y"]))
    assert out["saturated"][0] == 250                            # every arm-1 command was clipped
    assert out["tau"] == [300.0, -300.0, 150.0]                  # what the drive applied


def test_sim_stops_cleanly_when_the_plant_diverges(rclpy_ctx):
    """With the drive limits lifted, the same torques blow the plant up; the sim stops instead of crashing."""
    out = _absurd_torque_graph(rclpy_ctx, **{"arm1.torque_limit": [1e15, 1e15, 1e15]})
    assert out["diverged"] and out["k"] < 250


@pytest.mark.wallclock
def test_realtime_watchdog_holds_a_silent_arm_and_releases_it(rclpy_ctx):
    from coop_msgs.msg import SimStatus
    from coop_plant_sim.sim_node import SimNode
    from coop_common.runtime import make_executor
    # 100 Hz so that the 3-period watchdog (30 ms) is well above scheduling hiccups of a loaded CI machine
    sim = SimNode(parameter_overrides=params(mode="realtime", duration=1.5, rate=100.0))
    # (the PD gains are lowered too: K_D T / I must stay < 2 at T = 10 ms, docs/physics.md)
    slow = dict(period_ns=10_000_000, kp=1000.0, kd=20.0)
    stubs = [Stub(rclpy_ctx, 1, sim.run_id, skip=lambda k: 40 <= k < 80, **slow), Stub(rclpy_ctx, 2, sim.run_id, **slow)]
    status = []
    probe = rclpy_ctx.create_node("wd_probe")
    probe.create_subscription(SimStatus, "/sim/status", status.append, QOS)
    ex = make_executor()
    for node in (sim, probe, *[st.node for st in stubs]):
        ex.add_node(node)
    assert spin_until(ex, lambda: sim.done, 60.0, poll=sim.poll)
    spin_until(ex, lambda: len(status) >= sim.plant.k + 1, 3.0)
    ex.shutdown()
    held = {m.step: m.watchdog_hold[0] for m in status}
    # A host stall that freezes this whole process (the sim, the stubs and DDS share it) makes both arms
    # silent or late for 2-3 periods, and the watchdog then rightly holds. The healthy arm 2's missing and late
    # counters show where that happened (one CI run: both held at step 39, released at 40). From there on the hold
    # it began or prolonged is excused for as long as it lasts, because its release needs fresh periods again (a
    # fresh clone beside two CPU hogs: the silence's hold released at step 111, after arm 2 was late at 94). Any
    # other held step is not. (The hold flags are coordinated: every arm is flagged while any is held.)
    bad2 = {m.step: m.missing_commands[1] + m.late_commands[1] for m in status}
    stall = {k for k in bad2 if k - 1 in bad2 and bad2[k] > bad2[k - 1]}
    near_stall = {k + d for k in stall for d in range(-3, 4)}
    excused, stalled = set(), False
    for k in sorted(held):
        stalled = held[k] and (stalled or k in near_stall)     # within a hold, from a stall on
        if stalled:
            excused.add(k)
    assert all(held[k] for k in range(50, 80))            # held during the silence (after 3 periods + slack)
    assert all(m.watchdog_hold[1] for m in status if 50 <= m.step < 80)   # coordinated: the healthy arm too
    assert not any(held[k] for k in range(100, 150) if k in held and k not in excused | near_stall)  # released
    first = 60
    while held.get(first - 1):                            # start of the hold that covers the silence
        first -= 1
    assert 40 <= first <= 48 or first in near_stall       # engaged within a few periods of the silence
    # The release is observed, whatever the host did: the excuses above cannot make that check vacuous.
    assert any(not held[k] for k in range(80, 150) if k in held)
    missing = status[-1].missing_commands
    assert missing[0] >= 40                               # the silent steps were counted
    assert missing[0] > missing[1]                        # a host stall costs both arms; the silence only arm 1
    assert np.all(np.isfinite(sim.plant.y))
    for node in (sim, probe, *[st.node for st in stubs]):
        node.destroy_node()


def test_parameters_accept_integers_for_floats_and_reject_garbage(rclpy_ctx):
    from coop_annr_controller.controller_node import ControllerNode
    from coop_plant_sim.sim_node import SimNode
    sim = SimNode(parameter_overrides=params(duration=2, rate=250))          # integers where floats are declared
    assert sim.stepper.n_steps == 500 and sim.stepper.period_ns == 4_000_000
    sim.destroy_node()
    for bad in (dict(rate="fast"), dict(law="lqr"), dict(arm=3), {"gains.K_P": [1.0, 2.0]}, dict(believed_base=[0.1])):
        with pytest.raises(ValueError):
            ControllerNode(namespace="/arm1", parameter_overrides=params(**{"arm": 1, **bad}))


def test_running_nodes_refuse_changes_they_cannot_apply_and_apply_the_others(rclpy_ctx):
    from coop_annr_controller.controller_node import ControllerNode
    from coop_plant_sim.sim_node import SimNode
    sim = SimNode(parameter_overrides=params(duration=0.1))
    ctrl = ControllerNode(namespace="/arm1", parameter_overrides=params(arm=1))
    r = ctrl.set_parameters([Parameter("law", value="pid")])[0]
    assert not r.successful and "read-only" in r.reason and ctrl.ctrl.law == "annr"
    r = ctrl.set_parameters([Parameter("gains.rbf_grid", value=5)])[0]
    assert not r.successful and "read-only" in r.reason and ctrl.ctrl.g.rbf_grid == 9
    r = ctrl.set_parameters([Parameter("gains.K_P", value=[1.0, -1.0, 1.0])])[0]
    assert not r.successful and "gains.K_P" in r.reason                         # outside its range
    r = ctrl.set_parameters([Parameter("gains.K_P", value=[1.0, 1.0, 1.0])])[0]     # a run-time gain: accepted,
    assert r.successful and ctrl.ctrl.KP.tolist() == [8000.0, 8000.0, 3000.0]      # applied at the next new state
    assert ctrl.loop.queued == {"K_P": (1.0, 1.0, 1.0)}
    for name, value in (("rate", -5.0), ("rate", 500.0), ("mode", "realtime")):
        r = sim.set_parameters([Parameter(name, value=value)])[0]
        assert not r.successful and "read-only" in r.reason, (name, r.reason)
    assert sim.stepper.period_ns == 4_000_000 and sim.stepper.mode == "lockstep"
    r = sim.set_parameters([Parameter("watchdog_timeout", value=0.0)])[0]         # the spec's own check (> 0)
    assert not r.successful and "watchdog_timeout" in r.reason and sim.stepper.settings.watchdog_timeout == 0.032
    r = sim.set_parameters([Parameter("hold_damping", value=[1.0, -2.0, 3.0])])[0]  # the spec's own check
    assert not r.successful and "hold_damping" in r.reason and ">= 0" in r.reason
    assert sim.stepper.settings.hold_damping == (60.0, 60.0, 30.0)
    r = sim.set_parameters([Parameter("watchdog_timeout", value=0.02), Parameter("hold_damping", value=[1.0, 2.0, 3.0])])
    assert all(x.successful for x in r)
    assert sim.stepper.settings.watchdog_timeout == 0.02 and sim.stepper.settings.hold_damping == (1.0, 2.0, 3.0)
    for n in (sim, ctrl):
        n.destroy_node()


def test_controller_refuses_a_sim_on_another_rate(rclpy_ctx):
    """A joint state off the controller's step grid (sim at 200 Hz, controller at 250 Hz) is refused with a
    reason that names the rate, never answered as if it were some step."""
    from sensor_msgs.msg import JointState
    from coop_annr_controller.controller_node import ControllerNode
    ctrl = ControllerNode(namespace="/arm1", parameter_overrides=params(arm=1))
    msg = JointState(position=[0.1, 0.2, 0.3], velocity=[0.0, 0.0, 0.0])
    msg.header.stamp.nanosec = 5_000_000                    # step 1 at 200 Hz
    ctrl.on_state(msg)
    assert ctrl.loop.rejected == 1 and ctrl.loop.pending is None and ctrl.loop.steps == 0
    ctrl.destroy_node()




def test_every_node_reports_on_diagnostics_and_the_final_reports_carry_the_exact_counts(rclpy_ctx):
    """/diagnostics (diagnostic_msgs/DiagnosticArray): the sim's run and per-arm command statuses, and each
    controller's loop, once per second of wall time and when each node stops, with the run's own counts."""
    from coop_annr_controller.controller_node import ControllerNode
    from coop_common.runtime import make_executor
    from coop_plant_sim.sim_node import SimNode
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    sim = SimNode(parameter_overrides=params(duration=2.0))
    ctrls = [ControllerNode(namespace=f"/arm{a}", parameter_overrides=params(arm=a, peers=[3 - a])) for a in (1, 2)]
    probe = rclpy_ctx.create_node("diagnostics_probe")
    arrays = []
    probe.create_subscription(DiagnosticArray, "/diagnostics", arrays.append, QOS)
    ex = make_executor()
    for n in (sim, probe, *ctrls):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: sim.done, 120.0)
        k = sim.plant.k
        assert spin_until(ex, lambda: all(c.loop.answered == k for c in ctrls), 10.0)
        assert spin_until(ex, lambda: len(arrays) >= 3, 10.0)      # periodic reports (1 s of wall time apart)
        periodic = len(arrays)
        sim.on_stop()
        for c in ctrls:
            c.report()
        assert spin_until(ex, lambda: len(arrays) >= periodic + 3, 10.0)
    finally:
        ex.shutdown()
        for n in (sim, probe, *ctrls):
            n.destroy_node()
    last = {s.name: s for m in arrays for s in m.status}
    assert sorted(last) == ["arm1/controller: loop", "arm2/controller: loop", "plant_sim: arm1 commands",
                            "plant_sim: arm2 commands", "plant_sim: run"]
    values = {n: {kv.key: kv.value for kv in s.values} for n, s in last.items()}
    run = last["plant_sim: run"]
    assert (run.level, run.message, run.hardware_id) == (DiagnosticStatus.OK, "finished", "sim")
    assert values["plant_sim: run"]["step"] == str(k) == "500" and values["plant_sim: run"]["holds"] == "0"
    for a in (1, 2):
        arm = last[f"plant_sim: arm{a} commands"]
        assert arm.level == DiagnosticStatus.OK and arm.hardware_id == f"arm{a}"
        assert values[f"plant_sim: arm{a} commands"]["rejected"] == "0"
        loop = last[f"arm{a}/controller: loop"]
        assert (loop.level, loop.message) == (DiagnosticStatus.OK, "answering every state")
        v = values[f"arm{a}/controller: loop"]
        assert (v["answered_steps"], v["last_answered_step"], v["rejected_inputs"]) == (str(k + 1), str(k), "0")
        assert v["law"] == "annr" and v["variant"] == "working"


def test_the_variant_parameter_reads_the_variant_that_runs(rclpy_ctx):
    """Left unset, `variant` is the law's first one, and the parameter says so (`ros2 param get` never reads '')."""
    from coop_annr_controller.controller_node import ControllerNode
    for law, want in (("annr", "working"), ("pid", "paper"), ("erc", "paper")):
        n = ControllerNode(namespace="/arm1", parameter_overrides=params(arm=1, peers=[2], law=law))
        try:
            assert n.get_parameter("variant").value == want == n.ctrl.variant
        finally:
            n.destroy_node()
    for law, variant in (("pid", "literal"), ("annr", "")):
        with pytest.raises(Exception, match="parameter 'variant'.*must be one of"):
            ControllerNode(namespace="/arm1", parameter_overrides=params(arm=1, peers=[2], law=law, variant=variant))


def test_a_gain_set_on_a_running_lockstep_controller_is_applied_at_a_logged_step_and_batch_reproduces_the_run(
        rclpy_ctx):
    """SetParameters through the controller's standard parameter service, mid-run: the loop applies it at the next
    state it answers and logs that step; `batch run --set-at STEP:arm1.gains.K_P=...` then gives the same run."""
    from coop_annr_controller.controller_node import ControllerNode
    from coop_batch.batch import Scenario, run
    from coop_batch.overrides import parse_set_at
    from coop_common.runtime import make_executor
    from coop_plant_sim.sim_node import SimNode
    from geometry_msgs.msg import PoseStamped
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    sim = SimNode(parameter_overrides=params(duration=1.0))
    ctrls = [ControllerNode(namespace=f"/arm{a}", parameter_overrides=params(arm=a)) for a in (1, 2)]
    probe = rclpy_ctx.create_node("tuner")
    poses = []
    probe.create_subscription(PoseStamped, "/object/pose", poses.append, QOS)
    client = AsyncParameterClient(probe, "/arm1/controller")
    ex = make_executor()
    for n in (sim, probe, *ctrls):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: sim.plant.k >= 100, 60.0)
        future = client.set_parameters([Parameter("gains.K_P", value=[4000.0, 4000.0, 1500.0])])
        assert spin_until(ex, future.done, 30.0)
        assert future.result().results[0].successful, future.result().results[0].reason
        refused = client.set_parameters([Parameter("gains.rbf_grid", value=5)])
        assert spin_until(ex, refused.done, 30.0)
        assert not refused.result().results[0].successful, refused.result()   # fixed at construction: read-only
        assert spin_until(ex, lambda: sim.done, 120.0)
        spin_until(ex, lambda: len(poses) >= sim.plant.k + 1, 5.0)
        assert ctrls[0].get_parameter("gains.K_P").value.tolist() == [4000.0, 4000.0, 1500.0]
    finally:
        ex.shutdown()
        for n in (sim, probe, *ctrls):
            n.destroy_node()
    (k, done), = ctrls[0].loop.retuned
    assert 100 <= k < 250 and done == {"K_P": ((8000.0, 8000.0, 3000.0), (4000.0, 4000.0, 1500.0))}
    assert ctrls[1].loop.retuned == [] and ctrls[0].ctrl.g.rbf_grid == 9
    sc = parse_set_at(Scenario(duration=1.0), [f"{k}:arm1.gains.K_P=[4000.0, 4000.0, 1500.0]"])
    _, _, b = run(sc)
    _, _, unchanged = run(Scenario(duration=1.0))
    dds = np.array([[m.pose.position.x, m.pose.position.y] for m in poses])[:b.steps]
    assert len(dds) == b.steps == 250
    assert np.max(np.abs(dds - b.pose[:, :2])) <= 1e-12
    assert np.max(np.abs(dds - unchanged.pose[:, :2])) > 1e-6                 # the change did change the run
