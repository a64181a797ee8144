"""A live view of a run in the Foxglove app: ROS 2 topics forwarded as raw CDR with their
ros2msg schemas over the foxglove-sdk WebSocket server (protocol foxglove.sdk.v1), no rclpy here.

Open the Foxglove app -> "Open connection" -> Foxglove WebSocket -> ws://HOST:PORT; the 3D panel then shows /tf,
/markers and (URDF layer, topic /armN/robot_description) the arms. Latched topics (/tf_static, the URDFs) are kept
and sent again to every client that subscribes later, as a transient-local subscriber would receive them.
Message log times are sim time: a message's header stamp, else the newest header stamp seen.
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

    def add(self, topic: str, type_name: str, schema_text: str, latched: bool = False, stamped: bool = False):
        if topic in self.channels:
            return
        schema = self._fx.Schema(name=type_name, encoding="ros2msg", data=schema_text.encode())
        self.channels[topic] = self._fx.Channel(topic, message_encoding="cdr", schema=schema)
        self.stamped[topic] = stamped
        if latched:
            self.latched[topic] = None

    def log(self, topic: str, data: bytes):
        data = bytes(data)
        ns = stamp_ns(data) if self.stamped.get(topic) else None
        if ns is not None:
            self.now_ns = max(self.now_ns, ns)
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
