"""Physical parameters of the N-arm / disc plant (N = 2..6; the paper's is N = 2): one spec per field (default, range, unit,
description), validated by coop_common.spec.

The values the paper gives (Section 4.1 of Xu et al. 2018) come from coop_common.defaults; the ones it
omits (link masses, inertias, reflected rotor inertias, grasp rotational stiffness and damping) are our
choice, documented in docs/physics.md, and every one is a parameter.
"""
from __future__ import annotations

from dataclasses import dataclass, field, asdict, fields
import math

import numpy as np

from coop_common import defaults as D
from coop_common.spec import ParameterError, check_all, doc, specs_of

__all__ = ["ArmParams", "PlantParams", "ParameterError"]

_POS = dict(lo=0.0, lo_open=True)
_NONNEG = dict(lo=0.0)


@dataclass
class ArmParams:
    """One planar 3R arm (links in a vertical plane, gravity along -y)."""
    base: tuple = field(default=D.TRUE_BASE[1], metadata=doc("true base position [x, y]; the controllers never see it",
                                                             "m"))
    lengths: tuple = field(default=D.LINK_LENGTHS, metadata=doc("link lengths l1..l3 (paper)", "m", **_POS))
    masses: tuple = field(default=(1.2, 1.0, 0.4), metadata=doc("link masses (our choice)", "kg", **_POS))
    com: tuple = field(default=(0.3, 0.3, 0.1), metadata=doc("centre of mass of each link from its proximal joint",
                                                             "m", **_NONNEG))
    inertias: tuple = field(default=(0.036, 0.03, 0.00133333333333),
                            metadata=doc("link inertia about its centre of mass (m l^2 / 12)", "kg m^2", **_POS))
    rotor_inertias: tuple = field(default=(0.5, 0.5, 0.3),
                                  metadata=doc("reflected actuator (rotor) inertia per joint (our choice)", "kg m^2",
                                               **_NONNEG))
    viscous_friction: tuple = field(default=(0.15, 0.05, 0.01),
                                    metadata=doc("viscous joint friction coefficients (paper)", "N m s/rad", **_NONNEG))
    coulomb_friction: tuple = field(default=(0.02, 0.01, 0.005),
                                    metadata=doc("Coulomb joint friction levels (paper)", "N m", **_NONNEG))
    base_yaw: float = field(default=0.0, metadata=doc("true yaw of the base frame in the plane: the encoders measure q1 "
                                                      "from a zero direction rotated by this; the controllers never see it",
                                                      "rad", lo=-0.5, hi=0.5))
    elbow: int = field(default=D.ELBOW[1], metadata=doc("inverse-kinematics branch: sign of q2", choices=(-1, 1)))
    grasp_angle: float = field(default=D.GRASP_ANGLE[1], metadata=doc(
        "where the arm grasps the rim: angle from the disc's x axis (paper: arm 1 pi, arm 2 0)", "rad",
        lo=-2 * math.pi, hi=2 * math.pi))
    grasp_stiffness: float = field(default=0.0, metadata=doc("this grasp's translational stiffness; 0 = the plant's",
                                                             "N/m", **_NONNEG))
    grasp_rot_stiffness: float = field(default=0.0, metadata=doc("this grasp's rotational stiffness; 0 = the plant's",
                                                                 "N m/rad", **_NONNEG))
    grasp_damping: float = field(default=-1.0, metadata=doc("this grasp's translational damping; -1 = the plant's",
                                                            "N s/m", lo=-1.0))
    grasp_rot_damping: float = field(default=-1.0, metadata=doc("this grasp's rotational damping; -1 = the plant's",
                                                                "N m s/rad", lo=-1.0))
    torque_limit: tuple = field(default=D.TORQUE_LIMIT, metadata=doc(
        "drive saturation |tau_j| <= limit; commands beyond it are clipped and counted (docs/physics.md)", "N m",
        lo=0.0, lo_open=True))
    torque_rate_limit: tuple = field(default=(0.0, 0.0, 0.0), metadata=doc(
        "drive slew limit |d tau_j / dt| <= limit per control period; 0 = none", "N m/s", lo=0.0))

    @classmethod
    def for_arm(cls, arm: int, **overrides) -> "ArmParams":
        """The paper's arm `arm` (its true base and elbow branch from coop_common.defaults)."""
        return cls(**{"base": D.true_base(arm), "elbow": D.elbow(arm), "grasp_angle": D.grasp_angle(arm), **overrides})

    def arrays(self):
        return {f.name: (np.asarray(getattr(self, f.name), float) if f.name != "elbow" else int(self.elbow))
                for f in fields(self)}

    def validate(self, name="arm"):
        check_all(specs_of(self, f"{name}."), {f"{name}.{k}": v for k, v in asdict(self).items()})
        com = np.asarray(self.com, float)
        if np.any(com > np.asarray(self.lengths)):
            raise ParameterError(f"{name}.com: must lie on the link (0 <= com <= length), got {com.tolist()}")


ARM_KEYS = tuple(f"arm{i}" for i in range(1, D.MAX_ARMS + 1))


