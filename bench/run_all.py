#!/usr/bin/env python3
"""make bench: every measure against its target, in one run; writes bench/results.json.

  python bench/run_all.py            # full (about 12 min on 2 cores)
  python bench/run_all.py --smoke    # a few steps of each (what the test suite runs so this cannot rot)

Medians and p99 over repeated samples; comparisons (EventsExecutor vs SingleThreadedExecutor, batch vs
DDS, SCHED_FIFO vs normal scheduling, the graph vs its transport floor in bench/floor.py) are measured
in the same run, and a FIFO-99 canary (bench/canary.py) beside each real-time run tells which missed
steps coincide with the host taking the CPU. No timing here is asserted by the tests.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))      # bench/ (when imported, not run)
import canary  # noqa: E402  (bench/canary.py)
import floor  # noqa: E402  (bench/floor.py)


def pct(a, q):
    return float(np.percentile(np.asarray(a), q))


class StageTimeout(Exception):
    pass


def _on_alarm(signum, frame):
    raise StageTimeout()


def stage(R, key, limit_s, fn, *args, **kw):
    """R[key] = fn(*args, **kw), within `limit_s` s of wall time: a stage that runs over or raises is recorded as
    {"failed": why} and the bench goes on (the processes a graph stage started are stopped by graph.run's own
    cleanup, which the timeout's exception unwinds through)."""
    old = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, limit_s)
    t0 = time.monotonic()
    try:
        R[key] = fn(*args, **kw)
    except StageTimeout:
        R[key] = {"failed": f"over its wall-clock limit of {limit_s:g} s"}
    except Exception as exc:
        R[key] = {"failed": f"{type(exc).__name__}: {exc}"}
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    if "failed" in R[key]:
        print(f"bench: stage {key} FAILED after {time.monotonic() - t0:.0f} s: {R[key]['failed']}", flush=True)
    return R[key]


def _unrun(name, target, stages):
    """The row of stages that did not all run: skipped in the smoke, or failed (each named by its label, if it has
    one); None if every stage ran. `stages`: (label, result) pairs."""
    if any("skipped" in r for _, r in stages):
        return (name, "skipped (--smoke runs one stage per code path)", target, None)
    failed = [f"{label}: {r['failed']}" if label else r["failed"] for label, r in stages if "failed" in r]
    if failed:
        return (name, "stage failed: " + "; ".join(failed), target, False)
    return None


def row(R, keys, name, target, make):
    """One table row (name, result, target, met): make() gives (result, met); a row whose stage failed, or whose
    numbers are missing, says so and is not met."""
    unrun = _unrun(name, target, [(k, R.get(k, {})) for k in keys])
    if unrun:
        return unrun
    try:
        res, ok = make()
    except (KeyError, TypeError, ValueError, ZeroDivisionError) as exc:
        return (name, f"no result ({type(exc).__name__}: {exc})", target, False)
    return (name, res, target, ok)


def bench_annr_step(n):
    from coop_annr_controller.factory import make_controller
    from coop_plant_sim.params import PlantParams
    from coop_plant_sim.plant import Plant
    pl = Plant(PlantParams())
    c1 = make_controller(1, "annr", "working", psi=0.0)
    c2 = make_controller(2, "annr", "working", psi=math.pi)
    q1, qd1 = pl.joint_state(1)
    q2, qd2 = pl.joint_state(2)
    peer = c2.estimate(0, q2, qd2)
    ts = []
    for k in range(n):
        t0 = time.perf_counter()
        own = c1.estimate(k, q1, qd1)            # what one arm does per step: its estimate and its law
        c1.step(k / 250.0, q1, qd1, own, peer if k == 0 else peer)
        ts.append(time.perf_counter() - t0)
        peer = c2.estimate(k, q2, qd2)
    return {"median_us": pct(ts, 50) * 1e6, "p99_us": pct(ts, 99) * 1e6, "samples": n}


