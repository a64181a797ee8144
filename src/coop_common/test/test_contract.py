"""contract.py: names and the stamp/step grid."""
import pytest

from coop_common import contract as C


def test_topics_and_names_are_data_for_any_arm():
    assert C.arm_topic(2, C.ESTIMATE) == "/arm2/estimate"
    assert C.arm_topic(5, C.JOINT_STATES) == "/arm5/joint_states"
    assert C.joint_names(3) == ["arm3_joint1", "arm3_joint2", "arm3_joint3"]
    t = C.topic_types([1, 2, 3])
    assert len(t) == 5 * 3 + 6 and t["/arm3/status"] == "coop_msgs/msg/ControllerStatus" and t["/clock"]
    assert t["/arm3/effort_command"] == "coop_msgs/msg/EffortCommand" and t["/sim/run"] == "coop_msgs/msg/RunInfo"
    for bad in (0, -1, True, 1.0, "1"):
        with pytest.raises(ValueError):
            C.arm_topic(bad, C.ESTIMATE)
    with pytest.raises(ValueError):
        C.arm_topic(1, "joint_state")


def test_the_arms_of_a_topic_list():
    topics = ["/arm3/status", "/arm1/status", "/arm12/status", "/arm2/estimate", "/armx/status", "/sim/status"]
    assert C.arms_with(topics, C.STATUS) == (1, 3, 12)
    assert C.arms_with(topics, C.ESTIMATE) == (2,)
    assert C.arms_with([], C.STATUS) == ()


def test_stamp_step_grid():
    p = C.period_ns(250.0)
    assert p == 4_000_000 and C.period_ns(1000) == 1_000_000
    assert C.step_of_ns(C.step_ns(1234, p), p) == 1234
    assert C.step_of_ns(1234 * p + 1, p) is None and C.step_of_ns(-p, p) is None
    assert C.split_ns(3_004_000_000) == (3, 4_000_000) and C.join_ns(3, 4_000_000) == 3_004_000_000
    assert C.step_time(500, 250.0) == 2.0
    for bad in (0.0, -5.0, float("nan"), float("inf"), "fast"):
        with pytest.raises(ValueError):
            C.period_ns(bad)
