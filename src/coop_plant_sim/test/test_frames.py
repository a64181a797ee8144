"""frames.py: the TF chain and the URDF (issue #16, parts 1-2) against the plant's own kinematics."""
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