def bench_auth(n):
    """The run key's cost per step for one arm (coop_common.auth): the controller signs its command and its
    estimate, the sim checks the command, the peer checks the estimate. Measured against the same messages built
    without a key, interleaved in one run."""
    from coop_annr_controller.laws import Estimate
    from coop_common import auth, contract as C, messages as M
    keyed = auth.Authenticator(bytes(range(auth.KEY_BYTES)))
    names = C.joint_names(1)
    est = Estimate(1, 0, np.array([0.1, 0.8, 0.0]), np.zeros(3), np.array([-0.39, 0.01]))
    run_id = "r" * 32

    def one(a, k):
        st = M.stamp(k * 4_000_000)
        cmd = M.effort_command(names, st, [1.0, 2.0, 3.0], run_id, 7, a)
        m = M.arm_estimate(1, k, st, est, run_id, 7, a)
        if a is None:
            return True
        ok = a.verify(a.command_mac(run_id, 7, M.ns_of(cmd.header.stamp), list(cmd.name), cmd.effort), cmd.mac)
        return ok and a.verify(a.estimate_mac(run_id, 7, m.arm, m.step, m.pose, m.pose_rate, m.base_estimate),
                               m.mac)

    ts = {"keyed": [], "plain": []}
    for k in range(n):
        for name, a in (("keyed", keyed), ("plain", None)):
            t0 = time.perf_counter()
            ok = one(a, k)
            ts[name].append(time.perf_counter() - t0)
            assert ok
    extra = np.asarray(ts["keyed"]) - np.asarray(ts["plain"])
    return {"median_us": pct(extra, 50) * 1e6, "p99_us": pct(extra, 99) * 1e6, "samples": n,
            "plain_median_us": pct(ts["plain"], 50) * 1e6,
            "what": "signing a command and an estimate and checking both, minus building the same messages "
                    "without a key (pairs interleaved)"}


def bench_plant_step(n, engine="builtin"):
    from coop_plant_sim.engines import make_plant
    from coop_plant_sim.params import PlantParams
    from coop_plant_sim.plant import Plant
    y0, t1, t2 = Plant(PlantParams()).static_hold()
    pl = make_plant(engine, PlantParams(), (0.2, 0.8, 0.0), 250.0)
    pl.step(t1, t2)
    ts = []
    for k in range(n):
        t0 = time.perf_counter()
        pl.step(t1 + np.sin(k * 0.01), t2)
        ts.append(time.perf_counter() - t0)
    out = {"median_us": pct(ts, 50) * 1e6, "p99_us": pct(ts, 99) * 1e6, "samples": n, "substeps": pl.nsub,
           "engine": engine}
    if engine == "builtin":
        out["accuracy"] = (f"RK4 h = {pl.dt / pl.nsub * 1e3:.2f} ms: 1.6e-7 m vs Radau over 1 s (< 1e-6 m, "
                           "test_agrees_with_radau_reference)")
    return out


def bench_batch(duration, repeats):
    from coop_batch.batch import Scenario, run
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(Scenario(law="annr", duration=duration), record=False)
        walls.append(time.perf_counter() - t0)
    return {"median_s": pct(walls, 50), "min_s": min(walls), "repeats": repeats, "sim_seconds": duration}


def bench_repeat(n, fn, *args, **kw):
    """{"runs": [fn(*args, **kw), ...]}: n runs of one stage."""
    return {"runs": [fn(*args, **kw) for _ in range(n)]}


def _tracking_row(lock, T):
    """ΔX (x error rms over the scoring window) of quiet realtime runs against the lockstep run's: a realtime start
    that leaves the arms' unobservable base sum off shows as a larger ΔX (docs/control.md D5c)."""
    dx = [r["dx_mm"] for r in T["runs"]]
    holds = sum(r["holds"] for r in T["runs"])
    worst = max(dx) / lock["dx_mm"]
    text = (f"ΔX {min(dx):.3f}-{max(dx):.3f} mm in {len(dx)} runs ({holds} holds), lockstep {lock['dx_mm']:.3f} mm: "
            f"worst {worst:.2f}×")
    return text, worst <= 2.0


