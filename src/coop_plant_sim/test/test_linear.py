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

