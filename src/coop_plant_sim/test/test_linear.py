"""linear.py: the sampled-data PID loop is stable only with enough rotor inertia (docs/physics.md)."""
from coop_plant_sim.linear import pid_spectral_radius
from coop_plant_sim.params import PlantParams
from coop_plant_sim.plant import Plant


def test_pid_sampled_data_stability_depends_on_rotor_inertia():
    stable = pid_spectral_radius(Plant(PlantParams(friction_on=False, disturbance_on=False)))
    assert stable < 1.0
    p = PlantParams(friction_on=False, disturbance_on=False)
    p.arm1.rotor_inertias = p.arm2.rotor_inertias = (0.1, 0.1, 0.1)
    assert pid_spectral_radius(Plant(p)) > 1.0



def test_safe_hold_gains_are_stable_down_to_100_hz():
    import numpy as np
    from coop_plant_sim.stepper import SPECS
    g = {s.name: np.array(s.default * 2, float).reshape(6, 1) for s in SPECS if s.name.startswith("hold_")}
    plant = Plant(PlantParams(friction_on=False, disturbance_on=False))
    for rate in (100.0, 250.0, 1000.0):
        rho = pid_spectral_radius(plant, kp=g["hold_stiffness"], ki=0.0, kd=g["hold_damping"], rate_hz=rate)
        assert rho < 1.0, (rate, rho)
