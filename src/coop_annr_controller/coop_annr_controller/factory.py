"""Build a controller core from plain parameters (shared by the ROS node and the batch runner)."""
from __future__ import annotations

import math

from . import trajectory as trajectories
from .annr import AnnrController, AnnrGains
from .erc import ErcController, ErcGains
from .pid import PidController, PidGains

LAWS = ("annr", "pid", "erc")
DEFAULT_BELIEVED_BASE = {1: (-0.39, 0.01), 2: (0.39, 0.0)}   # paper Sec. 4.1
DEFAULT_PSI = {1: 0.0, 2: math.pi}                              # gripper angle - disc angle
DEFAULT_ELBOW = {1: -1, 2: 1}


def make_controller(arm: int, law: str = "annr", variant: str = "", gains: dict | None = None,
                    believed_base=None, trajectory="circle", rate_hz: float = 250.0,
                    radius: float = 0.2, psi: float | None = None, lengths=(0.6, 0.6, 0.2), elbow: int | None = None):
    if arm not in (1, 2):
        raise ValueError(f"arm must be 1 or 2, got {arm}")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate must be > 0, got {rate_hz}")
    gains = dict(gains or {})
    base = tuple(believed_base) if believed_base is not None else DEFAULT_BELIEVED_BASE[arm]
    if len(base) != 2 or not all(math.isfinite(b) for b in base):
        raise ValueError(f"believed base must be 2 finite numbers, got {base}")
    psi = DEFAULT_PSI[arm] if psi is None else float(psi)
    elbow = DEFAULT_ELBOW[arm] if elbow is None else int(elbow)
    traj = trajectory if callable(trajectory) else trajectories.make(trajectory)
    dt = 1.0 / rate_hz
    common = dict(radius=radius, psi=psi, lengths=lengths)
    if law == "annr":
        variant = variant or "working"
        return AnnrController(arm, base, AnnrGains.variant(variant, **gains), traj, dt, variant=variant, **common)
    if law == "pid":
        return PidController(arm, base, _dataclass(PidGains, gains), traj, dt, elbow=elbow, variant=variant or "paper", **common)
    if law == "erc":
        return ErcController(arm, base, _dataclass(ErcGains, gains), traj, dt, variant=variant or "paper", **common)
    raise ValueError(f"unknown law '{law}', expected one of {LAWS}")


def _dataclass(cls, overrides: dict):
    try:
        return cls(**overrides)
    except TypeError as exc:
        raise ValueError(f"bad {cls.__name__} gains {sorted(overrides)}: {exc}") from None
