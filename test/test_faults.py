"""Fault injection over real processes and DDS, each bounded in time: a controller killed in
realtime (the coordinated safe hold keeps the disc) and restarted (it resumes from its checkpoint along the
re-timed trajectory), the same in lockstep, a controller dead in lockstep (the sim stops with exit 4), a sim
killed under its controllers and recorder (each says so and exits 4; the bag is finalised), a second sim on the
domain (refused), a stray publisher (never the answer) and a flood of bad and huge commands (bounded)."""
import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest
from rclpy._rclpy_pybind11 import RCLError
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from graphutil import ProgressWatch, cfg, exe, spin_until, wait_or_explain

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
RUN_STATES = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def controller(procs, arm, *extra):
    return procs([exe("coop_annr_controller", "controller"), "--ros-args", "-r", f"__ns:=/arm{arm}",
                  "--params-file", cfg("coop_annr_controller", f"arm{arm}.yaml"), *extra])


def sim(procs, *extra, **kw):
    return procs([exe("coop_plant_sim", "sim"), "--ros-args", "--params-file", cfg("coop_plant_sim", "circle.yaml"),
                  *extra], **kw)


class Probe:
    """Records /sim/status, the latched /sim/run and /sim/run_state, the applied torques (joint_states), the
    commands and the sim's /diagnostics."""

    def __init__(self, rclpy, full=False):
        """`full`: also subscribe to what a sim with extra_subscribers:=1 waits for, so it waits for this probe."""
        from coop_common.qos import LATCHED as LATCHED_QOS
        from coop_common.runtime import make_executor
        from coop_msgs.msg import InternalForce, RunInfo, RunState, SimStatus
        from geometry_msgs.msg import PoseStamped, WrenchStamped
        from sensor_msgs.msg import JointState
        self.node = rclpy.create_node("fault_probe")
        from coop_msgs.msg import ArmEstimate, EffortCommand
        self.status, self.run, self.run_state, self.effort, self.cmds = [], [], [], {1: {}, 2: {}}, {1: {}, 2: {}}
        self.node.create_subscription(SimStatus, "/sim/status", self.status.append, QOS)
        self.node.create_subscription(RunInfo, "/sim/run", self.run.append, LATCHED_QOS)
        # every run state, not the newest only: tracking_error and timing_holds replay the holds step by step, and a
        # probe that falls behind would otherwise lose a hold and its release between two takes (the writer's
        # latched depth is 1; this reader keeps what arrives)
        self.node.create_subscription(RunState, "/sim/run_state", self.run_state.append, RUN_STATES)
        for a in (1, 2):
            self.node.create_subscription(JointState, f"/arm{a}/joint_states", lambda m, a=a: self.effort[a].__setitem__(
                (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 4_000_000, np.array(m.effort)), QOS)
            self.node.create_subscription(EffortCommand, f"/arm{a}/effort_command", lambda m, a=a: self.cmds[a].__setitem__(
                (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 4_000_000, np.array(m.effort)), QOS)
        self.instances = {1: set(), 2: set()}                        # the writers of each arm's estimates
        for a in (1, 2):
            self.node.create_subscription(ArmEstimate, f"/arm{a}/estimate", lambda m, a=a: self.instances[a].add(
                m.instance), QOS)
        from coop_common.qos import DIAGNOSTICS as DIAG_QOS
        from diagnostic_msgs.msg import DiagnosticArray
        self.diag = []                                               # (received, name, level, message): the sim's
        self.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: self.diag.extend(
            (time.time_ns(), s.name, int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level),
             s.message) for s in m.status if s.name.startswith("plant_sim:")), DIAG_QOS)
        if full:
            for typ, topic in ((WrenchStamped, "/arm1/grasp_wrench"), (WrenchStamped, "/arm2/grasp_wrench"),
                               (PoseStamped, "/object/pose"), (InternalForce, "/object/internal_force")):
                self.node.create_subscription(typ, topic, lambda m: None, QOS)
        self.ex = make_executor()
        self.ex.add_node(self.node)

    def until(self, cond, timeout):
        return spin_until(self.ex, cond, timeout)

    def step_at(self, wall_ns, timeout=30.0):
        """The sim's last step published before `wall_ns`, from the sim's own wall stamps (the probe takes seven
        topics at 250 Hz in Python and can be hundreds of steps behind: clean-clone CI once saw 164). Status is
        reliable and in order, so once one published at or after `wall_ns` is here, every earlier one is; it waits
        up to `timeout` for that one (none comes while a lockstep sim waits for a killed arm)."""
        self.until(lambda: self.status and self.status[-1].publish_wall_ns >= wall_ns, timeout)
        return max(m.step for m in self.status if m.publish_wall_ns < wall_ns)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