def bench_dds(duration, executor, record=True, mode="lockstep", rate=250.0, realtime_priority=0):
    from coop_bringup import graph
    from coop_analysis.metrics import load_bag
    env_old = os.environ.get("COOP_EXECUTOR")
    os.environ["COOP_EXECUTOR"] = executor
    try:
        with tempfile.TemporaryDirectory() as d:
            sleeper = None
            canary_out = os.path.join(d, "canary.json")
            if mode == "realtime":      # a SCHED_FIFO 99 sleeper beside the graph: when did the host take the CPU?
                sleeper = subprocess.Popen([sys.executable, canary.__file__, "--seconds", str(duration * 3 + 120),
                                            "--out", canary_out])
            cpu = CpuSampler(exclude=() if sleeper is None else (sleeper.pid,))
            try:
                bag, codes, wall = graph.run("annr", "", "circle", duration, "bench", d, mode=mode, rate=rate,
                                             record=True, timeout=duration * 20 + 60, progress=False,
                                             realtime_priority=realtime_priority)
            finally:
                cpu.stop()
                if sleeper is not None:                 # it writes its stalls on SIGTERM
                    sleeper.terminate()
                    sleeper.wait(30)
            failed_logs = _failed_logs(bag, codes)
            t0 = time.perf_counter()
            from coop_analysis.metrics import summarize
            try:
                run = load_bag(bag)
            except ValueError as exc:         # the recorder kept no per-step message at all (starved beside FIFO)
                return {"wall_s": wall, "codes": codes, "executor": executor, "mode": mode, "rate_hz": rate,
                        "realtime_priority": realtime_priority, "bag_error": f"{type(exc).__name__}: {exc}",
                        "failed_logs": failed_logs}
            dx_mm = None
            try:
                dx = summarize(run)["tracking"]["x"]["rms_window"]
                dx_mm = None if dx is None else dx * 1e3
                summary_error = None
            except Exception as exc:          # e.g. a bag the recorder could not keep up with (1 kHz)
                summary_error = f"{type(exc).__name__}: {exc}"
            summary_s = time.perf_counter() - t0
            counts = run.timing.get("messages", {})
            out = {"wall_s": wall, "codes": codes, "steps": int(len(run.t)), "executor": executor, "mode": mode,
                   "rate_hz": rate, "steps_per_s": run.timing.get("steps_per_second"),
                   "sim_loop_wall_s": run.timing.get("wall_time"),
                   "late": run.timing.get("late_commands"), "missing": run.timing.get("missing_commands"),
                   "rejected": run.timing.get("rejected_commands"), "bag_messages": int(sum(counts.values())),
                   "summary_s": summary_s, "summary_error": summary_error, "dx_mm": dx_mm,
                   "holds": run.timing.get("holds")}
            out["realtime_priority"] = realtime_priority
            out["pinned"] = bool(graph.cpu_plan(mode, None, [], os.sched_getaffinity(0)))   # the graph's default
            out["failed_logs"] = failed_logs
            last = _last_sim_status(bag)
            if last is not None:              # the sim's own counters: exact even when the bag lost messages
                out["sim_steps"] = int(last.step)
                out["sim_missing_per_arm"] = [int(v) for v in last.missing_commands]
                out["sim_late_per_arm"] = [int(v) for v in last.late_commands]
                out["sim_in_time_pct_bounds"] = [
                    100.0 * (1 - sum(last.missing_commands) / max(last.step, 1)),     # every miss on a different step
                    100.0 * (1 - max(last.missing_commands) / max(last.step, 1))]     # all misses on the same steps
            out["bag_sim_status_messages"] = int(counts.get("/sim/status", 0))
            if mode == "realtime":
                timing = _in_time(bag)
                windows = timing.pop("_windows")
                loop_ns = timing.pop("_loop_ns")
                rate_cpu = cpu.rate(*loop_ns) if loop_ns else float("nan")     # CPU s per s while the sim stepped
                out["graph_cpu_us_per_step"] = 1e6 * rate_cpu / rate
                out["graph_cpu_share"] = rate_cpu / (os.cpu_count() or 1)
                out.update(timing)
                out["canary"] = _attribute(json.load(open(canary_out)), windows)
                lat = _command_latency(bag)
                out.update(lat)
            return out
    finally:
        if env_old is None:
            os.environ.pop("COOP_EXECUTOR", None)
        else:
            os.environ["COOP_EXECUTOR"] = env_old


class CpuSampler:
    """The CPU time (user + system) of this process's descendants but `exclude`, every `every` s, from a thread;
    `rate(a_ns, b_ns)`: the CPU seconds they used per second of wall time between two wall-clock times."""

    def __init__(self, every: float = 0.25, exclude=()):
        import threading
        self.every = every
        self.exclude = set(exclude)
        self.samples = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.wait(self.every):
            self.samples.append((time.time_ns(), _descendants_cpu_s(os.getpid(), self.exclude)))

    def stop(self):
        self._stop.set()
        self._thread.join(5.0)

    def rate(self, a_ns: int, b_ns: int) -> float:
        inside = [(t, c) for t, c in self.samples if a_ns <= t <= b_ns]
        if len(inside) < 2:
            return float("nan")
        (t0, c0), (t1, c1) = inside[0], inside[-1]
        return (c1 - c0) / ((t1 - t0) * 1e-9)


def _descendants_cpu_s(root: int, exclude) -> float:
    """utime + stime (s) of the live descendants of `root`, those in `exclude` and theirs left out."""
    parent, used = {}, {}
    tick = os.sysconf("SC_CLK_TCK")
    for p in os.listdir("/proc"):
        if not p.isdigit():
            continue
        try:
            st = open(f"/proc/{p}/stat").read()
        except OSError:
            continue
        f = st[st.rindex(")") + 2:].split()
        parent[int(p)] = int(f[1])
        used[int(p)] = (int(f[11]) + int(f[12])) / tick
    total = 0.0
    for pid, c in used.items():
        q = pid
        while q in parent and q != root and q not in exclude:
            q = parent[q]
        if q == root and pid != root:
            total += c
    return total


