#!/usr/bin/env python3
"""Sweep engines (issue #17; bench/sweep_engines.json), in one run: the same N-run sweep (15 s ANNR runs, random
base errors) on the local pool (2 processes), on dask-local:2 and on dask-local:1. Reports runs/s, the overhead
per run against the pool, and the scaling from 1 to 2 Dask workers (goal on 2 cores: >= 1.7x).

  python bench/sweep_engines.py [--runs 200]
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    from coop_batch.sweeps import sweep
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--duration", type=float, default=15.0)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "sweep_engines.json"))
    a = ap.parse_args()
    R, metrics = {}, {}
    with tempfile.TemporaryDirectory() as d:
        for engine in ("local", "dask-local:2", "dask-local:1"):
            print(f"bench: {a.runs} runs on {engine} ...", flush=True)
            t0 = time.perf_counter()
            rows, _, _ = sweep(a.runs, 0.03, "annr", "", "circle", a.duration, 2, 1, os.path.join(d, engine.replace(":", "_")),
                               progress=False, scheduler=engine)
            wall = time.perf_counter() - t0
            run_wall = sum(r.get("wall_s") or 0.0 for r in rows)
            R[engine] = {"wall_s": wall, "runs_per_s": a.runs / wall, "ok": sum(r["status"] == "ok" for r in rows),
                         "mean_run_s_inside_workers": run_wall / max(len(rows), 1)}
            metrics[engine] = [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
    R["identical_metrics"] = metrics["local"] == metrics["dask-local:2"] == metrics["dask-local:1"]
    R["dask2_overhead_per_run_s"] = (R["dask-local:2"]["wall_s"] - R["local"]["wall_s"]) / a.runs
    R["dask_scaling_1_to_2"] = R["dask-local:1"]["wall_s"] / R["dask-local:2"]["wall_s"]
    R["goal"] = "dask scaling 1 -> 2 workers >= 1.7x on 2 cores"
    R["_machine"] = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count(),
                     "loadavg": os.getloadavg(), "runs": a.runs, "duration_s": a.duration}
    json.dump(R, open(a.out, "w"), indent=2)
    print(json.dumps(R, indent=1))


if __name__ == "__main__":
    main()
