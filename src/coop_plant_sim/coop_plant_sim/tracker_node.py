"""Object tracker node: a thin ROS shell around tracker.Tracker (a simulated motion-capture / camera sensor).

  ros2 run coop_plant_sim tracker --ros-args -p rate:=50.0 -p latency:=0.02 -p outlier_fraction:=0.01

Subscribes /sim/status (the sim's ground truth, step by step: the sensor sees the TRUE disc), or the
statuses in /sim/telemetry when the sim batches its telemetry (coop_common.telemetry), and publishes
/object/pose_measured (geometry_msgs/PoseWithCovarianceStamped, frame `plane`, stamp = the measurement time,
delivered `latency` s of sim time later), and /diagnostics once per second (health.TrackerHealth). Keyed to the
step, so lockstep runs are reproducible. It exits with the run (the sim's /sim/run_state finished), unless -p
exit_with_sim:=false."""

from __future__ import annotations

import sys

from geometry_msgs.msg import PoseWithCovarianceStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from coop_common import contract as C, defaults as D, diagout, messages as M, qos, runtime
from coop_common.identity import RunBinding
from coop_common.params import declare
from coop_common.spec import Spec, specs_of
from coop_common.telemetry_out import TelemetryIn
from coop_msgs.msg import RunState, SimStatus

from .health import TrackerHealth
from .tracker import Tracker, TrackerParams

SPECS = [
    Spec(
        "control_rate",
        D.RATE_HZ,
        "the sim's control rate (the step grid the samples lie on)",
        "Hz",
        lo=0.0,
        lo_open=True,
        hi=10_000.0,
    ),
    Spec("exit_with_sim", True, "exit (code 0) once the sim says the run is over"),
]


class TrackerNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__("object_tracker", **node_kwargs)
        p = declare(self, SPECS)
        tp = declare(self, specs_of(TrackerParams()))
        self.tracker = Tracker(TrackerParams(**tp), p["control_rate"])  # validates
        self.period_ns = C.period_ns(p["control_rate"])
        self.exit_with_sim = p["exit_with_sim"]
        self.finished = False
        self.run = RunBinding()
        self.last_step = -1
        self.pub = self.create_publisher(PoseWithCovarianceStamped, C.OBJECT_POSE_MEASURED, qos.STEP)
        self.create_subscription(SimStatus, C.SIM_STATUS, self.on_status, qos.STEP)
        self.batches = TelemetryIn(self, qos.STEP, self.on_entry)
        self.batches.follow(())                                 # the sim's batches only
        self.create_subscription(RunState, C.RUN_STATE, self.on_run_state, qos.LATCHED)
        self.diag = diagout.DiagnosticsOut(self, TrackerHealth(self, self.get_name()).reports)
        self.get_logger().info(
            f"object tracker: {tp['rate']} Hz, latency {tp['latency']} s, noise "
            f"{tp['noise_position']} m / {tp['noise_angle']} rad, outliers {tp['outlier_fraction']}"
        )

    def on_status(self, msg: SimStatus):
        if not self.run.accept(msg.run_id) or msg.step <= self.last_step:  # another run's, or a re-sent state
            return
        self.last_step = k = int(msg.step)
        self.tracker.sample(k, msg.object_twist[:3])
        for m in self.tracker.deliver(k):
            self.pub.publish(
                M.pose_measured(M.stamp(C.step_ns(m.step, self.period_ns)), m.pose, m.covariance, m.available)
            )

    def on_entry(self, topic, cdr, _publish_ns, _batch_topic):
        if topic == C.SIM_STATUS:
            self.on_status(deserialize_message(cdr, SimStatus))

    def on_run_state(self, msg: RunState):
        if self.run.accept(msg.run_id) and msg.finished:
            self.finished = True

    def report(self):
        t = self.tracker
        self.diag.publish()                             # the final counts
        self.get_logger().info(
            f"object tracker: {t.taken} measurements ({t.outliers} outliers), {t.dropped} dropped "
            f"in dropout bursts, {len(t.pending)} undelivered at the end"
        )


def main(args=None):
    node = runtime.make_node(TrackerNode, "coop_plant_sim tracker: invalid parameters", args)
    if node is None:
        return 2
    runtime.spin_node(node, stop_when=lambda: node.finished and node.exit_with_sim, on_stop=node.report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