@pytest.mark.wallclock
def test_controller_killed_in_realtime_the_safe_hold_keeps_the_disc(rclpy_ctx, procs):
    rt = ("-p", "mode:=realtime")
    c1, c2 = controller(procs, 1, *rt), controller(procs, 2, *rt)
    s = sim(procs, *rt, "-p", "duration:=15.0")
    probe = Probe(rclpy_ctx)
    try:
        assert probe.until(lambda: probe.status and probe.status[-1].step >= 500, 60.0), "the run did not start"
        t_kill = time.time_ns()
        c1.send_signal(signal.SIGKILL)
        # 10 s of hold and more, in sim time (a loaded realtime sim overruns, so wall time gives fewer steps)
        k_kill = probe.step_at(t_kill)
        assert probe.until(lambda: probe.status[-1].step > k_kill + 2600, 60.0)
    finally:
        probe.close()
    st = [m for m in probe.status if m.publish_wall_ns >= t_kill]
    held = [m for m in st if m.watchdog_hold[0]]
    assert held, "arm 1 was never held"
    k_hold = held[0].step
    # within 0.3 s of sim time of the kill (3 silent periods and the last command's delivery; k_kill <= the sim's
    # step at the kill, so this over-counts). Not in wall time: the sim itself can stall for ~1 s of wall time right
    # after a reader process is killed (clean-clone CI: hold at step 504, published 1.02 s after the kill; Fast DDS's
    # shared-memory port health check defaults to 1000 ms), and the plant does not advance while the sim is stalled.
    gaps = np.diff([m.publish_wall_ns for m in st]) * 1e-9
    assert k_hold - k_kill <= 75, (k_hold, k_kill, gaps.max() if gaps.size else None)
    pose = np.array([m.object_twist[:3] for m in st if m.step >= k_hold])
    steps = [m.step for m in st if m.step >= k_hold]
    assert steps[-1] - steps[0] >= 2500
    assert all(m.watchdog_hold[1] for m in st if m.step >= k_hold)       # coordinated: arm 2 held as well
    drift = np.abs(pose[:, :2] - pose[0, :2]).max()
    assert drift < 5e-3, drift                                            # < 5 mm for 10 s
    assert np.all(np.isfinite(pose))
    # /diagnostics: arm 1's entry was below ERROR before the kill and is ERROR for as long as it is held (every
    # report that left at least 1.5 s after the hold began); the run's entry says the graph is in the safe hold
    arm1 = [(t, lvl, msg) for t, name, lvl, msg in probe.diag if name == "plant_sim: arm1 commands"]
    t_held = held[0].publish_wall_ns
    assert any(lvl == 0 for t, lvl, _ in arm1 if t < t_kill), arm1[:10]
    during = [(lvl, msg) for t, lvl, msg in arm1 if t > t_held + 1.5e9]
    assert len(during) >= 3 and all(lvl == 2 and msg.startswith("held:") for lvl, msg in during), during
    run = [(lvl, msg) for t, name, lvl, msg in probe.diag if name == "plant_sim: run" and t > t_held + 1.5e9]
    assert run and all(r == (1, "safe hold: every arm holds its pose") for r in run), run
    s.send_signal(signal.SIGINT)
    c2.send_signal(signal.SIGINT)
    assert wait_or_explain(s, 30) == 0 and wait_or_explain(c2, 30) == 0


def test_a_dead_controller_in_lockstep_stops_the_sim_with_exit_4(rclpy_ctx, procs):
    c1, c2 = controller(procs, 1), controller(procs, 2)
    s = sim(procs, "-p", "duration:=600.0", "-p", "silence_timeout:=2.0", "-p", "on_silence:=stop")
    watch = ProgressWatch(rclpy_ctx)
    try:
        assert watch.until_t(1.0, 60.0, stop=lambda: s.poll() is not None), "the run did not reach t = 1 s"
    finally:
        watch.close()
    c1.send_signal(signal.SIGKILL)                                       # dead, mid-run
    assert s.wait(timeout=30) == 4
    log = s.stdout.read()
    said = [ln for ln in log.splitlines() if b"no valid command" in ln or b"stopping the run" in ln]
    # arm 2 may be silent too: in lockstep it waits for the dead arm's estimate
    assert re.search(rb"arm1(, arm2)?: no valid command for 2 s", log) and b"stopping the run (on_silence: stop)" in log, \
        said or log[-3000:]
    c2.send_signal(signal.SIGINT)
    assert wait_or_explain(c2, 30) == 0


def test_sim_killed_every_node_says_so_and_exits(rclpy_ctx, procs, tmp_path):
    lost = ("-p", "sim_timeout:=2.0", "-p", "on_sim_lost:=exit", "-p", "extra_subscribers:=1")
    rec = procs([exe("coop_recorder", "recorder"), "--ros-args", "-p", f"bag_root:={tmp_path}", "-p", "run_name:=r",
                 "-p", "graph_timeout:=3.0", "-p", "on_graph_lost:=exit"])
    c1, c2 = controller(procs, 1, *lost), controller(procs, 2, *lost)
    s = sim(procs, "-p", "duration:=600.0", "-p", "extra_subscribers:=1")
    watch = ProgressWatch(rclpy_ctx)
    try:
        assert watch.until_t(1.0, 60.0, stop=lambda: s.poll() is not None), s.stdout.read()[-2000:]
    finally:
        watch.close()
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
    from coop_analysis.metrics import load_bag, summarize
    warn = [w for w in summarize(load_bag(str(tmp_path / "r")))["warnings"] if "did not finish" in w]
    assert len(warn) == 1 and re.match(r"run did not finish: t = [1-9][0-9.]* of 600 s \(the sim's last status", warn[0]), \
        warn


W = 0.2 * np.pi                                       # the paper's circle: x_d = (0.2 cos wt, 0.8 + 0.2 sin wt)


def tracking_error(probe):
    """{step: |x - x_d(t_traj)|} from the true pose, against the re-timed trajectory: t_traj = t - held_time, frozen
    at the hold's first step while held (RunState, the same rule the controllers follow)."""
    states = sorted(probe.run_state, key=lambda m: m.step)
    out = {}
    for m in probe.status:
        k = m.step
        rs = [r for r in states if r.step <= k]
        t = k / 250.0
        if rs:
            r = rs[-1]
            t = (min(k, r.step) / 250.0 if r.hold else t) - r.held_time
        out[k] = float(np.hypot(m.object_twist[0] - 0.2 * np.cos(W * t), m.object_twist[1] - 0.8 - 0.2 * np.sin(W * t)))
    return out


def timing_holds(probe, k_kill, k_back, ramp=50):
    """Steps under a safe hold other than the fault's own (k_kill..k_back), or in the `release_ramp` blend after one:
    on a loaded host the realtime sim holds by itself when commands come late (by design), and the tracking error
    there says nothing about the restart. A timing hold that was already on when the kill came and became the
    fault's hold counts up to the kill (clean-clone CI: held from step 988, killed at 1500; its held steps 1250-1475
    were taken for the tracking before the fault)."""
    out, start = set(), None
    for r in sorted(probe.run_state, key=lambda m: m.step):
        if r.hold and start is None:
            start = r.step
        elif not r.hold and start is not None:
            if start <= k_kill + 5 and r.step >= k_back:           # the fault's own hold
                out.update(range(start, k_kill + 1))
            else:
                out.update(range(start, r.step + ramp + 1))
            start = None
    if start is not None and start > k_kill + 5:                   # held until the end
        out.update(range(start, max(m.step for m in probe.status) + 1))
    return out


