"""Sweeps that outgrow one machine: a YAML spec -> runs, one switch for the engine, and results as
Parquet + CSV, a Markdown report and PNG figures. No rclpy: every run is the batch runner (`one`).

Engines (`--scheduler`):
  local              a process pool on this machine (concurrent.futures; the default)
  dask-local:N       an in-process Dask LocalCluster with N worker processes
  tcp://HOST:PORT    a running Dask scheduler (`dask scheduler` / `dask worker`, see the README)

A run is a pure function of its scenario (the plant, the laws and the tracker are deterministic and seeded by the
run), so every engine gives bit-identical metrics. A worker that dies mid-sweep has its runs rescheduled by Dask
on the others; the report counts them (the scheduler's `suspicious` count per task). Ctrl-C cancels what has not
run and writes what has.

Spec (YAML):
  name: robustness            # optional, for the report
  base: {law: annr, variant: working, trajectory: circle, duration: 15}
  grid: {variant: [working, learning]}                   # every combination of these values
  random:                                                 # drawn per run, from the run's own seed
    believed_bases.1: {uniform: [[-0.43, -0.03], [-0.37, 0.03]]}    # lo, hi (per element)
    plant.object_mass: {normal: [1.5, 0.1]}                          # mean, standard deviation
    trajectory: {choice: [circle, straight]}
  seeds: [1, 2, 3]            # replicas: each grid point runs `runs` draws per seed
  runs: 10
  group_by: [variant]         # the report's groups (default: all runs together)
Keys are Scenario fields, gains.<name>, plant.<name> or believed_bases.<arm> (batch --set's keys); an unknown one
is refused with the list of valid ones.
"""
from __future__ import annotations

import concurrent.futures as cf
import itertools
import json
import math
import os
import sys
import time

import numpy as np

from coop_analysis.metrics import summarize

from .batch import Scenario, diverged, run
from .overrides import BadInput, apply_overrides

SPEC_KEYS = ("name", "base", "grid", "random", "seeds", "runs", "group_by")
DRAWS = ("uniform", "normal", "choice")
METRICS = ("rms_dx_mm", "rms_dy_mm", "rms_dR_mrad", "fint_mean_N", "rel_base_err_x_mm", "rel_base_err_y_mm",
           "wall_s")


def _bad(msg):
    return BadInput(msg)


def _draw(rng, key, how):
    if not isinstance(how, dict) or len(how) != 1 or next(iter(how)) not in DRAWS:
        raise _bad(f"spec random.{key}: expected one of {{{', '.join(f'{d}: ...' for d in DRAWS)}}}, got {how!r}")
    kind, arg = next(iter(how.items()))
    if kind == "choice":
        return arg[int(rng.integers(len(arg)))]
    a, b = (np.asarray(v, float) for v in arg)
    v = rng.uniform(a, b) if kind == "uniform" else rng.normal(a, b)
    return v.tolist() if np.ndim(v) else float(v)


def _label(v):
    return json.dumps(v) if isinstance(v, (list, tuple, dict)) else v


