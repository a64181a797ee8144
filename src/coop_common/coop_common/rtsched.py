"""The real-time thread layout of a node process. No rclpy.

With `realtime_priority` P > 0 (docs/architecture.md "Real time"):
- the loop thread (the one that spins the executor, the node's step) runs SCHED_FIFO at P;
- the middleware's receive threads (Fast DDS `dds.shm.*`, `dds.udp.*`, `dds.tcp.*`, data-sharing `dds.dsha.*`) run
  SCHED_FIFO at P - 1: they deliver what wakes the loop, so they preempt normal work, but never the loop itself;
- every other thread (the Fast DDS event, asynchronous-writer, watchdog and discovery threads, BLAS workers, the
  interpreter's helpers) stays under normal scheduling, so nothing that can spin or poll holds a core at a FIFO
  priority. Threads at the same FIFO priority do not time-slice: one that spins keeps its core for ever.
A FIFO thread blocks whenever it has nothing to do, so on two cores the loop threads of three nodes and their
receive threads share the cores without starving anything for longer than one step's work.

A guard makes a livelock impossible by construction: RLIMIT_RTTIME caps the CPU time a real-time thread may use
without blocking (`RTTIME_SOFT_S`). A thread that exceeds it (it spins, or works through a backlog without ever
waiting) makes the kernel send SIGXCPU, and the handler puts every thread of the process back under normal
scheduling, so the node runs on as a normal process and says so; the hard limit (`RTTIME_HARD_S`, SIGKILL) is
reached only if even that fails.

`mlockall` keeps the process's pages resident (no page fault inside a period); `cpu_affinity` pins the whole
process to a set of CPUs. Each is one clear warning when it cannot be applied, and the node runs on.
"""
from __future__ import annotations

import ctypes
import os
import resource
import signal
import subprocess
import sys
from dataclasses import dataclass

RECEIVE_PREFIXES = ("dds.shm.", "dds.udp.", "dds.tcp.", "dds.dsha.")
RTTIME_SOFT_S = 0.5          # a real-time thread running this long without blocking is demoted (SIGXCPU)
RTTIME_HARD_S = 5.0          # ... and killed at this (only if the demotion failed)
BELOW_LOOPS = 10             # a graph's recorder runs this far below the loops' priority: it takes what they leave,
                             # before any normally scheduled process, so a 1 kHz bag keeps up on two cores


def recorder_priority(loop_priority: int) -> int:
    """The SCHED_FIFO priority of a graph's recorder whose loops run at `loop_priority` (0: none)."""
    return max(1, int(loop_priority) - BELOW_LOOPS) if loop_priority else 0
MCL_CURRENT, MCL_FUTURE = 1, 2                     # sys/mman.h


@dataclass(frozen=True)
class Placement:
    tid: int
    name: str
    role: str            # "loop" | "receive" | "normal"
    policy: int          # os.SCHED_FIFO or os.SCHED_OTHER
    priority: int


def is_receive_thread(name: str) -> bool:
    return name.startswith(RECEIVE_PREFIXES) and not name.endswith(".wdog")


def layout(threads: dict, loop_tid: int, priority: int) -> list:
    """Where each thread ({tid: name}) goes for a loop at FIFO `priority` (>= 1)."""
    out = []
    for tid, name in sorted(threads.items()):
        if tid == loop_tid:
            out.append(Placement(tid, name, "loop", os.SCHED_FIFO, priority))
        elif is_receive_thread(name) and priority > 1:
            out.append(Placement(tid, name, "receive", os.SCHED_FIFO, priority - 1))
        else:
            out.append(Placement(tid, name, "normal", os.SCHED_OTHER, 0))
    return out


def threads(pid: int | str = "self") -> dict:
    """{tid: name} of a process's threads (/proc/PID/task/*/comm); threads that exit meanwhile are left out, and a
    process that has exited has none."""
    out = {}
    base = f"/proc/{pid}/task"
    try:
        tids = os.listdir(base)
    except FileNotFoundError:
        return out
    for t in tids:
        try:
            with open(f"{base}/{t}/comm") as f:
                out[int(t)] = f.read().strip()
        except OSError:
            pass
    return out


def apply(placements) -> None:
    """Set every placement (OSError without the privilege: CAP_SYS_NICE or an rtprio limit)."""
    for p in placements:
        try:
            os.sched_setscheduler(p.tid, p.policy, os.sched_param(p.priority))
        except ProcessLookupError:
            pass                                     # the thread ended meanwhile


