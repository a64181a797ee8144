"""The TF tree of a bag, composed back: where /tf puts each arm's gripper, against the disc's grasp
point. Used by the 3D-view test and by scripts/readme_view.py (the README's numbers)."""
from __future__ import annotations

from collections import defaultdict
import math

from coop_common import contract as C, defaults as D


def _yaw(q) -> float:
    return 2 * math.atan2(q.z, q.w)


def tf_by_step(bag: str, period_ns: int = 4_000_000):
    """({step: {child frame: TransformStamped}} of /tf, [TransformStamped of /tf_static]) from a bag."""
    from rclpy.serialization import deserialize_message
    from coop_recorder.bagio import read_raw
    from coop_common.schema import get_message
    cls = get_message(C.VIEW_TOPIC_TYPES[C.TF])
    tf, static = defaultdict(dict), []
    for topic, _, _, data in read_raw(bag):
        if topic in (C.TF, C.TF_STATIC):
            for t in deserialize_message(data, cls).transforms:
                k = (t.header.stamp.sec * 10**9 + t.header.stamp.nanosec) // period_ns
                (static.append(t) if topic == C.TF_STATIC else tf[k].__setitem__(t.child_frame_id, t))
    return tf, static


def gripper_in_plane(frames: dict, arm: int):
    """[x, y] of armN_gripper in `plane`: plane -> armN_base -> link1 -> link2 -> link3 -> gripper composed."""
    x = y = ang = 0.0
    for what in ("base", "link1", "link2", "link3", "gripper"):
        t = frames[C.arm_frame(arm, what)].transform
        x, y = (x + math.cos(ang) * t.translation.x - math.sin(ang) * t.translation.y,
                y + math.sin(ang) * t.translation.x + math.cos(ang) * t.translation.y)
        ang += _yaw(t.rotation)
    return x, y


def grasp_in_plane(frames: dict, arm: int, radius: float = D.OBJECT_RADIUS):
    """[x, y] of arm `arm`'s grasp point on the disc's rim, from the `object` frame and the layout's grasp angle."""
    o = frames[C.OBJECT_FRAME].transform
    th = _yaw(o.rotation) + D.GRASP_ANGLE[arm]
    return o.translation.x + radius * math.cos(th), o.translation.y + radius * math.sin(th)


def chain_residuals(tf: dict, arms) -> dict:
    """{arm: the largest distance (m) between the gripper /tf composes and its grasp point} over the sim's steps."""
    out = {a: 0.0 for a in arms}
    for frames in tf.values():
        if C.OBJECT_FRAME not in frames:
            continue
        for a in arms:
            (gx, gy), (px, py) = gripper_in_plane(frames, a), grasp_in_plane(frames, a)
            out[a] = max(out[a], math.hypot(gx - px, gy - py))
    return out
