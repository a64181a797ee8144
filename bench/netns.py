#!/usr/bin/env python3
"""Every node on its own network host (issue #14), in one run on this machine: lockstep steps/s over netns/UDP
against one host (goal >= 0.7x), lockstep with 5 % loss on arm 2's link, and realtime 250 Hz in-time % on one host
and over netns with 0, 1, 5 and 20 % loss on arm 2's link (plus stale peer estimates and the tracking error).
Needs root (graph --hosts netns); without it, writes why and exits 0.

    python bench/netns.py [--smoke] [--out bench/netns.json]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def one(mode, duration, hosts=None, loss=0.0):
    from coop_bringup import graph
    from coop_analysis.metrics import load_bag, summarize
    with tempfile.TemporaryDirectory() as d:
        faults = [f"arm2:loss={loss}"] if loss else []
        bag, codes, wall = graph.run("annr", "", "circle", duration, "b", d, mode=mode, timeout=duration * 40 + 120,
                                     progress=False, hosts=hosts, faults=faults)
        run = load_bag(bag)
        s = summarize(run)
        tm = run.timing
        steps = max(int(tm.get("sim_steps") or 0), 1)
        stale = [int(m.group(1)) for n in ("controller_arm1", "controller_arm2")
                 for m in [re.search(r"older peer estimate (\d+)", open(f"{bag}.logs/{n}.log").read())] if m]
        return {"mode": mode, "hosts": hosts or "one", "loss_arm2": loss, "codes": codes, "wall_s": wall,
                "loop_wall_s": tm.get("wall_time"), "steps_per_s": tm.get("steps_per_second"),
                "in_time_pct": 100.0 * (1 - max(tm.get("missing_commands") or [0]) / steps),
                "late": tm.get("late_commands"), "missing": tm.get("missing_commands"), "holds": tm.get("holds"),
                "held_s": tm.get("held_time"), "stale_peer_steps": stale,
                "rms_dx_mm": (s["tracking"]["x"]["rms_window"] or float("nan")) * 1e3,
                "rms_dy_mm": (s["tracking"]["y"]["rms_window"] or float("nan")) * 1e3}


def link_down(duration, at=4.0, seconds=0.2):
    """Realtime over netns with one 0.2 s cut of arm 2's link: the tracking error before, during and after it
    (steps mapped to wall time by SimStatus.publish_wall_ns; 'during' = the cut plus 0.5 s)."""
    import numpy as np
    from coop_bringup import graph
    from coop_analysis.metrics import decode_bag, load_bag
    with tempfile.TemporaryDirectory() as d:
        bag, codes, _ = graph.run("annr", "", "circle", duration, "b", d, mode="realtime", timeout=duration * 40 + 120,
                                  progress=False, hosts="netns", faults=[f"arm2:down={seconds}@{at:g}"])
        net = json.load(open(f"{bag}.logs/network.json"))
        cut = [f["wall_ns"] for f in net["faults"] if f["fault"] in ("down", "up")]
        wall = {int(m.step): m.publish_wall_ns for _, m in decode_bag(bag, ["/sim/status"])["/sim/status"]}
        run = load_bag(bag)
        steps = np.round(run.t / run.period).astype(int)
        w = np.array([wall.get(int(k), 0) for k in steps])
        err = np.linalg.norm((run.pose - run.xd)[:, :2], axis=1) * 1e3
        phases = {"before": (w >= 0) & (run.t >= 2.0) & (w < cut[0]),
                  "during": (w >= cut[0]) & (w < cut[-1] + 500_000_000), "after": w >= cut[-1] + 500_000_000}
        return {"codes": codes, "cut_s": (cut[-1] - cut[0]) * 1e-9 if len(cut) == 2 else None,
                "holds": run.timing.get("holds"),
                **{f"err_{k}_rms_mm": float(np.sqrt(np.mean(err[m] ** 2))) if m.any() else None
                   for k, m in phases.items()},
                **{f"err_{k}_max_mm": float(err[m].max()) if m.any() else None for k, m in phases.items()}}


def measure(smoke=False):
    from coop_bringup import netns
    why = netns.unavailable_reason()
    if why:
        return {"unavailable": why}
    ld, rd = (0.3, 0.5) if smoke else (10.0, 20.0)
    R = {"lockstep_one_host": one("lockstep", ld), "lockstep_netns": one("lockstep", ld, "netns"),
         "lockstep_netns_loss5": one("lockstep", ld, "netns", 0.05), "realtime_one_host": one("realtime", rd)}
    for p in (0.0, 0.01, 0.05, 0.20):
        R[f"realtime_netns_loss{int(p * 100)}"] = one("realtime", rd, "netns", p)
    R["link_down_0p2s"] = link_down(2.0 if smoke else 10.0, at=1.0 if smoke else 4.0)
    R["lockstep_netns_over_one_host"] = R["lockstep_netns"]["steps_per_s"] / R["lockstep_one_host"]["steps_per_s"]
    R["lockstep_loss5_over_no_loss"] = R["lockstep_netns_loss5"]["steps_per_s"] / R["lockstep_netns"]["steps_per_s"]
    R["goal_netns_ge_0p7_one_host"] = R["lockstep_netns_over_one_host"] >= 0.7
    return R


def table(R) -> str:
    if "unavailable" in R:
        return f"netns bench not run: {R['unavailable']}"
    rows = ["| run | steps/s | in time % | late per arm | holds (held s) | stale peer steps | ΔX rms (mm) |",
            "|---|---|---|---|---|---|---|"]
    for k, v in R.items():
        if isinstance(v, dict) and "steps_per_s" in v:
            rows.append(f"| {k} | {v['steps_per_s'] or 0:.0f} | {v['in_time_pct']:.1f} | {v['late']} | "
                        f"{v['holds']} ({v['held_s'] or 0:.2f}) | {v['stale_peer_steps']} | {v['rms_dx_mm']:.3f} |")
    rows.append(f"\nlockstep netns / one host: {R['lockstep_netns_over_one_host']:.2f}x (goal >= 0.7x: "
                f"{'met' if R['goal_netns_ge_0p7_one_host'] else 'NOT met'}); 5 % loss / no loss: "
                f"{R['lockstep_loss5_over_no_loss']:.2f}x")
    d = R["link_down_0p2s"]
    f = lambda v: "n/a" if v is None else f"{v:.2f}"   # noqa: E731
    rows.append(f"0.2 s cut of arm 2's link (realtime, netns): |error| rms before {f(d['err_before_rms_mm'])} mm, "
                f"during (cut + 0.5 s) {f(d['err_during_rms_mm'])} mm (max {f(d['err_during_max_mm'])}), after "
                f"{f(d['err_after_rms_mm'])} mm; holds {d['holds']}")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "netns.json"))
    a = ap.parse_args(argv)
    R = measure(a.smoke)
    print(table(R))
    R["_date"], R["_table"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), table(R)
    json.dump(R, open(a.out, "w"), indent=2, default=str)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
