"""health.py: the live viewer's /diagnostics from its LiveServer's counters (no server started)."""
from coop_common import diagnostics as D
from coop_viewer.health import ViewerHealth
from coop_viewer.live import LiveServer


def test_the_viewer_warns_for_messages_it_could_not_send_in_the_last_period():
    live = LiveServer("127.0.0.1", 0)
    live.channels = {"/tf": object(), "/markers": object()}
    health = ViewerHealth(live, "viewer")
    (r,) = health.reports()
    assert (r.name, r.hardware_id, r.level, r.message) == ("viewer: live view", "viewer", D.OK, "serving 2 topics")
    assert dict(r.values) == {"port": "0", "topics": "2", "sent": "0", "not_sent": "0", "latched_resends": "0",
                              "decimated": "0", "per_step_forward_hz": "0"}
    live.sent = {"/tf": 40, "/markers": 38}
    live.failed, live.last_error = 2, "/markers: closed"
    (r,) = health.reports()
    assert (r.level, r.message) == (D.WARN, "2 not sent since the last report (last: /markers: closed)")
    assert dict(r.values)["sent"] == "78"
    assert health.reports()[0].level == D.OK                     # nothing new failed


def test_per_step_topics_are_decimated_by_their_stamps_and_counted():
    """A topic added with min_period_ns forwards one message per period of its stamps (sim time), counts the rest
    in `skipped`; other topics and latched ones forward every message."""
    import struct

    from coop_viewer.live import LiveServer

    def stamped(ns):                                 # a CDR message that starts with a std_msgs/Header stamp
        return b"\x00\x01\x00\x00" + struct.pack("<iI", ns // 10**9, ns % 10**9) + b"\x00" * 8

    live = LiveServer("127.0.0.1", 0)
    live.add("/arm1/joint_states", "sensor_msgs/msg/JointState", "", stamped=True, min_period_ns=40_000_000)
    live.add("/tf", "tf2_msgs/msg/TFMessage", "", stamped=False)
    for k in range(100):                              # 250 Hz for 0.4 s of sim time
        live.log("/arm1/joint_states", stamped(k * 4_000_000))
        live.log("/tf", b"\x00\x01\x00\x00" + b"\x00" * 12)
    assert live.sent == {"/arm1/joint_states": 10, "/tf": 100} and live.skipped == {"/arm1/joint_states": 90}
    assert live.last_sent_ns["/arm1/joint_states"] == 36 * 10**7