def load_spec(spec):
    """(jobs, meta) from a spec dict or a YAML file path. A job is (index, Scenario fields, labels)."""
    import yaml
    if isinstance(spec, str):
        try:
            spec = yaml.safe_load(open(spec))
        except OSError as exc:
            raise _bad(f"--spec: {exc}") from None
    if not isinstance(spec, dict):
        raise _bad("--spec: a YAML mapping is expected")
    unknown = sorted(set(spec) - set(SPEC_KEYS))
    if unknown:
        raise _bad(f"spec: unknown key(s) {unknown}; valid: {', '.join(SPEC_KEYS)}")
    base, grid, rand = (dict(spec.get(k) or {}) for k in ("base", "grid", "random"))
    seeds, runs = list(spec.get("seeds") or [1]), int(spec.get("runs", 1))
    if runs < 1 or not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise _bad(f"spec: runs must be >= 1 and seeds non-negative integers, got runs={runs}, seeds={seeds}")
    bad_grid = [k for k, v in grid.items() if not isinstance(v, list) or not v]
    if bad_grid:
        raise _bad(f"spec grid: {bad_grid} need a non-empty list of values each")
    group_by = list(spec.get("group_by") or [])
    if set(group_by) - set(grid) - set(rand) - {"seed"}:
        raise _bad(f"spec group_by: {sorted(set(group_by) - set(grid) - set(rand) - {'seed'})} are neither grid nor "
                   f"random keys")
    points = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())] if grid else [{}]
    jobs = []
    for g, point in enumerate(points):
        for seed in seeds:
            for r in range(runs):
                rng = np.random.default_rng([seed, g, r])         # the run's own stream: engine-independent
                values = {**base, **point, **{k: _draw(rng, k, how) for k, how in rand.items()}}
                sc = apply_overrides(Scenario(), values, "spec ")
                labels = {k: _label(values[k]) for k in (*grid, *rand)}
                jobs.append((len(jobs), dict(sc.__dict__), {**labels, "seed": seed}))
    meta = {"name": spec.get("name", "sweep"), "group_by": group_by, "grid": grid, "random": rand, "seeds": seeds,
            "runs_per_point": runs, "base": base}
    return jobs, meta


def parse_scheduler(s: str):
    if s == "local":
        return "local", None
    if s.startswith("dask-local:"):
        n = s.split(":", 1)[1]
        if not n.isdigit() or int(n) < 1:
            raise _bad(f"--scheduler {s}: expected dask-local:N with N >= 1 workers")
        return "dask-local", int(n)
    if s.startswith("tcp://"):
        return "tcp", s
    raise _bad(f"--scheduler {s}: expected local, dask-local:N or tcp://HOST:PORT")


class _Progress:
    def __init__(self, n, on):
        self.bar = None
        if on:
            from tqdm import tqdm
            self.bar = tqdm(total=n, unit="run", file=sys.stderr, dynamic_ncols=True)

    def step(self):
        if self.bar is not None:
            self.bar.update(1)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def run_jobs(jobs, scheduler="local", workers=None, progress=True):
    """Run every job on the engine; (rows sorted by run, info: engine, workers, retries, cancelled, wall_s)."""
    kind, arg = parse_scheduler(scheduler)
    rows, info, t0 = [], {"engine": scheduler, "retries": 0, "cancelled": False}, time.perf_counter()
    bar = _Progress(len(jobs), progress)
    try:
        if kind == "local":
            info["workers"] = workers or os.cpu_count() or 2
            with cf.ProcessPoolExecutor(max_workers=info["workers"]) as ex:
                futs = [ex.submit(one, j) for j in jobs]
                try:
                    for f in cf.as_completed(futs):
                        rows.append(f.result())
                        bar.step()
                except KeyboardInterrupt:
                    info["cancelled"] = True
                    for f in futs:
                        f.cancel()
                    rows = [f.result() for f in futs if f.done() and not f.cancelled()]
        else:
            rows = _run_dask(jobs, kind, arg, info, bar)
    finally:
        bar.close()
    info["wall_s"] = time.perf_counter() - t0
    return sorted(rows, key=lambda r: r["run"]), info


def _run_dask(jobs, kind, arg, info, bar):
    from distributed import Client, LocalCluster, as_completed
    cluster = LocalCluster(n_workers=arg, threads_per_worker=1, processes=True, dashboard_address=None) \
        if kind == "dask-local" else None
    client = Client(cluster if cluster is not None else arg, timeout="30s")
    rows = []
    try:
        info["workers"] = len(client.scheduler_info()["workers"])
        futs = client.map(one, jobs, pure=False, key=[f"coop-run-{j[0]}-{os.getpid()}-{time.time_ns()}" for j in jobs])
        try:
            for f in as_completed(futs):
                rows.append(f.result())
                bar.step()
        except KeyboardInterrupt:
            info["cancelled"] = True
            client.cancel([f for f in futs if not f.done()])
            rows = [f.result() for f in futs if f.done() and f.status == "finished"]
        keys = [f.key for f in futs]
        info["retries"] = int(client.run_on_scheduler(
            lambda dask_scheduler, keys: sum(dask_scheduler.tasks[k].suspicious for k in keys
                                             if k in dask_scheduler.tasks), keys=keys))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return rows


