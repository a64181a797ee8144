"""dynamics.py: each test can fail if the rigid-body model is wrong."""
import numpy as np
import pytest

from coop_plant_sim import dynamics as dyn
from coop_plant_sim.params import PlantParams
from coop_plant_sim.plant import Plant

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def plant():
    return Plant(PlantParams())


def test_mass_matrix_symmetric_positive_definite(plant):
    for _ in range(50):
        q = RNG.uniform(-np.pi, np.pi, 3)
        M, _, _ = dyn.arm_dynamics(q, np.zeros(3), plant.ap1, 9.8)
        assert np.allclose(M, M.T, atol=1e-12)
        assert np.min(np.linalg.eigvalsh(M)) > 0.29   # >= the smallest rotor inertia (0.3) minus slack


def test_mdot_minus_2c_is_skew(plant):
    for _ in range(50):
        q, qd = RNG.uniform(-np.pi, np.pi, 3), RNG.uniform(-2, 2, 3)
        h = 1e-6
        Mp, _, _ = dyn.arm_dynamics(q + h * qd, qd, plant.ap1, 9.8)
        Mm, _, _ = dyn.arm_dynamics(q - h * qd, qd, plant.ap1, 9.8)
        Mdot = (Mp - Mm) / (2 * h)
        _, C, _ = dyn.arm_dynamics(q, qd, plant.ap1, 9.8)
        N = Mdot - 2 * C
        assert np.allclose(N, -N.T, atol=1e-7), N + N.T


def test_gravity_is_gradient_of_potential(plant):
    ap = plant.ap1
    def V(q):
        y = np.zeros(18); y[0:3] = q
        # potential of arm 1 links only: masses * g * y_com
        acc, yb, out = 0.0, ap[dyn.A_BASE + 1], 0.0
        for i in range(3):
            acc += q[i]
            out += ap[dyn.A_M + i] * 9.8 * (yb + ap[dyn.A_RC + i] * np.sin(acc))
            yb += ap[dyn.A_L + i] * np.sin(acc)
        return out
    q = RNG.uniform(-2, 2, 3)
    _, _, G = dyn.arm_dynamics(q, np.zeros(3), ap, 9.8)
    num = np.array([(V(q + e) - V(q - e)) / 2e-6 for e in np.eye(3) * 1e-6])
    assert np.allclose(G, num, atol=1e-6)


def test_tip_jacobian_matches_finite_differences(plant):
    for _ in range(20):
        q = RNG.uniform(-np.pi, np.pi, 3)
        _, J, _ = dyn.arm_tip(q, np.zeros(3), plant.ap2)
        tip = lambda x: dyn.arm_tip(x, np.zeros(3), plant.ap2)[0]   # noqa: E731
        num = np.column_stack([(tip(q + e) - tip(q - e)) / 2e-7
                               for e in np.eye(3) * 1e-7])
        assert np.allclose(J, num, atol=1e-6)
