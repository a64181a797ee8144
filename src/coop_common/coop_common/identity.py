"""Run identity, without ROS: the run id a sim creates at start, the binding
every other node makes to the first run id it sees, and the sim's per-arm binding to one controller
instance. Clocks are injected, so the policies are unit-tested with a fake one (test_identity.py).

This is mix-up protection (two graphs on one ROS_DOMAIN_ID, a stray test publisher, a controller left
over from an earlier run), not security: anyone on the domain can forge any of it. The README's
"Security" section says what to use on a shared network (SROS2 on a real Jazzy install).
"""
from __future__ import annotations

import secrets
import time


RUN_ID_HEX = 32


def new_run_id() -> str:
    """A random 128-bit run id as 32 hex digits; new every time a sim starts."""
    return secrets.token_hex(RUN_ID_HEX // 2)


def new_instance() -> int:
    """A random non-zero 63-bit instance id for one controller process (fits a ROS uint64 and an int64)."""
    return secrets.randbits(63) | 1


class RunBinding:
    """Bind to the first run id seen; afterwards accept only that one, and count what was rejected."""

    def __init__(self):
        self.run_id = None
        self.rejected = 0
        self.foreign = set()           # the other run ids seen (bounded: only the first few are kept)

    @property
    def bound(self) -> bool:
        return self.run_id is not None

    def bind(self, run_id: str) -> bool:
        """Bind if not bound yet; True if `run_id` is (now) ours."""
        if not run_id:
            return False
        if self.run_id is None:
            self.run_id = run_id
        return run_id == self.run_id

    def accept(self, run_id: str) -> bool:
        """True for a message of our run. A message before binding binds (the first run id seen wins);
        an empty or other run id is rejected and counted."""
        if self.bind(run_id):
            return True
        self.rejected += 1
        if len(self.foreign) < 16:
            self.foreign.add(run_id)
        return False


# 2 s: a restart takes longer than that anyway (process start, imports), while an alive controller on a loaded host
# can take 0.5 s for one lockstep step; with 0.5 s a second graph's fast controller once took over a slow arm
REBIND_AFTER_S = 2.0

class InstanceGate:
    """The sim's binding of each arm to one controller instance. The first valid command of an arm binds its
    instance. A command of another instance is foreign while the bound one is alive; once the bound one has been
    silent for `rebind_after` s *and* has left the graph, the new one is taken over (a restarted controller) and
    `admit` says so. `writers(a)`, if given, is the number of command writers of arm a the middleware still sees;
    the old instance has left when only the new one is there (its participant's lease expired or it said
    goodbye). A silent writer that is still on the graph (a stalled process) is never replaced: one owner per
    command interface, as ros2_control has it."""

    def __init__(self, n_arms: int, rebind_after: float = REBIND_AFTER_S, clock=time.monotonic, writers=None):
        self.bound = [None] * n_arms
        self.last = [None] * n_arms    # clock time of the bound instance's last valid command
        self.rebind_after, self.clock = float(rebind_after), clock
        self.writers = writers
        self.rebinds = [0] * n_arms
        self.held_off = [0] * n_arms   # commands of a new instance refused because the bound one is still there

    def admit(self, a: int, instance: int):
        """'ok', 'bound' (first binding), 'rebound' (a new instance took over) or 'foreign'."""
        if instance == self.bound[a]:
            return "ok"
        now = self.clock()
        if self.bound[a] is None:
            self.bound[a], self.last[a] = instance, now
            return "bound"
        if now - self.last[a] >= self.rebind_after:
            if self.writers is not None and self.writers(a) > 1:
                self.held_off[a] += 1
                return "still_there"
            self.bound[a], self.last[a] = instance, now
            self.rebinds[a] += 1
            return "rebound"
        return "foreign"

    def heard(self, a: int):
        """Call when the bound instance's command was valid and taken."""
        self.last[a] = self.clock()


class Ownership:
    """A controller's view of its arm's binding, from the run states (RunState.bound_instances and .rebinds). The
    arm is lost when a run state shows it rebound (its rebind count above the one this controller first saw) to
    another instance: the sim took it over while this process was stalled past its lease. A restarted controller
    that joins while the old instance is still shown bound has lost nothing: that binding is older than itself."""

    def __init__(self, instance: int):
        self.instance = int(instance)
        self.first_rebinds = None
        self.lost_to = None

    def update(self, bound: int, rebinds: int) -> bool:
        """True exactly once: when the arm has been rebound to another instance since this controller joined."""
        if self.first_rebinds is None:
            self.first_rebinds = int(rebinds)
            return False
        bound = int(bound)
        if self.lost_to is None and bound and bound != self.instance and int(rebinds) > self.first_rebinds:
            self.lost_to = bound
            return True
        return False
