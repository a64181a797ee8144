"""The plant engines behind the `Plant` interface (no rclpy): `builtin` (plant.Plant: numba RK4 and grasp springs)
and `mujoco` (mujoco_plant.MujocoPlant: MuJoCo with weld-constrained grasps). The sim node and the batch runner
build their plant here, so both run either engine the same way."""
from __future__ import annotations

from coop_common.spec import ParameterError, Spec

from .params import PlantParams
from .plant import Plant

ENGINES = ("builtin", "mujoco")
ENGINE = Spec("engine", "builtin", "the physics: builtin (RK4 and grasp springs) | mujoco (MuJoCo, weld-constrained "
              "grasps; docs/physics.md)", choices=ENGINES)


def make_plant(engine: str, params: PlantParams, initial_object_pose, rate_hz: float) -> Plant:
    """The plant of `engine`; ParameterError (one line) for an unknown engine or one that cannot be imported."""
    if engine == "builtin":
        return Plant(params, initial_object_pose, rate_hz)
    if engine != "mujoco":
        raise ParameterError(f"engine must be one of {list(ENGINES)}, got '{engine}'")
    try:
        import mujoco  # noqa: F401
    except ImportError as exc:
        raise ParameterError(f"engine 'mujoco': the mujoco package cannot be imported ({exc}); "
                             "scripts/bootstrap.sh installs it") from None
    from .mujoco_plant import MujocoPlant
    return MujocoPlant(params, initial_object_pose, rate_hz)
