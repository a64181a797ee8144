"""Fault injection over real processes and DDS (issue 11), each bounded in time: a controller killed in
realtime (the coordinated safe hold keeps the disc), a controller dead in lockstep (the sim stops with exit 4),
and a sim killed under its controllers and recorder (each says so and exits 4; the bag is finalised)."""
import os
import signal
import time

import numpy as np
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from rclpy.qos import QoSProfile, ReliabilityPolicy

from graphutil import spin_until

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def exe(pkg, name):
    return os.path.join(get_package_prefix(pkg), "lib", pkg, name)


def cfg(pkg, name):
    return os.path.join(get_package_share_directory(pkg), "config", name)


def controller(procs, arm, *extra):
    return procs([exe("coop_annr_controller", "controller"), "--ros-args", "-r", f"__ns:=/arm{arm}",
                  "--params-file", cfg("coop_annr_controller", f"arm{arm}.yaml"), *extra])


def sim(procs, *extra):
    return procs([exe("coop_plant_sim", "sim"), "--ros-args", "--params-file", cfg("coop_plant_sim", "circle.yaml"),
                  *extra])


class Probe:
    def __init__(self, rclpy):
        from coop_common.runtime import make_executor
        from coop_msgs.msg import SimStatus
        self.node = rclpy.create_node("fault_probe")
        self.status = []
        self.node.create_subscription(SimStatus, "/sim/status", self.status.append, QOS)
        self.ex = make_executor()
        self.ex.add_node(self.node)

    def until(self, cond, timeout):
        return spin_until(self.ex, cond, timeout)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


def test_controller_killed_in_realtime_the_safe_hold_keeps_the_disc(rclpy_ctx, procs):
    rt = ("-p", "mode:=realtime")
    c1, c2 = controller(procs, 1, *rt), controller(procs, 2, *rt)
    s = sim(procs, *rt, "-p", "duration:=15.0")
    probe = Probe(rclpy_ctx)
    try:
        assert probe.until(lambda: probe.status and probe.status[-1].step >= 500, 60.0), "the run did not start"
        c1.send_signal(signal.SIGKILL)
        t_kill = time.time_ns()                                           # (the probe may lag: use wall stamps)
        assert probe.until(lambda: probe.status[-1].publish_wall_ns > t_kill + 11e9, 40.0)   # 10 s of hold and more
    finally:
        probe.close()
    st = [m for m in probe.status if m.publish_wall_ns >= t_kill]
    held = [m for m in st if m.watchdog_hold[0]]
    assert held, "arm 1 was never held"
    k_hold = held[0].step
    assert (held[0].publish_wall_ns - t_kill) * 1e-9 < 0.3               # within 0.3 s of the kill (3 periods + load)
    pose = np.array([m.object_twist[:3] for m in st if m.step >= k_hold])
    steps = [m.step for m in st if m.step >= k_hold]
    assert steps[-1] - steps[0] >= 2500
    assert all(m.watchdog_hold[1] for m in st if m.step >= k_hold)       # coordinated: arm 2 held as well
    drift = np.abs(pose[:, :2] - pose[0, :2]).max()
    assert drift < 5e-3, drift                                            # < 5 mm for 10 s
    assert np.all(np.isfinite(pose))
    s.send_signal(signal.SIGINT)
    c2.send_signal(signal.SIGINT)
    assert s.wait(timeout=30) == 0 and c2.wait(timeout=30) == 0


def test_a_dead_controller_in_lockstep_stops_the_sim_with_exit_4(procs):
    c1, c2 = controller(procs, 1), controller(procs, 2)
    s = sim(procs, "-p", "duration:=600.0", "-p", "silence_timeout:=2.0", "-p", "on_silence:=stop")
    deadline = time.monotonic() + 60
    seen = b""
    while time.monotonic() < deadline and c1.poll() is None:
        time.sleep(0.5)
        seen += os.read(s.stdout.fileno(), 1 << 16) if _readable(s) else b""
        if b"progress" in seen:
            c1.send_signal(signal.SIGKILL)                                # dead, mid-run
    assert s.wait(timeout=30) == 4
    log = seen + s.stdout.read()
    assert b"arm1: no valid command for 2 s" in log and b"stopping the run (on_silence: stop)" in log, log[-2000:]
    c2.send_signal(signal.SIGINT)
    assert c2.wait(timeout=30) == 0


