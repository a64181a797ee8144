"""A node's telemetry publishers (the ROS side of coop_common.telemetry): with `telemetry_batch` 1 each topic has
its own publisher and every message goes out at once; with B > 1 the node has one coop_msgs/MessageBatch publisher
on its telemetry topic, and each message is serialized into the batch that leaves every B steps."""
from __future__ import annotations

import array
import time

from rclpy.serialization import deserialize_message, serialize_message

from coop_msgs.msg import MessageBatch

from . import contract as C, messages as M, qos
from .telemetry import Batcher, BatchError, expand


class TelemetryOut:
    """`publish(step, topic, msg)` per message, `end_step()` after each step, `flush()` before the node stops.
    `topics` maps each telemetry topic (as the node names it) to its message class. `live`: those of `topics` that
    always go out at once on their own publisher, whatever `every` is (what another node waits on to step)."""

    def __init__(self, node, batch_topic: str, topics: dict, every: int, period_ns: int, live=()):
        self.period_ns = int(period_ns)
        self.batcher = Batcher(every) if every > 1 else None
        own = topics if self.batcher is None else {t: cls for t, cls in topics.items() if t in live}
        self.pubs = {t: node.create_publisher(cls, t, qos.STEP) for t, cls in own.items()}
        self.pub_batch = None
        if self.batcher is not None:
            self.pub_batch = node.create_publisher(MessageBatch, batch_topic, qos.STEP)
            self.names = {t: node.resolve_topic_name(t) for t in topics}     # absolute, as the recorder names them

    def publishers(self, without=()) -> list:
        """The publishers on the graph (what a reader of this node's telemetry subscribes to), but those of the
        topics `without` that have their own."""
        own = [pub for t, pub in self.pubs.items() if t not in without]
        return own + ([self.pub_batch] if self.pub_batch is not None else [])

    def publish(self, step: int, topic: str, msg):
        pub = self.pubs.get(topic)
        if pub is not None:
            pub.publish(msg)
            return
        self.batcher.add(step, self.names[topic], serialize_message(msg), time.time_ns())

    def end_step(self):
        if self.batcher is not None:
            self._send(self.batcher.end_step())

    def flush(self):
        """The partial batch of the last steps (the run ended, or the node stops)."""
        if self.batcher is not None:
            self._send(self.batcher.flush())

    def _send(self, batch):
        if batch is None:
            return
        m = MessageBatch(topics=batch.topics, offsets=batch.offsets, publish_ns=batch.publish_ns)
        m.header.stamp = M.stamp(C.step_ns(batch.first_step, self.period_ns))
        m.data = array.array("B", batch.data)
        self.pub_batch.publish(m)


class TelemetryIn:
    """The reading side: `follow(arms)` subscribes (raw, with `profile`) to the telemetry topics of these arms and the
    sim's, once each; every entry of every batch received goes to `on_entry(topic, cdr, publish_ns, batch_topic)`. A
    malformed batch is counted in `bad` and logged (at most every 5 s), and none of it is passed on. `batches`: those
    expanded."""

    def __init__(self, node, profile, on_entry):
        self.node = node
        self.profile = profile
        self.on_entry = on_entry
        self.subs = {}
        self.batches = 0
        self.bad = 0

    def follow(self, arms):
        for topic in C.telemetry_topics(arms):
            if topic not in self.subs:
                self.subs[topic] = self.node.create_subscription(
                    MessageBatch, topic, lambda data, t=topic: self.receive(t, data), self.profile, raw=True)

    def receive(self, topic: str, data: bytes):
        for entry in self.entries(data, topic):
            self.on_entry(*entry, topic)

    def entries(self, data: bytes, topic: str) -> list:
        m = deserialize_message(data, MessageBatch)
        try:
            out = expand(m.topics, m.offsets, m.publish_ns, m.data)
        except BatchError as exc:
            self.bad += 1
            self.node.get_logger().error(f"malformed telemetry batch on {topic} (skipped whole, {self.bad} so far): "
                                         f"{exc}", throttle_duration_sec=5.0)
            return []
        self.batches += 1
        return out
