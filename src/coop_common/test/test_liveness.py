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


def test_a_check_after_the_checker_itself_stalled_restarts_the_silence():
    """A controller SIGSTOPped for 12 s (sim_timeout 10 s, checks every 0.5 s): its first check after the stop does
    not call the sim lost, as the states and run state sent meanwhile are still to be taken; the silence counts
    from the wake-up, and a sim that is really gone is lost one timeout later."""
    c = Clock()
    h = Heartbeat(10.0, c, period=0.5)
    h.beat()
    c.t = 0.5
    assert not h.check()
    c.t = 12.5                                 # the next check, 12 s later: the process was stopped
    assert not h.check() and h.silent_for() == 0.0
    lost = []
    for k in range(1, 25):                     # then on time, every 0.5 s, and still no state
        c.t = 12.5 + 0.5 * k
        lost += [c.t] if h.check() else []
    assert lost == [23.0]                      # 10.5 s after the wake-up: more than the 10 s it watched
    h2 = Heartbeat(10.0, c, period=0.5)        # checks on time: the silence is the upstream's
    c.t = 0.0
    h2.beat()
    for k in range(1, 22):
        c.t = 0.5 * k
        assert h2.check() == (k == 21)