def max_torque_step(probe, k0, k1):
    """Largest per-period change of any applied joint torque between steps k0 and k1 (N m)."""
    worst, where = 0.0, None
    for a, eff in probe.effort.items():
        for k in range(k0 + 1, k1):
            if k in eff and k - 1 in eff and len(eff[k]) == 3 and len(eff[k - 1]) == 3:
                d = float(np.abs(eff[k] - eff[k - 1]).max())
                if d > worst:
                    worst, where = d, (a, k)
    if where and worst > 5:
        a, k = where
        print(f"largest step: arm {a} at step {k}:", {j: np.round(probe.effort[a].get(j, []), 2).tolist()
                                                     for j in range(k - 3, k + 3)},
              "; its commands (by the step they answer):", {j: np.round(probe.cmds[a].get(j, []), 1).tolist()
                                                            for j in range(k - 6, k + 3)})
    return worst


def release_blend(probe, k_back, ramp, lookback=25):
    """The release after the hold that ends at step k_back, checked against the sim's bumpless rule: the torque
    applied over the i-th period of the ramp (the effort of state k_back + i) is (1 - w_i) h + w_i c with
    w_i = i / (ramp + 1), h the last hold torque (the effort of state k_back) and c a command the arm's controller
    sent for one of the `lookback` steps before (the sim holds the newest one it took). Returns (periods checked,
    the largest distance in N m of a recovered c from every command the controller sent, where it was). Stops at a
    hold engaging again, which ends the ramp by design."""
    rehold = [r.step for r in probe.run_state if r.hold and r.step > k_back]
    end = min([k_back + ramp] + rehold)
    checked, worst, where = 0, 0.0, None
    for a, eff in probe.effort.items():
        h = eff.get(k_back)
        if h is None or len(h) != 3:
            continue
        for i in range(1, end - k_back + 1):
            applied = eff.get(k_back + i)
            if applied is None or len(applied) != 3:
                continue
            w = i / (ramp + 1.0)
            c = (applied - (1.0 - w) * h) / w
            sent = [probe.cmds[a][j] for j in range(k_back + i - lookback, k_back + i) if j in probe.cmds[a]]
            d = min((float(np.abs(c - x).max()) for x in sent), default=float("inf"))
            checked += 1
            if d > worst:
                worst, where = d, (a, k_back + i, np.round(c, 3).tolist())
    return checked, worst, where


def command_slew(probe, a, k0, k1):
    """Largest change of arm a's commands between consecutive answered steps in [k0, k1) (N m), and how many."""
    ks = [k for k in range(k0, k1) if k in probe.cmds[a]]
    steps = [float(np.abs(probe.cmds[a][k] - probe.cmds[a][j]).max()) for j, k in zip(ks, ks[1:])]
    return max(steps, default=0.0), len(ks)


def _restart(rclpy_ctx, procs, tmp_path, mode, duration):
    """Kill arm 1's controller after 6 s of tracking, start a new one 3 s later with the same checkpoint file;
    return the probe, the step of the kill and the step at which the new controller took over."""
    args = ("-p", f"mode:={mode}")
    ck = lambda a: ("-p", f"checkpoint_file:={tmp_path}/arm{a}.npz")    # noqa: E731
    probe = Probe(rclpy_ctx)
    c1, c2 = controller(procs, 1, *args, *ck(1)), controller(procs, 2, *args, *ck(2))
    s = sim(procs, *args, "-p", f"duration:={duration}")
    try:
        assert probe.until(lambda: probe.status and probe.status[-1].step >= 1500, 90.0), "the run did not start"
        t_kill = time.time_ns()
        c1.send_signal(signal.SIGKILL)
        c1.wait()
        probe.until(lambda: False, 3.0)
        k_kill = probe.step_at(t_kill, timeout=3.0)
        t_restart = time.monotonic()
        c1b = controller(procs, 1, *args, *ck(1))

        def fail(what):                             # stop the nodes, then say where each one was
            for c in (s, c1b, c2):
                c.send_signal(signal.SIGINT)
            time.sleep(3)
            raise AssertionError(f"{what}: kill at {k_kill}, now at step {probe.status[-1].step}; run states "
                                 f"{[(r.step, r.hold) for r in probe.run_state]}" + "".join(
                                     f"\n--- {n}:\n" + c.stdout.read().decode(errors='replace')[-3000:]
                                     for n, c in (("sim", s), ("arm1 restarted", c1b), ("arm2", c2))))
        if mode == "realtime":                      # taken over = the hold released after the kill
            released = lambda: any(not r.hold and r.step > k_kill for r in probe.run_state)   # noqa: E731
            # a loaded host can take tens of seconds to start the new process: the run's duration leaves it that time
            probe.until(lambda: released() or s.poll() is not None, duration)
            if not released():
                fail("the hold was never released")
            k_back = min(r.step for r in probe.run_state if not r.hold and r.step > k_kill)
            print(f"released {time.monotonic() - t_restart:.1f} s after the new controller was started")
        else:                                       # lockstep: time stood still; taken over = the next step
            if not probe.until(lambda: probe.status[-1].step > k_kill + 1, 60.0):
                fail("the run did not resume")
            k_back = k_kill
        if not probe.until(lambda: probe.status[-1].step >= k_back + 600, 60.0):
            fail("no 2.4 s after the restart")
    finally:
        probe.close()
    for c in (s, c1b, c2):
        c.send_signal(signal.SIGINT)
    for c in (s, c1b, c2):
        assert wait_or_explain(c, 30) == 0
    outs = {"sim": s.stdout.read(), "arm1 (first)": c1.stdout.read(), "arm1 (restarted)": c1b.stdout.read(),
            "arm2": c2.stdout.read()}
    print("output sizes:", {k: len(v) for k, v in outs.items()})
    out = outs["arm1 (restarted)"]
    assert b"resumed the law's state from checkpoint" in out, out.decode()[-6000:]
    return probe, k_kill, k_back


