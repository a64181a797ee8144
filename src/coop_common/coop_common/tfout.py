"""The 3D-view topics: a thin ROS helper shared by the sim (the true frames, the disc, its trail, the
internal forces, the arms' URDFs) and the controllers (their estimated bases and object poses, the desired path).
Transforms are planar [x, y, angle] in the `plane` frame (z out of it); the static world -> plane rotation puts the
plane upright in the z-up world (REP-103). /tf and /markers (visualization_msgs/MarkerArray, from coop_common.view's
`Mark`s) are published every 1/viz_rate s of sim time, never every control step; /tf_static and each
/armN/robot_description (std_msgs/String, the URDF) are latched once. viz_rate 0 turns all of it off."""
from __future__ import annotations

import math


from . import contract as C, qos as Q, view as V
from .spec import Spec

SPECS = [Spec("viz_rate", V.VIZ_RATE, "rate of the /tf frames for 3D views, in sim time (never every control step); 0 = off",
              "Hz", lo=0.0, hi=10_000.0)]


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


def world_to_plane():
    """The latched /tf_static message: world -> plane (+90 deg about x, REP-103), stamp 0."""
    from builtin_interfaces.msg import Time
    from tf2_msgs.msg import TFMessage
    return TFMessage(transforms=[transform(Time(), C.WORLD, C.PLANE, *C.PLANE_IN_WORLD)])


_MARKER_TYPES = {}


def marker(stamp, m):
    """visualization_msgs/Marker from a coop_common.view.Mark (lifetime 0: kept until replaced)."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker
    if not _MARKER_TYPES:
        _MARKER_TYPES.update({V.CYLINDER: Marker.CYLINDER, V.ARROW: Marker.ARROW, V.LINE_STRIP: Marker.LINE_STRIP,
                              V.LINE_LIST: Marker.LINE_LIST})
    mk = Marker(ns=m.ns, id=int(m.id), type=_MARKER_TYPES[m.kind], action=Marker.ADD, frame_locked=bool(m.frame_locked))
    mk.header.stamp, mk.header.frame_id = stamp, m.frame
    x, y, angle = (float(v) for v in m.pose)
    mk.pose.position.x, mk.pose.position.y = x, y
    mk.pose.orientation.z, mk.pose.orientation.w = math.sin(angle / 2), math.cos(angle / 2)
    mk.scale.x, mk.scale.y, mk.scale.z = (float(v) for v in m.scale)
    mk.color.r, mk.color.g, mk.color.b, mk.color.a = (float(v) for v in m.colour)
    mk.points = [Point(x=float(px), y=float(py)) for px, py in m.points]
    return mk


def marker_array(stamp, marks):
    """(MarkerArray of the finite `Mark`s, how many were left out for a non-finite number)."""
    from visualization_msgs.msg import MarkerArray
    ok = [m for m in marks if V.is_finite(m)]
    return MarkerArray(markers=[marker(stamp, m) for m in ok]), len(marks) - len(ok)


class TfOut:
    """`send(k, stamp, [(parent, child, x, y, angle), ...], marks)` publishes on /tf (and the `Mark`s on /markers) at
    steps k that are multiples of the viz period; `static=True` also latches world -> plane on /tf_static (the sim),
    `descriptions` {arm: URDF} each on /armN/robot_description. `sent`: the views published so far."""

    def __init__(self, node, control_rate: float, viz_rate: float, static: bool = False, descriptions=None):
        self.every = 0 if viz_rate <= 0 else max(1, int(round(control_rate / viz_rate)))
        self.pub = self._msg = None
        self.sent = self.skipped = 0              # views published; markers left out (a non-finite number)
        self.last_k = None                        # the step of the last view
        if not self.every:
            return
        from std_msgs.msg import String
        from tf2_msgs.msg import TFMessage
        from visualization_msgs.msg import MarkerArray
        self.msg = TFMessage
        self.pub = node.create_publisher(TFMessage, C.TF, Q.VIEW)
        self.pub_markers = node.create_publisher(MarkerArray, C.MARKERS, Q.VIEW)
        if static:
            self.static = node.create_publisher(TFMessage, C.TF_STATIC, Q.LATCHED)
            self.static.publish(world_to_plane())
        self.descriptions = []
        for arm, text in (descriptions or {}).items():
            self.descriptions.append(node.create_publisher(String, C.robot_description(arm), Q.LATCHED))
            self.descriptions[-1].publish(String(data=text))

    def due(self, k: int) -> bool:
        """A view is due at multiples of the viz period, once per step (a lockstep re-send of state k is not a new
        view)."""
        return self.pub is not None and k % self.every == 0 and k != self.last_k

    def send(self, k: int, stamp, planar_transforms, marks=None):
        """`planar_transforms`: the list, or a callable that makes it; `marks`: a callable that makes the markers
        (both called only when k is due). The TF message is built once and refilled (same frames in the same order),
        as the sim refills its JointStates."""
        if not self.due(k):
            return
        if marks is not None:
            arr, skipped = marker_array(stamp, marks())
            self.skipped += skipped
            self.pub_markers.publish(arr)
        self.sent, self.last_k = self.sent + 1, k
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