def write_results(rows, out, meta, info):
    """out.parquet, out.csv, out.md (distributions per group) and out_hist.png, out_scatter.png; returns the paths."""
    import pandas as pd
    os.makedirs(os.path.dirname(os.path.abspath(out)) or ".", exist_ok=True)
    df = pd.DataFrame(rows)
    df.to_csv(out + ".csv", index=False)
    df.to_parquet(out + ".parquet", index=False)
    ok = df[df["status"] == "ok"] if len(df) else df
    groups = list(meta.get("group_by") or [])
    md = [f"# Sweep '{meta.get('name', 'sweep')}': {len(df)} runs on {info['engine']} ({info.get('workers', '?')} "
          f"workers)", "",
          f"wall time {info['wall_s']:.1f} s; {len(ok)} ok, {int((df['status'] == 'diverged').sum()) if len(df) else 0} "
          f"diverged, {int(df['status'].str.startswith('failed').sum()) if len(df) else 0} failed; runs rescheduled "
          f"after a worker was lost: {info['retries']}" + ("; CANCELLED (Ctrl-C): only the finished runs are here"
                                                           if info["cancelled"] else ""), ""]
    for key, sub in (ok.groupby(groups) if groups and len(ok) else [("all runs", ok)]):
        md += [f"## {', '.join(f'{g} = {v}' for g, v in zip(groups, key if isinstance(key, tuple) else (key,)))}"
               if groups else "## all runs", "", f"{len(sub)} ok runs", "",
               "| metric | median | p5 | p95 | worst (max abs) |", "|---|---|---|---|---|"]
        for m in METRICS:
            v = sub[m].dropna().to_numpy(float) if m in sub else np.zeros(0)
            if len(v):
                md.append(f"| {m} | {np.median(v):.4g} | {np.percentile(v, 5):.4g} | {np.percentile(v, 95):.4g} | "
                          f"{np.max(np.abs(v)):.4g} |")
        md.append("")
    paths = {"csv": out + ".csv", "parquet": out + ".parquet", "md": out + ".md"}
    if len(ok):
        paths.update(_figures(ok, out))
        md += [f"![histograms]({os.path.basename(paths['hist'])})", "",
               f"![scatter]({os.path.basename(paths['scatter'])})", ""]
    open(out + ".md", "w").write("\n".join(md) + "\n")
    return paths


def histogram_bins(n: int) -> int:
    """Sturges' rule, at least 1: 20 runs get 6 bins, 100 runs 8, so a bin holds a few runs, not 0 or 1."""
    return max(1, int(math.ceil(math.log2(max(n, 1)) + 1)))


def _figures(ok, out):
    import matplotlib.pyplot as plt
    for fig, suffix in ((histogram_figure(ok), "_hist.png"), (scatter_figure(ok), "_scatter.png")):
        fig.savefig(out + suffix, dpi=110)
        plt.close(fig)
    return {"hist": out + "_hist.png", "scatter": out + "_scatter.png"}


