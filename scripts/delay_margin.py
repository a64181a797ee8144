#!/usr/bin/env python3
"""Delay margin of each law on this plant: at what constant extra command delay (in control periods) does the
closed loop go unstable? (issue 11; docs/control.md, "Late commands")

  scripts/with_env.sh python scripts/delay_margin.py [--duration 5] [--max-delay 8] [--rate 250] [--delays 0 4 8]

Two views: the linearised sampled-data loop of the joint PID (Eq. 39) and of the safe-hold PD
(coop_plant_sim.linear, exact ZOH, spectral radius), and the nonlinear batch runner (all three laws on the
coupled plant, the command of step k applied at step k + d). A nonlinear run counts as unstable when it diverges,
saturates a drive, or more than doubles its undelayed disc error (+ 5 mm).

The burst margin (`--gaps`): no extra delay, but once a second the commands of B steps in a row are lost and the
plant keeps applying the last one (what a realtime sim does over missing commands), B = each of --gaps.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from coop_batch.batch import Scenario, run
from coop_common import defaults as D
from coop_plant_sim.linear import pid_spectral_radius
from coop_plant_sim.params import PlantParams
from coop_plant_sim.plant import Plant
from coop_plant_sim.stepper import SPECS


def nonlinear(law, variant, d, duration, base_err=None, gap=0, t0=0.0, rate_hz=D.RATE_HZ):
    """(outcome, max disc error from t0 on, saturated drives)."""
    gaps = (int(rate_hz), gap) if gap else ()
    sc = Scenario(law=law, variant=variant, duration=duration, command_delay=d, command_gaps=gaps, rate_hz=rate_hz)
    plant, _, rec = run(sc)
    n = rec.steps
    after = rec.t >= t0
    err = float(np.abs(rec.pose[after, :2] - rec.xd[after, :2]).max()) if after.any() else float("inf")
    if n < int(round(duration * sc.rate_hz)):
        return "diverged", err, plant.saturated
    if sum(plant.saturated):
        return "saturated", err, plant.saturated
    worse = base_err is not None and err > 2 * base_err + 5e-3      # twice the undelayed error, plus 5 mm
    return ("unstable" if worse else "stable"), err, plant.saturated


def gap_run(law, variant, duration, gap, rate_hz=D.RATE_HZ):
    """The disc's pose per step with a once-a-second gap of `gap` lost commands (0: none)."""
    gaps = (int(rate_hz), gap) if gap else ()
    _, _, rec = run(Scenario(law=law, variant=variant, duration=duration, command_gaps=gaps, rate_hz=rate_hz))
    return rec.pose


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--max-delay", type=int, default=8)
    ap.add_argument("--rate", type=float, default=D.RATE_HZ, help="control rate (Hz); the delays are in its periods")
    ap.add_argument("--delays", type=int, nargs="*", default=None,
                    help="the extra delays to try (periods); default 0 .. --max-delay")
    ap.add_argument("--gaps", type=int, nargs="*", default=[],
                    help="burst margin: lengths (steps) of a once-a-second gap of lost commands")
    a = ap.parse_args(argv)
    delays = list(range(a.max_delay + 1)) if a.delays is None else sorted(set([0, *a.delays]))
    period_ms = 1e3 / a.rate
    plant = Plant(PlantParams(friction_on=False, disturbance_on=False))
    hold = {s.name: np.array(s.default * 2, float).reshape(6, 1) for s in SPECS if s.name.startswith("hold_")}
    head = " | ".join(f"{d} ({d * period_ms:g} ms)" for d in delays)
    print(f"## Linearised loop, {a.rate:g} Hz (spectral radius; >= 1 is unstable)\n")
    print(f"| extra delay (periods) | {head} |")
    print("|---" * (len(delays) + 1) + "|")
    for name, g in (("joint PID (Eq. 39)", {}), ("safe hold PD", dict(kp=hold["hold_stiffness"], ki=0.0,
                                                                         kd=hold["hold_damping"]))):
        rho = [pid_spectral_radius(plant, delay=d, rate_hz=a.rate, **g) for d in delays]
        print(f"| {name} | " + " | ".join(f"{r:.4f}" for r in rho) + " |")
    print(f"\n## Nonlinear batch, circle, {a.duration:g} s at {a.rate:g} Hz (max disc error [mm], outcome)\n")
    print(f"| law | {head} | margin |")
    print("|---" * (len(delays) + 2) + "|")
    for law, variant in (("annr", "working"), ("pid", ""), ("erc", "")):
        cells, margin, base = [], None, None
        for d in delays:
            out, err, _ = nonlinear(law, variant, d, a.duration, base, rate_hz=a.rate)
            base = err if d == 0 else base
            cells.append(f"{err * 1e3:.3g} {out}" if np.isfinite(err) else out)
            if out != "stable" and margin is None:
                margin = d
        print(f"| {law}{'/' + variant if variant else ''} | " + " | ".join(cells) +
              f" | {'> ' + str(delays[-1]) if margin is None else margin} |", flush=True)
    if a.gaps:
        print(f"\n## Nonlinear batch, circle, {a.duration:g} s, a gap of B lost commands once a second from 1 s "
              "(the disc's largest deviation from the gap-free run [mm], and the outcome)\n")
        print("| law | " + " | ".join(f"B = {g}" for g in a.gaps) + " | first failing B |")
        print("|---" * (len(a.gaps) + 2) + "|")
        for law, variant in (("annr", "working"), ("pid", ""), ("erc", "")):
            _, base, _ = nonlinear(law, variant, 0, a.duration, t0=1.0, rate_hz=a.rate)
            ref = gap_run(law, variant, a.duration, 0, a.rate)
            cells, first = [], None
            for g in a.gaps:
                out, _, _ = nonlinear(law, variant, 0, a.duration, base, gap=g, t0=1.0, rate_hz=a.rate)
                pose = gap_run(law, variant, a.duration, g, a.rate)
                n = min(len(pose), len(ref))
                dev = float(np.abs(pose[:n, :2] - ref[:n, :2]).max())
                cells.append(f"{dev * 1e3:.3g} {out}")
                if out != "stable" and first is None:
                    first = g
            print(f"| {law}{'/' + variant if variant else ''} | " + " | ".join(cells) +
                  f" | {'none' if first is None else first} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
