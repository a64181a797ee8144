"""A live view of a run in the Foxglove app: ROS 2 topics forwarded as raw CDR with their
ros2msg schemas over the foxglove-sdk WebSocket server (protocol foxglove.sdk.v1), no rclpy here.

Open the Foxglove app -> "Open connection" -> Foxglove WebSocket -> ws://HOST:PORT; the 3D panel then shows /tf,
/markers and (URDF layer, topic /armN/robot_description) the arms. Latched topics (/tf_static, the URDFs) are kept
and sent again to every client that subscribes later, as a transient-local subscriber would receive them.
Message log times are sim time: a message's header stamp, else the newest header stamp seen. A topic added with
`min_period_ns` is decimated by its stamps: a message less than that after the last one forwarded is counted in
`skipped` and not sent (a viewer needs the per-step topics at tens of Hz, not at the control rate).
"""
from __future__ import annotations

import threading

from coop_common.flow import stamp_ns


def header_first(cls) -> bool:
    """Does a message type start with std_msgs/Header (its CDR then starts with the stamp)?"""
    fields = cls.get_fields_and_field_types()
    return bool(fields) and next(iter(fields.values())) == "std_msgs/Header"


class LiveServer:
    """`add(topic, type, schema text, latched, stamped)` for the topics known at start, then `start()`, then
    `log(topic, cdr)` per message (a topic added later is advertised to the connected clients then). Counts what it
    sent (`sent`) and what it could not (`failed`, with the last error)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, name: str = "coop_annr"):
        import foxglove
        self._fx = foxglove
        self.host, self.requested_port, self.name = host, int(port), name
        self.server = None
        self.channels, self.stamped, self.latched = {}, {}, {}
        self.sent, self.failed, self.last_error, self.resends = {}, 0, "", 0
        self.min_period_ns, self.last_sent_ns, self.skipped = {}, {}, {}
        self.now_ns = 0
        self._resubscribed, self._lock = set(), threading.Lock()

    def start(self):
        """Serve once the channels known at start exist, so a client that connects at once (Foxglove retries until
        the port serves) is advertised all of them: one that connects while channels are still being added can miss
        one of them for the whole run."""
        try:
            self.server = self._fx.start_server(name=self.name, host=self.host, port=self.requested_port,
                                                server_listener=self)
        except Exception as exc:         # noqa: BLE001 - the SDK raises its own error types: one clear line
            raise OSError(f"cannot serve the live view on {self.host}:{self.requested_port}: {exc}") from exc

    @property
    def port(self) -> int:
        return self.server.port

    def add(self, topic: str, type_name: str, schema_text: str, latched: bool = False, stamped: bool = False,
            min_period_ns: int = 0):
        """`min_period_ns` (stamped topics only): forward a message only that long after the last one forwarded."""
        if topic in self.channels:
            return
        schema = self._fx.Schema(name=type_name, encoding="ros2msg", data=schema_text.encode())
        metadata = {"forwarded_every_s": f"{min_period_ns * 1e-9:g}"} if min_period_ns else {}
        self.channels[topic] = self._fx.Channel(topic, message_encoding="cdr", schema=schema, metadata=metadata)
        self.stamped[topic] = stamped
        if stamped and min_period_ns > 0:
            self.min_period_ns[topic] = int(min_period_ns)
        if latched:
            self.latched[topic] = None

    def log(self, topic: str, data: bytes):
        data = bytes(data)
        ns = stamp_ns(data) if self.stamped.get(topic) else None
        if ns is not None:
            self.now_ns = max(self.now_ns, ns)
            period = self.min_period_ns.get(topic)
            last = self.last_sent_ns.get(topic)
            if period and last is not None and ns < last + period:
                self.skipped[topic] = self.skipped.get(topic, 0) + 1
                return
            self.last_sent_ns[topic] = ns
        if topic in self.latched:
            self.latched[topic] = data
        try:
            self.channels[topic].log(data, log_time=self.now_ns)
            self.sent[topic] = self.sent.get(topic, 0) + 1
        except Exception as exc:         # noqa: BLE001 - a view must never take the node down: counted, reported
            self.failed += 1
            self.last_error = f"{topic}: {exc}"

    # -- ServerListener (called on the server's thread: only note the request) ----------------------------------
    def on_subscribe(self, client, channel):
        with self._lock:
            self._resubscribed.add(channel.topic)

    def resend_latched(self):
        """Send the kept latched messages again on channels a client subscribed to since the last call."""
        with self._lock:
            topics, self._resubscribed = self._resubscribed, set()
        for topic in topics:
            data = self.latched.get(topic)
            if data is not None:
                self.log(topic, data)
                self.resends += 1

    def stop(self):
        if self.server is not None:
            self.server.stop()
