"""liveness.py: a heartbeat timeout reports once, re-arms on a new beat, and never fires before the first beat."""
from coop_common.liveness import Heartbeat, specs


class Clock:
    t = 0.0

    def __call__(self):
        return self.t


def test_heartbeat_reports_a_silence_once_and_rearms():
    c = Clock()
    h = Heartbeat(5.0, c)
    c.t = 100.0
    assert not h.check()                       # no beat yet: start-up is not a loss
    h.beat()
    c.t = 104.9
    assert not h.check()
    c.t = 105.1
    assert h.check() and h.lost and not h.check()       # once
    assert abs(h.silent_for() - 5.1) < 1e-9
    h.beat()
    assert not h.lost
    c.t = 111.0
    assert h.check()


def test_zero_timeout_never_fires_and_specs_are_ranged():
    c = Clock()
    h = Heartbeat(0.0, c)
    h.beat()
    c.t = 1e9
    assert not h.check()
    t, a = specs("sim", 5.0)
    assert t.name == "sim_timeout" and t.lo == 0.0 and a.name == "on_sim_lost" and a.choices == ("wait", "exit")
