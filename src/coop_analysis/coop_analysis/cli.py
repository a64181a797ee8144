"""coop_bag: analyse coop_annr bags without a running graph.

  coop_bag summary BAG [--json]      metrics of one run (docs/analysis.md documents the JSON)
  coop_bag plot BAG... --out DIR     paper-style figures (Figs. 2-6), bags overlaid
  coop_bag compare BAG...            markdown table across runs
  coop_bag reindex BAG               rewrite a crashed bag (recorder killed) into a complete, indexed one
"""
from __future__ import annotations

import argparse
import json
import os
import sys

from .metrics import load_bag, summarize


def _fmt(v, scale=1.0, nd=3):
    return "n/a" if v is None else f"{v * scale:.{nd}f}"


def summary_text(name, s) -> str:
    tr, fi, b = s["tracking"], s["internal_force"], s["base"]
    lines = [f"run: {name}   law: {s['law']}/{s['variant']}   steps: {s['steps']}   duration: {s['duration']:.3f} s"
             f"   bounded: {s['bounded']}",
             f"{'axis':5s} {'rms all':>10s} {'max all':>10s} {'rms [2,15]':>11s} {'max [2,15]':>11s} {'settle':>8s}"]
    for ax, unit in (("x", "mm"), ("y", "mm"), ("R", "mrad")):
        t = tr[ax]
        lines.append(f"{'Δ' + ax:5s} {_fmt(t['rms_all'], 1e3):>10s} {_fmt(t['max_all'], 1e3):>10s} "
                     f"{_fmt(t['rms_window'], 1e3):>11s} {_fmt(t['max_window'], 1e3):>11s} "
                     f"{_fmt(t['settle_time'], 1, 2) + ('' if t['settle_time'] is None else ' s'):>9s}  ({unit})")
    g = lambda k: _fmt(fi.get(k), 1, 2)                      # noqa: E731
    lines.append(f"internal force [2,15] s: |f_int| mean {g('mean_window')} N, max {g('max_window')} N (whole run "
                 f"{g('max_all')} N), std {g('std_window')} N; squeeze (> 0 compresses, < 0 pulls) mean "
                 f"{g('squeeze_mean_window')} N, range [{g('squeeze_min_window')}, {g('squeeze_max_window')}] N; "
                 f"internal moment mean {g('moment_mean_window')} N m, range [{g('moment_min_window')}, "
                 f"{g('moment_max_window')}] N m")
    if fi.get("norm_mean_window") is not None:
        lines.append(f"internal-force norm ||(I - G+G) F|| [2,15] s (docs/physics.md P10): mean {g('norm_mean_window')}"
                     f" N, max {g('norm_max_window')} N")
    for key, v in b.items():
        if key in ("pairs", "common_mode_error"):
            continue
        err = v.get("error")
        lines.append(f"base {key}: final {[round(x, 6) for x in v['final']]} m"
                     + (f", error {[round(x * 1e3, 4) for x in err]} mm" if err is not None else ""))
    rel = b.get("relative", {})
    if "within_1mm_time" in rel:
        lines.append(f"relative base within 1 mm of truth from t = {_fmt(rel['within_1mm_time'], 1, 3)} s; "
                     f"error at 2 s: {_fmt(rel.get('error_at_2s'), 1e3, 4)} mm")
    for pair, v in (b.get("pairs") or {}).items():
        lines.append(f"relative base {pair}{' (edge)' if v['edge'] else ''}: error at 2 s "
                     f"{_fmt(v['error_at_2s'], 1e3, 4)} mm, final {_fmt(v['error_final'], 1e3, 4)} mm, within 1 mm "
                     f"from t = {_fmt(v['within_1mm_time'], 1, 3)} s")
    if b.get("common_mode_error") is not None:
        lines.append(f"common-mode base error (mean over the arms; unobservable from encoders, docs/control.md D7): "
                     f"{[round(x * 1e3, 4) for x in b['common_mode_error']]} mm")
    lines.append(f"max |tau|: {s['max_abs_torque']:.2f} N m   joint-velocity chatter (rms 2nd difference): "
                 + ", ".join(f"{k} {'n/a' if v is None else f'{v:.3g}'} rad/s"
                             for k, v in s["joint_velocity_chatter"].items()))
    tm = s.get("timing") or {}
    if tm:
        lines.append(f"timing: mode {tm.get('mode')}, {tm.get('sim_steps')} sim steps in "
                     f"{_fmt(tm.get('wall_time'), 1, 2)} s wall "
                     f"({_fmt(tm.get('steps_per_second'), 1, 0)} steps/s); rejected {tm.get('rejected_commands')}, "
                     f"late {tm.get('late_commands')}, missing {tm.get('missing_commands')}, "
                     f"saturated {tm.get('saturated_commands')}; controller compute "
                     f"p50 {_fmt(tm.get('controller_compute_p50_us'), 1, 1)} µs, "
                     f"p99 {_fmt(tm.get('controller_compute_p99_us'), 1, 1)} µs; "
                     f"messages lost by the recorder: {sum((tm.get('lost_messages') or {}).values())}")
        if tm.get("annotations"):
            lines.append(f"annotations (graph runner): {tm['annotations']}")
        for c in tm.get("parameter_changes") or []:
            lines.append(f"parameter change at t = {c['t']:.3f} s: {c['node']} {c['name']} = {c['value']}")
        if tm.get("run_id"):
            lines.append(f"run id {tm['run_id']}; safe holds {tm.get('holds', 0)}, held {_fmt(tm.get('held_time'), 1, 3)} s")
    lines += [f"WARNING: {w}" for w in s.get("warnings") or []]
    return "\n".join(lines)


