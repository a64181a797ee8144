"""exchange.py: the timing rule and the peer store (lockstep waits, realtime falls back and counts)."""
from collections import namedtuple

import pytest

from coop_common.exchange import OWN_HISTORY, PEER_HISTORY, STALE_WINDOW, PeerExchange, peer_step_for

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
