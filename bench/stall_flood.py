#!/usr/bin/env python3
"""The stall-and-flood check, repeated: a realtime controller SIGSTOPped for 0.4 s and for 2.5 s while a stray
floods its arm's command topic with drive-limit torques (copied run id and instance), beside two CPU-bound
processes, N runs per stall; writes bench/stall_flood.json.

  python bench/stall_flood.py [--runs 10] [--hogs 2]

Each run is the suite's own test (test/test_faults.py, the hijack test with a run key), run by pytest, so there is
one copy of the scenario and of its verdict: no divergence, the stray never bound, the disc within 5 mm while held,
|x - x_d| < 40 mm from 2 s after the stall, and both controllers exit 0. Every run has a wall-clock limit and is
reported as a failure when it runs over.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TEST = "test/test_faults.py::test_with_a_run_key_a_stray_that_copies_the_run_id_and_instance_cannot_take_over_a_stalled_arm"
LINE = re.compile(r"hijack with a key, ([\d.]+) s stall: .*drift while held ([\d.]+) mm; .* max ([\d.]+) mm")


def one(stall: str, limit_s: float) -> dict:
    t0 = time.monotonic()
    try:
        r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider", f"{TEST}[{stall}]"],
                           cwd=ROOT, capture_output=True, text=True, timeout=limit_s)
    except subprocess.TimeoutExpired:
        return {"stall_s": float(stall), "passed": False, "why": f"over its wall-clock limit of {limit_s:g} s"}
    m = LINE.search(r.stdout)
    out = {"stall_s": float(stall), "passed": r.returncode == 0, "wall_s": time.monotonic() - t0}
    if m:
        out.update(drift_mm=float(m.group(2)), error_after_mm=float(m.group(3)))
    if r.returncode != 0:
        tail = [ln for ln in r.stdout.splitlines() if ln.startswith("E ")][:3]
        out["why"] = " | ".join(tail) or r.stdout[-500:]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10, help="runs per stall length")
    ap.add_argument("--hogs", type=int, default=2, help="CPU-bound processes beside every run")
    ap.add_argument("--limit", type=float, default=240.0, help="wall-clock limit of one run (s)")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "stall_flood.json"))
    a = ap.parse_args(argv)
    hogs = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(a.hogs)]
    runs = []
    try:
        for i in range(a.runs):
            for stall in ("0.4", "2.5"):                 # interleaved, so a host that changes hits both alike
                runs.append(one(stall, a.limit))
                r = runs[-1]
                print(f"run {i + 1}/{a.runs}, {stall} s stall: {'pass' if r['passed'] else 'FAIL'} "
                      f"{ {k: v for k, v in r.items() if k not in ('stall_s', 'passed')} }", flush=True)
    finally:
        for h in hogs:
            h.kill()
    verdict = {}
    for stall in (0.4, 2.5):
        rs = [r for r in runs if r["stall_s"] == stall]
        drift = [r["drift_mm"] for r in rs if "drift_mm" in r]
        after = [r["error_after_mm"] for r in rs if "error_after_mm" in r]
        verdict[f"{stall} s"] = {"passed": sum(r["passed"] for r in rs), "runs": len(rs),
                                 "drift_mm_max": max(drift, default=None), "error_after_mm_max": max(after, default=None)}
    R = {"runs": runs, "verdict": verdict,
         "_machine": {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(), "cpus": os.cpu_count(),
                      "args": vars(a)}}
    json.dump(R, open(a.out, "w"), indent=2)
    print(json.dumps(verdict, indent=1))
    print(f"wrote {a.out}")
    return 0 if all(v["passed"] == v["runs"] for v in verdict.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
