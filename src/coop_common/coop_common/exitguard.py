"""A bounded exit: once a node's own work is done, its process ends within a known time, with its own exit code.

What is left after the node's work is middleware teardown (acknowledgements, the executor, the node, the context, the
DDS participant at interpreter exit). A hang there must not keep the process alive: a runner waits for it, a graph
cannot stop, and a test fails on a node that did its job. `ExitGuard.arm(code)` starts two clocks:

- after `limit` s, a watcher thread writes one line naming the step it is stuck in, every thread's Python stack, and
  ends the process with `code()` (os._exit). It needs the GIL, so it covers waits that release it (the usual case
  for a call into C++);
- after `limit + backstop` s, faulthandler's own C thread (no GIL) writes the stacks and ends the process with
  code 1. It covers a hang that holds the GIL, and interpreter finalisation, where Python threads no longer run.

No rclpy here: the guard is unit-tested alone, with real processes that hang.
"""
from __future__ import annotations

import faulthandler
import os
import sys
import threading


class ExitGuard:
    def __init__(self, limit: float, backstop: float = 5.0, out=None):
        self.limit = float(limit)
        self.backstop = float(backstop)
        self.out = out if out is not None else sys.stderr
        self.step = "not armed"
        self._armed = False

    def arm(self, code=lambda: 0):
        """From now on the process ends within `limit` s (`code()`), or `limit + backstop` s (code 1)."""
        if self._armed:
            return
        self._armed = True
        self.step = "armed"
        faulthandler.dump_traceback_later(self.limit + self.backstop, exit=True, file=self.out)
        threading.Thread(target=self._watch, args=(code,), name="exit_guard", daemon=True).start()

    def at(self, step: str):
        """Name the teardown step that runs now (the line written on a hang names it)."""
        self.step = step

    def _watch(self, code):
        threading.Event().wait(self.limit)
        rc = int(code())
        self.out.write(f"exit guard: still running {self.limit:g} s after the node's work ended (in: {self.step}); "
                       f"exiting with code {rc}\n")
        faulthandler.dump_traceback(file=self.out, all_threads=True)
        self.out.flush()
        os._exit(rc)