def compare_table(names, sums) -> str:
    head = ("| run | law | ΔX rms (mm) | ΔY rms (mm) | ΔR rms (mrad) | ΔX max (mm) | ΔX max, whole run (mm) "
            "| mean abs f_int (N) | max abs f_int (N) | max abs f_int, whole run (N) | squeeze mean (N) "
            "| internal moment mean (N m) | rel. base error (mm) | chatter (rad/s) | max abs tau (N m) |")
    rows = [head, "|" + "---|" * 15]
    for n, s in zip(names, sums):
        tr, fi = s["tracking"], s["internal_force"]
        rel = s["base"].get("relative", {}).get("error")
        relmm = "n/a" if rel is None else f"{max(abs(v) for v in rel) * 1e3:.3f}"
        ch = max((v for v in s["joint_velocity_chatter"].values() if v is not None), default=None)
        rows.append(f"| {n} | {s['law']}/{s['variant']} | {_fmt(tr['x']['rms_window'], 1e3)} "
                    f"| {_fmt(tr['y']['rms_window'], 1e3)} "
                    f"| {_fmt(tr['R']['rms_window'], 1e3)} | {_fmt(tr['x']['max_window'], 1e3)} "
                    f"| {_fmt(tr['x']['max_all'], 1e3)} "
                    f"| {_fmt(fi['mean_window'], 1, 2)} | {_fmt(fi['max_window'], 1, 2)} | {_fmt(fi.get('max_all'), 1, 2)} "
                    f"| {_fmt(fi.get('squeeze_mean_window'), 1, 2)} | {_fmt(fi.get('moment_mean_window'), 1, 2)} "
                    f"| {relmm} | {'n/a' if ch is None else f'{ch:.3g}'} | {s['max_abs_torque']:.3g} |")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="coop_bag", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("summary", help="metrics of one bag")
    p.add_argument("bag")
    p.add_argument("--json", action="store_true", help="print the stable JSON form (docs/analysis.md)")
    p.add_argument("--key", default=None, help="the run key (auth_key_file; default BAG.logs/run.key if there): "
                   "commands and estimates without a valid MAC are counted and left out")
    p = sub.add_parser("plot", help="paper-style PNG figures")
    p.add_argument("bags", nargs="+")
    p.add_argument("--out", required=True, help="output directory")
    p = sub.add_parser("compare", help="markdown table across bags")
    p.add_argument("bags", nargs="+")
    p = sub.add_parser("reindex", help="rewrite a crashed bag (recorder killed) into a complete one")
    p.add_argument("bag")
    p = sub.add_parser("info", help="what `ros2 bag info` prints, read with rosbags")
    p.add_argument("bag")
    p = sub.add_parser("animate", help="an animation of the arms, the disc, the desired path and the estimated bases")
    p.add_argument("bag")
    p.add_argument("--out", required=True, help="run.gif (Pillow), run.mp4 (needs ffmpeg) or frame.png (the last frame)")
    p.add_argument("--speed", type=float, default=1.0, help="sim seconds per wall second")
    p.add_argument("--from", dest="t_from", type=float, default=None, help="start (sim time, s)")
    p.add_argument("--to", dest="t_to", type=float, default=None, help="end (sim time, s)")
    p.add_argument("--fps", type=float, default=25.0)
    a = ap.parse_args(argv)
    try:
        if a.cmd == "summary":
            s = summarize(load_bag(a.bag, a.key))
            name = os.path.basename(a.bag.rstrip("/"))
            print(json.dumps(s, indent=2, sort_keys=True) if a.json else summary_text(name, s))
        elif a.cmd == "info":
            from .baginfo import info_text
            print(info_text(a.bag))
        elif a.cmd == "reindex":
            from coop_recorder.bagio import reindex
            r = reindex(a.bag)
            print(f"reindexed {a.bag}: {r['messages']} messages on {len(r['topics'])} topics; the damaged file is "
                  f"kept as {r['kept']}")
        elif a.cmd == "animate":
            from .animate import animate
            print(animate(load_bag(a.bag), a.out, a.fps, a.speed, a.t_from, a.t_to,
                          os.path.basename(a.bag.rstrip("/"))))
        elif a.cmd == "plot":
            from .plots import all_figures
            runs = [load_bag(b) for b in a.bags]
            for path in all_figures(runs, [os.path.basename(b.rstrip("/")) for b in a.bags], a.out):
                print(path)
        else:
            names = [os.path.basename(b.rstrip("/")) for b in a.bags]
            print(compare_table(names, [summarize(load_bag(b)) for b in a.bags]))
    except (OSError, ValueError, KeyError) as exc:
        print(f"coop_bag: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
