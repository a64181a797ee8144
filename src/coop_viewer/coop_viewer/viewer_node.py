"""Live viewer node: serves a running graph to the Foxglove app over the foxglove-sdk WebSocket server
(coop_viewer.live). Opt-in: `graph --live`, or by hand

    ros2 run coop_viewer viewer --ros-args -p port:=8765

then in Foxglove: Open connection -> Foxglove WebSocket -> ws://localhost:8765. It subscribes best effort
(the view never slows the control loop or lockstep's flow control), latched topics transient local. Default
topics: the 3D views (/tf, /tf_static, /markers, /armN/robot_description), the object pose and internal
force, the joint states and statuses, every node's /diagnostics (its own too) and /parameter_events; the
arms of a layout with more than the default two are learned from /sim/run."""

from __future__ import annotations

import sys

from rclpy.node import Node

from coop_common import contract as C, defaults as D, diagout, qos, rtsched, runtime
from coop_common.params import declare
from coop_common.spec import Spec
from coop_common.telemetry_out import TelemetryIn
from coop_msgs.msg import RunInfo

from .health import ViewerHealth
from .live import LiveServer, header_first
from coop_common.schema import full_text, get_message, topic_specs


def live_topic_types(arms) -> dict:
    """The default topics of the live view for these arm ids."""
    per_arm = {C.arm_topic(a, t): C.ARM_TOPIC_TYPES[t] for a in arms for t in (C.JOINT_STATES, C.STATUS)}
    return {
        **C.view_topic_types(arms),
        C.OBJECT_POSE: C.GLOBAL_TOPIC_TYPES[C.OBJECT_POSE],
        C.OBJECT_INTERNAL_FORCE: C.GLOBAL_TOPIC_TYPES[C.OBJECT_INTERNAL_FORCE],
        **C.SIDE_TOPIC_TYPES,
        **per_arm,
    }


DEFAULT_TOPICS = [f"{t}|{typ}" for t, typ in live_topic_types(D.ARMS).items()]
SPECS = [
    Spec("host", "127.0.0.1", "address the WebSocket server binds to (0.0.0.0: every interface)"),
    Spec("port", 8765, "WebSocket port (0: any free port; the log says which)", lo=0, hi=65535),
    Spec("topics", DEFAULT_TOPICS, "topics to serve, each 'name|pkg/msg/Type'", length=-1),
    Spec("forward_rate", 25.0, "the per-step topics (joint states, statuses, the object's pose and "
         "internal force) are forwarded at most this often, by their stamps (sim time); 0 = every message",
         "Hz", lo=0.0, hi=10_000.0),
    Spec("nice", 10, "niceness of every thread of the viewer, so it yields the CPU to the control loop "
         "(0: as started)", lo=0, hi=19),
]


def decimated(topic: str) -> bool:
    """Is `topic` one the sim or a controller publishes every step (not a view, latched or side topic)?"""
    return not (C.is_view_topic(topic) or topic in C.LATCHED_TOPICS or topic in C.SIDE_TOPIC_TYPES)


class ViewerNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__("viewer", **node_kwargs)
        p = declare(self, SPECS)
        wanted = topic_specs(p["topics"])  # every topic validated before serving anything
        self.forward_period_ns = C.period_ns(p["forward_rate"]) if p["forward_rate"] > 0 else 0
        rtsched.yield_cpu(p["nice"])
        self.live = LiveServer(p["host"], p["port"])
        self.subs = {}
        self.learn_arms = list(p["topics"]) == DEFAULT_TOPICS
        for topic, typ, _, _ in wanted:
            self.serve(topic, typ)
        self.batches = TelemetryIn(self, qos.STREAM, self.on_entry)
        self.batches.follow(D.ARMS)
        self.live.start()  # OSError: the port is taken
        self.create_subscription(RunInfo, C.RUN_INFO, self.on_run_info, qos.LATCHED)
        runtime.wall_timer(self, 0.1, self.live.resend_latched)
        runtime.wall_timer(self, 5.0, self.report)
        self.diag = diagout.DiagnosticsOut(self, ViewerHealth(self.live, self.get_name()).reports)
        rate = f"at most {p['forward_rate']:g} Hz of sim time" if self.forward_period_ns else "every message"
        url = f"ws://{p['host']}:{self.live.port}"
        self.get_logger().info(f"serving {len(self.subs)} topics to Foxglove on {url}; the per-step topics {rate}")

    def serve(self, topic, typ):
        if topic in self.subs:
            return
        cls = get_message(typ)
        latched = C.is_latched_view_topic(topic) or topic in C.LATCHED_TOPICS
        period = self.forward_period_ns if decimated(topic) else 0
        stamped = header_first(cls)
        self.live.add(topic, typ, full_text(typ), latched=latched, stamped=stamped, min_period_ns=period)
        profile = qos.LATCHED if latched else qos.STREAM
        self.subs[topic] = self.create_subscription(
            cls, topic, lambda data, t=topic: self.live.log(t, data), profile, raw=True
        )

    def on_entry(self, topic, cdr, _publish_ns, _batch_topic):
        """A telemetry batch's entry is served as if it had come on its own topic (coop_common.telemetry)."""
        if topic in self.subs:
            self.live.log(topic, cdr)

    def on_run_info(self, m):
        if self.learn_arms:  # N arms: the layout's other arms' topics
            for topic, typ in live_topic_types(list(m.arms)).items():
                self.serve(topic, typ)
            self.batches.follow(list(m.arms))

    def report(self):
        if self.live.failed:
            self.get_logger().warning(
                f"live view: {self.live.failed} messages not sent (last: {self.live.last_error})",
                throttle_duration_sec=30.0,
            )

    def close(self):
        self.diag.publish()                             # the final counts
        never = [t for t, data in self.live.latched.items() if data is None]
        self.get_logger().info(
            f"live view: sent {sum(self.live.sent.values())} messages, {self.live.failed} failed, "
            f"{sum(self.live.skipped.values())} decimated, "
            f"{self.live.resends} latched re-sends; per topic {self.live.sent}"
            + (f"; latched topics that never had a message: {never}" if never else "")
        )
        self.live.stop()


def main(args=None):
    node = runtime.make_node(ViewerNode, "coop_viewer viewer", args)
    if node is None:
        return 2
    runtime.spin_node(node, on_stop=node.close)
    return 0


if __name__ == "__main__":
    sys.exit(main())
