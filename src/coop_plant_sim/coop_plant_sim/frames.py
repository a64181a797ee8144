"""Frames and robot descriptions for 3D views.

REP-103: `world` is z up. The arms move in a vertical plane whose x is world x and whose y ("up", against gravity)
is world z: the static transform world -> plane is a rotation of +90 deg about x. In the plane (z out of it):

  plane -> armN_base         the TRUE base [x, y] and base yaw (the sim's; estimates are armN_base_estimate)
  armN_base -> armN_link1    rotation q1 about z (joint armN_joint1)
  armN_linkK -> armN_linkK+1 translation l_K along x, rotation q_K+1 (joints 2 and 3)
  armN_link3 -> armN_gripper translation l3 along x (fixed): the grasp point on the disc's rim
  plane -> object            the disc pose [x, y, R]

`urdf()` writes the same chain (lengths, masses, centres of mass, inertias from the plant's ArmParams) so RViz and
Foxglove draw the arms from /tf and the joint states.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from coop_common import view as V
from coop_common.contract import OBJECT_FRAME as OBJECT, PLANE, PLANE_IN_WORLD, WORLD, arm_frame   # noqa: F401


def arm_transforms(arm: int, base, yaw: float, q, lengths):
    """[(parent, child, x, y, angle)] of one arm's chain in the plane, from its encoder angles q."""
    l1, l2, l3 = (float(v) for v in lengths)
    return [(PLANE, arm_frame(arm, "base"), float(base[0]), float(base[1]), float(yaw)),
            (arm_frame(arm, "base"), arm_frame(arm, "link1"), 0.0, 0.0, float(q[0])),
            (arm_frame(arm, "link1"), arm_frame(arm, "link2"), l1, 0.0, float(q[1])),
            (arm_frame(arm, "link2"), arm_frame(arm, "link3"), l2, 0.0, float(q[2])),
            (arm_frame(arm, "link3"), arm_frame(arm, "gripper"), l3, 0.0, 0.0)]


def compose(chain):
    """Planar composition of [(parent, child, x, y, angle)] from the first parent: the last child's [x, y, angle]."""
    x = y = a = 0.0
    for _, _, tx, ty, ta in chain:
        x, y = x + math.cos(a) * tx - math.sin(a) * ty, y + math.sin(a) * tx + math.cos(a) * ty
        a += ta
    return np.array([x, y, a])


def true_frames(plant):
    """Every arm's chain from the plant's state, and the disc: [(parent, child, x, y, angle)] in the plane."""
    out = []
    for a, arm in plant.params.arms:
        out += arm_transforms(a, arm.base, arm.base_yaw, plant.joint_state(a)[0], arm.lengths)
    x, y, r = plant.object_state[0]
    return out + [(PLANE, OBJECT, float(x), float(y), float(r))]


class SimView:
    """The sim's 3D view, every 1/viz_rate s of sim time: its TRUE frames (/tf) and its markers (/markers): the
    internal (null-space, docs/physics.md P10) force at each grasp every view, drawn `force_scale` m per N from the
    grasp point along the force the gripper applies to the disc; the disc and the trail of the true centre every
    `slow_every`-th view (the disc is locked to the `object` frame, so it moves with /tf; markers persist in a view
    until replaced). A Marker costs ~70 us in rclpy, so the sim sends one per view, three every 10th."""

    def __init__(self, plant, force_scale: float = 0.005, trail_points: int = 25, slow_every: int = 10):
        self.plant, self.scale, self.trail = plant, float(force_scale), V.Trail(trail_points)
        self.slow_every, self.views = max(1, int(slow_every)), 0

    def frames(self):
        return true_frames(self.plant)

    def markers(self, out) -> list:
        """`out`: the plant's StepOutput of this step."""
        pose, r = out.object_pose, self.plant.params.object_radius
        marks = [V.force_arrows(out.grasp_points, out.internal_wrenches[:, :2], self.scale)]   # computed by output()
        if self.views % self.slow_every == 0:
            marks += [V.disc(r), self.trail.add(pose[0], pose[1])]
        self.views += 1
        return marks


def urdfs(params) -> dict:
    """{arm: its URDF} for every arm of PlantParams `params` (latched on /armN/robot_description by the sim)."""
    return {a: urdf(a, arm) for a, arm in params.arms}


def urdf(arm: int, params) -> str:
    """The URDF of arm `arm` (ArmParams `params`): armN_base -> three revolute joints about z -> armN_gripper."""
    robot = ET.Element("robot", name=f"arm{arm}")
    link = lambda name: ET.SubElement(robot, "link", name=name)  # noqa: E731
    link(arm_frame(arm, "base"))
    origins = [0.0, *params.lengths[:2]]
    for k in range(3):
        L, m, c, izz = params.lengths[k], params.masses[k], params.com[k], params.inertias[k]
        el = link(arm_frame(arm, f"link{k + 1}"))
        inertial = ET.SubElement(el, "inertial")
        ET.SubElement(inertial, "origin", xyz=f"{c} 0 0", rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=f"{m}")
        ET.SubElement(inertial, "inertia", ixx=f"{izz / 100}", ixy="0", ixz="0", iyy=f"{izz}", iyz="0", izz=f"{izz}")
        visual = ET.SubElement(el, "visual")
        ET.SubElement(visual, "origin", xyz=f"{L / 2} 0 0", rpy="0 0 0")
        ET.SubElement(ET.SubElement(visual, "geometry"), "box", size=f"{L} 0.04 0.04")
        parent = arm_frame(arm, "base") if k == 0 else arm_frame(arm, f"link{k}")
        j = ET.SubElement(robot, "joint", name=f"arm{arm}_joint{k + 1}", type="revolute")
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=arm_frame(arm, f"link{k + 1}"))
        ET.SubElement(j, "origin", xyz=f"{origins[k]} 0 0", rpy="0 0 0")
        ET.SubElement(j, "axis", xyz="0 0 1")
        ET.SubElement(j, "limit", lower=f"{-2 * math.pi}", upper=f"{2 * math.pi}",
                      effort=f"{params.torque_limit[k]}", velocity="10")
    link(arm_frame(arm, "gripper"))
    g = ET.SubElement(robot, "joint", name=f"arm{arm}_gripper_joint", type="fixed")
    ET.SubElement(g, "parent", link=arm_frame(arm, "link3"))
    ET.SubElement(g, "child", link=arm_frame(arm, "gripper"))
    ET.SubElement(g, "origin", xyz=f"{params.lengths[2]} 0 0", rpy="0 0 0")
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode")


def main(argv=None):
    """python -m coop_plant_sim.frames --arm 1 [--arms N] > arm1.urdf (the layout's defaults)."""
    import argparse
    from .params import PlantParams
    ap = argparse.ArgumentParser(prog="python -m coop_plant_sim.frames", description=main.__doc__)
    ap.add_argument("--arm", type=int, default=1)
    ap.add_argument("--arms", type=int, default=2)
    a = ap.parse_args(argv)
    arms = dict(PlantParams.for_arms(a.arms).arms)
    if a.arm not in arms:
        ap.error(f"--arm {a.arm}: the {a.arms}-arm layout has arms {sorted(arms)}")
    print(urdf(a.arm, arms[a.arm]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
