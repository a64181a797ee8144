"""Physical parameters of the two-arm / disc plant, with validation.

Every constant of the simulator lives here, with its SI unit. The values the paper gives
(Section 4.1 of Xu et al. 2018) are used as printed; the ones it omits (link masses, inertias,
reflected rotor inertias, grasp rotational stiffness and damping) are our choice, documented in
docs/physics.md, and every one is a parameter.
"""
from __future__ import annotations

from dataclasses import dataclass, field, asdict, fields
import math

import numpy as np


class ParameterError(ValueError):
    """A physical parameter is invalid (raised at start-up, before anything runs)."""


def _vec(x, n, name):
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (n,):
        raise ParameterError(f"{name}: expected {n} values, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{name}: values must be finite, got {a.tolist()}")
    return a


@dataclass
class ArmParams:
    """One planar 3R arm (links in a vertical plane, gravity along -y)."""
    base: tuple = (-0.4, 0.0)                 # true base position [m] (world frame)
    lengths: tuple = (0.6, 0.6, 0.2)          # link lengths l1..l3 [m] (paper Sec. 4.1)
    masses: tuple = (1.2, 1.0, 0.4)           # link masses [kg] (our choice)
    com: tuple = (0.3, 0.3, 0.1)              # COM distance from the proximal joint [m] (uniform links)
    inertias: tuple = (0.036, 0.0833333333333, 0.00133333333333)  # link inertia about COM [kg m^2] (m l^2/12)
    rotor_inertias: tuple = (0.5, 0.5, 0.3)   # reflected actuator inertia per joint [kg m^2] (our choice)
    viscous_friction: tuple = (0.15, 0.05, 0.01)   # [N m s/rad] (paper)
    coulomb_friction: tuple = (0.02, 0.01, 0.005)  # [N m] (paper)
    elbow: int = -1                           # IK branch: sign of q2 (-1: elbow out for the left arm)

    def arrays(self):
        return {f.name: (np.asarray(getattr(self, f.name), float) if f.name != "elbow" else int(self.elbow))
                for f in fields(self)}

    def validate(self, name="arm"):
        _vec(self.base, 2, f"{name}.base")
        for key in ("lengths", "masses", "inertias"):
            v = _vec(getattr(self, key), 3, f"{name}.{key}")
            if np.any(v <= 0):
                raise ParameterError(f"{name}.{key}: must be > 0, got {v.tolist()}")
        com = _vec(self.com, 3, f"{name}.com")
        if np.any(com < 0) or np.any(com > np.asarray(self.lengths)):
            raise ParameterError(f"{name}.com: must lie on the link (0 <= com <= length), got {com.tolist()}")
        for key in ("rotor_inertias", "viscous_friction", "coulomb_friction"):
            v = _vec(getattr(self, key), 3, f"{name}.{key}")
            if np.any(v < 0):
                raise ParameterError(f"{name}.{key}: must be >= 0, got {v.tolist()}")
        if self.elbow not in (-1, 1):
            raise ParameterError(f"{name}.elbow: must be -1 or +1, got {self.elbow}")


@dataclass
class PlantParams:
    arm1: ArmParams = field(default_factory=lambda: ArmParams(base=(-0.4, 0.0), elbow=-1))
    arm2: ArmParams = field(default_factory=lambda: ArmParams(base=(0.4, 0.0), elbow=1))
    gravity: float = 9.8                 # [m/s^2] along -y (paper)
    object_mass: float = 1.5             # [kg] (paper)
    object_inertia: float = 0.3          # [kg m^2] (paper)
    object_radius: float = 0.2           # [m] (paper)
    grasp_stiffness: float = 3.0e5       # translational grasp spring [N/m] (paper: 300 kN/m)
    grasp_rot_stiffness: float = 1.2e4   # rotational grasp spring [N m/rad] (= k r^2, our choice)
    grasp_damping: float = 600.0         # translational grasp damper [N s/m] (our choice, zeta ~ 0.5)
    grasp_rot_damping: float = 60.0      # rotational grasp damper [N m s/rad] (our choice, zeta ~ 0.5)
    friction_smoothing: float = 1e-3     # sgn(v) ~ tanh(v / eps), eps [rad/s]
    disturbance_amplitude: tuple = (0.1, 0.1, 0.04)   # d(t) = a sin(w t) + o [N m] (paper)
    disturbance_offset: tuple = (0.2, 0.2, 0.1)       # [N m] (paper)
    disturbance_frequency: float = 0.2 * math.pi      # w [rad/s] (paper)
    friction_on: bool = True
    disturbance_on: bool = True
    grasp_damping_on: bool = True
    substeps: int = 4                    # RK4 sub-steps per control period (docs/physics.md: h = 1 ms at 250 Hz)

    def validate(self):
        self.arm1.validate("arm1")
        self.arm2.validate("arm2")
        for key in ("gravity",):
            if not math.isfinite(getattr(self, key)) or getattr(self, key) < 0:
                raise ParameterError(f"{key}: must be finite and >= 0, got {getattr(self, key)}")
        for key in ("object_mass", "object_inertia", "object_radius", "grasp_stiffness",
                    "grasp_rot_stiffness", "friction_smoothing"):
            v = getattr(self, key)
            if not math.isfinite(v) or v <= 0:
                raise ParameterError(f"{key}: must be finite and > 0, got {v}")
        for key in ("grasp_damping", "grasp_rot_damping"):
            v = getattr(self, key)
            if not math.isfinite(v) or v < 0:
                raise ParameterError(f"{key}: must be finite and >= 0, got {v}")
        _vec(self.disturbance_amplitude, 3, "disturbance_amplitude")
        _vec(self.disturbance_offset, 3, "disturbance_offset")
        if int(self.substeps) < 1:
            raise ParameterError(f"substeps: must be >= 1, got {self.substeps}")
        return self

    def to_dict(self):
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "PlantParams":
        d = dict(d)
        arm1 = ArmParams(**{**asdict(ArmParams(base=(-0.4, 0.0), elbow=-1)), **d.pop("arm1", {})})
        arm2 = ArmParams(**{**asdict(ArmParams(base=(0.4, 0.0), elbow=1)), **d.pop("arm2", {})})
        unknown = set(d) - {f.name for f in fields(cls)}
        if unknown:
            raise ParameterError(f"unknown plant parameter(s): {sorted(unknown)}")
        return cls(arm1=arm1, arm2=arm2, **d)
