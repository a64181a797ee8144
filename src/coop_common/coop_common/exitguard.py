"""A bounded exit: a node asked to stop, or done with its work, ends within a known time, with its own exit code.

Two moments are bounded (`runtime.spin_node` uses both):

- **after the node's own work** (its `on_stop`: the recorder's bag is closed by then). What is left is middleware
  teardown: acknowledgements, the executor, the node, the context, the DDS participant at interpreter exit. A hang
  there must not keep the process alive: a runner waits for it, a graph cannot stop, and a test fails on a node that
  did its job;
- **after SIGINT/SIGTERM, until the node's `on_stop` starts.** Python runs a signal handler only in the main thread,
  between bytecodes: a main thread stuck in C++ never runs it. `SignalWatch` learns of the signal from CPython's C
  handler (signal.set_wakeup_fd) on its own thread, and arms a guard that `spin_node` cancels once `on_stop` starts.

`LoopWatch` reports, once and without ending anything, a node loop that has not come back for a long time: where a
main thread hangs before any stop.

`ExitGuard.arm(code)` starts two clocks:

- after `limit` s, a watcher thread writes one line naming the step it is stuck in, every thread's Python stack, and
  ends the process with `code()` (os._exit). It needs the GIL, so it covers waits that release it (the usual case
  for a call into C++);
- after `limit + backstop` s, faulthandler's own C thread (no GIL) writes the stacks once. It covers a wait that
  holds the GIL (seen: rcl's node teardown), and interpreter finalisation, where Python threads no longer run.
  faulthandler has one such clock per process: the guard armed last owns it;
- `grace` s after that, a POSIX timer (`NativeExit`: glibc runs `_exit(code)` on a thread of its own, no GIL, no
  Python) ends the process with the code `code()` had when the guard was armed. The node's work is done by then;
  what a hang or a teardown slower than this costs is the middleware's goodbye (its peers drop its endpoints at
  their lease's end).

No rclpy here: the guard is unit-tested alone, with real processes that hang.
"""
from __future__ import annotations

import ctypes
import faulthandler
import os
import select
import signal
import sys
import threading
import time


class _Sigval(ctypes.Union):
    _fields_ = [("sival_int", ctypes.c_int), ("sival_ptr", ctypes.c_void_p)]


class _Sigevent(ctypes.Structure):          # glibc's struct sigevent (64 bytes), SIGEV_THREAD's members
    _fields_ = [("sigev_value", _Sigval), ("sigev_signo", ctypes.c_int), ("sigev_notify", ctypes.c_int),
                ("sigev_notify_function", ctypes.c_void_p), ("sigev_notify_attributes", ctypes.c_void_p),
                ("_pad", ctypes.c_byte * 32)]


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


SIGEV_THREAD = 2
CLOCK_MONOTONIC = 1

STOP_LIMIT = 10.0        # s after a signal (and the drain): the node's loop has ended and its on_stop begun
TEARDOWN_LIMIT = 10.0    # s after the publishers' flush: the rest of a node's exit
BACKSTOP = 10.0          # s after a guard's limit: faulthandler writes the stacks, whatever holds the GIL
GRACE = 1.0              # s after the backstop: the POSIX timer ends the process
DRAIN_TIMEOUT = 2.0      # s a node's executor still runs after a stop, by default
FLUSH_TIMEOUT = 4.0      # s a node waits for its publishers' acknowledgements, by default


def stop_bound(drain_timeout: float = DRAIN_TIMEOUT, flush_timeout: float = FLUSH_TIMEOUT) -> float:
    """The longest a node takes from SIGINT/SIGTERM to its end when every guard must fire and its own `on_stop` is
    quick: a runner that waits this long sees the node's own exit code and its stacks, not a SIGKILL of its own."""
    return drain_timeout + max(STOP_LIMIT, flush_timeout + TEARDOWN_LIMIT) + BACKSTOP + GRACE