@dataclass
class PlantParams:
    arm1: ArmParams = field(default_factory=lambda: ArmParams.for_arm(1))
    arm2: ArmParams = field(default_factory=lambda: ArmParams.for_arm(2))
    arm3: ArmParams | None = None            # arms 3..6: present when the layout has them (`for_arms`)
    arm4: ArmParams | None = None
    arm5: ArmParams | None = None
    arm6: ArmParams | None = None
    gravity: float = field(default=D.GRAVITY, metadata=doc("gravitational acceleration along -y (paper)", "m/s^2",
                                                           **_NONNEG))
    object_mass: float = field(default=D.OBJECT_MASS, metadata=doc("disc mass (paper)", "kg", **_POS))
    object_inertia: float = field(default=D.OBJECT_INERTIA, metadata=doc("disc rotational inertia (paper)", "kg m^2",
                                                                         **_POS))
    object_radius: float = field(default=D.OBJECT_RADIUS, metadata=doc("disc radius (paper)", "m", **_POS))
    grasp_stiffness: float = field(default=D.GRASP_STIFFNESS,
                                   metadata=doc("translational grasp spring stiffness (paper: 300 kN/m)", "N/m", **_POS))
    grasp_rot_stiffness: float = field(default=1.2e4, metadata=doc("rotational grasp spring stiffness (= k r^2, our "
                                                                   "choice)", "N m/rad", **_POS))
    grasp_damping: float = field(default=600.0, metadata=doc("translational grasp damping (zeta ~ 0.5, our choice)",
                                                             "N s/m", **_NONNEG))
    grasp_rot_damping: float = field(default=60.0, metadata=doc("rotational grasp damping (zeta ~ 0.5, our choice)",
                                                                "N m s/rad", **_NONNEG))
    friction_smoothing: float = field(default=1e-3, metadata=doc("sgn(v) is replaced by tanh(v / eps); eps",
                                                                 "rad/s", **_POS))
    disturbance_amplitude: tuple = field(default=(0.1, 0.1, 0.04),
                                         metadata=doc("joint disturbance amplitude a in d = a sin(w t) + o (paper)", "N m"))
    disturbance_offset: tuple = field(default=(0.2, 0.2, 0.1), metadata=doc("joint disturbance offset o (paper)", "N m"))
    disturbance_frequency: float = field(default=0.2 * math.pi,
                                         metadata=doc("joint disturbance angular frequency w (paper)", "rad/s"))
    friction_on: bool = field(default=True, metadata=doc("apply joint friction"))
    disturbance_on: bool = field(default=True, metadata=doc("apply the joint disturbance"))
    grasp_damping_on: bool = field(default=True, metadata=doc("apply grasp damping"))
    substeps: int = field(default=4, metadata=doc("RK4 sub-steps per control period (h = 1 ms at 250 Hz, "
                                                  "docs/physics.md)", lo=1, hi=1000))

    @property
    def arms(self) -> tuple:
        """(arm id, ArmParams) in order; arm ids are data (coop_common.contract)."""
        return tuple((i, a) for i, a in enumerate((getattr(self, k) for k in ARM_KEYS), 1) if a is not None)

    @property
    def n_arms(self) -> int:
        return len(self.arms)

    @classmethod
    def for_arms(cls, n: int, **kw) -> "PlantParams":
        """The layout of n arms (coop_common.defaults: the paper's two, then arms 3.. mounted around the paths)."""
        if not (isinstance(n, int) and 2 <= n <= D.MAX_ARMS):
            raise ParameterError(f"n_arms: must be an integer in [2, {D.MAX_ARMS}], got {n!r}")
        return cls(**{f"arm{i}": ArmParams.for_arm(i) for i in range(3, n + 1)}, **kw)

    def validate(self):
        ids = [i for i, _ in self.arms]
        if ids != list(range(1, len(ids) + 1)):
            raise ParameterError(f"arms must be numbered 1..N without gaps, got {ids}")
        for i, arm in self.arms:
            arm.validate(f"arm{i}")
        angles = sorted(math.remainder(a.grasp_angle, 2 * math.pi) for _, a in self.arms)
        gaps = np.diff(angles + [angles[0] + 2 * math.pi])
        if gaps.min() < 0.2:
            raise ParameterError(f"grasp angles must be >= 0.2 rad apart on the rim, got "
                                 f"{[round(a.grasp_angle, 4) for _, a in self.arms]}")
        top = {k: v for k, v in asdict(self).items() if k not in ARM_KEYS}
        check_all([s for s in specs_of(self) if "." not in s.name], top)
        return self

    def to_dict(self):
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "PlantParams":
        d = dict(d)
        n = d.pop("n_arms", None)
        named = [i for i, k in enumerate(ARM_KEYS, 1) if d.get(k) is not None]
        n = max([2] + named) if n is None else n
        if not (isinstance(n, int) and 2 <= n <= D.MAX_ARMS) or (named and max(named) > n):
            raise ParameterError(f"n_arms: must be an integer in [2, {D.MAX_ARMS}] covering every armK given "
                                 f"({[ARM_KEYS[i - 1] for i in named]}), got {n!r}")
        arms = {}
        for arm in range(1, n + 1):
            name = f"arm{arm}"
            sub = dict(d.pop(name, None) or {})
            unknown = set(sub) - {f.name for f in fields(ArmParams)}
            if unknown:
                raise ParameterError(f"unknown {name} parameter(s): {sorted(unknown)}")
            arms[name] = ArmParams.for_arm(arm, **sub)
        unknown = set(d) - {f.name for f in fields(cls)}
        if unknown:
            raise ParameterError(f"unknown plant parameter(s): {sorted(unknown)}; valid: "
                                 f"{sorted(f.name for f in fields(cls))}")
        return cls(**arms, **d)
