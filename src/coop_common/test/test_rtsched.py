"""rtsched.py: which thread of a node process runs at which priority, and what /proc tells about threads."""
import os
import subprocess
import sys
import threading
import time

import pytest

from coop_common import rtsched

FIFO_PERMITTED = rtsched.fifo_permitted()

NODE_THREADS = {100: "python", 101: "python", 102: "dds.shm.wdog", 103: "dds.ev.0", 104: "dds.udp.7400",
                105: "dds.shm.7001", 106: "dds.asyn.0.0", 107: "dds.dsha.3", 108: "dds.tcp.1", 109: "dds.udp.7411"}


def test_only_the_loop_runs_at_the_priority_receive_threads_one_below_the_rest_normal():
    placed = {p.tid: p for p in rtsched.layout(NODE_THREADS, 100, 50)}
    assert (placed[100].role, placed[100].policy, placed[100].priority) == ("loop", os.SCHED_FIFO, 50)
    receive = sorted(t for t, p in placed.items() if p.role == "receive")
    assert receive == [104, 105, 107, 108, 109]
    assert all(placed[t].policy == os.SCHED_FIFO and placed[t].priority == 49 for t in receive)
    normal = sorted(t for t, p in placed.items() if p.role == "normal")
    assert normal == [101, 102, 103, 106]                  # BLAS/helper, shm watchdog, events, asynchronous writer
    assert all(placed[t].policy == os.SCHED_OTHER and placed[t].priority == 0 for t in normal)


def test_at_priority_one_the_receive_threads_stay_normal():
    placed = rtsched.layout(NODE_THREADS, 100, 1)
    assert [p.tid for p in placed if p.policy == os.SCHED_FIFO] == [100]


def test_a_loop_thread_that_is_not_the_main_thread():
    placed = {p.tid: p.role for p in rtsched.layout(NODE_THREADS, 106, 10)}
    assert placed[106] == "loop" and placed[100] == "normal"


def test_threads_and_their_use_come_from_proc():
    done = threading.Event()
    t = threading.Thread(target=done.wait, name="probe-thread")
    t.start()
    try:
        mine = rtsched.threads()
        assert mine[threading.get_native_id()] and t.native_id in mine
        use = {u.tid: u for u in rtsched.thread_use(os.getpid())}
        me = use[threading.get_native_id()]
        assert me.policy == os.sched_getscheduler(0) and me.cpu_s > 0.0
        assert use[t.native_id].policy == os.SCHED_OTHER
        assert me.state == "R"                                        # this one reads /proc
        # the other waits on its Event's lock once it has got there; a new thread on a busy host may not have yet
        end = time.monotonic() + 30
        other = use[t.native_id]
        while (other.state != "S" or other.wchan == "0") and time.monotonic() < end:
            time.sleep(0.01)
            other = {u.tid: u for u in rtsched.thread_use(os.getpid())}[t.native_id]
        assert other.state == "S" and "futex" in other.wchan, other
    finally:
        done.set()
        t.join()


def test_cpus_this_process_may_not_use_are_named():
    allowed = sorted(os.sched_getaffinity(0))
    assert rtsched.check_cpus(allowed) is None
    assert rtsched.check_cpus([allowed[-1] + 64]) == (
        f"CPUs [{allowed[-1] + 64}] are not available to this process (allowed: {allowed})")


SPINNER = """
import os, sys, time
from coop_common import rtsched
demoted = []
rtsched.guard(lambda: demoted.append(time.monotonic()))
os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
t0 = time.monotonic()
while not demoted and time.monotonic() - t0 < 10.0:
    pass                                                   # spins at FIFO 1, never blocks
print(len(demoted), round(demoted[0] - t0, 2) if demoted else None, os.sched_getscheduler(0) == os.SCHED_OTHER)
"""


@pytest.mark.skipif(not FIFO_PERMITTED, reason="SCHED_FIFO needs CAP_SYS_NICE or an rtprio limit")
def test_a_process_that_has_exited_has_no_threads():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    assert rtsched.threads(p.pid) == {} and rtsched.thread_use(p.pid) == []


def test_a_graph_pins_the_sim_alone_and_spreads_the_controllers_over_the_other_cpus():
    ctrls = ["controller_arm1", "controller_arm2", "controller_arm3"]
    assert rtsched.graph_cpus(ctrls[:2], {0, 1}) == {"sim": [0], "controller_arm1": [1], "controller_arm2": [1]}
    assert rtsched.graph_cpus(ctrls, {3, 1, 2}) == {"sim": [1], "controller_arm1": [2], "controller_arm2": [3],
                                                    "controller_arm3": [2]}
    assert rtsched.graph_cpus(ctrls, {0}) == {}


def test_a_real_time_thread_that_spins_is_demoted_by_the_kernel_guard():
    r = subprocess.run([sys.executable, "-c", SPINNER], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    n, after, normal = r.stdout.split()
    assert n == "1" and normal == "True"
    assert rtsched.RTTIME_SOFT_S <= float(after) < rtsched.RTTIME_SOFT_S + 1.0     # the soft limit, not the 10 s
