"""The node runtime: how every coop_annr node is started, spun and stopped; the one place the executor
is chosen.

Measured on these 2-core machines (docs/architecture.md): SingleThreadedExecutor burns ~90 % of a
core and misses most 1 kHz deadlines; rclpy.experimental.EventsExecutor is about twice as fast at
half the CPU, but its spin() without a timeout hangs, so we only ever call spin_once(timeout).
Set COOP_EXECUTOR=single to fall back to SingleThreadedExecutor.
"""
from __future__ import annotations

import contextlib
import faulthandler
import gc
import os
import signal
import threading
import time

import rclpy
from rclpy.signals import SignalHandlerOptions

from .contract import Exit
from .exitguard import DRAIN_TIMEOUT, FLUSH_TIMEOUT, STOP_LIMIT, TEARDOWN_LIMIT, ExitGuard, LoopWatch, SignalWatch
from .params import check_overrides
from .spec import Spec


LOOP_STALL = 20.0                # s: a loop pass that takes this long is reported once, with every thread's stack
STACKS_SIGNAL = signal.SIGUSR1    # a node writes every thread's stack on it (see `init`)
STOP = threading.Event()          # set by SIGINT/SIGTERM from `init` on; `spin_node` stops on it
_OLD_HANDLERS = {}


def _on_signal(signum, frame):
    STOP.set()


def init(args=None):
    """rclpy.init without rclpy's own signal handlers. SIGINT/SIGTERM are caught from here on, so a
    Ctrl-C while the node is still starting (discovery, numba warm-up) is a clean stop, not a
    KeyboardInterrupt: `spin_node` sees it and runs the node's normal shutdown. From here on `STACKS_SIGNAL`
    (SIGUSR1) writes every thread's Python stack to stderr (faulthandler, no GIL needed): where a node hangs."""
    STOP.clear()
    for s in (signal.SIGINT, signal.SIGTERM):
        _OLD_HANDLERS.setdefault(s, signal.signal(s, _on_signal))
    faulthandler.register(STACKS_SIGNAL, all_threads=True)     # `kill -USR1 <pid>`: every thread's stack on stderr
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)


def dds_thread_settings(node_name: str, args=None) -> str | None:
    """Before rclpy.init: give Fast DDS the thread settings of the `realtime_priority` this node's command line asks
    for (coop_common.ddsthreads), so each DDS thread is created with its scheduling; the profile's path, or None.
    Nothing is set, silently, for a command line rcl or the node will refuse in one line of its own (a missing
    params file, a priority out of range) or a priority this user may not take (set_realtime_priority says so); a
    base profile that cannot be read is one warning. The by-name layout of set_realtime_priority applies in any case."""
    import sys
    from . import ddsthreads, rtsched
    from .rosargs import argv_values
    import yaml
    try:
        asked = argv_values(sys.argv if args is None else args, node_name).get(REALTIME_PRIORITY.name, 0)
        priority = REALTIME_PRIORITY.check(asked)          # ParameterError is a ValueError
    except (OSError, ValueError, TypeError, yaml.YAMLError):
        return None
    if not ddsthreads.settings(priority) or not rtsched.fifo_permitted(priority):
        return None
    try:
        return ddsthreads.install(priority)
    except (OSError, ValueError) as exc:
        print(f"{node_name}: no Fast DDS thread settings ({exc}); the threads are placed by name", file=sys.stderr)
        return None


def make_node(cls, what: str, args=None, realtime_name: str | None = None):
    """rclpy.init + construct the node; a bad parameter, a missing or malformed params file or a bad
    path is one clear line on stderr and None (the caller exits 2) instead of a traceback. `realtime_name`: the
    node's name, for a node with `realtime_priority` (its DDS threads get their settings at creation)."""
    profile = None if realtime_name is None else dds_thread_settings(realtime_name, args)
    try:
        return _construct(cls, what, args)
    finally:
        if profile is not None:                # read when the node's participant was created: not needed any more
            os.unlink(profile)


def _construct(cls, what: str, args):
    import sys
    from rclpy._rclpy_pybind11 import RCLError
    try:
        init(args)
    except RCLError as exc:                    # e.g. --params-file that does not exist or is not YAML
        print(f"{what}: cannot start: {str(exc).splitlines()[0]}", file=sys.stderr)
        return None
    node = None
    try:
        node = cls()
        check_overrides(node, args)
        return node
    except (ValueError, OSError) as exc:       # ParameterError is a ValueError
        print(f"{what}: {exc}", file=sys.stderr)
        with refused_teardown() as guard:
            if node is not None:
                guard.at("destroying the node")
                node.destroy_node()
            guard.at("shutting rclpy down")
            rclpy.try_shutdown()
        return None


