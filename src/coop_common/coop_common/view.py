"""What the nodes draw for 3D views: plain descriptions of visualization_msgs/Marker, no rclpy.

`tfout.TfOut` turns a list of `Mark` into a MarkerArray on /markers every 1/viz_rate s of sim time. Geometry is in
the `plane` frame (x right, y up, z out of the plane; SI units), except the disc, which is drawn in the `object`
frame so it follows /tf. Namespaces: `disc`, `trail` (the TRUE pose), `internal_force` (an arrow per grasp, in one
line list), `desired_path`, `estimate` (each arm's estimated object pose, id = arm).
"""
from __future__ import annotations

from collections import deque
import math
from typing import NamedTuple

import numpy as np

from .contract import OBJECT_FRAME, PLANE

VIZ_RATE = 50.0                                 # default rate of the 3D views, in sim time (Hz): `viz_rate`
CYLINDER, ARROW, LINE_STRIP, LINE_LIST = "cylinder", "arrow", "line_strip", "line_list"   # Marker types used here
PATH_WINDOW_S, PATH_POINTS = 10.0, 100          # the desired path drawn: the next 10 s (the paper's period)
PATH_EVERY = 50                                 # ... redrawn every 50th view (1 s at 50 Hz): markers persist
COLOURS = {"disc": (0.85, 0.65, 0.1, 0.8), "trail": (0.1, 0.4, 0.9, 1.0), "internal_force": (0.9, 0.1, 0.1, 1.0),
           "desired_path": (0.1, 0.7, 0.2, 0.6)}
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


def force_arrows(points, forces, scale: float) -> Mark:
    """One LINE_LIST of arrows (a shaft and a two-stroke head each): at grasp point [x, y] along force [F_x, F_y] (N),
    `scale` m per N (the internal force, P10). One marker for all grasps: a marker costs ~70 us to build and
    serialise whatever its size, so the sim sends three per view, not 2 + N."""
    segs = []
    for (x, y), (fx, fy) in zip(points, forces):
        x, y, dx, dy = float(x), float(y), scale * float(fx), scale * float(fy)
        ex, ey, n = x + dx, y + dy, math.hypot(dx, dy)
        segs += [(x, y), (ex, ey)]
        if n > 0:                                                   # head: two strokes at +-25 deg, 20 % long
            for a in (math.radians(155), -math.radians(155)):
                c, s_ = math.cos(a), math.sin(a)
                segs += [(ex, ey), (ex + 0.2 * (c * dx - s_ * dy), ey + 0.2 * (s_ * dx + c * dy))]
    return Mark("internal_force", 0, LINE_LIST, PLANE, scale=(0.006, 0.0, 0.0), colour=COLOURS["internal_force"],
                points=tuple(segs))


def estimate(arm: int, pose) -> Mark:
    """Arm `arm`'s estimate of the object pose [x, y, R]: an arrow along the estimated R."""
    return Mark("estimate", arm, ARROW, PLANE, pose=tuple(float(v) for v in pose[:3]), scale=(0.1, 0.01, 0.01),
                colour=arm_colour(arm))


def desired_path(trajectory, t: float) -> Mark:
    """The desired object path over the next PATH_WINDOW_S from `t` (trajectory(t) -> (x_d, x_d_dot, x_d_ddot))."""
    ts = t + PATH_WINDOW_S * np.arange(PATH_POINTS + 1) / PATH_POINTS
    try:                                        # the trajectories (Sinusoid) evaluate an array of times at once
        xy = np.asarray(trajectory(ts[:, None])[0], float)[:, :2]
    except (TypeError, ValueError):
        xy = np.array([np.asarray(trajectory(float(v))[0], float)[:2] for v in ts])
    pts = tuple(map(tuple, xy.tolist()))
    return Mark("desired_path", 0, LINE_STRIP, PLANE, scale=(0.004, 0.0, 0.0), colour=COLOURS["desired_path"],
                points=pts)


def controller_marks(arm: int, result, trajectory, t: float, n_sent: int) -> list:
    """A controller's view of step `result` (laws.StepResult): its estimated object pose and, every PATH_EVERY-th
    view, the desired path ahead."""
    marks = [estimate(arm, result.x_estimate)]
    return marks + [desired_path(trajectory, t)] if n_sent % PATH_EVERY == 0 else marks


class Trail:
    """The last `n` positions of the TRUE object centre, one per `add`."""

    def __init__(self, n: int = 25):
        self.points = deque(maxlen=max(2, int(n)))

    def add(self, x: float, y: float) -> Mark:
        self.points.append((float(x), float(y)))
        return Mark("trail", 0, LINE_STRIP, PLANE, scale=(0.004, 0.0, 0.0), colour=COLOURS["trail"],
                    points=tuple(self.points))


def is_finite(mark: Mark) -> bool:
    """A marker with a non-finite number is not published (the views must never carry NaN into a bag)."""
    vals = [*mark.pose, *mark.scale] + [v for p in mark.points for v in p]
    return all(math.isfinite(v) for v in vals)
