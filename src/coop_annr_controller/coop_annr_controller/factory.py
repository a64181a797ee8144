"""Build a controller core from plain parameters (shared by the ROS node and the batch runner), the gain
parameter specs of each law (`gain_specs`: one per field of the law's gains dataclass), and the run-time change of
the gains that may change while running (`retune`)."""
from __future__ import annotations

import dataclasses
import math

from coop_common import defaults as D
from coop_common.spec import ParameterError, specs_of

from . import trajectory as trajectories
from .annr import AnnrController, AnnrGains
from .calibration import CalibrationParams
from .erc import ErcController, ErcGains
from .pid import PidController, PidGains

LAWS = ("annr", "pid", "erc")
VARIANTS = {"annr": ("working", "literal", "learning"), "pid": ("paper",), "erc": ("paper",)}


def check_variant(law: str, variant: str) -> str:
    if law not in LAWS:
        raise ParameterError(f"unknown law '{law}', expected one of {LAWS}")
    variant = variant or VARIANTS[law][0]
    if variant not in VARIANTS[law]:
        raise ParameterError(f"law '{law}' has variants {VARIANTS[law]}, got '{variant}'")
    return variant


def default_gains(law: str, variant: str = "", n_arms: int = 2):
    """`n_arms`: the arms that share the disc (ERC's f_d is a 1/n_arms share of its weight)."""
    variant = check_variant(law, variant)
    if law == "erc":
        return ErcGains(f_d=D.load_share(int(n_arms)))
    return AnnrGains.variant(variant) if law == "annr" else PidGains()


def gain_specs(law: str, variant: str = "", prefix: str = "gains.", n_arms: int = 2):
    """The `gains.*` parameters of a law/variant, defaults from its gains dataclass; those with read_only False may
    change while running."""
    return specs_of(default_gains(law, variant, n_arms), prefix)


def check_retune(law: str, variant: str, changes: dict) -> dict:
    """New values of a law's run-time gains ({field: value}), each checked against its spec. Raises ParameterError
    for an unknown gain or one fixed at construction (the network's shape, the variant's switches)."""
    specs = {s.name: s for s in gain_specs(law, variant, prefix="")}
    checked = {}
    for name, value in changes.items():
        spec = specs.get(name)
        if spec is None or spec.read_only:
            tunable = sorted(n for n, s in specs.items() if not s.read_only)
            raise ParameterError(f"gain '{name}' of {law} cannot change while running; these can: {tunable}")
        value = spec.check(value)
        checked[name] = tuple(value) if isinstance(value, list) else value
    return checked


def retune(ctrl, changes: dict) -> dict:
    """Give the running law `ctrl` new run-time gains (check_retune); returns {field: (old, new)}."""
    checked = check_retune(ctrl.law, ctrl.variant, changes)
    old = {name: getattr(ctrl.g, name) for name in checked}
    ctrl.set_gains(dataclasses.replace(ctrl.g, **checked))
    return {name: (old[name], checked[name]) for name in checked}


def make_controller(arm: int, law: str = "annr", variant: str = "", gains: dict | None = None,
                    believed_base=None, trajectory="circle", rate_hz: float = D.RATE_HZ,
                    radius: float = D.OBJECT_RADIUS, psi: float | None = None, lengths=D.LINK_LENGTHS,
                    elbow: int | None = None, n_arms: int = 2, sensor: dict | None = None, believed_yaw: float = 0.0,
                    realtime: bool = False):
    """`gains`: overrides by field name, validated against the law's gain specs. `n_arms`: the arms that share
    the disc (ERC's default f_d is a 1/n_arms share of its weight). `sensor`: CalibrationParams fields ({} = its
    defaults) to calibrate ANNR's absolute base from the object-pose sensor (docs/control.md D8); None = off.
    `believed_yaw`: the yaw of the base frame the law believes (rad; D9). `realtime`: the controller answers only
    the newest state (docs/control.md D5a)."""
    variant = check_variant(law, variant)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate must be > 0, got {rate_hz}")
    specs = {s.name: s for s in gain_specs(law, variant, prefix="")}
    gains = dict(gains or {})
    bad = sorted(set(gains) - set(specs))
    if bad:
        raise ParameterError(f"unknown {law} gain(s) {bad}; valid: {sorted(specs)}")
    gains = {k: specs[k].check(v) for k, v in gains.items()}
    base = tuple(believed_base) if believed_base is not None else D.believed_base(arm)
    if len(base) != 2 or not all(math.isfinite(b) and abs(b) <= D.BASE_LIMIT for b in base):
        raise ParameterError(f"believed base must be 2 finite numbers within +-{D.BASE_LIMIT:g} m, got {base}")
    psi = D.grasp_angle_offset(arm) if psi is None else float(psi)
    elbow = D.elbow(arm) if elbow is None else int(elbow)
    traj = trajectory if callable(trajectory) else trajectories.make(trajectory)
    dt = 1.0 / rate_hz
    if not (math.isfinite(believed_yaw) and abs(believed_yaw) <= 0.5):
        raise ParameterError(f"believed yaw must be finite and within +-0.5 rad, got {believed_yaw}")
    common = dict(radius=radius, psi=psi, lengths=lengths, believed_yaw=float(believed_yaw))
    g = default_gains(law, variant, n_arms)
    for k, v in gains.items():
        setattr(g, k, v)
    if sensor is not None and law != "annr":
        raise ParameterError(f"the object sensor calibrates ANNR's base estimate; law '{law}' estimates no base")
    if law == "annr":
        cal = None if sensor is None else CalibrationParams(**sensor)
        return AnnrController(arm, base, g, traj, dt, variant=variant, sensor=cal, realtime=realtime, **common)
    if law == "pid":
        return PidController(arm, base, g, traj, dt, elbow=elbow, variant=variant, **common)
    return ErcController(arm, base, g, traj, dt, variant=variant, **common)