class NativeExit:
    """`_exit(code)` after `seconds`, from a thread glibc starts for a POSIX timer (timer_create, SIGEV_THREAD): it
    runs no Python and needs no GIL, so it ends a process whose main thread waits in C++ holding the GIL. `cancel()`
    disarms it. Where the C library has no timer_create, it is a no-op (`armed` False)."""

    def __init__(self, seconds: float, code: int):
        self.armed = False
        self._timer = ctypes.c_void_p()
        try:
            self._libc = ctypes.CDLL(None, use_errno=True)
            create, settime = self._libc.timer_create, self._libc.timer_settime
        except (OSError, AttributeError):
            return
        ev = _Sigevent()
        ev.sigev_notify = SIGEV_THREAD
        ev.sigev_value.sival_int = int(code)
        ev.sigev_notify_function = ctypes.cast(self._libc._exit, ctypes.c_void_p).value
        if create(CLOCK_MONOTONIC, ctypes.byref(ev), ctypes.byref(self._timer)) != 0:
            return
        when = _Itimerspec()
        when.it_value.tv_sec = int(seconds)
        when.it_value.tv_nsec = int(round((seconds - int(seconds)) * 1e9))
        self.armed = settime(self._timer, 0, ctypes.byref(when), None) == 0

    def cancel(self):
        if self.armed:
            self._libc.timer_delete(self._timer)
            self.armed = False


class ExitGuard:
    def __init__(self, limit: float, backstop: float = BACKSTOP, out=None, what: str = "the node's work ended",
                 grace: float = GRACE):
        self.limit = float(limit)
        self.backstop = float(backstop)
        self.grace = float(grace)
        self._native = None
        self.out = out if out is not None else sys.stderr
        self.what = what
        self.step = "not armed"
        self._armed = False
        self._cancelled = threading.Event()
        self._lock = threading.Lock()          # arm (any thread) against cancel (the main thread)

    def arm(self, code=lambda: 0):
        """From now on the process ends within `limit` s with `code()` (if the watcher gets the GIL); its stacks are
        written at `limit + backstop` s in any case, and it ends `grace` s later with the code it has now, whatever
        holds the GIL. A no-op once armed or cancelled."""
        with self._lock:
            if self._armed or self._cancelled.is_set():
                return
            self._armed = True
            faulthandler.dump_traceback_later(self.limit + self.backstop, exit=False, file=self.out)
            self._native = NativeExit(self.limit + self.backstop + self.grace, int(code()))
        threading.Thread(target=self._watch, args=(code,), name="exit_guard", daemon=True).start()

    def cancel(self):
        """Stand down for good (the next guard takes over)."""
        with self._lock:
            self._cancelled.set()
            if self._armed:
                faulthandler.cancel_dump_traceback_later()
                self._native.cancel()

    def at(self, step: str):
        """Name the step that runs now (the line written on a hang names it)."""
        self.step = step

    def _watch(self, code):
        if self._cancelled.wait(self.limit):
            return
        rc = int(code())
        self.out.write(f"exit guard: still running {self.limit:g} s after {self.what} (in: {self.step}); "
                       f"exiting with code {rc}\n")
        faulthandler.dump_traceback(file=self.out, all_threads=True)
        self.out.flush()
        os._exit(rc)


class SignalWatch:
    """Arm `guard` (with `code`) from a thread of its own when SIGINT or SIGTERM arrives, whatever the main thread is
    doing. Call it from the main thread, after the Python handlers are installed (set_wakeup_fd needs one)."""

    def __init__(self, guard: ExitGuard, code=lambda: 0):
        r, w = os.pipe2(os.O_NONBLOCK | os.O_CLOEXEC)
        self._w = w
        self._old = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        threading.Thread(target=self._watch, args=(r, guard, code), name="signal_watch", daemon=True).start()

    @staticmethod
    def _watch(r, guard, code):
        select.select([r], [], [])
        guard.at("waiting for the node to stop")
        guard.arm(code)

    def close(self):
        """Give the wakeup fd back (the watch thread stays blocked: it is a daemon)."""
        signal.set_wakeup_fd(self._old)


class LoopWatch:
    """Report once, with every thread's stack, a loop that has not come back for `stall` s (`beat()` each pass):
    where a node's main thread hangs, which nothing else would show. It never ends the process."""

    def __init__(self, stall: float, out=None):
        self.stall = float(stall)
        self.out = out if out is not None else sys.stderr
        self.last = time.monotonic()
        self._stopped = threading.Event()
        threading.Thread(target=self._watch, name="loop_watch", daemon=True).start()

    def beat(self):
        self.last = time.monotonic()

    def stop(self):
        self._stopped.set()

    def _watch(self):
        while not self._stopped.wait(min(1.0, self.stall)):
            away = time.monotonic() - self.last
            if away >= self.stall:
                self.out.write(f"loop watch: the node's loop has not come back for {away:.1f} s; every thread's "
                               "stack:\n")
                faulthandler.dump_traceback(file=self.out, all_threads=True)
                self.out.flush()
                return
