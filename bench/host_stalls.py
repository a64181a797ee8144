"""Host stalls on demand, to judge a wall-clock test on a host as noisy as a loaded CI machine.

One process per CPU, pinned to it at SCHED_FIFO 1: it takes the CPU for a random 5-40 ms, then sleeps a random
50-300 ms, until `--seconds` have passed. Every normal thread on that CPU waits meanwhile, as it does when the
hypervisor takes the virtual CPU away; a thread at a higher FIFO priority (a realtime loop, the canary) does not.

Beside two busy loops (`python3 -c "while True: pass"`), this made the realtime watchdog test's former bound on the
healthy arm's lateness fail 19 of 20 runs, which one CI run had failed once.

  python bench/host_stalls.py --seconds 300 &      # then run the test beside it
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import sys
import time

PRIORITY = 1               # the lowest FIFO priority: above every normal thread, below every realtime loop


def stall_cpu(cpu: int, seconds: float, busy_ms, gap_ms, seed: int) -> None:
    """Take `cpu` for busy_ms (a uniform draw) every gap_ms (another), until `seconds` have passed."""
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY))
    draw = random.Random(seed + cpu)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        until = time.perf_counter() + draw.uniform(*busy_ms) / 1e3
        while time.perf_counter() < until:
            pass
        time.sleep(draw.uniform(*gap_ms) / 1e3)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, required=True, help="how long to stall the CPUs (a bound, > 0)")
    ap.add_argument("--busy-ms", type=float, nargs=2, default=(5.0, 40.0), help="range of one stall, ms")
    ap.add_argument("--gap-ms", type=float, nargs=2, default=(50.0, 300.0), help="range between two stalls, ms")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    ranges_ok = all(0 < lo <= hi for lo, hi in (a.busy_ms, a.gap_ms))
    if not (a.seconds > 0 and ranges_ok):
        print("host_stalls: --seconds must be > 0 and each range 0 < lo <= hi", file=sys.stderr)
        return 2
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except PermissionError:
        print("host_stalls: SCHED_FIFO needs root or CAP_SYS_NICE", file=sys.stderr)
        return 2
    children = []
    for cpu in sorted(os.sched_getaffinity(0)):
        pid = os.fork()
        if pid == 0:
            stall_cpu(cpu, a.seconds, a.busy_ms, a.gap_ms, a.seed)
            os._exit(0)
        children.append(pid)

    def stop(signum, frame):
        for pid in children:
            os.kill(pid, signal.SIGKILL)

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    for pid in children:
        os.waitpid(pid, 0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
