"""standard_io.py: the ros2_control interface's joint-state input, without ROS."""
import math

import pytest

from coop_annr_controller import standard_io as S
from coop_common.spec import ParameterError

T = 4_000_000
NAMES = ["arm1_joint1", "arm1_joint2", "arm1_joint3"]


def test_joints_are_picked_by_name_whatever_the_order_and_the_other_joints():
    j = S.JointStateIn(NAMES, T)
    names = ["gripper", "arm1_joint3", "arm1_joint1", "arm1_joint2"]
    assert j.take(1_000_000_000_000, names, [9.0, 3.0, 1.0, 2.0], [-9.0, -3.0, -1.0, -2.0]) == (
        0, [1.0, 2.0, 3.0], [-1.0, -2.0, -3.0])
    k, *_ = j.take(1_000_000_000_000 + 10 * T + 700_000, names, [0.0] * 4, [0.0] * 4)   # jitter: snapped
    assert k == 10 and j.rejected == dict.fromkeys(S.REJECT_KINDS, 0)


def test_bad_joint_states_are_refused_counted_by_kind_and_the_first_of_a_kind_flagged():
    j = S.JointStateIn(NAMES, T)
    assert j.take(10 * T, NAMES, [1.0, 2.0, 3.0], [0.0, 0.0, 0.0])[0] == 0
    r = j.take(11 * T, NAMES[:2], [1.0, 2.0], [0.0, 0.0])
    assert (r.kind, r.first) == ("missing_joints", True) and "['arm1_joint3']" in r.why
    assert j.take(11 * T, NAMES, [1.0, 2.0, 3.0], [0.0, 0.0]).kind == "missing_joints"     # no velocity for it
    assert j.take(12 * T, NAMES, [1.0, math.nan, 3.0], [0.0] * 3).kind == "non_finite"
    r = j.take(9 * T, NAMES, [1.0, 2.0, 3.0], [0.0] * 3)
    assert (r.kind, r.first) == ("stamp_backwards", True)
    assert j.rejected == {"missing_joints": 2, "non_finite": 1, "stamp_backwards": 1}
    assert not j.take(11 * T, NAMES[:1], [1.0], [0.0]).first                                # logged once per kind
    assert j.take(13 * T, NAMES, [1.0, 2.0, 3.0], [0.0] * 3)[0] == 3                          # and it goes on


def test_the_standard_interface_is_refused_where_it_cannot_run():
    ok = {"interface": "ros2_control", "mode": "realtime", "joint_names": NAMES}
    S.check(ok)
    S.check({**ok, "interface": "coop", "mode": "lockstep"})
    with pytest.raises(ParameterError, match="set mode:=realtime"):
        S.check({**ok, "mode": "lockstep"})
    with pytest.raises(ParameterError, match="3 distinct"):
        S.check({**ok, "joint_names": ["a", "a", "b"]})
