"""Recorder node: subscribes to the graph's topics (raw CDR) and writes a rosbag2-style MCAP bag. `recorder
--ros-args -p run_name:=demo -p bag_root:=bags`. On SIGINT/SIGTERM it first writes what the middleware already
delivered (until 0.1 s pass without a message, at most 2 s), then finalises the bag (summary, index,
metadata.yaml) and exits 0. Chunks are flushed every `flush_period` s, so a kill -9 keeps everything up to
then. An existing bag, an unwritable directory or a full disk is a clear error (exit 2) and nothing is
touched. A disk that fills up mid-run stops recording with one error line (exit 1 at the end); what was
flushed stays readable."""

from __future__ import annotations

import errno
import os
import struct
import sys
import time

from rclpy.node import Node
from rclpy.serialization import deserialize_message

from coop_msgs.msg import RecorderProgress

from coop_common import contract as C, defaults as D, diagout, liveness, messages as M, qos, runtime
from coop_common.flow import StepCursor
from coop_common.identity import RunBinding
from coop_common.params import declare
from coop_common.spec import Spec
from coop_common.telemetry_out import TelemetryIn

from .bagio import DEFAULT_QOS_YAML, BagWriter, check_bag_name, check_bag_root, qos_yaml
from coop_common.schema import full_text, get_message, topic_specs, type_hash
from .health import RecorderHealth

DEFAULT_TOPICS = [f"{t}|{typ}" for t, typ in C.recorded_topic_types(D.ARMS).items()]


SPECS = [
    Spec("bag_root", "bags", "directory the bag directory is created in"),
    Spec("run_name", "", "bag directory name; empty = coop_<UTC timestamp>"),
    Spec("topics", DEFAULT_TOPICS, "topics to record, each 'name|pkg/msg/Type'", length=-1),
    Spec("flush_period", 0.5, "close and flush the open chunk this often", "s", lo=0.01, hi=60.0),
    *liveness.specs("graph", 10.0),
    Spec(
        "exit_with_sim",
        True,
        "finalise the bag and exit (code 0) once the sim says the run is over (/sim/run_state "
        "finished) and the graph has gone quiet; false = record until Ctrl-C",
    ),
    Spec(
        "annotations",
        "",
        "text stored in the bag's metadata (custom_data 'annotations'), e.g. the graph runner's "
        "injected network faults",
    ),
    Spec(
        "niceness",
        5,
        "os.nice increment: the recorder yields CPU to the control loop (its reliable queues absorb the lag)",
        lo=0,
        hi=19,
    ),
    runtime.REALTIME_PRIORITY,
]


class RecorderNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__("recorder", **node_kwargs)
        p = declare(self, SPECS)
        root, name, topics, niceness = p["bag_root"], p["run_name"], p["topics"], p["niceness"]
        self.realtime_priority = p["realtime_priority"]     # below the loops' (graph): what they leave
        self.flush_period = p["flush_period"]
        if niceness:
            os.nice(int(niceness))
        name = name or time.strftime("coop_%Y%m%d_%H%M%S", time.gmtime())
        # every topic validated before touching the disk, so a bad one leaves no empty bag folder behind
        wanted = topic_specs(topics)
        self.run = RunBinding()
        self.foreign = {}  # messages of another run: counted, not written
        self.run_cdr = b""  # once bound: the run id as CDR (length, bytes, NUL)
        self.exit_with_sim = p["exit_with_sim"]
        self.finished = False
        self.final_step = None  # the run's last step, from the sim's 'finished' run state
        self.annotations = p["annotations"]
        self.run_typed = {}
        self.learn_arms = list(topics) == DEFAULT_TOPICS  # N arms: from the sim's RunInfo
        # a bad name or root, an existing bag, an unwritable directory or a full disk: refused (ValueError, OSError)
        self.bag = BagWriter(os.path.join(check_bag_root(root), check_bag_name(name)))
        self.subs = []
        self.pending = {}
        self.failed = None
        self.last_rx_ns = self.received = 0
        self.cursor = None  # per-step progress, once the run's rate is known
        self.pub_progress = self.create_publisher(
            RecorderProgress, C.RECORDER_PROGRESS, qos.RECORD
        )  # flow control
        self.drain_from_ns = None
        self.batches = TelemetryIn(self, qos.RECORD, self.on_entry)
        self.unrecorded = 0                     # batch entries of topics left out of `topics`
        for topic, typ, cls, text in wanted:
            self.subscribe(topic, typ, cls, text)
        self.batches.follow(D.ARMS)
        runtime.wall_timer(self, self.flush_period, self.flush)
        self.beat = liveness.Heartbeat(p["graph_timeout"], period=liveness.CHECK_PERIOD)
        self.on_lost = p["on_graph_lost"]
        self.lost = False
        runtime.wall_timer(self, liveness.CHECK_PERIOD, self.check_graph)
        self.diag = diagout.DiagnosticsOut(self, RecorderHealth(self, self.get_name()).reports)
        # use_sim_time: log times are sim time (/clock), as `ros2 bag record --use-sim-time` does; else wall time
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.get_logger().info(f"recording {len(self.subs)} topics into {self.bag.dir}")

    def subscribe(self, topic, typ, cls, text):
        """Record `topic` (raw CDR); its channel is registered on the first message."""
        self.pending[topic] = (typ, text)
        if "run_id" in cls.get_fields_and_field_types():
            self.run_typed[topic] = cls
        profile = qos.LATCHED if topic in C.LATCHED_TOPICS or C.is_latched_view_topic(topic) else qos.RECORD
        self.subs.append(
            self.create_subscription(
                cls, topic, lambda data, t=topic: self.on_msg(t, data), profile, raw=True
            )
        )

    def on_entry(self, topic, cdr, publish_ns, batch_topic):
        """A telemetry batch's entry is recorded as if it had come on its own topic, logged at its sender's
        publish time (coop_common.telemetry)."""
        if topic in self.pending or topic in self.bag.counts:
            self.on_msg(topic, cdr, publish_ns, batch_topic)
        else:
            self.unrecorded += 1                                # a topic left out of `topics`

    def on_msg(self, topic, data, log_ns=None, batch_topic=None):
        """`log_ns`, `batch_topic`: a batch entry's publish time and the topic it came on. Otherwise the log
        time is the receive time: EventsExecutor cannot hand raw callbacks a MessageInfo (rclpy 7.1.6)."""
        if self.failed:
            return
        cls = self.run_typed.get(topic)
        if cls is not None and not (self.run_cdr and topic not in C.LATCHED_TOPICS and self.run_cdr in data):
            # our run's per-step messages carry our run id's CDR bytes: no deserialisation (17-44 us each); anything
            # else (another run's, the latched run info and state) is decoded and checked
            m = deserialize_message(data, cls)
            if m.run_id != C.STANDARD_RUN_ID and not self.run.accept(m.run_id):
                self.foreign[topic] = self.foreign.get(topic, 0) + 1
                self.get_logger().warning(
                    f"not recording messages of another run (bound to run {self.run.run_id}): {self.foreign}",
                    throttle_duration_sec=5.0,
                )
                return
            if self.run.bound and not self.run_cdr:
                rid = self.run.run_id.encode()
                self.run_cdr = struct.pack("<I", len(rid) + 1) + rid + b"\0"
            if topic == C.RUN_INFO and self.cursor is None:
                arms = list(m.arms)
                every_step = C.sim_step_topics(arms)  # the sim's: a gap there is a message lost on the way
                self.cursor = StepCursor(C.period_ns(m.rate), C.per_step_topics(arms), every_step)
                for t, typ in C.recorded_topic_types(list(m.arms)).items() if self.learn_arms else ():
                    if t not in self.bag.counts and t not in self.pending:  # the layout's other arms
                        self.subscribe(t, typ, get_message(typ), full_text(typ))
                self.batches.follow(list(m.arms))
            if topic == C.RUN_STATE and m.finished and not self.finished:
                self.finished = True
                self.final_step = int(m.step)
                self.get_logger().info(
                    "the sim says the run is over"
                    + (
                        "; finalising the bag once the graph is quiet (exit_with_sim)"
                        if self.exit_with_sim
                        else ""
                    )
                )
        try:
            if topic in self.pending:
                self.register(topic, batch_topic or topic)
            rx_ns = time.time_ns()
            if topic not in C.SIDE_TOPIC_TYPES:  # /diagnostics comes on wall timers, also from this node
                self.last_rx_ns = rx_ns
                if topic not in C.LATCHED_TOPICS:  # the run has started: from now on silence is loss
                    self.beat.beat()
            wall_ns = rx_ns if log_ns is None else log_ns
            self.bag.write(topic, data, self.get_clock().now().nanoseconds if self.sim_time else wall_ns)
        except OSError as exc:
            self.fail(exc)
        self.received += 1
        if self.cursor is not None:
            self.cursor.seen(topic, data)
            if self.cursor.due():
                k = self.cursor.progress
                self.pub_progress.publish(
                    M.recorder_progress(M.stamp(k * self.cursor.period_ns), self.run.run_id, k, self.received)
                )

    def check_graph(self):
        """Liveness: one clear line when every topic has gone quiet; finalise and exit (4) or wait, by
        parameter."""
        if self.beat.check():
            self.get_logger().error(
                f"no message on any recorded topic for {self.beat.timeout:g} s: the sim stopped or "
                f"died; {'finalising the bag and exiting' if self.on_lost == 'exit' else 'waiting'} "
                f"(on_graph_lost: {self.on_lost})"
            )
            self.lost = self.on_lost == "exit"

    def exit_code(self) -> int:
        if self.failed:
            return C.Exit.FAILED
        if self.lost:
            return C.Exit.LOST
        return C.Exit.OK

    def still_receiving(self, quiet_s: float = 0.1) -> bool:
        """After SIGINT/SIGTERM: true until no message has come for `quiet_s` since the stop, so what the
        middleware already delivered (a lagging recorder's queue) is written before the bag is closed. When the
        recorder ends itself because the sim said the run is over (exit_with_sim): 0.5 s of quiet, as the
        controllers' answers to the last state are still coming. (The graph runner signals the recorder last,
        once every publisher has exited and flushed, so a signal needs no such wait.)"""
        quiet_s = max(quiet_s, 0.5) if self.finished and not runtime.STOP.is_set() else quiet_s
        now = time.time_ns()
        if self.drain_from_ns is None:
            self.drain_from_ns = now
        return now - max(self.last_rx_ns, self.drain_from_ns) < quiet_s * 1e9

    def register(self, topic, qos_of=None):
        """Register the channel with the publisher's real QoS (the same text goes to metadata.yaml); a batched
        topic's is its batch publisher's (`qos_of`), which is what its own publisher would have."""
        typ, text = self.pending.pop(topic)
        infos = self.get_publishers_info_by_topic(qos_of or topic)
        self.bag.add_topic(
            topic, typ, text, qos_yaml(infos[0].qos_profile) if infos else DEFAULT_QOS_YAML, type_hash(typ)
        )

    def flush(self):
        if self.failed:
            return
        try:
            self.bag.flush()
        except OSError as exc:
            self.fail(exc)

    def fail(self, exc):
        self.failed = exc
        why = "disk full" if getattr(exc, "errno", None) == errno.ENOSPC else str(exc)
        self.get_logger().error(f"recording stopped: {why}; what was flushed before stays readable")

    def finalize(self):
        if self.bag.closed:
            return
        try:
            for topic in [
                t for t in self.pending if t not in C.SENSOR_TOPIC_TYPES and not C.is_view_topic(t)
            ]:
                self.register(topic)  # never carried a message (opt-in ones: left out)
            self.bag.close(
                {
                    "dropped_or_failed": bool(self.failed),
                    "run_id": self.run.run_id or "",
                    "rejected_other_run": dict(self.foreign),
                    "annotations": self.annotations,
                }
            )
        except OSError as exc:
            self.get_logger().error(f"could not finalise the bag: {exc}")
            return
        self.diag.publish()                             # the final counts
        total = sum(self.bag.counts.values())
        self.get_logger().info(
            f"bag finalised: {self.bag.dir} ({total} messages: "
            + ", ".join(f"{t}={n}" for t, n in self.bag.counts.items())
            + ")"
        )
        lost = self.lost_sim_messages()
        if any(lost.values()):
            self.get_logger().warning(
                f"the sim's messages this recorder never received: {sum(lost.values())} ("
                + ", ".join(f"{t}={n}" for t, n in sorted(lost.items()) if n)
                + "); the bag lacks those steps"
            )

    def lost_sim_messages(self) -> dict:
        """Per sim topic, the steps it never delivered to this recorder: the gaps so far, and the tail
        once the sim has named the run's last step."""
        return {} if self.cursor is None else self.cursor.missing(self.final_step)


def main(args=None):
    node = runtime.make_node(RecorderNode, "coop_recorder recorder", args, realtime_name="recorder")
    if node is None:
        return C.Exit.BAD_INPUT
    return runtime.spin_node(
        node,
        stop_when=lambda: node.lost or node.finished and node.exit_with_sim,
        on_stop=node.finalize,
        drain_while=node.still_receiving,
        drain_timeout=C.RECORDER_DRAIN_S,
        realtime_priority=node.realtime_priority,
        exit_code=node.exit_code,
    )


if __name__ == "__main__":
    sys.exit(main())
