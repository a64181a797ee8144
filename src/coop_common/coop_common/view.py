"""What the nodes draw for 3D views (issue #16, markers): plain descriptions of visualization_msgs/Marker, no rclpy.

`tfout.TfOut` turns a list of `Mark` into a MarkerArray on /markers every 1/viz_rate s of sim time. Geometry is in
the `plane` frame (x right, y up, z out of the plane; SI units), except the disc, which is drawn in the `object`
frame so it follows /tf. Namespaces: `disc`, `trail` (the TRUE pose), `internal_force` (one arrow per grasp, id =
arm), `desired` (the desired pose), `desired_path`, `estimate` (each arm's estimated object pose, id = arm).
"""
from __future__ import annotations

from collections import deque
import math
from typing import NamedTuple

from .contract import OBJECT_FRAME, PLANE

VIZ_RATE = 50.0                                 # default rate of the 3D views, in sim time (Hz): `viz_rate`
SPHERE, CYLINDER, ARROW, LINE_STRIP = "sphere", "cylinder", "arrow", "line_strip"   # Marker types used here
PATH_WINDOW_S, PATH_POINTS = 10.0, 200          # the desired path drawn: the next 10 s (the paper's period)
PATH_EVERY = 50                                 # ... redrawn every 50th view (1 s at 50 Hz): markers persist
COLOURS = {"disc": (0.85, 0.65, 0.1, 0.8), "trail": (0.1, 0.4, 0.9, 1.0), "internal_force": (0.9, 0.1, 0.1, 1.0),
           "desired": (0.1, 0.7, 0.2, 1.0), "desired_path": (0.1, 0.7, 0.2, 0.6)}
ARM_COLOURS = ((0.9, 0.45, 0.1, 1.0), (0.55, 0.2, 0.8, 1.0), (0.1, 0.7, 0.7, 1.0), (0.8, 0.2, 0.5, 1.0),
               (0.5, 0.5, 0.1, 1.0), (0.3, 0.3, 0.3, 1.0))


class Mark(NamedTuple):
    """One visualization_msgs/Marker: `pose` [x, y, angle about z] in `frame`, `scale` as Marker.scale, `points`
    [(x, y), ...] (arrows: start, end; line strips: the vertices)."""
    ns: str
    id: int
    kind: str
    frame: str
    pose: tuple = (0.0, 0.0, 0.0)
    scale: tuple = (1.0, 1.0, 1.0)
    colour: tuple = (1.0, 1.0, 1.0, 1.0)
    points: tuple = ()
    frame_locked: bool = False


def arm_colour(arm: int) -> tuple:
    return ARM_COLOURS[(arm - 1) % len(ARM_COLOURS)]


def disc(radius: float, thickness: float = 0.02) -> Mark:
    """The held disc: a cylinder about the object frame's z (the plane normal), locked to the frame."""
    return Mark("disc", 0, CYLINDER, OBJECT_FRAME, scale=(2 * radius, 2 * radius, thickness), colour=COLOURS["disc"],
                frame_locked=True)


def force_arrow(arm: int, point, force, scale: float) -> Mark:
    """Arrow at grasp `point` [x, y] along `force` [F_x, F_y] (N), `scale` m per N (the internal force, P10)."""
    x, y = float(point[0]), float(point[1])
    return Mark("internal_force", arm, ARROW, PLANE, scale=(0.01, 0.02, 0.02), colour=COLOURS["internal_force"],
                points=((x, y), (x + scale * float(force[0]), y + scale * float(force[1]))))


def estimate(arm: int, pose) -> Mark:
    """Arm `arm`'s estimate of the object pose [x, y, R]: an arrow along the estimated R."""
    return Mark("estimate", arm, ARROW, PLANE, pose=tuple(float(v) for v in pose[:3]), scale=(0.1, 0.01, 0.01),
                colour=arm_colour(arm))


def desired(pose) -> Mark:
    return Mark("desired", 0, SPHERE, PLANE, pose=tuple(float(v) for v in pose[:3]), scale=(0.03, 0.03, 0.03),
                colour=COLOURS["desired"])


def desired_path(trajectory, t: float) -> Mark:
    """The desired object path over the next PATH_WINDOW_S from `t` (trajectory(t) -> (x_d, x_d_dot, x_d_ddot))."""
    pts = []
    for i in range(PATH_POINTS + 1):
        x = trajectory(t + PATH_WINDOW_S * i / PATH_POINTS)[0]
        pts.append((float(x[0]), float(x[1])))
    return Mark("desired_path", 0, LINE_STRIP, PLANE, scale=(0.004, 0.0, 0.0), colour=COLOURS["desired_path"],
                points=tuple(pts))


def controller_marks(arm: int, result, trajectory, t: float, n_sent: int) -> list:
    """A controller's view of step `result` (laws.StepResult): its estimated object pose and the desired pose, and
    every PATH_EVERY-th view the desired path ahead."""
    marks = [estimate(arm, result.x_estimate), desired(result.x_desired)]
    return marks + [desired_path(trajectory, t)] if n_sent % PATH_EVERY == 0 else marks


class Trail:
    """The TRUE object position every `every` views (the last `n` of them), and the newest position after them."""

    def __init__(self, n: int = 100, every: int = 5):
        self.points, self.every, self.calls = deque(maxlen=max(2, int(n))), max(1, int(every)), 0

    def add(self, x: float, y: float) -> Mark:
        p = (float(x), float(y))
        sampled = self.calls % self.every == 0
        if sampled:
            self.points.append(p)
        self.calls += 1
        return Mark("trail", 0, LINE_STRIP, PLANE, scale=(0.004, 0.0, 0.0), colour=COLOURS["trail"],
                    points=tuple(self.points) + (() if sampled else (p,)))


def is_finite(mark: Mark) -> bool:
    """A marker with a non-finite number is not published (the views must never carry NaN into a bag)."""
    vals = [*mark.pose, *mark.scale] + [v for p in mark.points for v in p]
    return all(math.isfinite(v) for v in vals)
