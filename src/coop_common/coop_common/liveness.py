"""Heartbeat timeouts, without ROS: a node calls `beat()` whenever its upstream shows life and asks
`check()` now and then; the clock is injected so the policy is unit-tested with a fake one. No rclpy."""
from __future__ import annotations

import time

from .spec import Spec

ON_LOST = ("wait", "exit")
CHECK_PERIOD = 0.5          # s: how often a node checks its heartbeats (its wall timer, and Heartbeat's `period`)


def specs(what: str, default_timeout: float, default_action: str = "wait"):
    """The `<what>_timeout` / `on_<what>_lost` parameter pair a node declares for one upstream."""
    return [Spec(f"{what}_timeout", default_timeout, f"after this long without a sign of the {what}, say it is lost; "
                 "0 = never", "s", lo=0.0),
            Spec(f"on_{what}_lost", default_action, f"when the {what} is lost: wait (log once, keep waiting) | exit "
                 "(exit code 4)", choices=ON_LOST)]


class Heartbeat:
    """`period`: how often the caller checks. A check that comes more than two periods after the one before it
    (this process was stopped or starved) restarts the silence from now: the messages that came meanwhile have not
    been taken yet, and a silence this node did not watch is not its upstream's."""

    def __init__(self, timeout: float, clock=time.monotonic, period: float | None = None):
        self.timeout, self.clock, self.period = float(timeout), clock, period
        self.last = None            # no beat yet: nothing to lose (start-up waits are the caller's business)
        self.lost = False
        self.beats = 0
        self.checked = None         # when check() last ran

    def beat(self):
        self.last, self.lost = self.clock(), False
        self.beats += 1

    def silent_for(self) -> float:
        return 0.0 if self.last is None else self.clock() - self.last

    def check(self) -> bool:
        """True exactly once when the silence first exceeds the timeout (then again only after a new beat)."""
        now = self.clock()
        woke = self.period is not None and self.checked is not None and now - self.checked > 2 * self.period
        self.checked = now
        if self.timeout <= 0 or self.last is None or self.lost:
            return False
        if woke:
            self.last = now
            return False
        if now - self.last > self.timeout:
            self.lost = True
            return True
        return False
