"""The controller's object-sensor parameters (docs/control.md D8). The filter is calibration.BaseCalibration,
inside the law; the lockstep wait for a sample due by a step is ControlLoop's (loop.py).

A measurement is PoseWithCovarianceStamped (stamp = the measurement time, on the control grid); a sample the sensor
lost in a dropout arrives as a "no data" marker (covariance[0] = -1). In lockstep the controller does not compute
step k before every sample due by then (stamp + apply_delay <= k) is in, at most `sensor.wait_timeout` s each, so
the run equals the batch runner's; in realtime it never waits (a sample that comes after its step is counted late).
"""
from __future__ import annotations

from coop_common.spec import Spec, specs_of

from .calibration import CalibrationParams

SPECS = [Spec("object_sensor", False, "ANNR: calibrate the absolute base from /object/pose_measured (the object "
              "tracker; docs/control.md D8); sensor.* set the filter and must match the tracker's rate and latency"),
         *specs_of(CalibrationParams(), "sensor.")]


def sensor_params(p: dict):
    """The CalibrationParams fields from the declared parameters, or None when the sensor is off."""
    return {k.split(".", 1)[1]: v for k, v in p.items() if k.startswith("sensor.")} if p["object_sensor"] else None
