#!/usr/bin/env python3
"""make soak: long realtime runs beside CPU-bound load; writes bench/soak.json (about an hour).

  python bench/soak.py                       # 6 x 5 min at 250 Hz beside 2 busy loops, the same 6 with the sim and
                                             # the controllers at SCHED_FIFO 50, then one 30 min run
  python bench/soak.py --runs 2 --fifo-runs 0 --minutes 1 --long-minutes 0     # a short version

Per run: did the plant diverge (sim exit 3, or a non-finite pose), ΔX / ΔR rms over the run after 2 s, the share of
steps integrated with both arms' fresh commands (from the sim's own counters), the safe holds engaged, and the
resident memory of every node, sampled every 10 s (growth per minute by a least-squares line).
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NODES = {"sim": "coop_plant_sim/sim", "controller_arm1": "__ns:=/arm1", "controller_arm2": "__ns:=/arm2",
         "recorder": "coop_recorder/recorder"}


def _rss_mb(pid):
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def _find(name_part):
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmd = open(f"/proc/{pid}/cmdline", "rb").read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if os.path.join(ROOT, "install") in cmd and name_part in cmd and int(pid) != os.getpid():   # this checkout's
            return int(pid)
    return None


class MemorySampler(threading.Thread):
    def __init__(self, period=10.0):
        super().__init__(daemon=True)
        self.period, self.samples, self.stop = period, {n: [] for n in NODES}, threading.Event()

    def run(self):
        t0 = time.monotonic()
        while not self.stop.wait(self.period):
            for n, part in NODES.items():
                pid = _find(part)
                mb = _rss_mb(pid) if pid else None
                if mb is not None:
                    self.samples[n].append((time.monotonic() - t0, mb))

    def growth(self):
        out = {}
        for n, s in self.samples.items():
            if len(s) >= 3:
                t, m = np.array(s).T
                out[n] = {"mb_per_min": float(np.polyfit(t / 60.0, m, 1)[0]), "first_mb": float(m[0]),
                          "last_mb": float(m[-1]), "samples": len(s)}
        return out


def one_run(minutes, name, root, realtime_priority=0):
    """Only the topics the verdict needs are decoded (a 5 min bag holds 1.2 M messages; decoding them all beside
    the busy loops took longer than the run)."""
    from coop_bringup import graph
    from coop_recorder.bagio import read_raw
    from rclpy.serialization import deserialize_message
    from coop_msgs.msg import ControllerStatus, RunState, SimStatus
    mem = MemorySampler()
    mem.start()
    bag, codes, wall = graph.run("annr", "", "circle", minutes * 60.0, name, root, mode="realtime", rate=250.0,
                                 record=True, timeout=minutes * 60.0 * 3 + 120, progress=False,
                                 realtime_priority=realtime_priority)
    mem.stop.set()
    last, holds, prev, held = None, 0, False, 0.0
    pose, xd = {}, {}
    for topic, _, _, data in read_raw(bag):
        if topic == "/sim/status":
            st = deserialize_message(data, SimStatus)
            holds += bool(st.watchdog_hold[0]) and not prev
            prev = bool(st.watchdog_hold[0])
            last = st if last is None or st.step > last.step else last
            pose[int(st.step)] = np.array(st.object_twist[:3])
        elif topic == "/arm1/status":
            m = deserialize_message(data, ControllerStatus)
            xd[int(m.step)] = np.array(m.x_desired)              # the re-timed x_d (frozen in holds)
        elif topic == "/sim/run_state":
            held = max(held, deserialize_message(data, RunState).held_time)
    ks = [k for k in sorted(set(pose) & set(xd)) if k >= 500]     # after 2 s at 250 Hz
    err = np.array([pose[k] - xd[k] for k in ks]).reshape(-1, 3)
    finite = bool(all(np.all(np.isfinite(v)) for v in pose.values()))
    m = np.ones(len(err), bool)
    out = {"minutes": minutes, "realtime_priority": realtime_priority, "codes": codes, "wall_s": wall, "diverged": codes.get("sim") == 3 or not finite,
           "dx_rms_mm": float(np.sqrt(np.mean(err[:, 0] ** 2)) * 1e3) if m.any() else None,
           "dR_rms_mrad": float(np.sqrt(np.mean(err[:, 2] ** 2)) * 1e3) if m.any() else None,
           "holds": int(holds), "held_time_s": float(held), "memory": mem.growth()}
    if last is not None:
        steps = max(int(last.step), 1)
        miss = [int(v) for v in last.missing_commands]
        out.update(sim_steps=steps, missing_per_arm=miss, late_per_arm=[int(v) for v in last.late_commands],
                   saturated_per_arm=[int(v) for v in last.saturated_commands],
                   in_time_pct_bounds=[100.0 * (1 - sum(miss) / steps), 100.0 * (1 - max(miss) / steps)])
    log = os.path.join(bag + ".logs", "sim.log")
    out["sim_done_line"] = next((ln.strip() for ln in open(log) if "done:" in ln), None) if os.path.exists(log) else None
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--long-minutes", type=float, default=30.0)
    ap.add_argument("--hogs", type=int, default=2, help="CPU-bound processes beside every run")
    ap.add_argument("--fifo-runs", type=int, default=None, help="runs with --realtime-priority (default: --runs)")
    ap.add_argument("--realtime-priority", type=int, default=50, help="SCHED_FIFO priority of those runs")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "soak.json"))
    a = ap.parse_args(argv)
    hogs = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(a.hogs)]
    fifo_runs = a.runs if a.fifo_runs is None else a.fifo_runs
    R = {"loaded": [], "loaded_fifo": [], "long": None}
    try:
        with tempfile.TemporaryDirectory() as d:
            for i in range(a.runs):
                print(f"soak: run {i + 1}/{a.runs}, {a.minutes} min beside {a.hogs} busy loops ...", flush=True)
                R["loaded"].append(one_run(a.minutes, f"soak{i}", d))
                _write(R, a)                                    # after every run: a cut-short soak keeps its runs
                print("  ", {k: R["loaded"][-1].get(k) for k in ("diverged", "dx_rms_mm", "holds", "in_time_pct_bounds")},
                      flush=True)
            for i in range(fifo_runs):
                print(f"soak: SCHED_FIFO {a.realtime_priority} run {i + 1}/{fifo_runs}, {a.minutes} min beside "
                      f"{a.hogs} busy loops ...", flush=True)
                R["loaded_fifo"].append(one_run(a.minutes, f"soak_fifo{i}", d, a.realtime_priority))
                _write(R, a)
                print("  ", {k: R["loaded_fifo"][-1].get(k) for k in ("diverged", "dx_rms_mm", "holds",
                                                                       "in_time_pct_bounds")}, flush=True)
            if a.long_minutes > 0:
                for h in hogs:
                    h.kill()
                hogs = []
                print(f"soak: one {a.long_minutes} min run ...", flush=True)
                R["long"] = one_run(a.long_minutes, "soak_long", d)
    finally:
        for h in hogs:
            h.kill()
    _write(R, a)
    print(json.dumps(R["verdict"], indent=1))
    print(f"wrote {a.out}")
    return 0


def _write(R, a):
    runs = R["loaded"]
    fifo = R["loaded_fifo"]
    R["verdict"] = {"divergences": sum(r["diverged"] for r in runs + fifo) + bool(R["long"] and R["long"]["diverged"]),
                    "dx_rms_mm": [r["dx_rms_mm"] for r in runs], "dR_rms_mrad": [r["dR_rms_mrad"] for r in runs],
                    "in_time_pct_bounds": [r.get("in_time_pct_bounds") for r in runs],
                    "held_time_s": [r["held_time_s"] for r in runs],
                    "fifo": {"dx_rms_mm": [r["dx_rms_mm"] for r in fifo], "holds": [r["holds"] for r in fifo],
                             "held_time_s": [r["held_time_s"] for r in fifo],
                             "in_time_pct_bounds": [r.get("in_time_pct_bounds") for r in fifo]}}
    R["_machine"] = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(), "cpus": os.cpu_count(),
                     "args": vars(a)}
    json.dump(R, open(a.out, "w"), indent=2, default=str)


if __name__ == "__main__":
    sys.exit(main())
