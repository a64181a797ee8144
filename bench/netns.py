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
    from coop_analysis import graph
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


def measure(smoke=False):
    from coop_analysis import netns
    why = netns.unavailable_reason()
    if why:
        return {"unavailable": why}
    ld, rd = (0.3, 0.5) if smoke else (10.0, 20.0)
    R = {"lockstep_one_host": one("lockstep", ld), "lockstep_netns": one("lockstep", ld, "netns"),
         "lockstep_netns_loss5": one("lockstep", ld, "netns", 0.05), "realtime_one_host": one("realtime", rd)}
    for p in (0.0, 0.01, 0.05, 0.20):
        R[f"realtime_netns_loss{int(p * 100)}"] = one("realtime", rd, "netns", p)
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
        if isinstance(v, dict):
            rows.append(f"| {k} | {v['steps_per_s'] or 0:.0f} | {v['in_time_pct']:.1f} | {v['late']} | "
                        f"{v['holds']} ({v['held_s'] or 0:.2f}) | {v['stale_peer_steps']} | {v['rms_dx_mm']:.3f} |")
    rows.append(f"\nlockstep netns / one host: {R['lockstep_netns_over_one_host']:.2f}x (goal >= 0.7x: "
                f"{'met' if R['goal_netns_ge_0p7_one_host'] else 'NOT met'}); 5 % loss / no loss: "
                f"{R['lockstep_loss5_over_no_loss']:.2f}x")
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
