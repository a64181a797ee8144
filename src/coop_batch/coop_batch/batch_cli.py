"""batch: run scenarios in-process (same cores as the nodes, no DDS), optionally writing bags, and sweeps.

  batch run   --law annr --trajectory circle [--duration 15] [--arms N --topology ring] [--bag bags/NAME]
              [--set KEY=JSON ...] [--set-at STEP:[armN.]gains.NAME=JSON ...]
  batch sweep --runs 100 --base-error 0.03 [--law annr] [--workers 2] --out bench/out/sweep
  batch sweep --spec sweep.yaml --scheduler dask-local:2 | tcp://HOST:8786 --out bags/sweep   (coop_batch.sweeps)
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

from coop_analysis.cli import summary_text
from coop_analysis.metrics import summarize
from coop_annr_controller import trajectory
from coop_common.contract import Exit

from .batch import Scenario, diverged, run
from .batch_bag import write_bag
from .overrides import BadInput, parse_set_at, parse_sets
from .sweeps import sweep

MAX_DURATION_S = 1e5          # a batch run keeps its whole record in memory: about 28 h of sim time at 250 Hz


def main(argv=None):
    ap = argparse.ArgumentParser(prog="batch", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("run", help="one scenario in-process")
    p.add_argument("--law", default="annr")
    p.add_argument("--variant", default="")
    p.add_argument("--trajectory", default="circle")
    p.add_argument("--duration", type=float, default=15.0)
    p.add_argument("--arms", type=int, default=2, help="N arms, 2..6 (layouts: coop_common.defaults)")
    p.add_argument("--topology", default="complete", help="complete | ring | line | an edge list '1-2,2-3'")
    p.add_argument("--object-sensor", action="store_true", help="simulate the object tracker (/object/pose_measured); "
                   "ANNR calibrates its absolute base from it (docs/control.md D8)")
    p.add_argument("--no-calibration", action="store_true", help="with --object-sensor: record it only")
    p.add_argument("--bag", default=None, help="write a bag directory here (must not exist)")
    p.add_argument("--set", action="append", help="override: KEY=JSON, e.g. gains.kappa=0.1 or plant.object_mass=3")
    p.add_argument("--set-at", action="append", metavar="STEP:[armN.]gains.NAME=JSON",
                   help="a run-time gain change at state STEP (every arm, or arm N), as a SetParameters call on a "
                   "running controller: e.g. 500:gains.kappa=0.1 (the controller logs the step it applied one at)")
    p.add_argument("--json", action="store_true")
    p = sub.add_parser("sweep", help="random base-error sweep across processes")
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--base-error", type=float, default=0.03, help="max |error| per axis of each believed base (m)")
    p.add_argument("--law", default="annr")
    p.add_argument("--variant", default="")
    p.add_argument("--trajectory", default="circle")
    p.add_argument("--duration", type=float, default=15.0)
    p.add_argument("--workers", type=int, default=os.cpu_count() or 2, help="local: pool size")
    p.add_argument("--scheduler", default="local", help="local | dask-local:N | tcp://HOST:PORT (a Dask scheduler)")
    p.add_argument("--spec", default=None, help="a YAML sweep spec (grids, random draws, seeds; coop_batch.sweeps); "
                   "replaces --runs/--base-error/--law/...")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default="bags/sweep")
    a = ap.parse_args(argv)
    try:
        return _main(a)
    except (BadInput, ValueError, KeyError, TypeError) as exc:      # bad input: one line, never a traceback
        print(f"batch: error: {exc}", file=sys.stderr)
        return Exit.BAD_INPUT


def _main(a):
    if a.cmd == "run":
        if not (math.isfinite(a.duration) and 0 < a.duration <= MAX_DURATION_S):
            raise BadInput(f"--duration {a.duration}: expected 0 < duration <= {MAX_DURATION_S:g} s")
        if a.bag and os.path.exists(a.bag):
            raise BadInput(f"--bag {a.bag}: it exists; refusing to overwrite it (choose another path)")
        sc = parse_sets(Scenario(law=a.law, variant=a.variant, trajectory=trajectory.parse(a.trajectory),
                                 duration=a.duration, arms=a.arms,
                             topology=a.topology, object_sensor={} if a.object_sensor else None,
                             calibration={} if a.object_sensor and a.law == "annr" and not a.no_calibration else None),
                    a.set)
        sc = parse_set_at(sc, a.set_at)
        t0 = time.perf_counter()
        _, _, rec = run(sc)
        wall = time.perf_counter() - t0
        s = summarize(rec.to_run())
        if a.bag:
            write_bag(rec, a.bag)
        if a.json:
            print(json.dumps(s, indent=2, sort_keys=True))
        else:
            print(summary_text(f"batch {sc.law}/{rec.variant} {sc.trajectory}", s))
            print(f"wall: {wall:.2f} s for {rec.steps} steps" + (f"; bag: {a.bag}" if a.bag else ""))
        if diverged(rec, sc) or not s["bounded"]:
            return Exit.DIVERGED
        return Exit.OK
    rows, csv_path, md_path = sweep(a.runs, a.base_error, a.law, a.variant, a.trajectory, a.duration, a.workers, a.seed,
                                    a.out, scheduler=a.scheduler, spec=a.spec)
    print(open(md_path).read())
    print(f"table: {csv_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
