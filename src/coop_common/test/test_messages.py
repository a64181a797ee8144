"""messages.py: the builders the nodes and the batch bag share."""
import math
from types import SimpleNamespace

import numpy as np

from coop_common import messages as M
from coop_msgs.msg import ControllerStatus


def test_builders_fill_stamps_frames_and_values():
    st = M.stamp(3_004_000_000)
    assert (st.sec, st.nanosec) == (3, 4_000_000) and M.ns_of(st) == 3_004_000_000
    p = M.object_pose(st, [0.1, 0.8, 0.3])
    assert p.header.frame_id == "plane" and math.isclose(2 * math.atan2(p.pose.orientation.z, p.pose.orientation.w), 0.3)
    w = M.wrench(st, [1.0, -2.0, 0.5])
    assert (w.wrench.force.x, w.wrench.force.y, w.wrench.torque.z) == (1.0, -2.0, 0.5)
    c = M.effort_command(["a", "b", "c"], st, np.array([1, 2, 3]), "ab" * 16, 7)
    assert c.effort.tolist() == [1.0, 2.0, 3.0] and list(c.name) == ["a", "b", "c"] and c.header.stamp == st
    assert (c.run_id, c.instance) == ("ab" * 16, 7)
    est = SimpleNamespace(pose=np.array([0.2, 0.8, 0.0]), pose_rate=np.zeros(3), base=np.array([-0.39, 0.01]))
    e = M.arm_estimate(1, 751, st, est, "r1")
    assert e.run_id == "r1" and e.step == 751 and e.base_estimate.tolist() == [-0.39, 0.01] and e.header.frame_id == "plane"
    res = SimpleNamespace(x_desired=np.ones(3), x_estimate=np.zeros(3), e=np.ones(3), e_s=np.zeros(3),
                          varsigma=np.zeros(3), s=np.ones(3), tau=np.array([5.0, 6.0, 7.0]), nn_weight_norm=0.5,
                          base=np.array([1.0, 2.0]), yaw=0.03)
    s = M.controller_status(ControllerStatus(arm=1), st, 751, 750, res, 1e-5)
    assert (s.step, s.peer_step, s.effort.tolist(), s.compute_time, s.yaw_estimate) == (751, 750, [5.0, 6.0, 7.0], 1e-5,
                                                                                          0.03)
    fi = M.internal_force(st, 9, [1.0, 2.0, 3.0, math.sqrt(5.0)])
    assert fi.step == 9 and fi.squeeze == 1.0 and fi.magnitude == math.sqrt(5.0)


def test_a_dropout_marker_and_a_measurement_round_trip():
    st = M.stamp(4_000_000)
    m = M.pose_measured(st, [0.2, 0.8, 0.1], np.diag([1e-6, 2e-6, 3e-6]))
    pose, cov = M.planar_measurement(m)
    assert np.allclose(pose, [0.2, 0.8, 0.1], atol=1e-15) and np.allclose(cov, np.diag([1e-6, 2e-6, 3e-6]))
    marker = M.pose_measured(st, [np.nan] * 3, np.full((3, 3), np.nan), available=False)
    assert marker.pose.covariance[0] == -1.0 and M.planar_measurement(marker) is None
    assert marker.header.frame_id == "plane" and M.ns_of(marker.header.stamp) == 4_000_000
