"""plant.py: grasp kinematics, equilibrium, energy, the integrator and the internal force."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from coop_plant_sim import dynamics as dyn
from coop_plant_sim.params import PlantParams
from coop_plant_sim.plant import Plant, grasp_target, inverse_kinematics, internal_force

RNG = np.random.default_rng(7)


def conservative():
    return PlantParams(friction_on=False, disturbance_on=False, grasp_damping_on=False)


@pytest.fixture(scope="module")
def plant():
    return Plant(PlantParams())



def test_forward_inverse_kinematics_round_trip(plant):
    p = plant.params
    for _ in range(30):
        pose = (RNG.uniform(-0.2, 0.2), RNG.uniform(0.6, 1.0), RNG.uniform(-0.3, 0.3))
        for i, arm, ap in ((1, p.arm1, plant.ap1), (2, p.arm2, plant.ap2)):
            pt, ang = grasp_target(pose, p.object_radius, i)
            q = inverse_kinematics(arm.base, arm.lengths, pt, ang, arm.elbow)
            tip, _, _ = dyn.arm_tip(q, np.zeros(3), ap)
            assert np.allclose(tip[:2], pt, atol=1e-12)
            assert np.isclose(np.cos(tip[2] - ang), 1.0, atol=1e-12)
            assert np.sign(q[1]) == arm.elbow


def test_initial_state_springs_unloaded():
    pl = Plant(PlantParams(), (0.2, 0.8, 0.0))
    for w, _, _ in pl.grasp_wrenches():
        assert np.max(np.abs(w)) < 1e-9


def test_static_hold_keeps_system_still():
    pl = Plant(PlantParams(friction_on=False, disturbance_on=False))
    y0, t1, t2 = pl.static_hold()
    pl.set_state(y0)
    max_dev = 0.0
    for _ in range(250):
        pl.step(t1, t2)
        max_dev = max(max_dev, np.max(np.abs(pl.y[6:8] - y0[6:8])), np.max(np.abs(pl.y[:6] - y0[:6])))
    assert max_dev < 1e-6
    # and the hold torques are not trivially zero: gravity is being fought
    assert np.linalg.norm(t1) > 1.0


def test_static_hold_is_not_trivial_without_torque():
    """Counter-check: without the hold torques the system does move (the test above can fail)."""
    pl = Plant(PlantParams(friction_on=False, disturbance_on=False))
    y0, _, _ = pl.static_hold()
    pl.set_state(y0)
    for _ in range(25):
        pl.step(np.zeros(3), np.zeros(3))
    assert np.max(np.abs(pl.y[6:8] - y0[6:8])) > 1e-3


def test_energy_conserved_without_dissipation():
    pl = Plant(conservative())
    E0 = pl.energy()
    for _ in range(250):
        pl.step(np.zeros(3), np.zeros(3))
    assert abs(pl.energy() - E0) < 1e-3
    assert np.max(np.abs(pl.y[9:15])) > 0.5    # it really moved (fell) during that second


def test_friction_and_damping_dissipate():
    pl = Plant(PlantParams(disturbance_on=False))
    E = [pl.energy()]
    for _ in range(250):
        pl.step(np.zeros(3), np.zeros(3))
        E.append(pl.energy())
    assert np.all(np.diff(E) <= 1e-9)       # never gains energy without input
    assert E[0] - E[-1] > 0.1


def test_newton_third_law_at_each_grasp():
    pl = Plant(PlantParams())
    taus = [RNG.normal(0, 20, 3), RNG.normal(0, 20, 3)]
    for _ in range(20):
        pl.step(*taus)
    out = pl.output()
    gw = pl.grasp_wrenches()
    for (w_arm, rim, _), w_obj in zip(gw, out.wrench_on_object):
        assert np.allclose(w_arm, -w_obj, atol=0)
        assert np.linalg.norm(w_arm[:2]) > 1e-3
    # object acceleration equals the sum of reactions plus gravity (Newton 2 on the disc)
    acc = pl.rhs(pl.t, pl.y, *taus)[15:18]
    F = sum(out.wrench_on_object)[:2] + np.array([0, -pl.params.object_mass * pl.params.gravity])
    assert np.allclose(acc[:2] * pl.params.object_mass, F, rtol=1e-9, atol=1e-9)


def test_internal_force_definition():
    # pure squeeze: equal and opposite forces along the grasp line
    f = internal_force([5, 0, 0], [-5, 0, 0], [-0.2, 0], [0.2, 0])
    assert np.allclose(f[:2], [5, 0]) and np.isclose(f[3], 5)
    # pure load sharing (both push up): no internal force
    f = internal_force([0, 7.35, 0], [0, 7.35, 0], [-0.2, 0], [0.2, 0])
    assert np.allclose(f, 0)


def test_agrees_with_radau_reference():
    """1 s replay of recorded (random, smooth) torques: RK4 vs scipy Radau at tight tolerance."""
    pl = Plant(PlantParams())
    y0, t1, t2 = pl.static_hold()
    pl.set_state(y0)
    taus = [(t1 + 3 * np.sin(0.7 * k * 0.004 + np.arange(3)), t2 + 3 * np.cos(0.9 * k * 0.004 + np.arange(3)))
            for k in range(250)]
    y = y0.copy()
    for k, (a, b) in enumerate(taus):
        sol = solve_ivp(lambda t, yy: pl.rhs(t, yy, a, b), (k * pl.dt, (k + 1) * pl.dt), y, method="Radau",
                        rtol=1e-11, atol=1e-13)
        y = sol.y[:, -1]
        pl.step(a, b)
    assert np.max(np.abs(pl.y[6:8] - y[6:8])) < 1e-6
    assert abs(pl.y[8] - y[8]) < 1e-6
    assert np.max(np.abs(pl.y[6:8] - y0[6:8])) > 1e-3   # the replay did move the disc


def test_deterministic_bit_identical():
    def run():
        pl = Plant(PlantParams())
        for k in range(100):
            pl.step(np.array([1.0, 10.0, 2.0]) + 0.01 * k, np.array([7.0, -7.0, -2.0]))
        return pl.y.copy()
    assert np.array_equal(run(), run())


def test_drives_saturate_count_and_slew():
    p = PlantParams()
    p.arm1.torque_limit = (50.0, 50.0, 20.0)
    p.arm2.torque_rate_limit = (1000.0, 1000.0, 1000.0)          # 4 N m per 4 ms period
    pl = Plant(p)
    pl.advance(np.array([1e4, -60.0, 5.0]), np.array([10.0, 0.0, -10.0]))
    assert pl.last_tau[0].tolist() == [50.0, -50.0, 5.0] and pl.saturated == [1, 1]
    assert pl.last_tau[1].tolist() == [4.0, 0.0, -4.0]
    pl.advance(np.array([1.0, 2.0, 3.0]), np.array([6.0, 0.0, -6.0]))
    assert pl.last_tau[0].tolist() == [1.0, 2.0, 3.0] and pl.last_tau[1].tolist() == [6.0, 0.0, -6.0]
    assert pl.saturated == [1, 1]                                 # within the limits: not counted


def test_a_stream_of_huge_finite_commands_stays_bounded():
    """+-1000 N m every step diverged the unlimited plant at step 87; the drives clip it to their limits."""
    pl = Plant(PlantParams())
    for k in range(500):
        big = np.array([1000.0, -1000.0, 1000.0]) * (1 if k % 2 else -1)
        pl.advance(big, -big)
    assert np.all(np.isfinite(pl.y)) and pl.saturated == [500, 500]
    assert np.abs(pl.y[9:15]).max() < 50.0                       # bounded joint rates [rad/s]