def place(loop_tid: int, priority: int) -> list:
    """Lay out this process's threads as they are now and apply it (OSError without the privilege); returns the
    placements. Threads started since inherit the SCHED_FIFO of the thread that started them: place again."""
    placements = layout(threads(), loop_tid, priority)
    apply(placements)
    return placements


def demote_all() -> None:
    """Every thread of this process back under normal scheduling (always permitted)."""
    place(-1, 0)


def guard(on_demoted) -> None:
    """Arm the RLIMIT_RTTIME guard for this process: on SIGXCPU every thread is demoted, then `on_demoted()` runs
    (in the main thread, from the Python signal handler)."""
    def demote(signum, frame):
        demote_all()
        on_demoted()

    signal.signal(signal.SIGXCPU, demote)
    limit = (int(RTTIME_SOFT_S * 1e6), int(RTTIME_HARD_S * 1e6))      # microseconds
    resource.setrlimit(resource.RLIMIT_RTTIME, limit)


def fifo_permitted(priority: int = 1) -> bool:
    """May this user put a thread under SCHED_FIFO `priority` (CAP_SYS_NICE or an rtprio limit)? Asked of a child
    process, so the caller's own scheduling is untouched."""
    probe = f"import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param({int(priority)}))"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0


def supervise(priority: int) -> str | None:
    """Put the calling thread (a runner that starts and stops real-time nodes) at SCHED_FIFO `priority`, with
    reset-on-fork, so its timeouts and stops still run when the nodes below it misbehave, and the processes it
    starts begin under normal scheduling. None on success, else why not."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(int(priority)))
    except OSError as exc:
        return str(exc)
    return None


def unsupervise() -> None:
    """The calling thread back under normal scheduling (the runner's run is over)."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def lock_memory() -> str | None:
    """mlockall(MCL_CURRENT | MCL_FUTURE); None on success, else why not."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        return os.strerror(ctypes.get_errno())
    return None


def yield_cpu(niceness: int) -> int:
    """Make every thread of this process at least `niceness` nice (Linux keeps niceness per thread; threads created
    later inherit their creator's), so it yields the CPU to the control loop; returns how many threads it changed."""
    changed = 0
    for tid in threads():
        try:
            if os.getpriority(os.PRIO_PROCESS, tid) < niceness:
                os.setpriority(os.PRIO_PROCESS, tid, niceness)
                changed += 1
        except ProcessLookupError:                # the thread exited meanwhile
            continue
    return changed


def pin(cpus) -> None:
    """Pin every thread of this process to `cpus` (OSError for a CPU this process may not use)."""
    for tid in threads():
        try:
            os.sched_setaffinity(tid, set(cpus))
        except ProcessLookupError:
            pass


def graph_cpus(controllers, cpus) -> dict:
    """A graph's pinning ({node: [cpu]}): the sim alone on the first of `cpus`, the controllers spread over the others
    in turn, so the plant step and the control steps that answer it run on different cores. Nodes not named float
    (the recorder, the tracker, the viewer). Fewer than two CPUs: nothing is pinned ({})."""
    cpus = sorted(cpus)
    if len(cpus) < 2:
        return {}
    rest = cpus[1:]
    out = {"sim": [cpus[0]]}
    for i, name in enumerate(controllers):
        out[name] = [rest[i % len(rest)]]
    return out


def check_cpus(cpus) -> str | None:
    """Why `cpus` cannot be this process's affinity, or None."""
    allowed = os.sched_getaffinity(0)
    bad = sorted(set(cpus) - allowed)
    if bad:
        return f"CPUs {bad} are not available to this process (allowed: {sorted(allowed)})"
    return None


@dataclass(frozen=True)
class ThreadUse:
    tid: int
    name: str
    policy: int
    priority: int
    cpu_s: float         # user + system CPU time so far
    state: str           # R running, S sleeping, D in uninterruptible wait, ...
    wchan: str           # the kernel function it waits in ("0": none)


def thread_use(pid: int) -> list:
    """Every thread of process `pid` with its scheduling, CPU time, state and wait channel (/proc/PID/task/*): what
    a watchdog reads to name the thread that held a core, or where a process that will not exit waits."""
    tick = os.sysconf("SC_CLK_TCK")
    out = []
    for tid, name in threads(pid).items():
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{pid}/task/{tid}/wchan") as f:
                wchan = f.read().strip()
        except OSError:
            continue
        # fields after "(comm)": [0] state ... utime=[11], stime=[12], rt_priority=[37], policy=[38]
        out.append(ThreadUse(tid, name, int(fields[38]), int(fields[37]), (int(fields[11]) + int(fields[12])) / tick,
                             fields[0], wchan))
    return out
