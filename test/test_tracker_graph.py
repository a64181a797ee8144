"""The object tracker node over DDS: in lockstep it publishes exactly the batch runner's
measurements (same steps, stamps, delivery, values), the controllers calibrate their bases from them exactly as
the batch runner's cores do, and a bag keeps them."""
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from graphutil import spin_until


@pytest.mark.parametrize("batch", [1, 10])
def test_tracker_node_in_lockstep_equals_the_batch_sensor(rclpy_ctx, batch):
    """With the telemetry in batches of 10 too: in lockstep the sim's status, the tracker's input, keeps its own
    topic, and every state goes out once (a batched status made each sample wait for its batch, and the sim re-sent
    the state it waited on)."""
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from coop_batch.batch import Scenario, run
    from coop_annr_controller.controller_node import ControllerNode
    from coop_common.runtime import make_executor
    from coop_plant_sim.sim_node import SimNode
    from coop_plant_sim.tracker_node import TrackerNode
    from coop_msgs.msg import ControllerStatus, SimStatus
    sensor = {"outlier_fraction": 0.05, "dropout_start": [0.3], "dropout_length": 0.2}
    P = lambda **kw: [Parameter(k, value=v) for k, v in kw.items()]   # noqa: E731
    sim = SimNode(parameter_overrides=P(duration=1.0, telemetry_batch=batch))
    nodes = [sim, TrackerNode(parameter_overrides=P(**sensor)),
             *[ControllerNode(namespace=f"/arm{a}", parameter_overrides=P(arm=a, object_sensor=True)) for a in (1, 2)]]
    probe = rclpy_ctx.create_node("probe")
    got, status = [], []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    probe.create_subscription(PoseWithCovarianceStamped, "/object/pose_measured", got.append, qos)
    probe.create_subscription(SimStatus, "/sim/status", status.append, qos)
    base = {1: {}, 2: {}}
    for a in (1, 2):
        probe.create_subscription(ControllerStatus, f"/arm{a}/status",
                                  lambda m, a=a: base[a].__setitem__(m.step, list(m.base_estimate)), qos)
    ex = make_executor()
    for n in (*nodes, probe):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: sim.done, 120.0)
        assert spin_until(ex, lambda: len(status) >= 251, 5.0), len(status)
        spin_until(ex, lambda: len(got) >= 50, 3.0)
        from coop_plant_sim.health import TrackerHealth
        (health,) = TrackerHealth(nodes[1], "object_tracker").reports()     # its /diagnostics, counted from 0
    finally:
        ex.shutdown()
        for n in (*nodes, probe):
            n.destroy_node()
    assert [m.step for m in status] == list(range(251))           # every state once: none re-sent
    _, ctrls, rec = run(Scenario(duration=1.0, object_sensor=sensor, calibration={}))
    want = [m for _, m in rec.measured]
    stamp = lambda m: (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 4_000_000   # noqa: E731
    # states 0..250, one sample every 5 steps (10 of them "no data" markers of the 0.2 s dropout), the last in flight
    assert [stamp(m) for m in got] == [m.step for m in want] and len(want) == 51 - 1
    assert [m.pose.covariance[0] == -1.0 for m in got] == [not m.available for m in want] and sum(
        not m.available for m in want) == 10
    assert (health.name, health.level, health.message) == ("object_tracker: sensor", 1, "10 dropped since the last report")
    assert dict(health.values)["step"] == "250" and dict(health.values)["other_run_states"] == "0"
    real = [(g, w) for g, w in zip(got, want) if w.available]
    pose = np.array([[m.pose.pose.position.x, m.pose.pose.position.y,
                      2 * np.arctan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w)] for m, _ in real])
    assert np.max(np.abs(pose - np.array([m.pose for _, m in real]))) <= 1e-12
    assert all(m.header.frame_id == "plane" and m.pose.covariance[0] == 1e-6 for m, _ in real)
    # the controllers' base estimates, calibrated from these samples: the batch runner's, step for step
    assert all(c.sensor.counters()["applied"] > 30 for c in ctrls)
    for a in (1, 2):
        steps = sorted(base[a])[:250]                          # the DDS graph also answers the final state 250
        assert steps == list(range(250))
        assert np.max(np.abs(np.array([base[a][k] for k in steps]) - rec.arm[a].base)) <= 1e-12


def test_a_batch_bag_keeps_the_measurements(tmp_path):
    from coop_batch.batch import Scenario, run
    from coop_batch.batch_bag import write_bag
    from coop_recorder.bagio import read_raw
    _, _, rec = run(Scenario(duration=0.5, object_sensor={}))
    bag = write_bag(rec, str(tmp_path / "s"))
    got = [(topic, log_ns) for topic, _, log_ns, _ in read_raw(bag) if topic == "/object/pose_measured"]
    # the batch bag, like the rest of it, covers steps 0..n-1 (the DDS graph's also holds the final state n)
    assert [ns // 4_000_000 for _, ns in got] == [k for k, _ in rec.measured if k < 125] == list(range(5, 121, 5))
