"""coop_msgs and standard messages between two real nodes in one rclpy executor, and an installed
executable as a separate OS process over DDS."""
import math

import pytest
import os
import signal
import time

import numpy as np
from ament_index_python.packages import get_package_prefix

from coop_common import defaults as D
from graphutil import cfg, spin_until, wait_or_explain


def test_two_nodes_exchange_coop_msgs_and_joint_state(rclpy_ctx):
    rclpy = rclpy_ctx
    from coop_msgs.msg import ArmEstimate, ControllerStatus
    from sensor_msgs.msg import JointState
    from coop_common.runtime import make_executor
    a = rclpy.create_node("sender")
    b = rclpy.create_node("receiver")
    got = {}
    b.create_subscription(ArmEstimate, "/t/estimate", lambda m: got.setdefault("est", m), 10)
    b.create_subscription(ControllerStatus, "/t/status", lambda m: got.setdefault("st", m), 10)
    b.create_subscription(JointState, "/t/js", lambda m: got.setdefault("js", m), 10)
    pe = a.create_publisher(ArmEstimate, "/t/estimate", 10)
    ps = a.create_publisher(ControllerStatus, "/t/status", 10)
    pj = a.create_publisher(JointState, "/t/js", 10)
    ex = make_executor()
    ex.add_node(a)
    ex.add_node(b)
    est = ArmEstimate(arm=2, step=41, pose=[0.1, 0.8, -0.01], pose_rate=[1e-3, 2e-3, 3e-3], base_estimate=[0.39, 0.0])
    est.header.stamp.sec, est.header.stamp.nanosec = 0, 164_000_000
    st = ControllerStatus(arm=1, step=41, law="annr", variant="working", e=[1e-4, -2e-4, 0.0], nn_weight_norm=0.25)
    js = JointState(name=["arm1_joint1", "arm1_joint2", "arm1_joint3"], position=[2.1, -1.6, -0.5], effort=[1.0, 2.0, 3.0])

    def pump():
        pe.publish(est); ps.publish(st); pj.publish(js)
        return len(got) == 3
    assert spin_until(ex, pump, 20.0)
    e = got["est"]
    assert (e.arm, e.step, e.header.stamp.nanosec) == (2, 41, 164_000_000)
    assert np.allclose(e.pose, [0.1, 0.8, -0.01]) and np.allclose(e.base_estimate, [0.39, 0.0])
    assert got["st"].law == "annr" and got["st"].variant == "working" and math.isclose(got["st"].nn_weight_norm, 0.25)
    assert np.allclose(got["st"].e, [1e-4, -2e-4, 0.0])
    assert list(got["js"].name) == ["arm1_joint1", "arm1_joint2", "arm1_joint3"]
    assert np.allclose(got["js"].effort, [1, 2, 3])
    ex.shutdown()
    a.destroy_node(); b.destroy_node()


