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



@pytest.mark.parametrize("n", [2, 4, 6])
def test_forward_inverse_kinematics_round_trip(n):
    plant = Plant(PlantParams.for_arms(n))
    p = plant.params
    for _ in range(30):
        pose = (RNG.uniform(-0.2, 0.2), RNG.uniform(0.6, 1.0), RNG.uniform(-0.3, 0.3))
        for (i, arm), ap in zip(p.arms, plant.aps):
            pt, ang = grasp_target(pose, p.object_radius, arm.grasp_angle)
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


def test_work_of_the_joint_torques_is_the_energy_gained():
    """Work-energy balance with the grasps loaded: without friction, damping or disturbance, constant joint torques
    do work sum_a tau_a . (q_a(T) - q_a(0)), and the total energy (kinetic, gravity, grasp springs; computed from the
    state alone) gains exactly that. A grasp force applied to the arm and not equally and oppositely to the disc
    (Newton's third law) creates or destroys spring energy and breaks the balance."""
    pl = Plant(conservative())
    y0, t1, t2 = pl.static_hold()
    pl.set_state(y0)
    rng = np.random.default_rng(3)
    taus = [t1 + rng.normal(0, 3, 3), t2 + rng.normal(0, 3, 3)]
    E0 = pl.energy()
    q0 = [pl.y[0:3].copy(), pl.y[3:6].copy()]
    loaded = 0.0
    for _ in range(125):
        pl.step(*taus)
        loaded = max(loaded, min(np.linalg.norm(w[:2]) for w, _, _ in pl.grasp_wrenches()))
    work = sum(float(tau @ (pl.y[3 * a:3 * a + 3] - q0[a])) for a, tau in enumerate(taus))
    gained = pl.energy() - E0
    assert abs(work) > 0.05                       # the torques really did work
    assert loaded > 1.0                           # through grasps that carried the disc [N]
    assert abs(gained - work) < 2e-5 * abs(work)   # RK4: ~2e-6; a 5 % weaker reaction on the disc: 2.4e-4


def test_newton_second_law_on_the_disc():
    pl = Plant(PlantParams())
    taus = [RNG.normal(0, 20, 3), RNG.normal(0, 20, 3)]
    for _ in range(20):
        pl.step(*taus)
    out = pl.output()
    acc = pl.rhs(pl.t, pl.y, *taus)[15:18]
    F = sum(out.wrench_on_object)[:2] + np.array([0, -pl.params.object_mass * pl.params.gravity])
    assert np.linalg.norm(F) > 1e-3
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


# ---- N arms (docs/physics.md P10) -----------------------------------------------------------------------------

def test_three_arms_conserve_energy_and_hold_statically():
    pl = Plant(PlantParams.for_arms(3, friction_on=False, disturbance_on=False, grasp_damping_on=False))
    assert pl.y.shape == (24,)
    E0 = pl.energy()
    for _ in range(250):
        pl.step(*[np.zeros(3)] * 3)
    assert abs(pl.energy() - E0) < 1e-3 and np.max(np.abs(pl.y[12:21])) > 0.5   # it fell, energy kept
    pl = Plant(PlantParams.for_arms(3, friction_on=False, disturbance_on=False))
    y0, *taus = pl.static_hold()
    pl.set_state(y0)
    for _ in range(250):
        pl.step(*taus)
    assert np.max(np.abs(pl.y - y0)) < 1e-6 and min(np.linalg.norm(t) for t in taus) > 1.0


def test_three_arms_agree_with_radau():
    pl = Plant(PlantParams.for_arms(3))
    y0, *hold = pl.static_hold()
    pl.set_state(y0)
    y = y0.copy()
    for k in range(125):
        taus = [h + 3 * np.sin(0.7 * k * 0.004 + np.arange(3) + i) for i, h in enumerate(hold)]
        sol = solve_ivp(lambda t, yy: pl.rhs(t, yy, *taus), (k * pl.dt, (k + 1) * pl.dt), y, method="Radau",
                        rtol=1e-11, atol=1e-13)
        y = sol.y[:, -1]
        pl.step(*taus)
    assert np.max(np.abs(pl.y[9:12] - y[9:12])) < 1e-6 and np.max(np.abs(pl.y[9:11] - y0[9:11])) > 1e-4


def test_two_arms_as_a_layout_are_the_paper_plant_bit_for_bit():
    a, b = Plant(PlantParams()), Plant(PlantParams.from_dict({"n_arms": 2}))
    for k in range(50):
        taus = [RNG.normal(0, 20, 3), RNG.normal(0, 20, 3)]
        a.step(*taus)
        b.step(*taus)
    assert np.array_equal(a.y, b.y) and a.aps.shape == (2, dyn.ARM_SIZE)
    assert (a.aps[0, dyn.A_CTH], a.aps[0, dyn.A_STH], a.aps[1, dyn.A_CTH], a.aps[1, dyn.A_STH]) == (-1, 0, 1, 0)


