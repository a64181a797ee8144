"""The controller node's object-sensor input (issue #15 part 2; docs/control.md D8): its parameters, the
subscription to /object/pose_measured, validation at the boundary, and the lockstep wait. The filter itself is
calibration.BaseCalibration, inside the law (the batch runner feeds the same one directly).

A measurement is PoseWithCovarianceStamped (stamp = the measurement time, on the control grid); a sample the sensor
lost in a dropout arrives as a "no data" marker (covariance[0] = -1). In lockstep the controller does not compute
step k before every sample due by then (stamp + apply_delay <= k) is in, at most `sensor.wait_timeout` s each, so
the run equals the batch runner's; in realtime it never waits (a sample that comes after its step is counted late).
"""
from __future__ import annotations

from geometry_msgs.msg import PoseWithCovarianceStamped

from coop_common import contract as C, messages as M
from coop_common.spec import Spec, specs_of

from .calibration import CalibrationParams

SPECS = [Spec("object_sensor", False, "ANNR: calibrate the absolute base from /object/pose_measured (the object "
              "tracker; docs/control.md D8); sensor.* set the filter and must match the tracker's rate and latency"),
         *specs_of(CalibrationParams(), "sensor.")]


def sensor_params(p: dict):
    """The CalibrationParams fields from the declared parameters, or None when the sensor is off."""
    return {k.split(".", 1)[1]: v for k, v in p.items() if k.startswith("sensor.")} if p["object_sensor"] else None


class SensorInput:
    """`node.reject(what)` counts a refused sample; `resume(msg)` re-delivers a joint state that `blocks()` deferred
    once a sample has arrived."""

    def __init__(self, node, ctrl, period_ns: int, qos, resume):
        self.node, self.cal, self.period_ns, self.resume = node, ctrl.sensor, period_ns, resume
        self.deferred = None
        self.sub = node.create_subscription(PoseWithCovarianceStamped, C.OBJECT_POSE_MEASURED, self.on_msg, qos)
        self.received = 0

    @classmethod
    def attach(cls, node, ctrl, period_ns: int, qos, resume):
        """The input of a law that calibrates from the sensor (ctrl.sensor set), else None."""
        return cls(node, ctrl, period_ns, qos, resume) if getattr(ctrl, "sensor", None) is not None else None

    def on_msg(self, msg: PoseWithCovarianceStamped):
        k = C.step_of_ns(M.ns_of(msg.header.stamp), self.period_ns)
        if k is None:
            return self.node.reject(f"object pose stamped {M.ns_of(msg.header.stamp)} ns: not on the control grid")
        sample = M.planar_measurement(msg)
        why = self.cal.put(k, *(sample or (None,)))
        if why:
            return self.node.reject(why)
        self.received += 1
        if self.deferred is not None:
            msg, self.deferred = self.deferred, None
            self.resume(msg)

    def ready(self) -> bool:
        return self.sub.get_publisher_count() >= 1

    def blocks(self, k: int, lockstep: bool, msg) -> bool:
        """Lockstep: True (and `msg` kept for `resume`) while a sample due by step k is missing."""
        if lockstep and self.cal.waiting(k):
            self.deferred = msg
            return True
        return False

    def summary(self) -> str:
        return f"; sensor samples {self.received} ({self.cal.counters()})"
