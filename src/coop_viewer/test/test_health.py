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
    assert dict(r.values) == {"port": "0", "topics": "2", "sent": "0", "not_sent": "0", "latched_resends": "0"}
    live.sent = {"/tf": 40, "/markers": 38}
    live.failed, live.last_error = 2, "/markers: closed"
    (r,) = health.reports()
    assert (r.level, r.message) == (D.WARN, "2 not sent since the last report (last: /markers: closed)")
    assert dict(r.values)["sent"] == "78"
    assert health.reports()[0].level == D.OK                     # nothing new failed