@pytest.mark.parametrize("mode", [pytest.param("realtime", marks=pytest.mark.wallclock), "lockstep"])
def test_a_controller_killed_and_restarted_resumes_along_the_re_timed_trajectory(rclpy_ctx, procs, tmp_path, mode):
    """The disc stays within 5 mm during the hold, and within 2 s of the restart the tracking error (against the
    re-timed trajectory) is back within 1 mm of its value before the fault. Realtime: the hold is released only
    into a restarted controller that answers steadily, and bumplessly: over `release_ramp` periods the applied torque
    is exactly the blend from the last hold torque to commands the controllers sent. What the law itself commands
    after the release (it accelerates the disc back onto the re-timed trajectory: beside two CPU-bound processes its
    commands moved 4-12 N m per period) is judged by the recovery of the tracking error, not by a torque bound."""
    probe, k_kill, k_back = _restart(rclpy_ctx, procs, tmp_path, mode, 100.0)
    pose = {m.step: np.array(m.object_twist[:2]) for m in probe.status}
    engaged = [r.step for r in probe.run_state if r.hold and r.step <= k_kill + 25]   # the fault's hold began at the
    k_hold = max(engaged) if mode == "realtime" else k_kill     # last engagement before the watchdog had to fire
    held = [k for k in range(k_hold, k_back) if k in pose]
    drift = max((np.abs(pose[k] - pose[held[0]]).max() for k in held), default=0.0)   # from the pose it holds
    states = [(r.step, r.hold, round(r.held_time, 3)) for r in probe.run_state]
    print(f"{mode}: kill at step {k_kill}, hold from {k_hold}, back at {k_back}; drift in the hold {drift * 1e3:.3f} mm; "
          f"largest applied torque step at the release {max_torque_step(probe, k_back - 5, k_back + 50):.2f} N m; "
          f"run states {states}")
    assert drift < 5e-3                             # these two hold on any host
    if mode == "realtime":
        from coop_plant_sim.policies import StepperSettings
        st = StepperSettings()
        steady, answers = command_slew(probe, 1, k_back - st.release_periods, k_back)
        checked, off, where = release_blend(probe, k_back, st.release_ramp)
        slew, _ = command_slew(probe, 1, k_back, k_back + st.release_ramp)
        print(f"restarted arm 1: largest command change over the {st.release_periods} steps before the release "
              f"{steady:.2e} N m ({answers} answers), over the ramp {slew:.2f} N m; the blend checked over {checked} "
              f"arm-periods, largest distance of a recovered command from a sent one {off:.1e} N m {where}")
        # held about a still pose with x_d frozen, a controller past its start answers the same to ~1e-4 N m
        assert answers >= 2 and steady < 0.5, (steady, answers)
        assert checked >= 2 and off < 1e-6, (checked, off, where)
    err = tracking_error(probe)
    other = timing_holds(probe, k_kill, k_back)
    before = [err[k] for k in range(k_kill - 250, k_kill - 25) if k in err and k not in other]
    after = [err[k] for k in range(k_back + 375, k_back + 500) if k in err and k not in other]   # 1.5-2 s after
    if len(before) < 50 or len(after) < 50:
        pytest.skip(f"host too loaded to judge the recovery: realtime timing holds cover the windows before the fault "
                    f"or 1.5-2 s after the restart ({len(before)} and {len(after)} of 225 and 125 steps are tracking; "
                    f"run states {states})")
    before, after = np.mean(before), np.mean(after)
    print(f"{mode}: |x - x_d| {before * 1e3:.3f} mm before, {after * 1e3:.3f} mm 1.5-2 s after")
    assert abs(after - before) < 1e-3, (before, after)


def test_a_second_sim_on_the_domain_is_refused_and_the_running_graph_goes_on(rclpy_ctx, procs):
    """The first graph runs until this test stops it: a second sim that takes long to start on a loaded host (imports,
    numba) must still find it running (with a fixed short duration, the first run could end before the second sim was
    up, and there was then nothing to refuse)."""
    probe = Probe(rclpy_ctx)
    c1, c2 = controller(procs, 1), controller(procs, 2)
    s = sim(procs, "-p", "duration:=0.0")                                  # until Ctrl-C
    try:
        assert probe.until(lambda: probe.status and probe.status[-1].step >= 100, 60.0)
        s2 = sim(procs, "-p", "duration:=8.0")
        probe.until(lambda: s2.poll() is not None, 60.0)
        if s2.poll() is None:
            s2.kill()
        out = s2.stdout.read()
        assert s2.wait() == 5, out[-3000:]
        dom = os.environ["ROS_DOMAIN_ID"].encode()
        assert b"another plant sim is on ROS_DOMAIN_ID " + dom in out and b"refusing to start" in out, out[-2000:]
        assert probe.run, "the probe never got /sim/run"
        assert probe.run[0].run_id.encode() in out or b"not identified" in out   # the run, if its RunInfo came first
        k_refused = probe.status[-1].step
        assert probe.until(lambda: probe.status[-1].step >= k_refused + 500, 60.0)   # the first graph goes on
    finally:
        probe.close()
    s.send_signal(signal.SIGINT)
    assert wait_or_explain(s, 30) == 0
    assert {m.run_id for m in probe.status} == {probe.run[0].run_id}
    assert all(m.rejected_commands.tolist() == [0, 0] for m in probe.status)
    for c in (c1, c2):
        assert wait_or_explain(c, 30) == 0                                     # they leave with their sim (exit_with_sim)


def test_a_controller_on_another_scenario_than_the_sim_exits_2_in_one_line_and_the_sim_says_what_it_waits_for(procs):
    """Hand-started: the sim on circle.yaml, arm 1's controller on the straight line. The controller reads the sim's
    RunInfo and exits 2 naming both start poses before it answers anything; the sim, still waiting, names what is
    missing (arm 2's controller, and the recorder its extra_subscribers:=1 expects) instead of subscriber counts."""
    s = sim(procs, "-p", "extra_subscribers:=1")
    c = controller(procs, 1, "-p", "trajectory.type:=straight")
    assert c.wait(timeout=60) == 2
    out = c.stdout.read()
    lines = [ln for ln in out.splitlines() if b"[ERROR]" in ln]       # one clear line, among the start-up lines
    assert len(lines) == 1 and b"answered 0 steps" in out, out.decode()
    assert (b"the sim starts the disc at [0.2, 0.8, 0] but the trajectory straight starts at [0, 0.6, 0] (0.2 off): "
            b"start the sim with the trajectory's scenario file; exiting") in lines[0], out.decode()
    # arm 1's controller may have come and gone between two of these lines (logged every 2 s while it waits)
    want = re.compile(rb"waiting for the graph: no controller yet on arm (1, )?2 \(no command publisher\); no recorder yet")
    log, t_end = b"", time.monotonic() + 30.0
    while not want.search(log) and time.monotonic() < t_end and s.poll() is None:
        log += s.stdout.read()
        time.sleep(0.1)
    s.send_signal(signal.SIGINT)
    assert wait_or_explain(s, 30) == 0
    log += s.stdout.read()
    assert want.search(log), log[-3000:]
    assert b"drop extra_subscribers:=1 to run without one" in log, log[-3000:]


