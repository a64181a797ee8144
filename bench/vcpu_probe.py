"""How often does this machine take the CPU away from a process that wants it?

One busy loop per core reads CLOCK_MONOTONIC back to back for `seconds`; any gap between two reads
longer than `min_gap_ms` is time the process did not run (host steal, interrupts, other tasks). No ROS
and no sleeping is involved, so this is a ceiling for any deadline loop on the machine: a period of
P ms in which the CPU disappears for longer than the slack of that period cannot be met, whatever the
executor. Also reads the kernel's steal counter (/proc/stat) over the same interval.

  python bench/vcpu_probe.py --seconds 10          # prints JSON
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time


def _busy(seconds: float, min_gap_s: float, q):
    t0 = time.monotonic()
    last = t0
    gaps = []                                   # (start offset s, length s)
    while True:
        t = time.monotonic()
        if t - last > min_gap_s:
            gaps.append((last - t0, t - last))
        last = t
        if t - t0 > seconds:
            break
    q.put(gaps)


def _steal_ticks() -> int:
    with open("/proc/stat") as f:
        fields = f.readline().split()
    return int(fields[8]) if len(fields) > 8 else 0          # cpu user nice system idle iowait irq softirq steal


def windows_hit(gaps, seconds: float, period_s: float, slack_s: float) -> float:
    """Fraction of back-to-back windows of `period_s` that contain a gap longer than `slack_s`
    (a long gap spanning several windows hits each of them)."""
    n = int(seconds / period_s)
    hit = set()
    for start, length in gaps:
        if length > slack_s:
            first, last = int(start / period_s), int((start + length) / period_s)
            hit.update(range(first, min(last, n - 1) + 1))
    return len(hit) / max(n, 1)


def probe(seconds: float = 10.0, min_gap_ms: float = 0.2, workers: int | None = None) -> dict:
    workers = workers or os.cpu_count() or 1
    q = mp.Queue()
    hz = os.sysconf("SC_CLK_TCK")
    s0 = _steal_ticks()
    procs = [mp.Process(target=_busy, args=(seconds, min_gap_ms * 1e-3, q)) for _ in range(workers)]
    for p in procs:
        p.start()
    per = [q.get() for _ in procs]
    for p in procs:
        p.join()
    steal_s = (_steal_ticks() - s0) / hz
    out = {"seconds": seconds, "workers": workers, "min_gap_ms": min_gap_ms,
           "steal_s_all_cpus": steal_s, "per_worker": []}
    for gaps in per:
        lens = sorted(g for _, g in gaps)
        out["per_worker"].append({
            "gaps": len(lens),
            "lost_pct": 100.0 * sum(lens) / seconds,
            "gaps_over_2ms_per_s": sum(1 for g in lens if g > 2e-3) / seconds,
            "gaps_over_4ms_per_s": sum(1 for g in lens if g > 4e-3) / seconds,
            "max_gap_ms": 1e3 * (lens[-1] if lens else 0.0),
            # a period is lost when the CPU vanishes for longer than its slack; the slack is taken as
            # half the period (the graph's median step needs ~1 ms of the 4 ms / 2 ms periods)
            "windows_4ms_hit_pct": 100.0 * windows_hit(gaps, seconds, 4e-3, 2e-3),
            "windows_2ms_hit_pct": 100.0 * windows_hit(gaps, seconds, 2e-3, 1e-3),
        })
    w = out["per_worker"]
    out["best_in_time_pct_250hz"] = 100.0 - min(x["windows_4ms_hit_pct"] for x in w)
    out["best_in_time_pct_500hz"] = 100.0 - min(x["windows_2ms_hit_pct"] for x in w)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--min-gap-ms", type=float, default=0.2)
    a = ap.parse_args(argv)
    print(json.dumps(probe(a.seconds, a.min_gap_ms), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
