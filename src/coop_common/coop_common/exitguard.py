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
- after `limit + backstop` s, faulthandler's own C thread (no GIL) writes the stacks once, and ends nothing. It
  covers a wait that holds the GIL, and interpreter finalisation, where Python threads no longer run: there a slow
  teardown (a reader destroyed with a flood's backlog) cannot be told from a hang, so it is reported, not cut short.
  faulthandler has one such clock per process: the guard armed last owns it.

No rclpy here: the guard is unit-tested alone, with real processes that hang.
"""
from __future__ import annotations

import faulthandler
import os
import select
import signal
import sys
import threading
import time


class ExitGuard:
    def __init__(self, limit: float, backstop: float = 10.0, out=None, what: str = "the node's work ended"):
        self.limit = float(limit)
        self.backstop = float(backstop)
        self.out = out if out is not None else sys.stderr
        self.what = what
        self.step = "not armed"
        self._armed = False
        self._cancelled = threading.Event()
        self._lock = threading.Lock()          # arm (any thread) against cancel (the main thread)

    def arm(self, code=lambda: 0):
        """From now on the process ends within `limit` s with `code()` (if the watcher gets the GIL), and its stacks
        are written at `limit + backstop` s in any case. A no-op once armed or cancelled."""
        with self._lock:
            if self._armed or self._cancelled.is_set():
                return
            self._armed = True
            faulthandler.dump_traceback_later(self.limit + self.backstop, exit=False, file=self.out)
        threading.Thread(target=self._watch, args=(code,), name="exit_guard", daemon=True).start()

    def cancel(self):
        """Stand down for good (the next guard takes over)."""
        with self._lock:
            self._cancelled.set()
            if self._armed:
                faulthandler.cancel_dump_traceback_later()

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