def _failed_logs(bag, codes) -> dict:
    """{node: the end of its log} for every node that did not exit 0: the run's folder is temporary."""
    logs = {}
    for name, code in codes.items():
        path = os.path.join(bag + ".logs", f"{name}.log")
        if code != 0 and os.path.exists(path):
            with open(path) as f:
                logs[name] = f.read()[-3000:]
    return logs


def _last_sim_status(bag):
    from coop_recorder.bagio import read_raw
    from rclpy.serialization import deserialize_message
    from coop_msgs.msg import SimStatus
    last = None
    for topic, _, _, data in read_raw(bag):
        if topic == "/sim/status":
            st = deserialize_message(data, SimStatus)
            if last is None or st.step > last.step:
                last = st
    return last


def _in_time(bag):
    """Steps integrated with BOTH arms' fresh commands: a step misses when either arm's `missing`
    counter in /sim/status rose at it (the union over the arms, not the worse arm alone)."""
    from coop_recorder.bagio import read_raw
    from rclpy.serialization import deserialize_message
    from coop_msgs.msg import SimStatus
    miss, wall = [], []
    for topic, _, _, data in read_raw(bag):
        if topic == "/sim/status":
            st = deserialize_message(data, SimStatus)
            miss.append(list(st.missing_commands))
            wall.append(st.publish_wall_ns)
    m = np.asarray(miss, dtype=np.int64).reshape(-1, 2)
    if len(m) < 2:
        return {"_windows": ([], []), "_loop_ns": None}
    missed = np.any(np.diff(m, axis=0) > 0, axis=1)
    union = int(missed.sum())
    n = len(m) - 1
    # the window an arm had to answer step k-1: from publishing state k-1 to the tick that integrated it
    win = list(zip(wall[:-1], wall[1:]))
    return {"both_commands_in_time_pct": 100.0 * (1 - union / n), "steps_missed_union": union,
            "steps_missed_per_arm": m[-1].tolist(),
            "_windows": ([w for w, x in zip(win, missed) if x], [w for w, x in zip(win, missed) if not x]),
            "_loop_ns": (min(wall), max(wall))}             # the sim's stepping: its first and last status


def _attribute(canary_raw, windows):
    """How many missed steps coincide with a canary stall (> 1 ms), against the in-time steps' base rate."""
    missed, ok = windows
    s = canary.summarize(canary_raw)
    s["missed_steps_with_a_stall_pct"] = 100.0 * canary.coincidence(canary_raw["stalls"], missed)
    s["in_time_steps_with_a_stall_pct"] = 100.0 * canary.coincidence(canary_raw["stalls"], ok)
    return s


FLOOR_PATTERNS = (("states_commands", False, False, False, 0),
                  ("with_estimate_exchange", True, False, False, 0),
                  ("with_exchange_and_sink", True, True, False, 0),
                  ("all_14_topics_sink_and_work", True, True, True, 6))   # (key, exchange, sink, work, telemetry)


def bench_floor(steps, repeats, plant_us, law_us, patterns=None):
    """The graph's lockstep message pattern without its work (bench/floor.py), same executor and QoS;
    last, all 14 topics of the graph with busy waits as long as the measured plant and control steps.
    `patterns`: the keys to run (default: all)."""
    out = {}
    for key, ex, sink, work, tel in FLOOR_PATTERNS:
        if patterns is not None and key not in patterns:
            continue
        hub_us, echo_us = (plant_us, law_us) if work else (0, 0)
        runs = [floor.run(steps, ex, sink, hub_us=hub_us, echo_us=echo_us, telemetry=tel) for _ in range(repeats)]
        rates = [r.get("steps_per_s", 0.0) for r in runs]
        out[key] = {"steps": steps, "repeats": repeats, "steps_per_s_median": float(np.median(rates)),
                    "steps_per_s_all": rates, "completed": [r.get("steps", 0) for r in runs],
                    "messages_per_step": runs[0].get("messages_per_step"), "hub_us": hub_us, "echo_us": echo_us,
                    "wall_s_for_3750_steps": 3750.0 / max(float(np.median(rates)), 1e-9)}
    return out