def test_two_sims_started_together_both_refuse(procs):
    a, b = sim(procs), sim(procs)
    assert a.wait(timeout=60) == 5 and b.wait(timeout=60) == 5
    for p in (a, b):
        out = p.stdout.read()
        assert b"refusing to start" in out and b"Traceback" not in out, out[-2000:]


class Stray:
    """A hostile publisher on /arm1/effort_command: it learns the run id and the real controller's instance from
    the graph itself, and answers every joint state at once (before the controller can) with `make(k)`."""

    def __init__(self, rclpy, make, instance=None, until_step=None):
        """`until_step`: answer no state from this step on (the stray stops, and its count is final)."""
        from coop_common.qos import LATCHED as LATCHED_QOS
        from coop_msgs.msg import EffortCommand, RunInfo
        from sensor_msgs.msg import JointState
        self.node = rclpy.create_node("stray")
        self.C, self.make, self.run_id, self.instance, self.sent = EffortCommand, make, "", instance, 0
        self.not_sent = 0
        self.own = instance
        self.until_step = until_step
        # KEEP_ALL: the flood is never dropped from the stray's own history, so whatever is missing was lost by the sim
        self.pub = self.node.create_publisher(EffortCommand, "/arm1/effort_command", QoSProfile(
            reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL))
        self.node.create_subscription(RunInfo, "/sim/run", lambda m: setattr(self, "run_id", m.run_id), LATCHED_QOS)
        self.node.create_subscription(EffortCommand, "/arm1/effort_command", self.learn, QOS)
        self.node.create_subscription(JointState, "/arm1/joint_states", self.on_state, QOS)

    def close(self):
        """Destroy the node: a stray left alive in this process would hold every later sim at its start (two
        command publishers on /arm1)."""
        self.node.destroy_node()

    def learn(self, m):
        if self.own is None and m.instance:
            self.instance = m.instance                # impersonate the bound controller

    def on_state(self, m):
        if not self.run_id or self.instance is None:
            return
        k = (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 4_000_000
        if self.until_step is not None and k >= self.until_step:
            return
        for fields in self.make(k):
            c = self.C(header=m.header, run_id=self.run_id, instance=self.instance,
                       name=["arm1_joint1", "arm1_joint2", "arm1_joint3"])
            for f, v in fields.items():
                setattr(c, f, v)
            try:
                self.pub.publish(c)
            except RCLError:            # its own KEEP_ALL writer is full (the sim has not acknowledged in time):
                self.not_sent += 1      # this one never left, and is not in `sent`
                continue
            self.sent += 1


def _lockstep_poses(rclpy_ctx, procs, stray_make=None, seconds=3.0):
    """A lockstep run that waits for the probe; the stray, if any, joins at step 25 (a sim refuses to start while an
    arm has two command publishers: the first valid command binds the instance)."""
    probe = Probe(rclpy_ctx, full=True)
    stray = None
    c1, c2 = controller(procs, 1), controller(procs, 2)
    s = sim(procs, "-p", f"duration:={seconds}", "-p", "extra_subscribers:=1")
    try:
        if stray_make:
            assert probe.until(lambda: probe.status and probe.status[-1].step >= 25, 60.0)
            stray = Stray(rclpy_ctx, stray_make, instance=12345)
            probe.ex.add_node(stray.node)
        probe.until(lambda: s.poll() is not None, 90.0)
        n = int(seconds * 250)
        probe.until(lambda: probe.status and probe.status[-1].step >= n, 10.0)
    finally:
        probe.close()
        if stray:
            stray.close()
    assert s.wait(timeout=10) == 0
    for c in (c1, c2):
        c.send_signal(signal.SIGINT)
        assert wait_or_explain(c, 30) == 0            # (a fresh clone once saw arm 2 still running 30 s after it)
    return {m.step: tuple(m.object_twist) for m in probe.status}, probe.status[-1], stray


def test_a_stray_publisher_answering_first_never_counts_and_the_physics_are_unchanged(rclpy_ctx, procs):
    """Lockstep: a stray of the right run, another instance, answers every state first with 300 N m. Every one is
    rejected (foreign_instance) and the run is bit-identical to one without it."""
    clean, _, _ = _lockstep_poses(rclpy_ctx, procs)
    dirty, last, stray = _lockstep_poses(rclpy_ctx, procs, lambda k: [dict(effort=[300.0, 300.0, 150.0])])
    # Every stray command that reaches the sim is rejected; with COOP_EXECUTOR=single all of them do (4 of 4 runs:
    # 717-720 sent, rejected = sent - 0..2 in flight). Under rclpy's EventsExecutor (the default) 5-50 % of them are
    # missing from the sim's count in about half of the runs while the real commands all arrive (no re-sends): the
    # sim then does not see them at all (not solved: the middleware's or the executor's loss).
    assert stray.sent > 400 and 100 <= last.rejected_commands[0] <= stray.sent, (stray.sent, last.rejected_commands)
    print(f"stray: sent {stray.sent}, rejected {last.rejected_commands[0]}")
    if os.environ.get("COOP_EXECUTOR") == "single":
        assert last.rejected_commands[0] >= stray.sent - 5
    assert len(clean) == 751
    assert sorted(clean) == sorted(dirty) and all(clean[k] == dirty[k] for k in clean)


@pytest.mark.wallclock
def test_a_flood_of_bad_and_huge_commands_in_realtime_stays_bounded(rclpy_ctx, procs):
    """Realtime, 15 s: a stray of the right run sends, for every state and before the real answer, NaN, Inf, a
    wrong length, a stale and a future step, and a finite-huge +-1e4 N m command (1500 commands/s on arm 1's
    topic) until step 3000 (12 s), 3 s before the run's last status. Every one that reaches the sim is rejected and
    counted, and the tracking stays as without it.
    (Finite-huge commands from the bound controller itself are clipped by the drives:
    test_absurd_finite_torques_are_clipped_by_the_drives_...)"""
    nan, inf = float("nan"), float("inf")

    def flood(k):
        return [dict(effort=[nan, 0.0, 0.0]), dict(effort=[inf, 0.0, 0.0]), dict(effort=[1.0, 2.0]),
                dict(header=_hdr(k - 3)), dict(header=_hdr(k + 5)), dict(effort=[1e4, -1e4, 1e4])]
    probe, stray = Probe(rclpy_ctx), None
    rt = ("-p", "mode:=realtime")
    c1, c2 = controller(procs, 1, *rt), controller(procs, 2, *rt)
    s = sim(procs, *rt, "-p", "duration:=15.0")
    try:
        assert probe.until(lambda: probe.status and probe.status[-1].step >= 25, 60.0)
        stray = Stray(rclpy_ctx, flood, instance=777, until_step=3000)
        probe.ex.add_node(stray.node)
        assert probe.until(lambda: s.poll() is not None, 90.0)
        probe.until(lambda: probe.status[-1].step >= 3750, 30.0)    # a loaded probe is behind: take the backlog
    finally:
        probe.close()
        if stray:
            stray.close()
    assert s.wait() == 0, s.stdout.read().decode(errors="replace")[-8000:]
    last = probe.status[-1]
    err = tracking_error(probe)
    late = [v for k, v in err.items() if k >= 500]
    print(f"flood: {stray.sent} stray commands ({stray.not_sent} its own full writer refused); rejected "
          f"{last.rejected_commands.tolist()}, saturated "
          f"{last.saturated_commands.tolist()}; |x - x_d| after 2 s: max {max(late) * 1e3:.1f} mm; "
          f"holds {probe.run_state[-1].holds}")
    assert last.step == 3750 and all(np.all(np.isfinite(m.object_twist)) for m in probe.status)
    assert stray.sent > 1000, stray.sent          # the flood happened (6 commands for each of ~2975 states)
    # Every stray command that reached the sim was rejected, and none was applied (the drives saw no saturation, the
    # tracking is bounded). Alone, every one reaches the sim (17,814 of 17,814 counted); beside two CPU-bound
    # processes 14 % never reached its count (9,177 of 10,674): a loss in the sim's command path under load, not
    # yet counted anywhere (docs/architecture.md, "Known losses"), so the count is bounded here, not equal.
    assert 0 < last.rejected_commands[0] <= stray.sent, (last.rejected_commands[0], stray.sent)
    assert last.rejected_commands[1] == 0
    assert last.saturated_commands.tolist() == [0, 0] and max(late) < 40e-3   # bounded; a clean run: 7.8 mm
    for c in (c1, c2):
        c.send_signal(signal.SIGINT)
        assert wait_or_explain(c, 30) == 0


def _hdr(k):
    from std_msgs.msg import Header
    h = Header()
    h.stamp.sec, h.stamp.nanosec = divmod(max(k, 0) * 4_000_000, 10**9)
    return h


def test_a_second_graph_on_the_domain_changes_nothing_in_the_first(rclpy_ctx, procs):
    """A whole second graph started on the same domain mid-run: its sim refuses (exit 5), and its two controllers,
    started after that, bind to the first graph's run (its latched RunInfo) and answer its states like restarted ones,
    are rejected by the sim (foreign_instance) and by the first graph's controllers (estimates of another instance of
    their peer). The first graph's trajectory is bit-identical to a run without the intruders."""
    def poses(intrude, until=0):
        probe = Probe(rclpy_ctx, full=True)
        c1, c2 = controller(procs, 1), controller(procs, 2)
        s = sim(procs, "-p", "duration:=0.0", "-p", "extra_subscribers:=1")          # until this test stops it
        others = []

        def reached():                   # an intruder's estimates seen, or its commands refused by the first sim
            return any(len(probe.instances[a]) > 1 for a in (1, 2)) or sum(probe.status[-1].rejected_commands) > 0
        try:
            assert probe.until(lambda: probe.status and probe.status[-1].step >= 100, 60.0)
            if intrude:
                # the second sim first, then its controllers once it has refused: started together, a controller
                # could bind to the refusing sim's own RunInfo and never meet the first graph (it then rejects every
                # message as another run's and exits 4 when that sim is gone; seen in a fresh clone, both arms)
                second = sim(procs, "-p", "duration:=5.0")
                assert probe.until(lambda: second.poll() is not None, 60.0), "the second sim did not refuse"
                others = [controller(procs, 1), controller(procs, 2), second]
                # the first graph runs on until the intruders have reached it, however long they take to start
                probe.until(reached, 60.0)
            k = probe.status[-1].step
            reached_at.append(k)
            end = until or max(2000, k + 750)       # the intruded run ends 750 steps after they reached it
            probe.until(lambda: probe.status[-1].step >= end, 60.0)
            s.send_signal(signal.SIGINT)
            probe.until(lambda: s.poll() is not None, 30.0)
        finally:
            probe.close()
        assert s.wait(timeout=10) == 0
        for c in (c1, c2, *others[:2]):             # they leave with the run (exit_with_sim); Ctrl-C the slow ones
            try:
                c.wait(timeout=15)
            except subprocess.TimeoutExpired:
                c.send_signal(signal.SIGINT)
        # an intruder may give up: 3 (its law failed) or 4 (its own sim, which refused, is gone: sim_timeout)
        outs = [wait_or_explain(c, 30) for c in (c1, c2, *others[:2])]
        assert outs[:2] == [0, 0] and set(outs[2:]) <= {0, 3, 4}, [c.stdout.read()[-1500:] for c in (c1, c2, *others[:2])]
        if intrude:
            print([ln for ln in s.stdout.read().decode(errors="replace").splitlines() if "now bound" in ln or "done" in ln])
            assert others[2].wait() == 5
            logs = [c.stdout.read() for c in (c1, c2)]
            rejected = [int(re.search(rb"rejected inputs (\d+)", x).group(1)) for x in logs]
            # an intruder arm whose estimates the probe saw was refused by the first graph's other arm (clean-clone
            # CI once had no intruder estimate reach arm 1's log: check what was sent, not a log line)
            for a, peer in ((1, 1), (2, 0)):
                if len(probe.instances[a]) > 1:
                    assert rejected[peer] > 0, (a, probe.instances, logs[peer][-2000:])
            intruded.extend(a for a in (1, 2) if len(probe.instances[a]) > 1)
        return {m.step: tuple(m.object_twist) for m in probe.status}, probe.status[-1]
    intruded, reached_at = [], []
    dirty, last = poses(True)
    clean, _ = poses(False, until=last.step)            # the run without intruders, as far as the intruded one went
    # bit-identical on every step the probe saw in both runs (a probe on a loaded host can miss a few samples),
    # including the steps after the intruders reached the first graph
    both = set(clean) & set(dirty)
    assert all(clean[k] == dirty[k] for k in both), len(both)
    assert len(both) > 1000 and max(both) >= reached_at[0] + 500, (len(both), reached_at, last.step)
    # the intruders' commands, all refused: at least one intruder answered (an intruder whose law fails before its
    # first answer exits 3 without a command, as arm 1's did once in clean-clone CI: rejected [0, 2633])
    assert sum(last.rejected_commands) > 0 or intruded, "the intruders never reached the first graph"


def _keyed(tmp_path):
    from coop_common.auth import create_key
    return ("-p", f"auth_key_file:={create_key(str(tmp_path / 'run.key'))}")


@pytest.mark.wallclock
@pytest.mark.parametrize("stall_s", [0.4, 2.5])
def test_with_a_run_key_a_stray_that_copies_the_run_id_and_instance_cannot_take_over_a_stalled_arm(
        rclpy_ctx, procs, tmp_path, stall_s):
    """The hijack: realtime, a run key on the sim and both controllers; a stray copies the run id (latched /sim/run)
    and arm 1's instance (its commands) and answers every state first with the drive limits; arm 1's controller is
    stopped (SIGSTOP) for 0.4 s, or for 2.5 s (longer than `rebind_after`). The stray never binds: each of its
    commands is refused as unauthenticated, the graph holds while arm 1 is silent, and the real controller drives
    again after SIGCONT, answering only the newest state. `bench/stall_flood.py` runs this 10 times per stall beside
    two CPU-bound processes."""
    rt = ("-p", "mode:=realtime")
    key = _keyed(tmp_path)
    c1, c2 = controller(procs, 1, *rt, *key), controller(procs, 2, *rt, *key)
    s = sim(procs, *rt, *key, "-p", "duration:=12.0")
    probe, stray = Probe(rclpy_ctx), None
    try:
        assert probe.until(lambda: probe.status and probe.status[-1].step >= 250, 60.0), "the run did not start"
        stray = Stray(rclpy_ctx, lambda k: [dict(effort=[300.0, 300.0, 150.0])])
        probe.ex.add_node(stray.node)
        assert probe.until(lambda: stray.sent >= 100, 30.0), stray.sent
        c1.send_signal(signal.SIGSTOP)
        t_stop = time.time_ns()
        k_stop = probe.status[-1].step
        # stopped for stall_s of wall time and of the sim's steps: a host pause of the whole VM inside the stop
        # leaves the graph nothing to hold for
        assert probe.until(lambda: time.time_ns() - t_stop > stall_s * 1e9
                           and probe.status[-1].step - k_stop >= stall_s * 250, 30.0), "the sim did not step"
        c1.send_signal(signal.SIGCONT)
        k_back = probe.status[-1].step
        assert probe.until(lambda: s.poll() is not None, 90.0)
        probe.until(lambda: probe.status[-1].step >= 3000, 30.0)
    finally:
        c1.send_signal(signal.SIGCONT)
        probe.close()
        if stray:
            stray.close()
    assert s.wait() == 0
    out = s.stdout.read().decode(errors="replace")
    last = probe.status[-1]
    assert "(a restart)" not in out and "rejected effort command (unauthenticated" in out, out[-3000:]
    assert stray.sent > 500 and 0 < last.rejected_commands[0] <= stray.sent, (stray.sent, last.rejected_commands)
    assert last.saturated_commands.tolist() == [0, 0]                 # no 300 N m command was ever applied
    after = [m for m in probe.status if m.publish_wall_ns >= t_stop]
    first = next((i for i, m in enumerate(after) if m.watchdog_hold[0]), None)
    said = [ln for ln in out.splitlines() if "safe hold" in ln or "released" in ln]
    steps = [m.step for m in after]
    assert first is not None, (f"arm 1 was never held while it was stopped, as the probe saw it: {len(after)} statuses "
                               f"after the stop, steps {steps[:3]}..{steps[-3:]}, largest gap "
                               f"{max(np.diff(steps), default=0)}; the sim said: {said[:6]}")
    end = next((i for i in range(first, len(after)) if not after[i].watchdog_hold[0]), len(after))
    held = after[first:end]                                           # the stall's hold, until it was released
    pose = np.array([m.object_twist[:2] for m in held])
    drift = float(np.abs(pose - pose[0]).max())
    err = tracking_error(probe)
    after = [v for k, v in err.items() if k >= k_back + 500]
    print(f"hijack with a key, {stall_s} s stall: stray sent {stray.sent}, rejected {last.rejected_commands.tolist()}; "
          f"drift while held {drift * 1e3:.2f} mm; |x - x_d| 2 s after the stall max {max(after) * 1e3:.1f} mm")
    assert drift <= 5e-3, drift
    assert after and max(after) < 40e-3
    # Arm 1's controller, resumed, answers only the newest state (qos.NEWEST): no backlog of queued states, no law
    # failure, a clean exit for both.
    for c in (c1, c2):
        c.send_signal(signal.SIGINT)
        assert wait_or_explain(c, 30) == 0


class EstimateStray:
    """A hostile writer on /arm2/estimate with the copied run id: every joint state of arm 2 gets a forged estimate
    (a pose 10 cm off, step k and k + 1)."""

    def __init__(self, rclpy):
        from coop_common.qos import LATCHED as LATCHED_QOS
        from coop_msgs.msg import ArmEstimate, RunInfo
        from sensor_msgs.msg import JointState
        self.node = rclpy.create_node("estimate_stray")
        self.M, self.run_id, self.sent = ArmEstimate, "", 0
        self.pub = self.node.create_publisher(ArmEstimate, "/arm2/estimate", QoSProfile(
            reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL))
        self.node.create_subscription(RunInfo, "/sim/run", lambda m: setattr(self, "run_id", m.run_id), LATCHED_QOS)
        self.node.create_subscription(JointState, "/arm2/joint_states", self.on_state, QOS)

    def on_state(self, m):
        if not self.run_id:
            return
        k = (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 4_000_000
        for step in (k, k + 1):
            e = self.M(header=m.header, run_id=self.run_id, instance=4242, arm=2, step=step,
                       pose=[0.3, 0.9, 0.1], pose_rate=[0.0, 0.0, 0.0], base_estimate=[0.4, 0.0])
            self.pub.publish(e)
            self.sent += 1

    def close(self):
        self.node.destroy_node()


def test_with_a_run_key_an_estimate_stray_leaves_a_lockstep_run_bit_identical(rclpy_ctx, procs, tmp_path):
    """Lockstep, 3 s, a run key: a forged writer on /arm2/estimate (copied run id, 2 estimates per state) joins at
    step 25. Arm 1 refuses every one before its exchange, its KEEP_ALL reader keeps every real estimate, and the
    run is bit-identical to the same keyed run without the stray."""
    def run(with_stray):
        key = _keyed(tmp_path / ("dirty" if with_stray else "clean"))
        probe, stray = Probe(rclpy_ctx, full=True), None
        c1, c2 = controller(procs, 1, *key), controller(procs, 2, *key)
        s = sim(procs, *key, "-p", "duration:=3.0", "-p", "extra_subscribers:=1")
        try:
            if with_stray:
                assert probe.until(lambda: probe.status and probe.status[-1].step >= 25, 60.0)
                stray = EstimateStray(rclpy_ctx)
                probe.ex.add_node(stray.node)
            probe.until(lambda: s.poll() is not None, 90.0)
            probe.until(lambda: probe.status and probe.status[-1].step >= 750, 10.0)
        finally:
            probe.close()
            if stray:
                stray.close()
        assert s.wait(timeout=10) == 0
        for c in (c2, c1):                          # they exit by themselves (exit_with_sim); SIGINT is the backstop
            try:
                code = c.wait(timeout=30)
            except subprocess.TimeoutExpired:
                c.send_signal(signal.SIGINT)
                code = c.wait(timeout=30)
            assert code == 0, c.stdout.read().decode(errors="replace")[-3000:]
        log1 = c1.stdout.read().decode(errors="replace")
        return {m.step: tuple(m.object_twist) for m in probe.status}, stray, log1

    (tmp_path / "clean").mkdir()
    (tmp_path / "dirty").mkdir()
    clean, _, _ = run(False)
    dirty, stray, log1 = run(True)
    assert stray.sent > 400, stray.sent
    assert "not authenticated" in log1 and "steps a restarted peer skipped 0" in log1, log1[-2000:]
    assert len(clean) == 751 and sorted(clean) == sorted(dirty) and all(clean[k] == dirty[k] for k in clean)


def test_a_controller_stalled_past_its_lease_and_replaced_finds_itself_unbound_and_exits_5(rclpy_ctx, procs,
                                                                                          tmp_path):
    """Lockstep, a run key: arm 1's controller is stopped (SIGSTOP); a second arm 1 controller with the key is
    started meanwhile, and the sim rebinds the arm to it only once the old writer has left the graph (its
    participant's 5 s lease). Resumed, the old controller reads the latched run state, says in one line that the
    sim takes the arm's commands from another instance, and exits 5; the new one drives the arm to the end. (The
    protocol is the same in realtime; lockstep keeps the host's speed out of the outcome.)"""
    key = _keyed(tmp_path)
    c1, c2 = controller(procs, 1, *key), controller(procs, 2, *key)
    s = sim(procs, *key, "-p", "duration:=6.0")
    probe = Probe(rclpy_ctx)
    try:
        def rebound():                              # a first binding is no change of the run state; a rebind is
            return bool(probe.run_state) and probe.run_state[-1].rebinds[0] >= 1

        assert probe.until(lambda: probe.status and probe.status[-1].step >= 250, 60.0), "the run did not start"
        c1.send_signal(signal.SIGSTOP)
        probe.until(lambda: False, 1.0)
        c1b = controller(procs, 1, *key)
        assert probe.until(rebound, 60.0), [(r.step, list(r.bound_instances)) for r in probe.run_state]
        t_rebound = time.monotonic()
        c1.send_signal(signal.SIGCONT)
        assert c1.wait(timeout=30) == 5, c1.stdout.read().decode(errors="replace")[-3000:]
        assert probe.until(lambda: s.poll() is not None, 90.0)
        probe.until(lambda: probe.status[-1].step >= 1500, 10.0)       # a probe that lags takes its backlog
    finally:
        c1.send_signal(signal.SIGCONT)
        probe.close()
    out = c1.stdout.read().decode(errors="replace")
    lines = [ln for ln in out.splitlines() if "the sim now takes its commands from instance" in ln]
    assert len(lines) == 1 and "exiting (code 5)" in lines[0] and "Traceback" not in out, out[-3000:]
    sim_out = s.stdout.read().decode(errors="replace")
    assert s.wait() == 0 and sim_out.count("(a restart)") == 1, sim_out[-3000:]
    assert probe.status[-1].step == 1500 and time.monotonic() - t_rebound < 90
    for name, c in (("arm 1 (new)", c1b), ("arm 2", c2)):      # they exit by themselves; SIGINT is the backstop
        try:
            code = c.wait(timeout=30)
        except subprocess.TimeoutExpired:
            c.send_signal(signal.SIGINT)
            code = c.wait(timeout=30)
        assert code == 0, (name, c.stdout.read().decode(errors="replace")[-3000:])