def test_null_space_internal_force_reduces_to_the_two_grasp_squeeze():
    from coop_plant_sim.plant import grasp_matrix, internal_wrenches
    rims, c = np.array([[-0.2, 0.8], [0.2, 0.8]]), np.array([0.0, 0.8])
    for _ in range(20):
        F = RNG.normal(0, 30, (2, 3))
        F_int, norm, sq = internal_wrenches(F, rims, c, 0.2, [(0, 1)])
        assert np.isclose(sq[0], internal_force(F[0], F[1], rims[0], rims[1])[0], atol=1e-9)
        assert np.allclose(grasp_matrix(rims, c) @ F_int.reshape(-1), 0, atol=1e-9)   # internal: no resultant
    # pure squeeze is internal through and through; a pure load (each grasp carries 1/N) has none
    _, norm, sq = internal_wrenches([[5, 0, 0], [-5, 0, 0]], rims, c, 0.2, [(0, 1)])
    assert np.isclose(sq[0], 5) and np.isclose(norm, np.sqrt(50))
    pl = Plant(PlantParams.for_arms(4))
    rims4 = np.array([g for _, g, _ in pl.grasp_wrenches()])
    load = np.tile([0.0, 1.5 * 9.8 / 4, 0.0], (4, 1))
    _, norm, sq = internal_wrenches(load, rims4, pl.y[12:15], 0.2, pl.pairs)
    assert norm < 1e-9 and np.allclose(sq, 0, atol=1e-9) and len(pl.pairs) == 4


def test_layout_out_of_reach_or_singular_is_refused_with_arm_and_time():
    from coop_plant_sim.params import ParameterError
    from coop_plant_sim.plant import check_layout
    p = PlantParams.for_arms(3)
    path = [(t, (0.2 * np.cos(0.2 * np.pi * t), 0.8 + 0.2 * np.sin(0.2 * np.pi * t), 0.0)) for t in np.linspace(0, 15, 61)]
    check_layout(p, path)                                              # the shipped layout follows the circle
    p.arm3.base = (0.0, 2.3)                                           # too far: out of reach near the bottom
    with pytest.raises(ParameterError, match=r"arm 3 cannot follow the object at t = 5\.750 s"):
        check_layout(p, path)
    p.arm3.base = (0.0, 2.1998)                                        # the elbow straightens at the bottom
    with pytest.raises(ParameterError, match=r"arm 3 is singular at t = 7\.\d+ s"):
        check_layout(p, path)
    with pytest.raises(ParameterError, match="n_arms"):
        PlantParams.from_dict({"n_arms": 7})
    with pytest.raises(ParameterError, match="0.2 rad apart"):
        PlantParams.from_dict({"n_arms": 3, "arm3": {"grasp_angle": 0.05}}).validate()


def test_a_yawed_base_rotates_the_encoders_zero_not_the_physics():
    """base_yaw: the arm's geometry and dynamics are the same, its encoders read q1 from a
    rotated zero direction, and the safe hold (given encoder angles, as the sim sees them) still holds the disc."""
    yaw = (np.deg2rad(-2.0), np.deg2rad(3.0))
    pl0 = Plant(PlantParams(friction_on=False, disturbance_on=False))
    pl = Plant(PlantParams.from_dict({"friction_on": False, "disturbance_on": False,
                                      "arm1": {"base_yaw": yaw[0]}, "arm2": {"base_yaw": yaw[1]}}))
    assert np.array_equal(pl.y, pl0.y)                                  # the same physical pose (absolute angles)
    for a in (1, 2):
        q, qd = pl.joint_state(a)
        assert np.allclose(q, pl0.joint_state(a)[0] - [yaw[a - 1], 0.0, 0.0], atol=1e-15)
        assert np.array_equal(qd, pl0.joint_state(a)[1])
    holds = [pl.hold_torque(a, pl.joint_state(a + 1)[0], [3000.0] * 3, [60.0] * 3) for a in (0, 1)]
    assert all(np.allclose(h, pl0.hold_torque(a, pl0.joint_state(a + 1)[0], [3000.0] * 3, [60.0] * 3), atol=1e-12)
               for a, h in enumerate(holds))                            # encoder frame in, same torques out
    x0, q_hold = pl.object_state[0].copy(), [pl.joint_state(a)[0] for a in (1, 2)]
    for _ in range(250):
        pl.step(*[pl.hold_torque(a, q_hold[a], [3000.0] * 3, [60.0] * 3) for a in (0, 1)])
    assert np.max(np.abs(pl.object_state[0][:2] - x0[:2])) < 1e-3      # 1 s: the disc stays (no drift by the yaw)
