#!/usr/bin/env python3
"""Compile the numba kernels once after a build (their cache lives next to the installed modules), so the first
`ros2 run` of the sim or a controller, and the first test, does not stall for the ~5-10 s of compilation."""
import time

import numpy as np


def main():
    t0 = time.perf_counter()
    from coop_annr_controller.factory import make_controller
    from coop_plant_sim.params import PlantParams
    from coop_plant_sim.plant import Plant
    plant = Plant(PlantParams())
    plant.step(np.zeros(3), np.zeros(3))
    q, qd = plant.joint_state(1)
    for variant in ("literal", "working", "learning"):
        c = make_controller(1, "annr", variant, psi=0.0)
        own = c.estimate(0, q, qd)
        c.step(0.0, q, qd, own, own)
    print(f"[bootstrap] numba kernels compiled/cached in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
