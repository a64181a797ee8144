"""The estimate-exchange timing rule and the peer store, shared by the controller node and the batch
runner (docs/architecture.md, "timing"). No rclpy.

At step k an arm publishes its own estimate k, then computes its torque with each peer's estimate of
step `peer_step_for(k)` = max(k-1, 0): the newest one that exists without waiting a round trip.
Lockstep waits for exactly that step, unless the peer has already published a newer one: estimates of
one writer arrive in order (reliable), so then the peer skipped that step because it was restarted (its
old process died between its command and its estimate) and the step will never come; the oldest newer
one is taken and counted in `skipped` (without it both arms waited for each other forever). A newer one is
never beyond k: a peer's estimate of a step after k means the sim has stepped past state k without this arm's
command (this instance was stalled and the arm rebound to another), so state k is waited on, not answered, until
a newer state or the run state that unbinds this instance comes. Realtime takes the newest older one within
`STALE_WINDOW` steps and counts it as stale.
"""
from __future__ import annotations

import time

from .identity import REBIND_AFTER_S, InstanceGate

PEER_HISTORY = 50      # peer estimates kept per peer (steps behind the newest)
STALE_WINDOW = 40      # realtime: the oldest peer estimate still usable, in steps before peer_step_for(k)
OWN_HISTORY = PEER_HISTORY + 14   # own estimates a law keeps to time-align e_s with any usable peer step
assert OWN_HISTORY > STALE_WINDOW + 1, "a law must still hold its own estimate of every usable peer step"


def peer_step_for(k: int) -> int:
    """Step of the peer estimate an arm uses at step k."""
    return max(k - 1, 0)


class PeerExchange:
    """Peer estimates by arm id and step; `pick(k)` applies the timing rule. Anything with `.arm` and
    `.step` can be stored (the controller's Estimate)."""

    def __init__(self, peers, realtime: bool = False, rebind_after: float = REBIND_AFTER_S, clock=time.monotonic):
        self.peers = tuple(int(p) for p in peers)
        if len(set(self.peers)) != len(self.peers):
            raise ValueError(f"peer list has duplicates: {list(self.peers)}")
        self.realtime = bool(realtime)
        # one controller instance per peer (the first one heard; another only once it has been silent for
        # rebind_after s: a restart): a second graph's controller on this domain, bound to this run because its
        # own sim refused, publishes estimates with this run's id and must not become our peer
        self.gate = InstanceGate(len(self.peers), rebind_after, clock)
        self.foreign = 0              # estimates of another instance of a peer arm (rejected)
        self.store = {p: {} for p in self.peers}
        self.stale = 0                # steps answered with an older peer estimate (realtime)
        self.skipped = 0              # steps answered with a newer one: the peer skipped the step (a restart)

    def accepts(self, arm: int) -> bool:
        return arm in self.store

    def put(self, est, instance: int = 0) -> bool:
        """Store a peer estimate; False (not stored) if it is not from one of our peers, or from another instance
        of that peer than the bound one (counted in `foreign`)."""
        table = self.store.get(est.arm)
        if table is None:
            return False
        i = self.peers.index(est.arm)
        if self.gate.admit(i, int(instance)) == "foreign":
            self.foreign += 1
            return False
        self.gate.heard(i)
        table[est.step] = est
        for old in [s for s in table if s < est.step - PEER_HISTORY]:
            del table[old]
        return True

    def pick(self, k: int):
        """{peer: estimate} for step k, or None while one is missing (lockstep: wait for it)."""
        j = peer_step_for(k)
        out = {}
        for p, table in self.store.items():
            est = table.get(j)
            if est is None and self.realtime:
                older = [s for s in table if j - STALE_WINDOW <= s < j]
                if older:
                    est = table[max(older)]
                    self.stale += 1
            if est is None and not self.realtime:
                newer = [s for s in table if j < s <= k]
                if newer:                     # step j was skipped by a restarted peer: it will never come
                    est = table[min(newer)]
                    self.skipped += 1
            if est is None:
                return None
            out[p] = est
        return out


class SyncLedger:
    """Realtime: every pair of estimates of one step (this arm's, a peer's) that the consensus laws integrate, each
    exactly once (docs/control.md D5c).

    e_s of a pair is exactly antisymmetric between the two arms (D5), so the sum of their base estimates, which e_s
    does not observe, is conserved if and only if both integrate the same pairs. A realtime answer uses the newest
    peer estimate it has, which after a late period is one it has used before; integrating e_s per answer would
    then weigh a pair twice on one side and not on the other. A pair is complete once this arm has sent its estimate
    of the step and the peer's has come; the two arrive in step order (one reliable writer each), so a step either
    side has passed without the other's estimate (a skipped state) never completes, on either side."""

    def __init__(self, exchange: PeerExchange):
        self.exchange = exchange
        self.own = {}                                    # this arm's sent estimates by step (the last OWN_HISTORY)
        self.done = dict.fromkeys(exchange.peers, -1)    # per peer: every step up to this one is integrated or gone
        self.newest = None                               # the step of the last estimate sent

    def sent(self, est):
        """This arm's estimate went out (in step order: the oldest kept is the first)."""
        self.own[est.step] = est
        while next(iter(self.own)) < est.step - OWN_HISTORY:
            del self.own[next(iter(self.own))]
        self.newest = est.step

    def new_pairs(self) -> list:
        """[(own, peer), ...]: the pairs completed since the last call, by peer and step."""
        if not self.own:
            return []
        newest_own = self.newest
        out = []
        for p, table in self.exchange.store.items():
            if not table:
                continue
            upto = min(newest_own, max(table))
            for s in range(max(self.done[p] + 1, upto - OWN_HISTORY), upto + 1):
                if s in self.own and s in table:
                    out.append((self.own[s], table[s]))
            self.done[p] = max(self.done[p], upto)
        return out
