#!/usr/bin/env python3
"""Controller step time with the issue #15 options (bench/beyond.json): ANNR working (the paper's network) against
learning (729-node network) and learning + object sensor (a sample every 5 steps, the Kalman update at 50 Hz), one
arm's estimate + law per step on the core, interleaved in the same run so the ratios are fair on a noisy host.

  python bench/beyond.py [--steps 20000]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    from coop_annr_controller.factory import make_controller
    from coop_plant_sim.params import PlantParams
    from coop_plant_sim.plant import Plant
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "beyond.json"))
    a = ap.parse_args()
    pl = Plant(PlantParams())
    (q1, qd1), (q2, qd2) = pl.joint_state(1), pl.joint_state(2)
    cases = {"working": ("working", None), "learning": ("learning", None), "learning_sensor": ("learning", {})}
    ctrl = {n: (make_controller(1, "annr", v, psi=0.0, sensor=s), make_controller(2, "annr", v, psi=math.pi))
            for n, (v, s) in cases.items()}
    times = {n: [] for n in cases}
    rng = np.random.default_rng(0)
    for k in range(a.steps):
        for n, (c1, c2) in ctrl.items():
            peer = c2.estimate(max(k - 1, 0), q2, qd2)
            if c1.sensor is not None and k % 5 == 0:
                c1.sensor.put(k, np.array([0.2, 0.8, 0.0]) + rng.normal(size=3) * 1e-3, np.eye(3) * 1e-6)
            t0 = time.perf_counter()
            own = c1.estimate(k, q1, qd1)
            c1.step(k / 250.0, q1, qd1, own, peer)
            times[n].append(time.perf_counter() - t0)
    R = {n: {"median_us": float(np.percentile(t, 50) * 1e6), "p99_us": float(np.percentile(t, 99) * 1e6)}
         for n, t in times.items()}
    R["learning_sensor"]["kalman_updates"] = ctrl["learning_sensor"][0].sensor.counters()
    R["ratio_learning_sensor_to_working"] = R["learning_sensor"]["median_us"] / R["working"]["median_us"]
    R["target"] = "learning + sensor <= 60 us median"
    R["met"] = R["learning_sensor"]["median_us"] <= 60.0
    R["_machine"] = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count(),
                     "loadavg": os.getloadavg(), "steps": a.steps}
    json.dump(R, open(a.out, "w"), indent=2, default=str)
    print(json.dumps(R, indent=1, default=str))


if __name__ == "__main__":
    main()
