"""The builtin arm dynamics equal Pinocchio's, built from the URDF the sim publishes (coop_plant_sim.rigid_body_check):
the mass matrix, the Coriolis and centrifugal torque and the gravity torque, per arm, with yawed bases."""
import dataclasses

import numpy as np
import pinocchio

from coop_plant_sim import rigid_body_check as R
from coop_plant_sim.params import PlantParams
from coop_plant_sim.plant import pack_arm

TOL = 1e-9


def test_the_paper_arms_equal_pinocchio_at_1000_random_states_per_base_yaw():
    rows = R.compare(PlantParams(), n_states=1000, seed=1)
    assert sorted((r["arm"], r["yaw"]) for r in rows) == [(a, y) for a in (1, 2) for y in sorted(R.YAWS)]
    for r in rows:
        assert max(r["M"], r["Cqd"], r["G"]) < TOL, r


def test_every_arm_of_the_six_arm_layout_equals_pinocchio():
    rows = R.compare(PlantParams.for_arms(6), n_states=150, seed=2, yaws=(0.4,))
    assert sorted({r["arm"] for r in rows}) == [1, 2, 3, 4, 5, 6]
    for r in rows:
        assert max(r["M"], r["Cqd"], r["G"]) < TOL, r


def _worst(model, ap, yaw):
    """Largest relative differences (M, C q_d, G) of the builtin at `ap` and yaw from `model`, over 50 states."""
    d = R.worst(model, ap, 9.81, yaw, 50, np.random.default_rng(3))
    return np.array([d["M"], d["Cqd"], d["G"]])


def test_the_check_sees_a_wrong_model():
    """A check that cannot fail is a defect: a 1 % heavier middle link, no armature, or the base yaw left out each
    show up by orders of magnitude above the tolerance."""
    p = PlantParams(gravity=9.81)
    arm = p.arm1
    ap = pack_arm(arm, 0.0, p)
    good = _worst(R.pinocchio_model(1, arm, 9.81, 0.7), ap, 0.7)
    assert good.max() < TOL
    heavier = dataclasses.replace(arm, masses=(arm.masses[0], arm.masses[1] * 1.01, arm.masses[2]))
    assert _worst(R.pinocchio_model(1, heavier, 9.81, 0.7), ap, 0.7)[[0, 2]].min() > 1e-4
    bare = R.pinocchio_model(1, arm, 9.81, 0.7)
    bare.armature = np.zeros(3)
    assert _worst(bare, ap, 0.7)[0] > 1e-2
    assert _worst(R.pinocchio_model(1, arm, 9.81, 0.7), ap, 0.0)[2] > 1e-2


def test_the_command_line_prints_the_table(capsys):
    assert R.main(["--states", "5"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n| 1 |") == len(R.YAWS) and out.count("\n| 2 |") == len(R.YAWS)
    assert f"(Pinocchio {pinocchio.__version__})" in out
    assert R.main(["--states", "0"]) == 2
