"""flow.py: the stamp read from raw CDR, the recorder's per-topic step cursor, and the window constants."""
import struct

from coop_common.flow import PROGRESS_EVERY, StepCursor, stamp_ns

P = 4_000_000


def cdr(sec, nsec, little=True, tail=b"\0" * 8):
    return bytes([0, 1 if little else 0, 0, 0]) + struct.pack("<iI" if little else ">iI", sec, nsec) + tail


def test_the_stamp_is_read_from_a_serialised_message_without_deserialising_it():
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    js = JointState(name=["a", "b"], position=[1.0, 2.0])
    js.header.stamp = Time(sec=12, nanosec=340_000_000)
    js.header.frame_id = "x"
    assert stamp_ns(serialize_message(js)) == 12_340_000_000
    assert stamp_ns(serialize_message(Clock(clock=Time(sec=3, nanosec=4)))) == 3_000_000_004
    assert stamp_ns(cdr(5, 6, little=False)) == 5_000_000_006
    assert stamp_ns(b"\0\1\0\0\1") is None and stamp_ns(bytes([0, 7, 0, 0]) + b"\0" * 12) is None   # short, not CDR


def test_progress_is_the_slowest_topic_and_is_reported_every_few_steps():
    c = StepCursor(P, ["/a", "/b"])
    assert c.progress == -1 and not c.due()
    c.seen("/a", cdr(0, 0))
    c.seen("/other", cdr(100, 0))                           # not a per-step topic: ignored
    assert c.progress == 0 and not c.due()                  # reports come every PROGRESS_EVERY steps
    for k in range(1, 30):
        c.seen("/a", cdr(0, k * P))
    assert c.progress == 29 and c.due() and not c.due()     # only /a seen so far; reported once
    c.seen("/b", cdr(0, 5 * P))
    assert c.progress == 5 and not c.due()                  # behind the last report: nothing new to say
    c.seen("/b", cdr(0, 3 * P))                             # an older one (a re-send) never moves it back
    assert c.newest["/b"] == 5
    c.seen("/b", cdr(0, 39 * P))
    assert c.progress == 29 and not c.due()                 # /a is the slowest again
    c.seen("/a", cdr(0, (29 + PROGRESS_EVERY) * P))
    assert c.progress == 29 + PROGRESS_EVERY and c.due()


def test_the_steps_a_contiguous_topic_never_delivered_are_counted_exactly():
    c = StepCursor(P, ["/s", "/c", "/off"], contiguous=["/s", "/off", "/not_per_step"])
    for k in [0, 1, 2, 6, 6, 4, 7, 10]:                     # 3-5 and 8-9 never came; a re-send and an old one
        c.seen("/s", cdr(0, k * P))
    for k in [0, 5, 9]:                                     # a controller's topic: its skipped states are not losses
        c.seen("/c", cdr(0, k * P))
    assert c.skipped == {"/s": 5}
    assert c.missing() == {"/s": 5}                         # /off never came: not published in this run
    assert c.missing(final=12) == {"/s": 7}                 # and the tail after step 10
    late = StepCursor(P, ["/s"], contiguous=["/s"])
    late.seen("/s", cdr(0, 4 * P))                          # a recorder that started after step 3
    assert late.missing(final=4) == {"/s": 4}
