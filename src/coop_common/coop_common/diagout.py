"""/diagnostics for a node: a thin ROS helper around coop_common.diagnostics, shared by the sim, the controllers and
the recorder (as tfout is for the 3D views). `reports()` gives the node's `Report`s; they go out once per
diagnostics.PERIOD s of wall time and when the node stops (`publish()`, the final counts)."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

from . import contract as C, diagnostics as D, qos as Q, runtime


def diagnostic_array(stamp, reports) -> DiagnosticArray:
    return DiagnosticArray(header=Header(stamp=stamp), status=[
        DiagnosticStatus(level=bytes([r.level]), name=r.name, message=r.message, hardware_id=r.hardware_id,
                         values=[KeyValue(key=k, value=v) for k, v in r.values])
        for r in reports])


class DiagnosticsOut:
    def __init__(self, node, reports):
        self.node = node
        self.reports = reports
        self.pub = node.create_publisher(DiagnosticArray, C.DIAGNOSTICS, Q.DIAGNOSTICS)
        runtime.wall_timer(node, D.PERIOD, self.publish)

    def publish(self):
        self.pub.publish(diagnostic_array(self.node.get_clock().now().to_msg(), self.reports()))
