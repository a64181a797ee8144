"""/tf and /tf_static for 3D views (issue #16): a thin ROS helper shared by the sim (the true frames) and the
controllers (their estimated bases). Transforms are planar [x, y, angle] in the `plane` frame (z out of it); the
static world -> plane rotation puts the plane upright in the z-up world (REP-103). Published every 1/viz_rate s of
sim time, never every control step; viz_rate 0 turns it off."""
from __future__ import annotations

import math

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from . import contract as C
from .spec import Spec

SPECS = [Spec("viz_rate", 50.0, "rate of the /tf frames for 3D views, in sim time (never every control step); 0 = off",
              "Hz", lo=0.0, hi=10_000.0)]
TF_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100)
TF_STATIC_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)


def transform(stamp, parent, child, xyz, quat):
    from geometry_msgs.msg import TransformStamped
    t = TransformStamped()
    t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, parent, child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = (float(v) for v in xyz)
    q = t.transform.rotation
    q.x, q.y, q.z, q.w = (float(v) for v in quat)
    return t


def planar(stamp, parent, child, x, y, angle):
    return transform(stamp, parent, child, (x, y, 0.0), (0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)))


class TfOut:
    """`send(k, stamp, [(parent, child, x, y, angle), ...])` publishes on /tf at steps k that are multiples of the
    viz period; `static=True` also latches world -> plane on /tf_static (the sim)."""

    def __init__(self, node, control_rate: float, viz_rate: float, static: bool = False):
        self.every = 0 if viz_rate <= 0 else max(1, int(round(control_rate / viz_rate)))
        self.pub = self._msg = None
        if not self.every:
            return
        from tf2_msgs.msg import TFMessage
        self.msg = TFMessage
        self.pub = node.create_publisher(TFMessage, C.TF, TF_QOS)
        if static:
            from builtin_interfaces.msg import Time
            self.static = node.create_publisher(TFMessage, C.TF_STATIC, TF_STATIC_QOS)
            self.static.publish(TFMessage(transforms=[transform(Time(), C.WORLD, C.PLANE, *C.PLANE_IN_WORLD)]))

    def due(self, k: int) -> bool:
        return self.pub is not None and k % self.every == 0

    def send(self, k: int, stamp, planar_transforms):
        """`planar_transforms`: the list, or a callable that makes it (called only when k is due). The message is
        built once and refilled (same frames in the same order), as the sim refills its JointStates."""
        if not self.due(k):
            return
        ts = planar_transforms() if callable(planar_transforms) else planar_transforms
        if self._msg is None or len(self._msg.transforms) != len(ts) or any(
                m.child_frame_id != t[1] for m, t in zip(self._msg.transforms, ts)):
            self._msg = self.msg(transforms=[planar(stamp, *t) for t in ts])
        else:
            for m, (_, _, x, y, angle) in zip(self._msg.transforms, ts):
                m.header.stamp = stamp
                tr, q = m.transform.translation, m.transform.rotation
                tr.x, tr.y, q.z, q.w = float(x), float(y), math.sin(angle / 2), math.cos(angle / 2)
        self.pub.publish(self._msg)
