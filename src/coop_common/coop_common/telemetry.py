"""Telemetry batches: the messages that nothing on the step path waits for, several steps in one message (no rclpy).

A node's step path is what a peer needs before it can answer: the sim's joint states, a controller's command and
estimate. Everything else it publishes every step (the sim's ground truth, /clock, a controller's status) is
telemetry. With `telemetry_batch` B > 1 a node serializes its telemetry as it goes and publishes it as one
coop_msgs/MessageBatch per B steps; the recorder and the live view `expand` each batch into the per-step topics, so
a bag is the same with or without batching and nothing is lost. B = 1 publishes every message on its own topic.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .spec import Spec

TELEMETRY_BATCH = Spec(
    "telemetry_batch", 1, "steps of telemetry (everything but the step path: the sim's ground truth and /clock, a "
    "controller's status) per coop_msgs/MessageBatch on the node's telemetry topic; 1 = each message on its own "
    "topic every step. The recorder and the live view expand the batches, so the bag is the same", "steps",
    lo=1, hi=1000)


BATCH_RATE_HZ = 100.0     # a realtime graph's telemetry batches per second (graph's default)


def default_batch(mode: str, rate_hz: float) -> int:
    """The graph's telemetry_batch: 1 in lockstep (its per-step topics as they are), else about BATCH_RATE_HZ
    batches a second (10 steps at 1 kHz, 2 at 250 Hz)."""
    return 1 if mode == "lockstep" else max(1, int(rate_hz // BATCH_RATE_HZ))


def batch_problem(mode: str, flow_window: int, batch: int) -> str | None:
    """Why a sim cannot run with `batch` steps per telemetry batch, or None: in lockstep the recorder's progress
    trails by up to a batch, so a batch of the flow window or more would make the run wait for it for ever."""
    if mode == "lockstep" and 0 < flow_window <= batch:
        return (f"telemetry_batch {batch} must stay below flow_window {flow_window} in lockstep: the recorder's "
                "progress trails by up to a batch, so the run would wait for it for ever")
    return None


class BatchError(ValueError):
    """A MessageBatch whose offsets do not fit its topics and data."""


@dataclass
class Batch:
    """One batch to publish: its first step and its entries."""
    first_step: int
    topics: list = field(default_factory=list)
    offsets: list = field(default_factory=lambda: [0])
    publish_ns: list = field(default_factory=list)
    data: bytearray = field(default_factory=bytearray)


class Batcher:
    """Collects the serialized telemetry of `every` steps: `add` each message, `end_step` after each step (it returns
    the full batch to publish, else None), `flush` at the end (the partial batch, or None)."""

    def __init__(self, every: int):
        if int(every) < 1:
            raise ValueError(f"a batch spans at least 1 step, got {every}")
        self.every = int(every)
        self.batch = None
        self.steps = 0
        self.sent = 0              # batches handed out
        self.entries = 0           # messages in them

    def add(self, step: int, topic: str, data: bytes, publish_ns: int):
        if self.batch is None:
            self.batch = Batch(int(step))
        b = self.batch
        b.topics.append(topic)
        b.data += data
        b.offsets.append(len(b.data))
        b.publish_ns.append(int(publish_ns))

    def end_step(self):
        if self.batch is None:
            return None
        self.steps += 1
        return self.flush() if self.steps >= self.every else None

    def flush(self):
        out, self.batch, self.steps = self.batch, None, 0
        if out is not None:
            self.sent += 1
            self.entries += len(out.topics)
        return out


def expand(topics, offsets, publish_ns, data):
    """The entries of a received batch, in order: (topic, serialized bytes, publish_ns). BatchError if its offsets do
    not describe its data (a sender bug or a corrupt message): nothing of it is returned then."""
    n = len(topics)
    if len(offsets) != n + 1 or len(publish_ns) != n:
        raise BatchError(f"{n} topics need {n + 1} offsets and {n} publish times, got {len(offsets)} and "
                         f"{len(publish_ns)}")
    if n and (offsets[0] != 0 or offsets[-1] != len(data)):
        raise BatchError(f"offsets run from {offsets[0]} to {offsets[-1]}, the data has {len(data)} bytes")
    view = memoryview(data)
    out = []
    for i in range(n):
        lo, hi = offsets[i], offsets[i + 1]
        if hi < lo:
            raise BatchError(f"entry {i} ({topics[i]}) ends at {hi} before it starts at {lo}")
        out.append((topics[i], view[lo:hi].tobytes(), int(publish_ns[i])))
    return out