def test_installed_controller_process_replies_and_exits_on_sigint(rclpy_ctx, procs):
    rclpy = rclpy_ctx
    from sensor_msgs.msg import JointState
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from coop_common.runtime import make_executor
    exe = os.path.join(get_package_prefix("coop_annr_controller"), "lib", "coop_annr_controller", "controller")
    assert os.access(exe, os.X_OK)
    p = procs([exe, "--ros-args", "-r", "__ns:=/arm1", "-p", "arm:=1", "-p", "law:=pid", "-p", "trajectory.type:=hold"])
    n = rclpy.create_node("probe")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    replies = []
    from coop_common import messages as M
    from coop_common.qos import LATCHED as LATCHED_QOS
    from coop_msgs.msg import EffortCommand, RunInfo, RunState
    n.create_subscription(EffortCommand, "/arm1/effort_command", replies.append, qos)
    pub = n.create_publisher(JointState, "/arm1/joint_states", qos)
    run = n.create_publisher(RunInfo, "/sim/run", LATCHED_QOS)          # this probe plays the sim: it names the run
    run.publish(M.run_info("c" * 32, 0, "lockstep", 250.0, [1, 2], "probe", os.getpid(), 0, D.INITIAL_POSE))
    run_state = n.create_publisher(RunState, "/sim/run_state", LATCHED_QOS)   # and its state: a controller that joins
    run_state.publish(M.run_state(M.stamp(0), "c" * 32, 0, False, 0.0, 0))   # after step 0 waits for it (no hold)
    ex = make_executor()
    ex.add_node(n)
    state = JointState(name=["arm1_joint1", "arm1_joint2", "arm1_joint3"], position=[2.139, -1.626, -0.513],
                       velocity=[0.0, 0.0, 0.0])
    state.header.stamp.sec, state.header.stamp.nanosec = 0, 8_000_000          # step 2 at 250 Hz
    last = [0.0]

    def ask():
        if time.monotonic() - last[0] > 0.2:
            pub.publish(state)
            last[0] = time.monotonic()
        return bool(replies)
    assert spin_until(ex, ask, 30.0), p.stdout.read1().decode() if p.poll() is not None else "no reply"
    r = replies[0]
    assert (r.header.stamp.sec, r.header.stamp.nanosec) == (0, 8_000_000)      # answers the state it got
    assert len(r.effort) == 3 and all(math.isfinite(v) for v in r.effort)
    assert list(r.name) == ["arm1_joint1", "arm1_joint2", "arm1_joint3"]
    assert r.run_id == "c" * 32 and r.instance > 0                             # bound to the run it was told
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=15) == 0
    ex.shutdown()
    n.destroy_node()


INVALID = {
    ("coop_plant_sim", "sim"): [("object_mass:=-1.0", b"object_mass"), ("grasp_stiffness:=0.0", b"grasp_stiffness"),
                                ("arm2.base:=[3.0, 0.0]", b"out of reach"), ("rate:=abc", b"rate"),
                                ("rate:=-5.0", b"rate"), ("duration:=.nan", b"value: nan"),
                                ("duration:=1.0e308", b"duration"), ("mode:=fast", b"one of"),
                                ("watchdog_timeout:=0.0", b"watchdog_timeout"), ("hold_damping:=[1.0, -1.0, 1.0]", b">= 0"),
                                ("resend_period:=0.0", b"resend_period"), ("realtime_priority:=120", b"realtime_priority"),
                                ("ratee:=500.0", b"unknown parameter 'ratee' (did you mean rate"),
                                ("auth_key_file:=/nonexistent/run.key", b"auth_key_file"),
                                ("cpu_affinity:=[4096]", b"are not available to this process"),
                                ("cpu_affinity:=[-1]", b"cpu_affinity")],
    ("coop_annr_controller", "controller"): [("law:=lqr", b"one of"), ("gains.K_P:=[1.0, .nan, 1.0]", b"finite"),
                                             ("gains.eta:=-1.0", b">= 0"), ("rate:=-1", b"> 0"), ("arm:=3", b"arm 3"),
                                             ("trajectory.type:=spiral", b"one of"),
                                             ("variant:=magic", b"one of working, literal, learning"),
                                             ("gains.K_P:=fast", b"gains.K_P"),
                                             ("gains.zeta:=1.0", b"unknown parameter 'gains.zeta'"),
                                             ("gains.K_P:=[1.0e12, 1.0e12, 1.0e12]", b"gains.K_P"),
                                             ("believed_base:=[1.0e9, 0.0]", b"believed_base"),
                                             ("torque_limit:=[0.0, 1.0, 1.0]", b"torque_limit"),
                                             ("auth_key_file:=/etc/hostname", b"auth_key_file"),
                                             ("cpu_affinity:=[4096]", b"are not available to this process")],
    ("coop_recorder", "recorder"): [("flush_period:=0.0", b"flush_period"), ("run_name:=../escaped", b"bag name"),
                                    ("run_name:=/abs/olute", b"bag name"), ("flush_perod:=1.0", b"unknown parameter")],
}
# The same with the node's params file: a wrong type on the command line is an error, never a fallback to the
# file's value.
INVALID_WITH_FILE = {
    ("coop_plant_sim", "sim"): ("circle.yaml", [("rate:=fast", b"rate"), ("duration:=long", b"duration")]),
    ("coop_annr_controller", "controller"): ("arm1.yaml", [("peers:=[a, b]", b"peers"), ("rate:=fast", b"rate")]),
}