def _command_latency(bag):
    """Latency from the sim publishing state k to the recorder seeing the command for k (log times)."""
    from coop_recorder.bagio import read_raw
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from coop_msgs.msg import EffortCommand
    pub, cmd = {}, {}
    for topic, _, ns, data in read_raw(bag):
        if topic in ("/arm1/joint_states", "/arm1/effort_command"):
            m = deserialize_message(data, JointState if topic.endswith("joint_states") else EffortCommand)
            key = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            (pub if topic.endswith("joint_states") else cmd).setdefault(key, ns)
    lat = np.array([cmd[k] - pub[k] for k in pub if k in cmd]) * 1e-6
    if not len(lat):
        return {}
    return {"latency_ms_p50": pct(lat, 50), "latency_ms_p99": pct(lat, 99), "latency_ms_max": float(lat.max())}


def bench_recorder(rate_hz, seconds):
    """Publish JointState at rate_hz from this process to a recorder process; count what the bag holds."""
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from coop_common.runtime import make_executor
    from coop_recorder.bagio import read_raw
    exe = os.path.join(get_package_prefix("coop_recorder"), "lib", "coop_recorder", "recorder")
    with tempfile.TemporaryDirectory() as d:
        p = subprocess.Popen([exe, "--ros-args", "-p", f"bag_root:={d}", "-p", "run_name:=rec",
                              "-p", "topics:=['/bench/js|sensor_msgs/msg/JointState']"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        rclpy.init()
        n = rclpy.create_node("bench_feeder")
        pub = n.create_publisher(JointState, "/bench/js", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        ex = make_executor()
        ex.add_node(n)
        t_end = time.monotonic() + 20
        while pub.get_subscription_count() < 1 and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        m = JointState(name=["a", "b", "c"], position=[0.0] * 3, velocity=[0.0] * 3, effort=[0.0] * 3)
        sent = 0
        t0 = time.perf_counter()
        period = 1.0 / rate_hz
        while time.perf_counter() - t0 < seconds:
            target = t0 + sent * period
            while time.perf_counter() < target:
                pass
            m.header.stamp.sec = sent
            pub.publish(m)
            sent += 1
        achieved = sent / (time.perf_counter() - t0)
        time.sleep(1.0)
        p.send_signal(2)
        p.wait(timeout=30)
        ex.shutdown()
        n.destroy_node()
        rclpy.try_shutdown()
        got = sum(1 for _ in read_raw(os.path.join(d, "rec")))
    return {"offered_msgs_per_s": achieved, "sent": sent, "recorded": got, "drops": sent - got}


def bench_sweep(runs, duration):
    from coop_batch.sweeps import sweep
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        rows, _, md = sweep(runs, 0.03, "annr", "", "circle", duration, os.cpu_count() or 2, 1, os.path.join(d, "s"), progress=False)
        wall = time.perf_counter() - t0
        ok = [r for r in rows if r["status"] == "ok"]
        rel = np.array([max(abs(r["rel_base_err_x_mm"]), abs(r["rel_base_err_y_mm"])) for r in ok]) if ok else np.zeros(1)
        rmsx = np.array([r["rms_dx_mm"] for r in ok if r["rms_dx_mm"] is not None] or [np.nan])
        return {"wall_s": wall, "runs": runs, "ok": len(ok), "rel_base_err_mm_median": float(np.median(rel)),
                "rel_base_err_mm_max": float(rel.max()), "rms_dx_mm_median": float(np.median(rmsx)),
                "rms_dx_mm_max": float(rmsx.max())}


RT_PRIORITY = 50          # SCHED_FIFO priority of the sim and controllers in the *_fifo runs


def _floor_ratio_row(R):
    """The lockstep loop as a multiple of the same run's 14-topic transport floor (goal <= 1.5x)."""
    loop = R["lockstep_dds_15s"]["sim_loop_wall_s"] or float("nan")
    fl = R["transport_floor"]["all_14_topics_sink_and_work"]
    floor_s = fl["steps"] / max(fl["steps_per_s_median"], 1e-9)
    steps = R["lockstep_dds_15s"]["steps"] or 1
    ratio = (loop / steps) / (floor_s / fl["steps"])
    R["lockstep_over_floor"] = ratio
    return ("  lockstep loop / 14-topic floor", f"{ratio:.2f}× ({loop / steps * 1e3:.3f} vs {floor_s / fl['steps'] * 1e3:.3f}"
            " ms per step)", "≤ 1.5×", ratio <= 1.5)


def _work_medians(v) -> list:
    """The canary's median reference work (µs) of a stage's result, of each run for a repeated stage."""
    if isinstance(v, list):
        return [m for item in v for m in _work_medians(item)]
    if not isinstance(v, dict):
        return []
    if "runs" in v:
        return _work_medians(v["runs"])
    us = v.get("work_us_median", (v.get("canary") or {}).get("work_us_median"))
    return [] if us is None else [us]


def quickest_work_us(R) -> float:
    """The quickest the host was in this bench run: the lowest stage median of the canary's reference work."""
    meds = [m for v in R.values() for m in _work_medians(v)]
    return min(meds) if meds else float("nan")


def _rt_row(name, r, target, sim_counters=False, reference_us=float("nan")):
    unrun = _unrun(name, f"≥ {target} %", [("", r)])
    if unrun:
        return unrun
    ok = r.get("both_commands_in_time_pct", 0) >= target
    c = r.get("canary", {})
    extra = ""
    if sim_counters and r.get("sim_in_time_pct_bounds"):
        lo, hi = r["sim_in_time_pct_bounds"]
        ok = lo >= target
        extra = (f"; sim counters: {lo:.2f}-{hi:.2f} % in time over {r['sim_steps']} steps (missing per arm "
                 f"{r['sim_missing_per_arm']}); bag kept {r['bag_sim_status_messages']} of {r['sim_steps'] + 1} states"
                 + (f"; summary failed: {r['summary_error']}" if r.get("summary_error") else ""))
    if r.get("bag_error"):
        ok, extra = False, f"; the bag is unusable: {r['bag_error']}"
    res = (f"{r.get('both_commands_in_time_pct', 0):.2f} % in time ({r.get('steps_missed_union', '?')} missed); latency "
           f"p50/p99/max {r.get('latency_ms_p50', float('nan')):.2f}/{r.get('latency_ms_p99', float('nan')):.2f}/"
           f"{r.get('latency_ms_max', float('nan')):.2f} ms; host stall (> 1 ms) during "
           f"{c.get('missed_steps_with_a_stall_pct', float('nan')):.0f} % of missed vs "
           f"{c.get('in_time_steps_with_a_stall_pct', float('nan')):.1f} % of in-time steps; misses without a host "
           f"stall {_unexplained_pct(r):.2f} % of steps; host {canary.slowdown(c, reference_us):.2f}× slower than at "
           f"the run's quickest; the graph's CPU {r.get('graph_cpu_us_per_step', float('nan')):.0f} µs per "
           f"{1e3 / r.get('rate_hz', 250.0):.0f} ms step, {100 * r.get('graph_cpu_share', float('nan')):.0f} % of both "
           f"CPUs" + ("; sim and controllers pinned" if r.get("pinned") else "") + extra)
    return (name, res, f"≥ {target} %", ok)


def _unexplained_pct(r):
    """Missed steps that no canary stall explains, as a share of all steps (nan without the numbers)."""
    c = r.get("canary", {})
    missed = r.get("steps_missed_union")
    steps = r.get("sim_steps") or r.get("steps")
    with_stall = c.get("missed_steps_with_a_stall_pct")
    if missed is None or not steps or with_stall is None:
        return float("nan")
    return 100.0 * missed * (1.0 - with_stall / 100.0) / steps


def _floor_text(f):
    return "; ".join(f"{v['messages_per_step']} msgs/step{' + sink' if 'sink' in k else ''}"
                     f"{' + plant/law busy waits' if v.get('hub_us') else ''}: "
                     f"{v['steps_per_s_median']:.0f} steps/s ({v['wall_s_for_3750_steps']:.2f} s)" for k, v in f.items())


def _siblings_text(c):
    if not c:
        return "one CPU: not measured"
    return (f"pure-Python work {c['alone_us']:.0f} µs alone, {c['other_cpu_busy_us']:.0f} µs with a Python process "
            f"busy on the other CPU ({c['slowdown']:.2f}×)")


def _canary_text(c):
    return (f"FIFO-99 1 kHz sleeper alone ({'FIFO' if c['fifo'] else 'no FIFO'}): late > 2 ms {c['stalls_over_2ms_per_s']:.1f}/s, "
            f"> 4 ms {c['stalls_over_4ms_per_s']:.1f}/s, max {c['max_stall_ms']:.0f} ms, {c['stalled_pct']:.1f} % of the time")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results.json"))
    a = ap.parse_args(argv)
    sm = a.smoke
    R = {}

    def graph_limit(seconds):
        """A graph stage's wall-clock limit (s): three times the run, plus start-up and the bag's analysis."""
        return seconds * 3 + 120

    print("bench: ANNR step, plant step ...", flush=True)
    stage(R, "annr_step", 300, bench_annr_step, 50 if sm else 20000)
    stage(R, "plant_step", 300, bench_plant_step, 20 if sm else 5000)
    stage(R, "plant_step_mujoco", 300, bench_plant_step, 20 if sm else 5000, "mujoco")
    stage(R, "auth_step", 300, bench_auth, 50 if sm else 20000)
    print("bench: batch 15 s ...", flush=True)
    stage(R, "batch_15s", 300, bench_batch, 0.1 if sm else 15.0, 1 if sm else 3)
    print("bench: lockstep DDS (events vs single executor) ...", flush=True)
    d = 0.2 if sm else 15.0
    stage(R, "lockstep_dds_15s", graph_limit(d), bench_dds, d, "events")
    if sm:                                  # the same code path as the stage above: not run twice in the smoke
        R["lockstep_dds_15s_single_executor"] = {"skipped": "smoke"}
    else:
        stage(R, "lockstep_dds_15s_single_executor", graph_limit(d), bench_dds, d, "single")
    print("bench: realtime 250 / 500 Hz ...", flush=True)
    d = 0.3 if sm else 60.0
    for key, rate, prio in (("realtime_250hz_60s", 250.0, 0), ("realtime_250hz_60s_fifo", 250.0, RT_PRIORITY),
                            ("realtime_500hz_60s", 500.0, 0), ("realtime_500hz_60s_fifo", 500.0, RT_PRIORITY)):
        if sm and (rate == 500.0 or prio):  # 250 Hz default and 1 kHz SCHED_FIFO run the same code paths
            R[key] = {"skipped": "smoke"}
            continue
        stage(R, key, graph_limit(d), bench_dds, d, "events", mode="realtime", rate=rate, realtime_priority=prio)
    print("bench: realtime tracking against lockstep ...", flush=True)
    if sm:                                  # the realtime 250 Hz stage's code path, five times
        R["realtime_tracking"] = {"skipped": "smoke"}
    else:
        stage(R, "realtime_tracking", 5 * graph_limit(15.0), bench_repeat, 5, bench_dds, 15.0, "events",
              mode="realtime")
    print("bench: realtime 1 kHz, SCHED_FIFO ...", flush=True)     # ros2_control's usual rate
    d = 0.3 if sm else 20.0
    stage(R, "realtime_1khz_20s_fifo", graph_limit(d), bench_dds, d, "events", mode="realtime", rate=1000.0,
          realtime_priority=RT_PRIORITY)
    print("bench: transport floor, CPU availability probe ...", flush=True)
    plant_us = R["plant_step"].get("median_us", 100.0)
    law_us = R["annr_step"].get("median_us", 35.0)
    smoke_floors = ("with_exchange_and_sink", "all_14_topics_sink_and_work") if sm else None   # one per code path
    stage(R, "transport_floor", 600, bench_floor, 100 if sm else 3750, 1 if sm else 3, plant_us, law_us, smoke_floors)
    stage(R, "cpu_availability", 120, canary.alone, 0.3 if sm else 20.0)
    stage(R, "cpu_siblings", 120, canary.siblings, 20 if sm else 300)
    print("bench: recorder ...", flush=True)
    stage(R, "recorder", 120, bench_recorder, 2000.0, 0.3 if sm else 10.0)
    print("bench: sweep ...", flush=True)
    stage(R, "sweep_100", 600, bench_sweep, 2 if sm else 100, 0.1 if sm else 15.0)
    lock = R["lockstep_dds_15s"]
    single = R["lockstep_dds_15s_single_executor"]

    def batch_over_dds():
        return ((lock["sim_loop_wall_s"] or 0) / max(R["batch_15s"]["median_s"], 1e-9)
                * (15.0 / (0.2 if sm else 15.0)) * ((0.1 if sm else 15.0) / 15.0))

    ref_us = quickest_work_us(R)
    rows = [
        row(R, ["annr_step"], "ANNR control step (core)", "≤ 60 µs median", lambda: (
            f"{R['annr_step']['median_us']:.1f} µs median, p99 {R['annr_step']['p99_us']:.1f} µs",
            R["annr_step"]["median_us"] <= 60)),
        row(R, ["plant_step"], "plant step (4 ms)", "≤ 400 µs median", lambda: (
            f"{R['plant_step']['median_us']:.0f} µs median, p99 {R['plant_step']['p99_us']:.0f} µs",
            R["plant_step"]["median_us"] <= 400)),
        row(R, ["plant_step_mujoco", "plant_step"], "  same, MuJoCo engine", "(comparison)", lambda: (
            f"{R['plant_step_mujoco']['median_us']:.0f} µs median, p99 {R['plant_step_mujoco']['p99_us']:.0f} µs: "
            f"{R['plant_step_mujoco']['median_us'] / R['plant_step']['median_us']:.1f}× the builtin's", None)),
        row(R, ["batch_15s"], "batch 15 s scenario", "≤ 1 s", lambda: (
            f"{R['batch_15s']['median_s']:.2f} s median", R["batch_15s"]["median_s"] <= 1.0)),
        row(R, ["lockstep_dds_15s"], "lockstep DDS 15 s, 4 procs (events)", "≤ 2.5 s", lambda: (
            f"{lock['sim_loop_wall_s'] or 0:.2f} s loop ({lock['steps_per_s'] or 0:.0f} steps/s); "
            f"{lock['wall_s']:.1f} s incl. start-up", (lock["sim_loop_wall_s"] or 1e9) <= 2.5)),
        row(R, ["lockstep_dds_15s_single_executor"], "  same, SingleThreadedExecutor", "(comparison)", lambda: (
            f"{single['sim_loop_wall_s'] or 0:.2f} s loop ({single['steps_per_s'] or 0:.0f} steps/s)", None)),
        row(R, ["transport_floor"], "  transport floor, same pattern, no work", "(bound)", lambda: (
            _floor_text(R["transport_floor"]), None)),
        row(R, ["lockstep_dds_15s", "transport_floor"], "  lockstep loop / 14-topic floor", "≤ 1.5×",
            lambda: _floor_ratio_row(R)[1:4:2]),
        row(R, ["lockstep_dds_15s", "batch_15s"], "  batch / DDS speed ratio", "(comparison)", lambda: (
            f"{batch_over_dds():.1f}×", None)),
        _rt_row("realtime 250 Hz 60 s", R["realtime_250hz_60s"], 99.9, reference_us=ref_us),
        _rt_row(f"  same, SCHED_FIFO {RT_PRIORITY}", R["realtime_250hz_60s_fifo"], 99.9, reference_us=ref_us),
        _rt_row("realtime 500 Hz 60 s", R["realtime_500hz_60s"], 99.0, reference_us=ref_us),
        _rt_row(f"  same, SCHED_FIFO {RT_PRIORITY}", R["realtime_500hz_60s_fifo"], 99.9, reference_us=ref_us),
        row(R, ["realtime_tracking", "lockstep_dds_15s"], "realtime 250 Hz tracking, 5 × 15 s",
            "≤ 2× lockstep ΔX, every run", lambda: _tracking_row(lock, R["realtime_tracking"])),
        _rt_row(f"realtime 1 kHz 20 s, SCHED_FIFO {RT_PRIORITY}", R["realtime_1khz_20s_fifo"], 99.0, sim_counters=True,
                reference_us=ref_us),
        row(R, ["cpu_availability"], "  CPU availability (host stalls)", "(machine)", lambda: (
            _canary_text(R["cpu_availability"]), None)),
        row(R, ["cpu_siblings"], "  CPU siblings (the other CPU busy)", "(machine)", lambda: (
            _siblings_text(R["cpu_siblings"]), None)),
        row(R, ["lockstep_dds_15s"], "summary of the 15 s bag", "< 2 s", lambda: (
            f"{lock['summary_s']:.2f} s (load + metrics, in-process)", lock["summary_s"] < 2.0)),
        row(R, ["recorder"], "recorder", "0 drops at ≥ 2000/s", lambda: (
            f"{R['recorder']['drops']} drops at {R['recorder']['offered_msgs_per_s']:.0f} msgs/s "
            f"({R['recorder']['sent']} sent)",
            R["recorder"]["drops"] == 0 and R["recorder"]["offered_msgs_per_s"] >= 1900)),
        row(R, ["sweep_100"], "100-run sweep, 2 cores", "< 120 s", lambda: (
            f"{R['sweep_100']['wall_s']:.1f} s ({R['sweep_100']['ok']}/{R['sweep_100']['runs']} ok)",
            R["sweep_100"]["wall_s"] < 120)),
        row(R, ["auth_step"], "run key per arm per step", "≤ 50 µs median (5 % of 1 kHz)", lambda: (
            f"{R['auth_step']['median_us']:.1f} µs median over building the messages unsigned "
            f"({R['auth_step']['plain_median_us']:.1f} µs), p99 {R['auth_step']['p99_us']:.1f} µs",
            R["auth_step"]["median_us"] <= 50)),
    ]
    print("\n| measure | result | target | met |\n|---|---|---|---|")
    for name, res, tgt, ok in rows:
        print(f"| {name} | {res} | {tgt} | {'' if ok is None else ('yes' if ok else 'NO')} |")
    R["_machine"] = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(), "python": sys.version.split()[0],
                     "platform": platform.platform(), "cpus": os.cpu_count(), "smoke": sm}
    R["_table"] = [{"measure": n, "result": r, "target": t, "met": ok} for n, r, t, ok in rows]
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    json.dump(R, open(a.out, "w"), indent=2, default=str)
    print(f"\nwrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
