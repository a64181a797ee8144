"""Lockstep flow control between the sim and the recorder: no writer's history may overwrite a
sample the recorder has not received yet. No rclpy.

Every per-step message the graph publishes begins with its stamp (std_msgs/Header or builtin_interfaces/Time
first), so the recorder reads the step of each raw CDR message without deserialising it (`stamp_ns`), keeps the
newest step per topic (`StepCursor`) and publishes the minimum over its per-step topics on /recorder/progress
(coop_msgs/RecorderProgress). In lockstep the sim does not publish step k while k - progress > `flow_window`
(coop_plant_sim.stepper), and the window is smaller than every per-step writer's history depth (100): a
sample that is still in a writer's history is one the recorder will get. A recorder that makes no progress for
`flow_timeout` s is given up on, once, loudly, and the run goes on; whatever it then misses shows up in the
bag's per-topic step counts (coop_analysis.metrics). Realtime cannot wait: there the loss is counted only.
"""
from __future__ import annotations

import struct

FLOW_WINDOW = 50          # steps the lockstep sim may run ahead of the recorder (< the writers' depth, 100)
PROGRESS_EVERY = 10       # the recorder reports after this many steps of progress
WRITER_DEPTH = 100        # history depth of every per-step writer (sim and controllers)
assert PROGRESS_EVERY < FLOW_WINDOW < WRITER_DEPTH


def stamp_ns(data: bytes):
    """The stamp (ns) at the start of a serialised message whose first field is a Header or a Time; None if the
    buffer is too short or not CDR. CDR: a 4-byte encapsulation header (byte 1: 1 = little endian, 0 = big), then
    int32 sec, uint32 nanosec."""
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        return None
    sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nsec


class StepCursor:
    """The newest step received per per-step topic, and the progress (the minimum over the topics seen). On the
    `contiguous` topics, which carry every step from 0 (the sim's own, contract.sim_step_topics), it also counts the
    steps that never arrived: `skipped` while the run goes on, `missing(final)` once its last step is known."""

    def __init__(self, period_ns: int, topics, contiguous=()):
        self.period_ns, self.topics = int(period_ns), frozenset(topics)
        self.contiguous = frozenset(contiguous) & self.topics
        self.newest = {}
        self.skipped = {}          # contiguous topic -> steps before its newest that it never delivered
        self.reported = -1

    def seen(self, topic: str, data: bytes) -> None:
        if topic not in self.topics:
            return
        ns = stamp_ns(data)
        if ns is None or ns < 0:
            return
        k = ns // self.period_ns
        last = self.newest.get(topic, -1)
        if k <= last:              # a re-sent state, or an older one: nothing new
            return
        if topic in self.contiguous and k > last + 1:
            self.skipped[topic] = self.skipped.get(topic, 0) + k - last - 1
        self.newest[topic] = k

    def missing(self, final: int | None = None) -> dict:
        """Steps each contiguous topic received so far lacks: the skipped ones, and with the run's last step `final`
        the ones after its newest. A topic never received is left out: it may not be published in this run."""
        seen = [t for t in self.newest if t in self.contiguous]
        out = {t: self.skipped.get(t, 0) for t in seen}
        if final is not None:
            for t in seen:
                out[t] += max(0, final - self.newest[t])
        return out

    @property
    def progress(self) -> int:
        """Every topic seen so far has delivered up to this step (-1: none yet)."""
        return min(self.newest.values()) if self.newest else -1

    def due(self) -> bool:
        """True (and remembered) when the progress has moved by PROGRESS_EVERY steps since the last report."""
        p = self.progress
        if p >= 0 and p - self.reported >= PROGRESS_EVERY:
            self.reported = p
            return True
        return False
