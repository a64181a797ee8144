#!/usr/bin/env python3
"""What the 3D-view frames cost the lockstep graph (issue #16: at most 10 %; bench/viz_rate.json): the same 15 s
lockstep run (sim, 2 controllers, recorder) with /tf at the default 50 Hz of sim time and with viz_rate 0,
interleaved `--pairs` times in one run; steps/s from each bag's own timing.

  python bench/viz_rate.py [--pairs 3]
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    from coop_bringup import graph
    from coop_analysis.metrics import load_bag, summarize
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "viz_rate.json"))
    a = ap.parse_args()
    rates = {"viz_50hz": [], "viz_off": []}
    with tempfile.TemporaryDirectory() as d:
        for i in range(a.pairs):
            for name, args in (("viz_50hz", []), ("viz_off", ["-p", "viz_rate:=0.0"])):
                bag, codes, _ = graph.run(name=f"{name}_{i}", bag_root=d, timeout=300, progress=False,
                                          extra_sim_args=args, extra_ctrl_args=args)
                rates[name].append(summarize(load_bag(bag))["timing"]["steps_per_second"])
                print(f"bench: {name} #{i}: {rates[name][-1]:.0f} steps/s", flush=True)
    med = {k: float(np.median(v)) for k, v in rates.items()}
    R = {"steps_per_s": rates, "median": med, "slowdown": 1.0 - med["viz_50hz"] / med["viz_off"],
         "target": "lockstep speed drops by at most 10 %",
         "_machine": {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count(),
                      "loadavg": os.getloadavg()}}
    R["met"] = R["slowdown"] <= 0.10
    json.dump(R, open(a.out, "w"), indent=2)
    print(json.dumps(R, indent=1))


if __name__ == "__main__":
    main()
