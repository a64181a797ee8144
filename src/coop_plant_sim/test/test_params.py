"""params.py: every field is a documented, ranged parameter spec; bad values are refused."""
import pytest

from coop_common import defaults as D
from coop_common.spec import specs_of
from coop_plant_sim.params import ParameterError, PlantParams
from coop_plant_sim.plant import Plant


@pytest.mark.parametrize("bad", [
    {"object_mass": -1.0}, {"grasp_stiffness": 0.0}, {"arm1": {"masses": (1.0, -1.0, 1.0)}},
    {"arm2": {"base": (3.0, 0.0)}}, {"substeps": 0}, {"friction_smoothing": float("nan")},
])
def test_invalid_parameters_are_rejected(bad):
    with pytest.raises(ParameterError):
        Plant(PlantParams.from_dict(bad))


def test_every_field_is_a_documented_spec_with_the_paper_defaults():
    specs = {s.name: s for s in specs_of(PlantParams())}
    assert len(specs) == 2 * 17 + 16 and all(s.description for s in specs.values())   # 17 per arm: + base_yaw
    assert specs["arm1.base"].default == list(D.TRUE_BASE[1]) and specs["arm2.base"].default == list(D.TRUE_BASE[2])
    assert specs["arm2.elbow"].default == 1 and specs["grasp_stiffness"].default == 3.0e5
    assert specs["grasp_stiffness"].unit == "N/m" and specs["grasp_stiffness"].lo == 0.0
    with pytest.raises(ParameterError, match="unknown plant parameter"):
        PlantParams.from_dict({"grasp_stifness": 1.0})
    with pytest.raises(ParameterError, match="arm1.com"):
        Plant(PlantParams.from_dict({"arm1": {"com": (0.7, 0.3, 0.1)}}))     # off the 0.6 m link


@pytest.mark.parametrize("n", [3, 4])
def test_shipped_layout_files_are_the_default_layouts(n):
    """config/layout_<n>arms.yaml (what a user edits) loads to the same plant as PlantParams.for_arms(n)."""
    import os
    import yaml
    from ament_index_python.packages import get_package_share_directory
    path = os.path.join(get_package_share_directory("coop_plant_sim"), "config", f"layout_{n}arms.yaml")
    values = yaml.safe_load(open(path))["/**"]["ros__parameters"]
    d = {"n_arms": values.pop("n_arms")}
    for name, v in values.items():
        arm, _, key = name.partition(".")
        d.setdefault(arm, {})[key] = tuple(v) if isinstance(v, list) else v
    assert PlantParams.from_dict(d) == PlantParams.for_arms(n)
