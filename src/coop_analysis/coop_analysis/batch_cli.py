"""batch: run scenarios in-process (same cores as the nodes, no DDS), optionally writing bags, and sweeps.

  batch run   --law annr --trajectory circle [--duration 15] [--arms N --topology ring] [--bag bags/NAME]
              [--set KEY=JSON ...]
  batch sweep --runs 100 --base-error 0.03 [--law annr] [--workers 2] --out bench/out/sweep
  batch sweep --spec sweep.yaml --scheduler dask-local:2 | tcp://HOST:8786 --out bags/sweep   (coop_analysis.sweeps)
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from .batch import Scenario, diverged, run
from .metrics import Run, summarize


def run_to_metrics(rec) -> dict:
    arms = list(rec.get("arms", (1, 2)))
    per = lambda k: {a: rec[f"{k}{a}"] for a in arms}                  # noqa: E731
    r = Run(t=rec["t"], pose=rec["pose"], xd=rec["xd"], internal=rec["internal"][:, 3] if len(rec["t"]) else np.zeros(0),
            q=per("q"), qd=per("qd"), tau=per("tau"), base=per("base"),
            yaw={a: np.array([r.yaw for r in rec[f"res{a}"]], float) for a in arms},
            true_base={a: np.asarray(b) for a, b in zip(arms, rec["true_base"])}, law=rec["law"], variant=rec["variant"],
            arms=tuple(arms), edges=list(rec.get("edges", [])), internal_norm=rec.get("internal_norm"))
    return summarize(r)


def _apply(sc: Scenario, sets):
    """--set KEY=JSON overrides; an unknown key or a value that is not JSON is refused (BadInput), listing the
    valid keys. Gain and plant values are checked when the scenario is built (make_controller, PlantParams)."""
    values = {}
    for item in sets or []:
        key, eq, val = item.partition("=")
        if not eq:
            raise BadInput(f"--set '{item}': expected KEY=JSON, e.g. gains.kappa=0.1")
        try:
            values[key] = json.loads(val)
        except json.JSONDecodeError:
            raise BadInput(f"--set {key}: '{val}' is not JSON (strings need quotes: {key}='\"name\"')") from None
    return apply_overrides(sc, values, "--set ")


def apply_overrides(sc: Scenario, values: dict, where: str = ""):
    """Set Scenario fields, `gains.<name>` and `plant.<name>` from `values`; an unknown key is refused (BadInput)
    with the list of valid ones (shared by --set and sweep specs)."""
    from dataclasses import fields
    from coop_plant_sim.params import PlantParams
    from coop_annr_controller.factory import gain_specs
    top = sorted(f.name for f in fields(Scenario) if f.name not in ("gains", "plant"))
    for key, v in values.items():          # the law and variant first: they decide which gains exist
        if key in ("law", "variant"):
            setattr(sc, key, v)
    gains = sorted(s.name for s in gain_specs(sc.law, sc.variant, prefix=""))
    plant = sorted(PlantParams().to_dict())
    for key, v in values.items():
        if key.startswith("gains."):
            if key[6:] not in gains:
                raise BadInput(f"{where}{key}: unknown {sc.law} gain; valid: {', '.join(gains)}")
            sc.gains[key[6:]] = v
        elif key.startswith("plant."):
            if key[6:].split(".")[0] not in plant:
                raise BadInput(f"{where}{key}: unknown plant parameter; valid: {', '.join(plant)}")
            sc.plant[key[6:]] = v
        elif key in top:
            setattr(sc, key, tuple(v) if isinstance(v, list) else v)
        else:
            raise BadInput(f"{where}{key}: unknown key; valid: {', '.join(top)}, gains.<name>, plant.<name>")
    return sc


class BadInput(ValueError):
    """Bad command-line input: one line, exit 2."""


def one(job):
    """One sweep run (any engine): (index, Scenario fields[, labels: the swept values, copied into the row])."""
    i, sc_dict, labels = (*job, {})[:3]
    sc = Scenario(**sc_dict)
    sc.viz_rate = 0.0                 # a sweep writes no bag: no 3D views
    t0 = time.perf_counter()
    try:
        _, _, rec = run(sc)
        s = run_to_metrics(rec)
        status = "diverged" if diverged(rec, sc) or not s["bounded"] else "ok"
    except Exception as exc:          # noqa: BLE001 - a failed run is recorded, never stops the sweep
        return {"run": i, "status": f"failed: {exc}", **labels, **_flat_inputs(sc_dict)}
    rel = s["base"].get("relative", {}).get("error") or [np.nan, np.nan]
    cm = np.mean([np.subtract(sc.believed_base(a), tb) for a, tb in zip(rec["arms"], rec["true_base"])], axis=0)
    return {"run": i, "status": status, **labels, **_flat_inputs(sc_dict), "wall_s": time.perf_counter() - t0,
            "common_mode_err_x_mm": cm[0] * 1e3, "common_mode_err_y_mm": cm[1] * 1e3,
            "rms_dx_mm": _mm(s["tracking"]["x"]["rms_window"]), "rms_dy_mm": _mm(s["tracking"]["y"]["rms_window"]),
            "rms_dR_mrad": _mm(s["tracking"]["R"]["rms_window"]), "fint_mean_N": s["internal_force"]["mean_window"],
            "rel_base_err_x_mm": rel[0] * 1e3, "rel_base_err_y_mm": rel[1] * 1e3}


def _mm(v):
    return None if v is None else v * 1e3


def _flat_inputs(d):
    return {"b1x": d["believed_base_1"][0], "b1y": d["believed_base_1"][1], "b2x": d["believed_base_2"][0],
            "b2y": d["believed_base_2"][1]}


def sweep(n, base_error, law, variant, trajectory, duration, workers, seed, out, progress=True, scheduler="local",
          spec=None):
    """A sweep on any engine (sweeps.run_jobs): the random base-error study (n runs, errors U(+-base_error) per axis
    of each believed base), or the runs of a YAML spec (`spec`: a path or dict; sweeps.load_spec). Writes out.csv,
    out.parquet, out.md and the figures; returns (rows, csv path, md path)."""
    from . import sweeps
    if spec is not None:
        jobs, meta = sweeps.load_spec(spec)
    else:
        rng = np.random.default_rng(seed)
        jobs = []
        for i in range(n):
            e = rng.uniform(-base_error, base_error, 4)
            sc = Scenario(law=law, variant=variant, trajectory=trajectory, duration=duration,
                          believed_base_1=(-0.4 + e[0], 0.0 + e[1]), believed_base_2=(0.4 + e[2], 0.0 + e[3]))
            jobs.append((i, sc.__dict__.copy()))
        meta = {"name": f"{n} runs, {law}{'/' + variant if variant else ''}, {trajectory}, base errors U(+-{base_error} m) "
                        "per axis", "group_by": []}
    rows, info = sweeps.run_jobs(jobs, scheduler, workers, progress)
    paths = sweeps.write_results(rows, out, meta, info)
    return rows, paths["csv"], paths["md"]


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
    p.add_argument("--spec", default=None, help="a YAML sweep spec (grids, random draws, seeds; coop_analysis.sweeps); "
                   "replaces --runs/--base-error/--law/...")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default="bags/sweep")
    a = ap.parse_args(argv)
    try:
        return _main(a)
    except (BadInput, ValueError, KeyError, TypeError) as exc:      # bad input: one line, never a traceback
        print(f"batch: error: {exc}", file=sys.stderr)
        return 2


def _main(a):
    if a.cmd == "run":
        sc = _apply(Scenario(law=a.law, variant=a.variant, trajectory=a.trajectory, duration=a.duration, arms=a.arms,
                             topology=a.topology, object_sensor={} if a.object_sensor else None,
                             calibration={} if a.object_sensor and a.law == "annr" and not a.no_calibration else None),
                    a.set)
        t0 = time.perf_counter()
        _, _, rec = run(sc)
        wall = time.perf_counter() - t0
        s = run_to_metrics(rec)
        if a.bag:
            from .batch_bag import write_bag
            write_bag(rec, a.bag)
        if a.json:
            print(json.dumps(s, indent=2, sort_keys=True))
        else:
            from .cli import summary_text
            print(summary_text(f"batch {sc.law}/{rec['variant']} {sc.trajectory}", s))
            print(f"wall: {wall:.2f} s for {len(rec['t'])} steps" + (f"; bag: {a.bag}" if a.bag else ""))
        return 0 if not diverged(rec, sc) else 3
    rows, csv_path, md_path = sweep(a.runs, a.base_error, a.law, a.variant, a.trajectory, a.duration, a.workers, a.seed,
                                    a.out, scheduler=a.scheduler, spec=a.spec)
    print(open(md_path).read())
    print(f"table: {csv_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
