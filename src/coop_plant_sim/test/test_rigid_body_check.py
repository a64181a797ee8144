"""The builtin arm dynamics equal Pinocchio's and MuJoCo's, each built from the URDF the sim publishes
(coop_plant_sim.rigid_body_check): the mass matrix, the Coriolis and centrifugal torque and the gravity torque, per
arm, with yawed bases."""
import dataclasses

import mujoco
import numpy as np
import pinocchio
import pytest

from coop_plant_sim import rigid_body_check as R
from coop_plant_sim.params import PlantParams
from coop_plant_sim.plant import pack_arm

TOL = 1e-9


@pytest.mark.parametrize("engine", R.ENGINES)
def test_the_paper_arms_equal_the_engine_at_1000_random_states_per_base_yaw(engine):
    rows = R.compare(PlantParams(), n_states=1000, seed=1, engine=engine)
    assert sorted((r["arm"], r["yaw"]) for r in rows) == [(a, y) for a in (1, 2) for y in sorted(R.YAWS)]
    for r in rows:
        assert max(r["M"], r["Cqd"], r["G"]) < TOL, r


@pytest.mark.parametrize("engine", R.ENGINES)
def test_every_arm_of_the_six_arm_layout_equals_the_engine(engine):
    rows = R.compare(PlantParams.for_arms(6), n_states=150, seed=2, yaws=(0.4,), engine=engine)
    assert sorted({r["arm"] for r in rows}) == [1, 2, 3, 4, 5, 6]
    for r in rows:
        assert max(r["M"], r["Cqd"], r["G"]) < TOL, r


def _worst(terms, ap, yaw):
    """Largest relative differences (M, C q_d, G) of the builtin at `ap` and yaw from `terms`, over 50 states."""
    d = R.worst(terms, ap, 9.81, yaw, 50, np.random.default_rng(3))
    return np.array([d["M"], d["Cqd"], d["G"]])


def _pin(model):
    data = model.createData()
    return lambda q, qd: R.pinocchio_terms(model, data, q, qd)


def _mj(model):
    data = mujoco.MjData(model)
    return lambda q, qd: R.mujoco_terms(model, data, q, qd)


@pytest.mark.parametrize("make,terms", [(R.pinocchio_model, _pin), (R.mujoco_model, _mj)])
def test_the_check_sees_a_wrong_model(make, terms):
    """A check that cannot fail is a defect: a 1 % heavier middle link, no armature, or the base yaw left out each
    show up by orders of magnitude above the tolerance, for either engine."""
    p = PlantParams(gravity=9.81)
    arm = p.arm1
    ap = pack_arm(arm, 0.0, p)
    good = _worst(terms(make(1, arm, 9.81, 0.7)), ap, 0.7)
    assert good.max() < TOL
    heavier = dataclasses.replace(arm, masses=(arm.masses[0], arm.masses[1] * 1.01, arm.masses[2]))
    assert _worst(terms(make(1, heavier, 9.81, 0.7)), ap, 0.7)[[0, 2]].min() > 1e-4
    bare = make(1, arm, 9.81, 0.7)
    if make is R.pinocchio_model:
        bare.armature = np.zeros(3)
    else:
        bare.dof_armature[:] = 0.0
    assert _worst(terms(bare), ap, 0.7)[0] > 1e-2
    assert _worst(terms(make(1, arm, 9.81, 0.7)), ap, 0.0)[2] > 1e-2


def test_the_command_line_prints_the_table(capsys):
    assert R.main(["--states", "5"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n| 1 |") == len(R.YAWS) and out.count("\n| 2 |") == len(R.YAWS)
    assert f"(Pinocchio {pinocchio.__version__})" in out
    assert R.main(["--states", "5", "--engine", "mujoco"]) == 0
    assert f"(MuJoCo {mujoco.__version__})" in capsys.readouterr().out
    assert R.main(["--states", "0"]) == 2
