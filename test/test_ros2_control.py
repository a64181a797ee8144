"""A controller on the standard ros2_control interface (`interface: ros2_control`), driven over DDS by a stand-in
for a robot: joint_state_broadcaster's sensor_msgs/JointState (the arm's joints among others, in another order, on
the robot's clock) in, JointGroupEffortController's std_msgs/Float64MultiArray out."""
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from graphutil import spin_until

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
T = 4_000_000
T0 = 1_700_000_000 * 10**9                         # the robot's clock: wall time, nowhere near the sim's 0
ORDER = ["gripper_finger", "arm1_joint3", "arm1_joint1", "arm1_joint2"]


def params(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


def robot_states(n):
    """n joint states of a slowly moving arm (rad, rad/s), each as [q1, q2, q3], [qd1, qd2, qd3]."""
    t = np.arange(n) * 0.004
    q = np.stack([2.1 + 0.05 * np.sin(t), -1.6 + 0.03 * t, -0.5 + 0.0 * t], axis=1)
    return q, np.gradient(q, 0.004, axis=0)


def test_an_unchanged_controller_answers_a_ros2_control_robot_as_its_core_computes_and_refuses_bad_states(rclpy_ctx):
    from coop_annr_controller.controller_node import ControllerNode
    from coop_annr_controller.factory import make_controller
    from coop_batch.batch import make_loop
    from coop_common import messages as M
    from coop_common.runtime import make_executor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    ctrl = ControllerNode(namespace="/arm1", parameter_overrides=params(
        arm=1, law="pid", mode="realtime", interface="ros2_control", peers=[2]))
    robot = rclpy_ctx.create_node("robot", namespace="/arm1")
    got = []
    robot.create_subscription(Float64MultiArray, "effort_controller/commands", got.append, QOS)
    pub = robot.create_publisher(JointState, "joint_states", QOS)
    ex = make_executor()
    for n in (ctrl, robot):
        ex.add_node(n)
    q, qd = robot_states(22)

    def state(k, names=ORDER, pos=None):
        pos = pos if pos is not None else [0.3, q[k, 2], q[k, 0], q[k, 1]]
        m = JointState(name=names, position=pos, velocity=[0.0, qd[k, 2], qd[k, 0], qd[k, 1]][:len(pos)])
        m.header.stamp = M.stamp(T0 + k * T + 200_000)              # 0.2 ms of jitter: snapped to the grid
        return m
    try:
        assert spin_until(ex, lambda: pub.get_subscription_count() >= 1 and ctrl.pub_cmd.get_subscription_count(), 20)
        for k in range(20):                                           # one state, then its command
            pub.publish(state(k))
            assert spin_until(ex, lambda: len(got) == k + 1, 20.0), (k, len(got))
        bad = [state(20, names=ORDER[:3], pos=[0.3, q[0, 2], q[0, 0]]),     # arm1_joint2 missing
               state(21, pos=[0.3, q[0, 2], float("nan"), q[0, 1]]),          # not finite
               state(5)]                                                      # older than the last one
        for i, m in enumerate(bad):                                   # one at a time: realtime takes the newest
            pub.publish(m)
            assert spin_until(ex, lambda: sum(ctrl.stdio.rejected.values()) == i + 1, 20.0), ctrl.stdio.rejected
        spin_until(ex, lambda: False, 0.3)
    finally:
        ex.shutdown()
        for n in (ctrl, robot):
            n.destroy_node()
    assert ctrl.stdio.rejected == {"missing_joints": 1, "non_finite": 1, "stamp_backwards": 1}
    assert len(got) == 20 and ctrl.loop.steps == 20                  # nothing answered a refused state
    law = make_controller(1, "pid")                                    # the same core, fed the same states
    loop = make_loop(law, 250.0, (), ctrl.loop.torque_limit)
    want = [o.tau for k in range(20) for o in loop.on_state(k * T, None, q[k], qd[k]) if hasattr(o, "tau")]
    assert np.array_equal(np.array([m.data for m in got]), np.array(want))


def test_graph_refuses_the_standard_interface_in_lockstep_before_anything_starts(tmp_path):
    from coop_bringup import graph
    with pytest.raises(graph.GraphConfigError, match="add --mode realtime"):
        graph.run(duration=1.0, name="x", bag_root=str(tmp_path), interface="ros2_control")
    with pytest.raises(graph.GraphConfigError, match="--interface"):
        graph.run(duration=1.0, name="x", bag_root=str(tmp_path), interface="can")
    with pytest.raises(graph.GraphConfigError, match="--engine: one of"):
        graph.run(duration=1.0, name="x", bag_root=str(tmp_path), engine="bullet")
    assert list(tmp_path.iterdir()) == []


def test_the_standard_interface_refuses_lockstep_in_one_line():
    from coop_annr_controller.controller_node import ControllerNode
    from coop_common.spec import ParameterError
    import rclpy
    rclpy.init()
    try:
        with pytest.raises(ParameterError, match="set mode:=realtime"):
            ControllerNode(namespace="/arm1", parameter_overrides=params(arm=1, interface="ros2_control"))
    finally:
        rclpy.try_shutdown()


STARVED = 0.2        # share of steps without a fresh command beyond which a realtime comparison is not judged


@pytest.mark.wallclock
def test_the_unchanged_controllers_drive_the_sim_over_the_ros2_control_topics_as_well_as_over_coop(tmp_path):
    """The same realtime graph (sim, two ANNR controllers, recorder) twice: on the coop interface, and with
    `interface:=ros2_control` on the sim and the controllers (JointState in, Float64MultiArray efforts out, no run
    identity on the commands). The standard run tracks the circle within 2x of the coop run's error.

    The sum of the arms' base estimates is unobservable (e_s sees only their difference), so it stays where the
    arms' timing leaves it: each arm integrating every estimate pair once (D5c) keeps it at the lockstep value in
    either interface (0.036-0.038 mm of x error in 8 standard runs beside 2-5 CPU hogs; 0.04-2.4 mm in 11 runs when
    each answer integrated the e_s it used).

    The comparison is of the interfaces, not of the safe hold: both runs give the watchdog 0.2 s (instead of 32 ms
    and 20 ms) before a missing or late command holds the arms, so a host stall of a few tens of milliseconds, which
    held the coop run in 4 of 6 fresh clones, keeps the last command in either run instead of holding. That
    patience is beyond the delay margin: on a host starved for CPU it lets either run lose the circle (0.4-1.2 m in
    12 of 12 runs beside two busy loops, 38-46 % of the commands missing; a fresh clone's standard run beside
    bench/host_stalls.py, 45 % missing, while its coop run held the circle). So a failure on a host that left
    STARVED or more of the steps without a command is skipped with those shares; on a host that answers in time it
    fails."""
    from coop_analysis.metrics import load_bag, summarize
    from coop_bringup import graph
    got = {}
    patient = ("-p", "watchdog_timeout:=0.2", "-p", "late_timeout:=0.2")
    for name, interface in (("coop", "coop"), ("standard", "ros2_control")):
        bag, codes, _ = graph.run(duration=6.0, name=name, bag_root=str(tmp_path), mode="realtime", timeout=90,
                                  progress=False, authenticate=False, interface=interface, extra_sim_args=patient)
        assert all(c == 0 for n, c in codes.items() if n != "graph") and "graph" not in codes, (name, codes)
        s = summarize(load_bag(bag))
        got[name] = s
        if s["timing"]["holds"]:          # a loaded host held the graph: after a hold only coop re-times x_d
            pytest.skip(f"host too loaded to compare the interfaces: the {name} run was held "
                        f"{s['timing']['holds']} times ({s['timing']['held_time']:.3f} s); a standard controller "
                        "reads no hold, so its trajectory time runs on through one (docs/architecture.md)")
        print(name, {ax: s["tracking"][ax]["rms_window"] for ax in "xyR"}, s["timing"]["late_commands"],
              s["timing"]["messages"].get("/arm1/effort_command", 0))
    assert got["standard"]["timing"]["messages"].get("/arm1/effort_command", 0) == 0     # no coop command was sent
    worse = [ax for ax in "xy" if got["standard"]["tracking"][ax]["rms_window"]
             > 2 * got["coop"]["tracking"][ax]["rms_window"] + 0.5e-3]
    starved = {name: max(s["timing"]["missing_commands"]) / s["timing"]["sim_steps"] for name, s in got.items()}
    if (worse or not all(s["bounded"] for s in got.values())) and max(starved.values()) >= STARVED:
        shares = ", ".join(f"{name} {share:.0%}" for name, share in starved.items())
        pytest.skip(f"host too loaded to compare the interfaces: steps without a command in time: {shares}; the "
                    "patient watchdog applied the old ones far beyond the delay margin")
    assert got["standard"]["bounded"] and got["coop"]["bounded"]
    assert not worse, {ax: (got["coop"]["tracking"][ax]["rms_window"], got["standard"]["tracking"][ax]["rms_window"])
                       for ax in "xy"}