def _readable(p):
    import select
    return bool(select.select([p.stdout], [], [], 0)[0])


def test_sim_killed_every_node_says_so_and_exits(procs, tmp_path):
    lost = ("-p", "sim_timeout:=2.0", "-p", "on_sim_lost:=exit", "-p", "extra_subscribers:=1")
    rec = procs([exe("coop_analysis", "recorder"), "--ros-args", "-p", f"bag_root:={tmp_path}", "-p", "run_name:=r",
                 "-p", "graph_timeout:=3.0", "-p", "on_graph_lost:=exit"])
    c1, c2 = controller(procs, 1, *lost), controller(procs, 2, *lost)
    s = sim(procs, "-p", "duration:=600.0", "-p", "extra_subscribers:=1")
    deadline = time.monotonic() + 60
    seen = b""
    while time.monotonic() < deadline and b"progress: t = 1.0" not in seen:
        time.sleep(0.2)
        if _readable(s):
            seen += os.read(s.stdout.fileno(), 1 << 16)
    assert b"progress: t = 1.0" in seen, seen[-2000:]
    s.send_signal(signal.SIGKILL)
    t0 = time.monotonic()
    for c in (c1, c2):
        assert c.wait(timeout=30) == 4
        out = c.stdout.read()
        assert b"the sim stopped or died; exiting (on_sim_lost: exit)" in out and b"Traceback" not in out, out[-2000:]
    assert rec.wait(timeout=30) == 4
    assert time.monotonic() - t0 < 20
    out = rec.stdout.read()
    assert b"finalising the bag and exiting" in out and b"bag finalised" in out, out[-2000:]
    assert os.path.exists(os.path.join(tmp_path, "r", "metadata.yaml"))


def _type_of(topic):
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from sensor_msgs.msg import JointState
    from coop_msgs.msg import InternalForce
    return {"joint_states": JointState, "grasp_wrench": WrenchStamped, "pose": PoseStamped,
            "internal_force": InternalForce}[topic.rsplit("/", 1)[1]]


def test_a_controller_restarted_in_lockstep_rejoins_and_the_run_completes(rclpy_ctx, procs):
    """Lockstep: kill arm 1's controller mid-run, start a new one; the sim re-sends the unanswered state, the
    healthy peer re-sends its last estimates with its cached answer, and the new controller (believed base,
    fresh integrators) takes over at that step. Time stands still meanwhile, so the disc does not move."""
    probe = Probe(rclpy_ctx)                                               # before the sim: it must see step 0
    c1, c2 = controller(procs, 1), controller(procs, 2)
    s = sim(procs, "-p", "duration:=4.0", "-p", "extra_subscribers:=1")
    for topic in ("/arm1/joint_states", "/arm2/joint_states", "/arm1/grasp_wrench", "/arm2/grasp_wrench",
                  "/object/pose", "/object/internal_force"):                # what extra_subscribers waits for
        probe.node.create_subscription(_type_of(topic), topic, lambda m: None, QOS)
    try:
        assert probe.until(lambda: probe.status and probe.status[-1].step >= 300, 60.0)
        c1.send_signal(signal.SIGKILL)
        c1.wait()
        assert probe.until(lambda: False, 1.0) is False                    # dead for a second
        k_dead = probe.status[-1].step
        time.sleep(0.5)
        c1b = controller(procs, 1)
        assert probe.until(lambda: probe.status[-1].step >= 1000, 60.0), "the run did not resume"
    finally:
        probe.close()
    assert s.wait(timeout=30) == 0
    st = {m.step: m for m in probe.status}
    assert sorted(st)[-1] == 1000
    w = 0.2 * np.pi
    err = {k: np.hypot(m.object_twist[0] - 0.2 * np.cos(w * k / 250), m.object_twist[1] - 0.2 * np.sin(w * k / 250) - 0.8)
           for k, m in st.items()}
    before = max(err[k] for k in range(k_dead - 50, k_dead) if k in err)
    after = max(err[k] for k in range(k_dead, 1001) if k in err)
    assert after < 0.05, (before, after)                                   # bounded through the restart
    print(f"restart at step {k_dead}: |x - x_d| max {before * 1e3:.2f} mm before, {after * 1e3:.2f} mm after")
    for c in (c1b, c2):
        c.send_signal(signal.SIGINT)
        assert c.wait(timeout=30) == 0
