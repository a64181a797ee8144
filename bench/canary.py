"""A canary for CPU availability: a process at the highest real-time priority that asks to wake every
millisecond and logs how late it woke.

Nothing else in the guest can keep a SCHED_FIFO 99 sleeper from running, so a late wake-up of several
milliseconds means its virtual CPU was gone (the host took it). Run alone it says how often that
happens on an idle machine; run beside the graph (bench/run_all.py) it says how many missed deadlines
coincide with such a stall, against the same rate for the deadlines that were met. Without the privilege it runs at
normal priority and says so (`fifo: false`). Every 0.1 s it also times a fixed piece of work (`work_unit`): a host
that is slow rather than stalled takes longer for it, and the bench reports each stage's slowdown against the
quickest moment of the same run.

  python bench/canary.py --seconds 10            # alone; prints JSON
"""
from __future__ import annotations

import argparse
import bisect
import itertools
import json
import os
import signal
import subprocess
import sys
import time

STALL_S = 0.5e-3           # wake-ups later than this are logged
WORK_EVERY = 100           # wake-ups between two timings of the reference work (every 0.1 s)
WORK_N = 3000              # loop iterations of the reference work (about 0.1 ms of CPython on this host)


def work_unit() -> float:
    """Time a fixed piece of pure-Python work (s). At SCHED_FIFO 99 nothing in the guest preempts it, so its
    duration is the host's speed at that moment: a virtual CPU that is shared, throttled or slowed down by
    its neighbours takes longer for the same work, without any stall the wake-ups would show."""
    t0 = time.perf_counter()
    x = 0
    for i in range(WORK_N):
        x += i * i
    return time.perf_counter() - t0


def run(seconds: float, period_s: float = 1e-3, priority: int = 99, out=None) -> dict:
    """Sleep-wake every `period_s` for `seconds` (or until SIGTERM). Returns {fifo, wakeups, stalls, work},
    stalls as (wall-clock ns at wake-up, lateness s), work as the reference work's duration (s) every
    WORK_EVERY wake-ups."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        fifo = True
    except OSError:
        fifo = False
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    t0 = time.monotonic()
    target = t0
    stalls, n, work = [], 0, []
    while not stop and time.monotonic() - t0 < seconds:
        target += period_s
        d = target - time.monotonic()
        if d > 0:
            time.sleep(d)
        now = time.monotonic()
        late = now - target
        n += 1
        if late > STALL_S:
            stalls.append((time.time_ns(), late))
            target = now                          # re-phase: one stall is one event, not a burst of them
        if n % WORK_EVERY == 0:
            work.append(work_unit())
            target = time.monotonic()             # the work is not a late wake-up
    res = {"fifo": fifo, "priority": priority if fifo else 0, "seconds": time.monotonic() - t0, "wakeups": n,
           "stalls": stalls, "work": work}
    if out:
        with open(out, "w") as f:
            json.dump(res, f)
    return res


def coincidence(stalls, windows, min_late_s: float = 1e-3) -> float:
    """Fraction of wall-clock windows [(start_ns, end_ns)] that overlap a stall longer than `min_late_s`
    (a stall occupies [wake-up - lateness, wake-up])."""
    iv = sorted((t - int(l * 1e9), t) for t, l in stalls if l > min_late_s)
    if not windows:
        return 0.0
    starts = [a for a, _ in iv]
    reach = list(itertools.accumulate((b for _, b in iv), max))   # latest end among stalls started so far
    hit = 0
    for a, b in windows:
        i = bisect.bisect_right(starts, b)          # stalls that start before the window ends ...
        if i and reach[i - 1] >= a:                 # ... and one of them ends after it starts
            hit += 1
    return hit / len(windows)


def summarize(res: dict) -> dict:
    secs = max(res["seconds"], 1e-9)
    late = [l for _, l in res["stalls"]]
    out = {"fifo": res["fifo"], "seconds": secs, "wakeups": res["wakeups"],
           "stalls_over_2ms_per_s": sum(1 for l in late if l > 2e-3) / secs,
           "stalls_over_4ms_per_s": sum(1 for l in late if l > 4e-3) / secs,
           "max_stall_ms": 1e3 * max(late, default=0.0),
           "stalled_pct": 100.0 * sum(late) / secs}
    work = sorted(res.get("work", []))
    if work:
        out["work_us_median"] = 1e6 * work[len(work) // 2]
        out["work_us_p90"] = 1e6 * work[int(0.9 * (len(work) - 1))]
    return out


def slowdown(stage: dict, reference_us: float) -> float:
    """How much slower the host was during a stage than at the quickest moment of the same bench run: the
    stage's median reference work over `reference_us` (nan without the numbers)."""
    us = stage.get("work_us_median")
    if us is None or not reference_us:
        return float("nan")
    return us / reference_us


def siblings(samples: int = 300) -> dict:
    """The reference work pinned to CPU 0, alone and beside a pure-Python process busy on CPU 1 (medians, µs).
    On a machine whose two virtual CPUs share one physical core (hyperthreads) or its caches, the same work
    takes longer while the other CPU is busy: the graph's processes slow each other down even when none of
    them waits. Needs two CPUs (else {})."""
    if len(os.sched_getaffinity(0)) < 2:
        return {}
    cpus = sorted(os.sched_getaffinity(0))[:2]
    old = os.sched_getaffinity(0)

    def median_us() -> float:
        w = sorted(work_unit() for _ in range(samples))
        return 1e6 * w[len(w) // 2]

    os.sched_setaffinity(0, {cpus[0]})
    try:
        alone_us = median_us()
        hog = subprocess.Popen([sys.executable, "-c", f"import os\nos.sched_setaffinity(0, {{{cpus[1]}}})\nwhile 1: pass"])
        try:
            time.sleep(0.3)
            busy_us = median_us()
        finally:
            hog.kill()
            hog.wait()
    finally:
        os.sched_setaffinity(0, old)
    return {"alone_us": alone_us, "other_cpu_busy_us": busy_us, "slowdown": busy_us / alone_us}


def alone(seconds: float) -> dict:
    return summarize(run(seconds))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--out", default=None, help="write the raw stalls here (JSON) instead of a summary")
    a = ap.parse_args(argv)
    if a.out:
        run(a.seconds, out=a.out)
        return 0
    print(json.dumps(alone(a.seconds), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
