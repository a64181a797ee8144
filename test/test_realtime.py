"""The realtime graph under SCHED_FIFO (coop_common/rtsched.py): real processes, real DDS, the real scheduler,
beside two CPU-bound processes."""
import os
import subprocess
import sys
import threading
import time

import pytest

from coop_common import rtsched
from graphutil import ProgressWatch, distinct_steps, spin_until

HOG = "while True: pass"


def graph_pids(marker: str) -> dict:
    """{pid: node} of this run's sim and controllers (their command lines name the run's logs folder)."""
    out = {}
    for pid in (int(p) for p in os.listdir("/proc") if p.isdigit()):
        try:
            argv = open(f"/proc/{pid}/cmdline", "rb").read().split(b"\0")
        except OSError:
            continue
        if any(marker.encode() in a for a in argv) and any(a.endswith((b"/sim", b"/controller")) for a in argv):
            out[pid] = os.path.basename(next(a for a in argv if a.endswith((b"/sim", b"/controller"))).decode())
    return out


def busiest_fifo_thread(pids: dict) -> str:
    """The real-time thread that used the most CPU over one second, named (what held a core)."""
    before = {(pid, u.tid): u.cpu_s for pid in pids for u in rtsched.thread_use(pid)}
    time.sleep(1.0)
    rows = [(u.cpu_s - before.get((pid, u.tid), u.cpu_s), pid, u) for pid in pids for u in rtsched.thread_use(pid)
            if u.policy == os.SCHED_FIFO]
    if not rows:
        return "no SCHED_FIFO thread left"
    used, pid, u = max(rows, key=lambda r: r[0])
    return f"{pids[pid]} (pid {pid}) thread {u.name} (tid {u.tid}, FIFO {u.priority}) used {used:.0%} of a core"


@pytest.mark.wallclock
@pytest.mark.skipif(not rtsched.fifo_permitted(50), reason="SCHED_FIFO needs CAP_SYS_NICE or an rtprio limit")
def test_a_fifo_graph_at_1_khz_beside_two_cpu_hogs_never_livelocks(rclpy_ctx, tmp_path):
    from coop_bringup import graph
    hogs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(2)]
    watch = ProgressWatch(rclpy_ctx)
    out = {}

    def run():
        out["result"] = graph.run(mode="realtime", rate=1000.0, duration=5.0, name="fifo", bag_root=str(tmp_path),
                                  timeout=180, progress=False, realtime_priority=50)

    t = threading.Thread(target=run)
    t.start()
    try:
        assert watch.until_t(1.0, 90.0, stop=lambda: not t.is_alive()), "the run did not reach t = 1 s"
        started = time.monotonic()
        finished = lambda: watch.samples[-1]["finished"]                 # noqa: E731
        # the end, not t = 5 s: the sim reports its last second (t = 5, not finished) just before it finishes
        spin_until(watch.ex, finished, 14.0)
        if not finished():
            held = busiest_fifo_thread(graph_pids(str(tmp_path)))
            pytest.fail(f"4 s of a 1 kHz run took over {time.monotonic() - started:.0f} s of wall time: {held}")
    finally:
        for h in hogs:
            h.kill()
            h.wait()
        t.join(timeout=200)
        watch.close()
    bag, codes, _ = out["result"]
    assert watch.samples[-1]["step"] == 5000 and watch.samples[-1]["steps"] == 5000
    assert all(c == 0 for n, c in codes.items() if n != "graph") and "graph" not in codes, codes
    sim_log = open(os.path.join(bag + ".logs", "sim.log")).read()
    assert "done: 5000 steps" in sim_log and "loop thread SCHED_FIFO 50" in sim_log
    # the recorder runs below the loops, above the hogs; what it kept of the step path is printed
    rec_log = open(os.path.join(bag + ".logs", "recorder.log")).read()
    assert f"loop thread SCHED_FIFO {rtsched.recorder_priority(50)}" in rec_log, rec_log[-2000:]
    steps = distinct_steps(bag, period_ns=1_000_000)
    print({t: steps[t] for t in ("/arm1/joint_states", "/arm1/effort_command", "/sim/status")})
