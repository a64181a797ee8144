"""batch: run scenarios in-process (same cores as the nodes, no DDS), optionally writing bags, and sweeps.

  batch run   --law annr --trajectory circle [--duration 15] [--arms N --topology ring] [--bag bags/NAME]
              [--set KEY=JSON ...]
  batch sweep --runs 100 --base-error 0.03 [--law annr] [--workers 2] --out bench/out/sweep
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import csv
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
    from dataclasses import fields
    from coop_plant_sim.params import PlantParams
    from coop_annr_controller.factory import gain_specs
    top = sorted(f.name for f in fields(Scenario) if f.name not in ("gains", "plant"))
    gains = sorted(s.name for s in gain_specs(sc.law, sc.variant, prefix=""))
    plant = sorted(PlantParams().to_dict())
    for item in sets or []:
        key, eq, val = item.partition("=")
        if not eq:
            raise BadInput(f"--set '{item}': expected KEY=JSON, e.g. gains.kappa=0.1")
        try:
            v = json.loads(val)
        except json.JSONDecodeError:
            raise BadInput(f"--set {key}: '{val}' is not JSON (strings need quotes: {key}='\"name\"')") from None
        if key.startswith("gains."):
            if key[6:] not in gains:
                raise BadInput(f"--set {key}: unknown {sc.law} gain; valid: {', '.join(gains)}")
            sc.gains[key[6:]] = v
        elif key.startswith("plant."):
            if key[6:].split(".")[0] not in plant:
                raise BadInput(f"--set {key}: unknown plant parameter; valid: {', '.join(plant)}")
            sc.plant[key[6:]] = v
        elif key in top:
            setattr(sc, key, tuple(v) if isinstance(v, list) else v)
        else:
            raise BadInput(f"--set {key}: unknown key; valid: {', '.join(top)}, gains.<name>, plant.<name>")
    return sc


class BadInput(ValueError):
    """Bad command-line input: one line, exit 2."""


def one(job):
    i, sc_dict = job
    sc = Scenario(**sc_dict)
    t0 = time.perf_counter()
    try:
        _, _, rec = run(sc)
        s = run_to_metrics(rec)
        status = "diverged" if diverged(rec, sc) or not s["bounded"] else "ok"
    except Exception as exc:          # noqa: BLE001 - a failed run is recorded, never stops the sweep
        return {"run": i, "status": f"failed: {exc}", **_flat_inputs(sc_dict)}
    rel = s["base"].get("relative", {}).get("error") or [np.nan, np.nan]
    return {"run": i, "status": status, **_flat_inputs(sc_dict), "wall_s": time.perf_counter() - t0,
            "rms_dx_mm": _mm(s["tracking"]["x"]["rms_window"]), "rms_dy_mm": _mm(s["tracking"]["y"]["rms_window"]),
            "rms_dR_mrad": _mm(s["tracking"]["R"]["rms_window"]), "fint_mean_N": s["internal_force"]["mean_window"],
            "rel_base_err_x_mm": rel[0] * 1e3, "rel_base_err_y_mm": rel[1] * 1e3}


def _mm(v):
    return None if v is None else v * 1e3


def _flat_inputs(d):
    return {"b1x": d["believed_base_1"][0], "b1y": d["believed_base_1"][1], "b2x": d["believed_base_2"][0],
            "b2y": d["believed_base_2"][1]}


def sweep(n, base_error, law, variant, trajectory, duration, workers, seed, out, progress=True):
    rng = np.random.default_rng(seed)
    jobs = []
    for i in range(n):
        e = rng.uniform(-base_error, base_error, 4)
        sc = Scenario(law=law, variant=variant, trajectory=trajectory, duration=duration,
                      believed_base_1=(-0.4 + e[0], 0.0 + e[1]), believed_base_2=(0.4 + e[2], 0.0 + e[3]))
        jobs.append((i, sc.__dict__.copy()))
    rows = []
    t0 = time.perf_counter()
    with cf.ProcessPoolExecutor(max_workers=workers) as ex:
        for k, row in enumerate(ex.map(one, jobs, chunksize=1)):
            rows.append(row)
            if progress:
                done = int(40 * (k + 1) / n)
                print(f"\r[{'#' * done}{'.' * (40 - done)}] {k + 1}/{n} runs, {time.perf_counter() - t0:.0f} s",
                      end="", flush=True, file=sys.stderr)
    if progress:
        print(file=sys.stderr)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    keys = sorted({k for r in rows for k in r}, key=lambda k: (k != "run", k != "status", k))
    with open(out + ".csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    ok = [r for r in rows if r["status"] == "ok"]
    md = [f"# Sweep: {n} runs, {law}{'/' + variant if variant else ''}, {trajectory}, "
          f"base errors U(±{base_error} m) per axis",
          "", f"wall time {time.perf_counter() - t0:.1f} s on {workers} workers; {len(ok)} ok, "
          f"{sum(r['status'] == 'diverged' for r in rows)} diverged, "
          f"{sum(r['status'].startswith('failed') for r in rows)} failed", "",
          "| metric | p5 | median | p95 | max |", "|---|---|---|---|---|"]
    for key in ("rel_base_err_x_mm", "rel_base_err_y_mm", "rms_dx_mm", "rms_dy_mm", "rms_dR_mrad", "fint_mean_N"):
        v = np.array([abs(r[key]) for r in ok if r.get(key) is not None], float)
        if len(v):
            md.append(f"| abs({key}) | {np.percentile(v, 5):.4g} | {np.median(v):.4g} | {np.percentile(v, 95):.4g} "
                      f"| {v.max():.4g} |")
    open(out + ".md", "w").write("\n".join(md) + "\n")
    return rows, out + ".csv", out + ".md"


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
    p.add_argument("--workers", type=int, default=os.cpu_count() or 2)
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
                                    a.out)
    print(open(md_path).read())
    print(f"table: {csv_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
