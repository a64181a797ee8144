"""frames.py: the TF chain and the URDF against the plant's own kinematics."""
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from coop_common import contract as C
from coop_plant_sim import dynamics as dyn
from coop_plant_sim.frames import PLANE_IN_WORLD, arm_transforms, compose, urdf
from coop_plant_sim.params import PlantParams
from coop_plant_sim.plant import Plant


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("n, yaw", [(2, 0.0), (2, 0.04), (4, -0.03)])
def test_the_tf_chain_lands_every_gripper_on_its_grasp_point(n, yaw):
    d = {"n_arms": n, **{f"arm{a}": {"base_yaw": yaw * a} for a in range(1, n + 1)}}
    pl = Plant(PlantParams.from_dict(d))
    x, y, r = pl.object_state[0]
    for i, (a, arm) in enumerate(pl.params.arms):
        q_enc, _ = pl.joint_state(a)
        tip = compose(arm_transforms(a, arm.base, arm.base_yaw, q_enc, arm.lengths))
        truth, _, _ = dyn.arm_tip(pl.views(i)[0], np.zeros(3), pl.aps[i])            # the plant's own FK
        assert np.allclose(tip[:2], truth[:2], atol=1e-12) and abs(_wrap(tip[2] - truth[2])) < 1e-12
        grasp = [x + pl.params.object_radius * math.cos(r + arm.grasp_angle),
                 y + pl.params.object_radius * math.sin(r + arm.grasp_angle)]
        assert np.hypot(*(tip[:2] - grasp)) < 1e-9                 # the initial state: springs unloaded
    q = PLANE_IN_WORLD[1]                                          # world -> plane: plane y (up) is world z
    rx = 2 * math.atan2(q[0], q[3])
    assert np.isclose(rx, math.pi / 2) and np.isclose(sum(v * v for v in q), 1.0)


def test_the_urdf_parses_and_its_kinematics_are_the_plants():
    p = PlantParams()
    for a, arm in p.arms:
        root = ET.fromstring(urdf(a, arm))
        joints = [j for j in root.iter("joint") if j.get("type") == "revolute"]
        assert [j.get("name") for j in joints] == C.joint_names(a)
        masses = [float(lk.find("inertial/mass").get("value")) for lk in root.iter("link") if lk.find("inertial")
                  is not None]
        assert masses == list(arm.masses)
        q = np.array([2.1, -1.4, -0.6]) * (1 if a == 1 else -1)
        chain = []
        for j, qj in zip(joints, q):                               # walk the URDF: origin along x, then rotate
            chain.append(("", "", float(j.find("origin").get("xyz").split()[0]), 0.0, qj))
        fixed = next(j for j in root.iter("joint") if j.get("type") == "fixed")
        chain.append(("", "", float(fixed.find("origin").get("xyz").split()[0]), 0.0, 0.0))
        tip = compose([("", "", arm.base[0], arm.base[1], 0.0)] + chain)
        truth, _, _ = dyn.arm_tip(q, np.zeros(3), Plant(p).aps[a - 1])
        assert np.allclose(tip[:2], truth[:2], atol=1e-12)


def test_the_sims_markers_draw_the_disc_its_trail_and_balanced_internal_forces():
    """SimView: every view one internal-force arrow per grasp at its rim point; the internal
    forces are in the grasp matrix's null space, so the arrows of all grasps sum to zero (no net force on the disc),
    and each is force_scale m per N of the plant's F_int. Every slow_every-th view also the disc (object frame) and
    the trail of the TRUE centre (the last trail_points samples)."""
    from coop_common import view as V
    from coop_plant_sim.frames import SimView
    from coop_plant_sim.plant import internal_wrenches
    for n in (2, 3):
        pl = Plant(PlantParams.for_arms(n))
        view = SimView(pl, force_scale=0.01, trail_points=2, slow_every=5)
        squeeze = [np.array([30.0, 5.0, -2.0]) * (1 if a == 1 else -1) for a, _ in pl.params.arms]
        poses, kinds, marks = [], [], None
        for k in range(12):
            out = pl.step(*(pl.hold_torque(i, pl.joint_state(a)[0], 200.0, 20.0) + (squeeze[i] if k < 6 else 0)
                            for i, (a, _) in enumerate(pl.params.arms)))
            poses.append(out.object_pose[:2].copy())
            views = {(m.ns, m.id): m for m in view.markers(out)}
            kinds.append(sorted(ns for ns, _ in views))
            marks = views if k == 10 else marks
        assert kinds[0] == kinds[5] == kinds[10] == ["disc", "internal_force", "trail"]
        assert all(kinds[k] == ["internal_force"] for k in range(12) if k % 5)
        assert marks["disc", 0].frame == C.OBJECT_FRAME and marks["disc", 0].frame_locked
        assert marks["disc", 0].scale[0] == pytest.approx(2 * pl.params.object_radius)
        assert np.allclose(marks["trail", 0].points, [poses[5], poses[10]], atol=1e-15)   # the last 2 samples
        out = pl.output()
        marks = {(m.ns, m.id): m for m in view.markers(out)}
        f_int = internal_wrenches(out.wrench_on_object, out.grasp_points, out.object_pose,
                                  pl.params.object_radius, pl.pairs)[0]
        total = np.zeros(2)
        segs = marks["internal_force", 0].points                 # per grasp: the shaft, then two head strokes
        assert marks["internal_force", 0].kind == V.LINE_LIST and len(segs) == 6 * n
        for i, (a, _) in enumerate(pl.params.arms):
            (x0, y0), (x1, y1) = segs[6 * i], segs[6 * i + 1]
            assert np.allclose((x0, y0), out.grasp_points[i], atol=1e-15)
            assert segs[6 * i + 2] == segs[6 * i + 4] == (x1, y1)   # the head starts at the tip
            assert np.allclose((x1 - x0, y1 - y0), 0.01 * f_int[i, :2], rtol=1e-12, atol=1e-15)
            total += (x1 - x0, y1 - y0)
        assert np.abs(f_int[:, :2]).max() > 0.05                  # there is an internal force to draw
        assert np.abs(total).max() < 1e-9 * np.abs(f_int[:, :2]).max()
        assert all(V.is_finite(m) for m in marks.values())
    assert not V.is_finite(V.estimate(1, [float("nan"), 0.0, 0.0]))
    assert V.force_arrows([(0.0, 0.0)], [(0.0, 0.0)], 0.01).points == ((0.0, 0.0), (0.0, 0.0))   # no force: no head