@contextlib.contextmanager
def refused_teardown(what: str = "the refusal"):
    """Bound the teardown of a node that refused its parameters: a middleware hang there (a node's or a
    participant's destruction) ends the process within `TEARDOWN_LIMIT` s with Exit.BAD_INPUT and every thread's
    stack, instead of keeping a refused node alive; its line names `what`. The guard stands down when the block
    ends."""
    guard = ExitGuard(TEARDOWN_LIMIT, what=what)
    guard.arm(lambda: Exit.BAD_INPUT)
    try:
        yield guard
    finally:
        guard.cancel()


def build_or_destroy(node, build):
    """Run a node's `build()` right after rclpy created it; if it raises (a refused parameter), destroy the node
    before the error goes on, so no parameter service of a node that never ran is left on the graph (in-process
    users: a second node of the same name would share its service names)."""
    try:
        build()
    except BaseException as exc:
        with refused_teardown(f"the refusal ({exc})") as guard:
            guard.at("destroying the node")
            node.destroy_node()
        raise


def wall_timer(node, period_s: float, callback):
    """A timer on the steady (wall) clock, whatever `use_sim_time` says: the sim produces sim time itself and
    must never wait on it, and liveness timeouts are about wall time (a frozen run must still be noticed)."""
    from rclpy.clock import Clock, ClockType
    return node.create_timer(period_s, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


def make_executor():
    kind = os.environ.get("COOP_EXECUTOR", "events")
    if kind == "single":
        return rclpy.executors.SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


REALTIME_PRIORITY = Spec("realtime_priority", 0, "SCHED_FIFO priority 1-99 for this node's loop thread (the "
                         "middleware's receive threads one below, every other thread normal; needs CAP_SYS_NICE); "
                         "0 = normal scheduling", lo=0, hi=99)
CPU_AFFINITY = Spec("cpu_affinity", [], "CPUs this node's threads may run on (e.g. [1]); empty = every CPU",
                    length=-1, optional=True, elem="int", lo=0)


def check_cpu_affinity(cpus) -> None:
    """Refuse (ParameterError) a `cpu_affinity` with a CPU this process may not run on."""
    from . import rtsched
    from .spec import ParameterError
    why = rtsched.check_cpus(cpus) if cpus else None
    if why:
        raise ParameterError(f"parameter 'cpu_affinity' = {list(cpus)}: {why}")


def set_realtime_priority(node, priority: int, cpu_affinity=()) -> bool:
    """The real-time layout of coop_common.rtsched for the calling thread as the loop thread (call it after the
    executor exists, from the thread that spins it), plus mlockall; `cpu_affinity` pins the process. 0 = leave the
    scheduling alone. Without the privilege it logs one warning and the node runs on as before."""
    from . import rtsched
    log = node.get_logger()
    if cpu_affinity:
        try:
            rtsched.pin(cpu_affinity)
            log.info(f"cpu_affinity: every thread on CPUs {sorted(cpu_affinity)}")
        except OSError as exc:
            log.warning(f"cpu_affinity {list(cpu_affinity)}: not applied ({exc})")
    if priority <= 0:
        return False
    def demoted():
        log.error(f"realtime_priority {priority}: a real-time thread ran {rtsched.RTTIME_SOFT_S:g} s without "
                  "blocking; every thread is back under normal scheduling, so it cannot hold a core")

    try:
        rtsched.guard(demoted)
        placements = rtsched.place(threading.get_native_id(), int(priority))
    except (OSError, ValueError) as exc:
        rtsched.demote_all()
        log.warning(f"realtime_priority {priority}: not applied ({exc}); running with normal scheduling")
        return False
    why = rtsched.lock_memory()
    if why:
        log.warning(f"mlockall: not applied ({why}); pages may fault inside a period")
    receive = [p.name for p in placements if p.role == "receive"]
    log.info(f"realtime_priority: loop thread SCHED_FIFO {priority}, {len(receive)} receive threads SCHED_FIFO "
             f"{priority - 1} ({', '.join(receive)}), {len(placements) - len(receive) - 1} other threads normal"
             + ("" if why else "; memory locked"))
    return True


def place_late_threads(priority: int) -> None:
    """The real-time layout once more, from the loop thread: threads started since `set_realtime_priority` (the
    executor's) inherited the loop thread's SCHED_FIFO and go back under normal scheduling."""
    from . import rtsched
    rtsched.place(threading.get_native_id(), int(priority))


def flush_publishers(node, timeout_sec: float = 4.0) -> list:
    """Wait until every reliable subscriber has acknowledged everything `node` published, at most
    `timeout_sec` in all; return the topics still unacknowledged (logged as one warning). A process
    that exits before this loses what the middleware had not delivered yet: its writers' history
    dies with it (the tail of a run, for a recorder that is a few messages behind). Readers acknowledge
    only on a writer heartbeat: every 3 s by Fast DDS's default (hence the 4 s bound), 0.1 s with the
    profile coop_common installs (config/fastdds.xml)."""
    from rclpy.duration import Duration
    end = time.monotonic() + timeout_sec
    pending = []
    for pub in list(node.publishers):
        left = max(0.0, end - time.monotonic())
        try:
            acked = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except Exception as exc:             # e.g. the context is already gone: report, never block the exit
            node.get_logger().warning(f"flush of {pub.topic_name} failed: {exc}")
            acked = False
        if not acked:
            pending.append(pub.topic_name)
    if pending:
        node.get_logger().warning(f"exiting with messages not acknowledged within {timeout_sec} s on {pending}")
    return pending


def spin_node(node, stop_when=lambda: False, on_stop=None, timeout_sec: float = 0.05, poll=None,
              realtime_priority: int = 0, cpu_affinity=(), drain_while=None, drain_timeout: float = DRAIN_TIMEOUT,
              flush_timeout: float = FLUSH_TIMEOUT, exit_code=lambda: 0) -> int:
    """Spin until SIGINT/SIGTERM or `stop_when()`; then call `on_stop()`, clean up, return `exit_code()`.

    `poll()`, if given, runs every iteration and returns how long the executor may block (s): a
    deadline scheduler for wall-clock loops that rclpy timers cannot hold on a loaded 2-core machine.
    `realtime_priority` > 0 puts the loop thread under SCHED_FIFO, `cpu_affinity` pins the process
    (see `set_realtime_priority`).
    `drain_while()`, if given, keeps the executor running after the stop while it returns True (at most
    `drain_timeout` s), so callbacks for messages the middleware already delivered still run.
    Before the node is destroyed, its publishers are flushed (`flush_publishers`, `flush_timeout` s).
    Both ends are bounded (coop_common.exitguard). After `on_stop()`, the process ends at most `TEARDOWN_LIMIT` s
    after the flush, with `exit_code()`, unless a wait holds the GIL (then its stacks are written, and it runs on).
    After SIGINT/SIGTERM, a loop that has not reached `on_stop()` within `drain_timeout + STOP_LIMIT` s (a main
    thread stuck in C++ never runs Python's handler) is ended with Exit.FAILED and every thread's stack. A loop
    pass that takes `LOOP_STALL` s is reported once, with every thread's stack (a hang before any stop), and not
    ended."""
    if not _OLD_HANDLERS:                                     # `init` was not used: catch from now on
        STOP.clear()
        for s in (signal.SIGINT, signal.SIGTERM):
            _OLD_HANDLERS[s] = signal.signal(s, _on_signal)
    # Real-time hygiene: move start-up objects out of the collector's reach and make the cyclic GC rare,
    # so that no multi-millisecond gen-2 pause lands inside a control period.
    gc.collect()
    gc.freeze()
    gc.set_threshold(700, 10, 1000)         # young collections stay small; full ones become rare
    executor = make_executor()
    executor.add_node(node)
    stopping = ExitGuard(drain_timeout + STOP_LIMIT, what="SIGINT/SIGTERM")
    watch = SignalWatch(stopping, code=lambda: Exit.FAILED)
    loop = LoopWatch(LOOP_STALL)
    # after the watchers' threads exist: the layout places them under normal scheduling (a thread started later
    # from the loop thread would inherit its SCHED_FIFO)
    place_again = set_realtime_priority(node, realtime_priority, cpu_affinity)     # True: FIFO applied
    try:
        while rclpy.ok() and not STOP.is_set() and not stop_when():
            loop.beat()
            wait = timeout_sec if poll is None else max(0.0, min(timeout_sec, poll()))
            executor.spin_once(timeout_sec=wait)
            if place_again:      # the executor starts its own threads on its first spin, at the loop's SCHED_FIFO
                place_late_threads(realtime_priority)
                place_again = False
        if drain_while is not None:
            end = time.monotonic() + drain_timeout
            while rclpy.ok() and drain_while() and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.02)
    finally:
        loop.stop()
        stopping.cancel()
        watch.close()
        if on_stop is not None:
            on_stop()
        guard = ExitGuard(flush_timeout + TEARDOWN_LIMIT)
        guard.arm(exit_code)
        guard.at("flushing the publishers")
        flush_publishers(node, flush_timeout)
        guard.at("removing the node from the executor")
        executor.remove_node(node)
        if hasattr(executor, "shutdown"):
            guard.at("shutting the executor down")
            executor.shutdown(timeout_sec=1.0)
        guard.at("destroying the node")
        node.destroy_node()
        guard.at("shutting rclpy down")
        rclpy.try_shutdown()
        guard.at("interpreter exit")
        # The node is down and the process exits: a Ctrl-C or a runner's SIGINT landing now (interpreter and numba
        # teardown, ~0.1 s) must not turn a clean exit into -SIGINT. Python's finalisation resets a Python handler to
        # SIG_DFL, but leaves SIG_IGN alone.
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, signal.SIG_IGN)
        _OLD_HANDLERS.clear()
    return exit_code()
