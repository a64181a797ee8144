"""The MuJoCo plant's model and its mirror of the builtin state layout (coop_plant_sim.mujoco_plant)."""
import numpy as np
import pytest

from coop_plant_sim.mujoco_plant import MujocoPlant
from coop_plant_sim.params import PlantParams


@pytest.mark.parametrize("n", [2, 3, 4])
def test_the_model_has_the_layouts_arms_and_one_weld_per_grasp_and_starts_where_the_builtin_does(n):
    from coop_plant_sim.plant import Plant
    params = PlantParams.from_dict({"n_arms": n})
    m, b = MujocoPlant(params, (0.2, 0.8, 0.0)), Plant(PlantParams.from_dict({"n_arms": n}), (0.2, 0.8, 0.0))
    assert m.model.neq == n and m.model.nv == 3 * n + 3 and m.model.nu == 0
    assert np.array_equal(m.y, b.y)                                   # the same initial state, the builtin layout
    for a in range(n):                                                # each gripper sits on its rim point
        gripper = m.data.body(f"arm{params.arms[a][0]}_gripper").xpos[:2]
        assert np.allclose(gripper, m.output().grasp_points[a], atol=1e-9)
    # each weld's solref is the grasp's stiffness and damping per unit of its effective inverse mass (positive)
    A = m.model.eq_solref[:, 0] / -params.grasp_stiffness
    assert np.all(A > 0) and np.allclose(m.model.eq_solref[:, 1] / -params.grasp_damping, A)


def test_the_state_round_trips_and_the_outputs_read_the_welds():
    m = MujocoPlant(PlantParams(), (0.2, 0.8, 0.0))
    y = m.y.copy()
    y[m.no + 3:] = 0.01                                               # some velocity everywhere
    m.set_state(y, 1.0, 250)
    assert np.array_equal(m.y, y) and (m.k, m.t) == (250, 1.0)
    m.advance(np.zeros(3), np.zeros(3))
    assert m.k == 251 and abs(m.t - 251 / 250) < 1e-15 and not np.array_equal(m.y, y)
    out = m.output()
    total = sum(w[:2] for w in out.wrench_on_object)                  # what the two welds put on the disc
    assert np.all(np.isfinite(total)) and total[1] > 0                # together they carry it up against gravity
    with pytest.raises(NotImplementedError):
        m.energy()


def test_an_unstable_step_is_a_divergence_not_a_silent_reset():
    """MuJoCo resets a state whose accelerations blow up; the plant reports that as NaN (the stepper's divergence),
    never as a disc teleported back to its reference pose."""
    m = MujocoPlant(PlantParams(), (0.2, 0.8, 0.0))
    y = m.y.copy()
    y[m.no + 3:m.no + 6] = 1e200                                      # absurd joint velocities of arm 1
    m.set_state(y)
    m.advance(np.zeros(3), np.zeros(3))
    assert np.all(np.isnan(m.y))
