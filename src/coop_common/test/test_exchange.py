"""exchange.py: the timing rule and the peer store (lockstep waits, realtime falls back and counts)."""
from collections import namedtuple

import pytest

from coop_common.exchange import OWN_HISTORY, PEER_HISTORY, STALE_WINDOW, PeerExchange, SyncLedger, peer_step_for

Est = namedtuple("Est", "arm step")


def test_timing_rule():
    assert [peer_step_for(k) for k in range(4)] == [0, 0, 1, 2]
    assert OWN_HISTORY > STALE_WINDOW + 1 and PEER_HISTORY >= STALE_WINDOW


def test_lockstep_waits_for_exactly_the_peer_step():
    ex = PeerExchange([2])
    assert ex.pick(0) is None
    assert ex.put(Est(2, 0)) and ex.pick(0) == {2: Est(2, 0)} and ex.pick(1) == {2: Est(2, 0)}
    assert ex.pick(2) is None                              # needs step 1, has only 0: wait
    assert not ex.put(Est(3, 1)) and not ex.accepts(3)     # not a peer: refused
    assert ex.stale == 0


def test_realtime_uses_the_newest_older_estimate_within_the_window():
    ex = PeerExchange([2], realtime=True)
    ex.put(Est(2, 10))
    assert ex.pick(20) == {2: Est(2, 10)} and ex.stale == 1
    assert ex.pick(11 + STALE_WINDOW + 1) is None          # too old


def test_history_is_bounded_and_every_peer_is_needed():
    ex = PeerExchange([2, 3])
    for k in range(300):
        ex.put(Est(2, k))
    assert sorted(ex.store[2]) == list(range(299 - PEER_HISTORY, 300))      # bounded: the newest only
    ex = PeerExchange([2, 3])
    for k in range(100):
        ex.put(Est(2, k))
    assert ex.pick(100) is None                            # arm 3 is missing
    ex.put(Est(3, 99))
    assert ex.pick(100) == {2: Est(2, 99), 3: Est(3, 99)}
    with pytest.raises(ValueError):
        PeerExchange([2, 2])


def test_lockstep_takes_the_next_newer_step_when_the_peer_skipped_one_and_counts_it():
    """A peer restarted between its command and its estimate of step 9 publishes step 10 next and never 9: waiting
    for 9 deadlocked both arms (seen in the restart fault test). One writer's estimates arrive in order, so a newer
    one in the store means the step was skipped."""
    ex = PeerExchange([2])
    ex.put(Est(2, 8))
    assert ex.pick(10) is None and ex.skipped == 0         # needs 9: not there, nothing newer: wait
    ex.put(Est(2, 11))
    ex.put(Est(2, 10))
    assert ex.pick(10) == {2: Est(2, 10)} and ex.skipped == 1   # the oldest newer one
    ex.put(Est(2, 9))
    assert ex.pick(10) == {2: Est(2, 9)} and ex.skipped == 1    # the exact step wins when it is there


def test_lockstep_never_takes_a_peer_estimate_beyond_the_state_it_answers():
    """A peer's estimate of a step after k is no skipped step: the sim has passed state k (without this arm's
    command), so state k waits; the same estimate stands in for a later state it is not beyond."""
    ex = PeerExchange([2])
    ex.put(Est(2, 12))
    assert ex.pick(10) is None and ex.skipped == 0
    assert ex.pick(11) is None and ex.skipped == 0
    assert ex.pick(12) == {2: Est(2, 12)} and ex.skipped == 1


def test_one_instance_per_peer_a_second_graphs_controller_is_rejected_and_a_restart_is_taken():
    """A controller of a second graph on this domain (its own sim refused) binds to this run and publishes estimates
    with this run's id, as arm 2: they are rejected while our arm 2 is alive; a restart (the bound instance silent
    for rebind_after) is taken over."""
    t = [0.0]
    ex = PeerExchange([2], rebind_after=0.5, clock=lambda: t[0])
    assert ex.put(Est(2, 0), instance=7)                   # the first one heard binds
    assert not ex.put(Est(2, 1), instance=9) and ex.foreign == 1 and 1 not in ex.store[2]   # a stranger: rejected
    t[0] = 0.3
    assert ex.put(Est(2, 1), instance=7)
    t[0] = 0.9                                             # ours silent for 0.6 s: it was restarted
    assert ex.put(Est(2, 2), instance=9) and ex.gate.rebinds == [1]
    assert not ex.put(Est(2, 3), instance=7) and ex.foreign == 2   # the old one, back, is the stranger now


def test_the_ledger_pairs_each_step_once_per_peer_and_never_one_a_side_skipped():
    """Two peers: arm 2 sends every step, arm 3 skips step 2; this arm skips step 3. Each pair comes once, when the
    later of its two estimates is there; a pair a side skipped never comes, and the arm 2 pairs do not wait for 3."""
    ex = PeerExchange([2, 3], realtime=True)
    ledger = SyncLedger(ex)
    assert ledger.new_pairs() == []
    for k in (0, 1, 2):
        ledger.sent(Est(1, k))
    for k in (0, 1, 2, 3, 4):
        ex.put(Est(2, k))
    ex.put(Est(3, 0))
    got = [(o.step, p.arm, p.step) for o, p in ledger.new_pairs()]
    assert got == [(0, 2, 0), (1, 2, 1), (2, 2, 2), (0, 3, 0)]
    assert ledger.new_pairs() == []                         # nothing twice
    ex.put(Est(3, 1))
    ex.put(Est(3, 3))                                       # 3 skipped its step 2
    ledger.sent(Est(1, 4))                                  # this arm skipped its step 3
    got = [(o.step, p.arm, p.step) for o, p in ledger.new_pairs()]
    assert got == [(4, 2, 4), (1, 3, 1)]
    ex.put(Est(3, 4))
    assert [(o.step, p.arm, p.step) for o, p in ledger.new_pairs()] == [(4, 3, 4)]