@pytest.mark.parametrize("pkg,exe", sorted(INVALID))
def test_installed_nodes_reject_invalid_parameters_with_one_line_and_exit_2(procs, tmp_path, pkg, exe):
    path = os.path.join(get_package_prefix(pkg), "lib", pkg, exe)
    missing, broken = str(tmp_path / "nope.yaml"), tmp_path / "broken.yaml"
    broken.write_text("/**:\n  ros__parameters: [unclosed\n")
    cases = [(["-p", a], n) for a, n in INVALID[(pkg, exe)]]
    if (pkg, exe) in INVALID_WITH_FILE:
        name, extra = INVALID_WITH_FILE[(pkg, exe)]
        cases += [(["--params-file", cfg(pkg, name), "-p", a], n) for a, n in extra]
    cases += [(["--params-file", missing], b"nope.yaml"),
                                                                   (["--params-file", str(broken)], b"cannot start")]
    argvs = [[path, "--ros-args", *args, "-p", f"bag_root:={tmp_path}"] if exe == "recorder"
             else [path, "--ros-args", *args] for args, _ in cases]
    wave = os.cpu_count() or 1             # as many at once as the host has cores: each has its own minute to refuse
    for first in range(0, len(cases), wave):
        started = [procs(argv) for argv in argvs[first:first + wave]]
        for p, (args, needle) in zip(started, cases[first:first + wave]):
            assert wait_or_explain(p, 60) == 2, args
            out = p.stdout.read()
            assert needle in out and b"Traceback" not in out, (args, out)
            # one clear line (plus rcl's). A middleware hang in the refused node's teardown (seen once in CI) is
            # bounded by runtime.refused_teardown: exit 2 all the same, and its report (a line naming the refusal,
            # then every thread's stack) follows what the node said
            said = out.split(b"exit guard: ", 1)[0]
            assert len([ln for ln in said.splitlines() if ln.strip()]) <= 2, (args, out)


def test_realtime_priority_puts_the_loop_at_fifo_the_receive_threads_one_below_and_nothing_else(procs):
    from coop_common import rtsched
    exe = os.path.join(get_package_prefix("coop_plant_sim"), "lib", "coop_plant_sim", "sim")
    p = procs([exe, "--ros-args", "-p", "realtime_priority:=7"])      # no controllers: it waits for the graph
    permitted = rtsched.fifo_permitted(7)

    deadline = time.monotonic() + 30
    use = []
    while time.monotonic() < deadline and p.poll() is None and not any(
            u.tid == p.pid and u.policy == os.SCHED_FIFO for u in use):
        time.sleep(0.1)
        use = rtsched.thread_use(p.pid)
    time.sleep(2.0)                    # the sim spins, waiting for the graph: threads its executor started since
    late = rtsched.thread_use(p.pid)
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=15) == 0
    log = p.stdout.read()
    if not permitted:                                   # without the privilege: one warning, normal scheduling
        assert b"realtime_priority 7: not applied" in log, log
        return
    placed = {u.tid: (u.name, u.policy, u.priority) for u in use}
    assert placed[p.pid][1:] == (os.SCHED_FIFO, 7), placed                   # the loop thread
    receive = [v for t, v in placed.items() if t != p.pid and rtsched.is_receive_thread(v[0])]
    other = [v for t, v in placed.items() if t != p.pid and not rtsched.is_receive_thread(v[0])]
    assert len(receive) >= 2 and all(v[1:] == (os.SCHED_FIFO, 6) for v in receive), placed
    assert any(v[0].startswith("dds.ev") for v in other) and any(v[0].startswith("dds.asyn") for v in other), placed
    assert all(v[1:] == (os.SCHED_OTHER, 0) for v in other), placed         # nothing else can spin at FIFO
    assert b"realtime_priority: loop thread SCHED_FIFO 7, " in log and b"receive threads SCHED_FIFO 6" in log
    fifo = sorted((u.tid, u.name, u.priority) for u in late if u.policy == os.SCHED_FIFO)
    assert (p.pid, "sim", 7) in fifo and all(t == p.pid or rtsched.is_receive_thread(n) for t, n, _ in fifo), fifo
