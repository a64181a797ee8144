#!/usr/bin/env python3
"""How the cost grows with the number of arms (issue #13), all in one run on this machine:
lockstep DDS steps/s of the real graph (N + 2 processes, recorder on) and batch runs/s, for N = 2, 3, 4, 6 on the
ring (and N = 6 on the complete graph: the same arms, more edges). Messages per step grow with the edges: each arm
publishes 3 messages a step (command, estimate, status) and the sim 2 per arm plus 4; an estimate is read by every
neighbour. Goal: N = 4 on the ring >= 0.5x the N = 2 steps/s.

    python bench/n_arms.py [--smoke] [--out bench/n_arms.json]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = [(2, "complete"), (3, "ring"), (4, "ring"), (6, "ring"), (6, "complete")]


def dds(n, topo, duration):
    from coop_bringup import graph
    from coop_analysis.metrics import load_bag
    from coop_common import contract as C
    from coop_common.topology import edges
    with tempfile.TemporaryDirectory() as d:
        bag, codes, wall = graph.run("annr", "", "circle", duration, "bench", d, timeout=duration * 40 + 120,
                                     progress=False, arms=n, topology=topo)
        run = load_bag(bag)
        counts = run.timing.get("messages", {})
        steps = int(run.timing.get("sim_steps") or 0) + 1
        # every step on a topic; 3D views (viz_rate, latched) and /diagnostics, /parameter_events are not per step
        full = {t: v for t, v in counts.items() if v >= steps and not C.is_view_topic(t) and t not in C.SIDE_TOPIC_TYPES}
        return {"arms": n, "topology": topo, "edges": len(edges(n, topo)), "codes": codes, "wall_s": wall,
                "steps_per_s": run.timing.get("steps_per_second"), "sim_loop_wall_s": run.timing.get("wall_time"),
                "bag_messages_per_step": sum(counts.values()) / max(steps, 1),
                "per_step_topics": len(full),   # 5 N + 4
                "duplicates_or_resends": sum(v - steps for v in full.values()),
                "lost": sum((run.timing.get("lost_messages") or {}).values())}


def dds_unrecorded(n, topo, duration):
    """The loop alone, no recorder (and so no flow control): steps/s from the sim's 'done' line."""
    import re
    from coop_bringup import graph
    with tempfile.TemporaryDirectory() as d:
        _, codes, _ = graph.run("annr", "", "circle", duration, "bench", d, record=False, timeout=duration * 40 + 120,
                                progress=False, arms=n, topology=topo)
        m = re.search(r"done: (\d+) steps in ([\d.]+) s wall", open(os.path.join(d, "bench.logs", "sim.log")).read())
        return {"codes": codes, "steps_per_s": int(m.group(1)) / float(m.group(2)) if m else None}


def batch(n, topo, duration, repeats):
    from coop_batch.batch import Scenario, run
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(Scenario(arms=n, topology=topo, duration=duration), record=False)
        walls.append(time.perf_counter() - t0)
    walls.sort()
    return {"median_s": walls[len(walls) // 2], "runs_per_s": 1.0 / walls[len(walls) // 2], "repeats": repeats}


def measure(smoke=False):
    dur, bdur, reps = (0.2, 0.1, 1) if smoke else (10.0, 15.0, 3)
    out = {"duration_s": dur, "batch_duration_s": bdur, "cases": []}
    for n, topo in (CASES[:1] + CASES[2:3] if smoke else CASES):      # smoke: N = 2 and the N = 4 ring only
        print(f"bench n_arms: N = {n}, {topo} ...", flush=True)
        unrecorded = {"skipped": "smoke", "steps_per_s": None} if smoke else dds_unrecorded(n, topo, dur)
        out["cases"].append({**dds(n, topo, dur), "unrecorded": unrecorded,   # (the smoke: the same graph as the
                             "batch": batch(n, topo, bdur, reps)})           # recorded one, without its recorder)
    base = out["cases"][0]
    for c in out["cases"]:
        c["dds_ratio_to_n2"] = (c["steps_per_s"] or 0) / max(base["steps_per_s"] or 1e-9, 1e-9)
        c["unrecorded_ratio_to_n2"] = (c["unrecorded"]["steps_per_s"] or 0) / max(
            base["unrecorded"]["steps_per_s"] or 1e-9, 1e-9)
        c["recorded_msgs_per_s"] = (c["steps_per_s"] or 0) * c["bag_messages_per_step"]
        c["batch_ratio_to_n2"] = c["batch"]["runs_per_s"] / base["batch"]["runs_per_s"]
    ring4 = next(c for c in out["cases"] if c["arms"] == 4 and c["topology"] == "ring")
    out["goal_n4_ring_ge_half_n2"] = ring4["dds_ratio_to_n2"] >= 0.5
    out["goal_n4_ring_ge_half_n2_unrecorded"] = ring4["unrecorded_ratio_to_n2"] >= 0.5
    return out


def table(R) -> str:
    rows = ["| N | graph | edges | DDS steps/s, recorded | × N = 2 | recorder msgs/s | DDS steps/s, no recorder | "
            "× N = 2 | bag msgs/step | lost | batch 15 s (s) | batch × N = 2 |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in R["cases"]:
        rows.append(f"| {c['arms']} | {c['topology']} | {c['edges']} | {c['steps_per_s'] or 0:.0f} | "
                    f"{c['dds_ratio_to_n2']:.2f} | {c['recorded_msgs_per_s']:.0f} | "
                    f"{c['unrecorded']['steps_per_s'] or 0:.0f} | {c['unrecorded_ratio_to_n2']:.2f} | "
                    f"{c['bag_messages_per_step']:.1f} | {c['lost']} | "
                    f"{c['batch']['median_s']:.2f} | {c['batch_ratio_to_n2']:.2f} |")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "n_arms.json"))
    a = ap.parse_args(argv)
    R = measure(a.smoke)
    print(table(R))
    print(f"goal N = 4 ring >= 0.5x N = 2: recorded {'met' if R['goal_n4_ring_ge_half_n2'] else 'NOT met'}, "
          f"without the recorder {'met' if R['goal_n4_ring_ge_half_n2_unrecorded'] else 'NOT met'}")
    R["_date"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    R["_table"] = table(R)
    json.dump(R, open(a.out, "w"), indent=2, default=str)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