def histogram_figure(ok):
    """The distribution of each axis' rms tracking error over the runs that finished (`ok`: their table)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.6))
    for a, (m, label) in zip(ax, (("rms_dx_mm", "ΔX rms (mm)"), ("rms_dy_mm", "ΔY rms (mm)"),
                                  ("rms_dR_mrad", "ΔR rms (mrad)"))):
        values = ok[m].dropna()
        a.hist(values, bins=histogram_bins(len(values)))
        a.set_title(f"{label.split(' (')[0]} over {len(values)} runs")
        a.set_xlabel(label)
        a.set_ylabel("runs")
    fig.suptitle("Tracking error of the sweep's runs, [2, 15] s")
    fig.tight_layout()
    return fig


def scatter_figure(ok):
    """Each run's rms tracking error against its common-mode base error, per axis."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(9, 4.0))
    for a, (x, y), axis in zip(ax, (("common_mode_err_x_mm", "rms_dx_mm"), ("common_mode_err_y_mm", "rms_dy_mm")),
                               "xy"):
        a.scatter(ok[x], ok[y], s=8)
        a.set_title(f"tracking error against the common-mode base error, {axis}")
        a.set_xlabel(f"common-mode base error in {axis} (mm)")
        a.set_ylabel(f"Δ{axis.upper()} rms (mm)")
    fig.suptitle("What the arms cannot observe shows in the tracking (docs/control.md)")
    fig.tight_layout()
    return fig


def one(job):
    """One sweep run (any engine): (index, Scenario fields[, labels: the swept values, copied into the row])."""
    i, sc_dict, labels = (*job, {})[:3]
    sc = Scenario(**sc_dict)
    sc.viz_rate = 0.0                 # a sweep writes no bag: no 3D views
    t0 = time.perf_counter()
    try:
        _, _, rec = run(sc)
        s = summarize(rec.to_run())
        status = "diverged" if diverged(rec, sc) or not s["bounded"] else "ok"
    except Exception as exc:          # noqa: BLE001 - a failed run is recorded, never stops the sweep
        return {"run": i, "status": f"failed: {exc}", **labels, **_flat_inputs(sc)}
    rel = s["base"].get("relative", {}).get("error") or [np.nan, np.nan]
    cm = np.mean([np.subtract(sc.believed_base(a), tb) for a, tb in rec.true_base.items()], axis=0)
    return {"run": i, "status": status, **labels, **_flat_inputs(sc), "wall_s": time.perf_counter() - t0,
            "common_mode_err_x_mm": cm[0] * 1e3, "common_mode_err_y_mm": cm[1] * 1e3,
            "rms_dx_mm": _mm(s["tracking"]["x"]["rms_window"]), "rms_dy_mm": _mm(s["tracking"]["y"]["rms_window"]),
            "rms_dR_mrad": _mm(s["tracking"]["R"]["rms_window"]), "fint_mean_N": s["internal_force"]["mean_window"],
            "rel_base_err_x_mm": rel[0] * 1e3, "rel_base_err_y_mm": rel[1] * 1e3}


def _mm(v):
    return None if v is None else v * 1e3


def _flat_inputs(sc: Scenario):
    """Every arm's believed base as columns b<arm>x, b<arm>y."""
    cols = {}
    for a in range(1, int(sc.arms) + 1):
        cols[f"b{a}x"], cols[f"b{a}y"] = sc.believed_base(a)
    return cols


def sweep(n, base_error, law, variant, trajectory, duration, workers, seed, out, progress=True, scheduler="local",
          spec=None):
    """A sweep on any engine (run_jobs): the random base-error study (n runs, errors U(+-base_error) per axis
    of each believed base), or the runs of a YAML spec (`spec`: a path or dict; load_spec). Writes out.csv,
    out.parquet, out.md and the figures; returns (rows, csv path, md path)."""
    if spec is not None:
        jobs, meta = load_spec(spec)
    else:
        rng = np.random.default_rng(seed)
        jobs = []
        for i in range(n):
            e = rng.uniform(-base_error, base_error, 4)
            sc = Scenario(law=law, variant=variant, trajectory=trajectory, duration=duration,
                          believed_bases={1: (-0.4 + e[0], 0.0 + e[1]), 2: (0.4 + e[2], 0.0 + e[3])})
            jobs.append((i, sc.__dict__.copy()))
        meta = {"name": f"{n} runs, {law}{'/' + variant if variant else ''}, {trajectory}, base errors U(+-{base_error} m) "
                        "per axis", "group_by": []}
    rows, info = run_jobs(jobs, scheduler, workers, progress)
    paths = write_results(rows, out, meta, info)
    return rows, paths["csv"], paths["md"]
