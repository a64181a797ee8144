"""The paper's numbers (Xu et al. 2018, Sec. 4.1-4.2) in one registry, keyed by arm id. No rclpy.

Every package takes its defaults from here: the plant (true bases, lengths, disc), the controllers
(believed bases, grasp offsets, elbow branches, rate) and ERC's load share (disc mass and gravity).
"""
from __future__ import annotations

import math

RATE_HZ = 250.0                               # control rate [Hz] (Sec. 4.1)
DURATION_S = 15.0                             # length of the paper's runs [s]
GRAVITY = 9.8                                 # [m/s^2] along -y
OBJECT_MASS = 1.5                             # disc mass [kg]
OBJECT_INERTIA = 0.3                          # disc inertia [kg m^2]
OBJECT_RADIUS = 0.2                           # disc radius [m]
GRASP_STIFFNESS = 3.0e5                       # [N/m] (300 kN/m)
LINK_LENGTHS = (0.6, 0.6, 0.2)                # l1..l3 [m]
ARMS = (1, 2)                                 # the paper's two arms
TRUE_BASE = {1: (-0.4, 0.0), 2: (0.4, 0.0)}          # where the bases really are [m]
BELIEVED_BASE = {1: (-0.39, 0.01), 2: (0.39, 0.0)}   # what the controllers are told [m]
GRASP_ANGLE_OFFSET = {1: 0.0, 2: math.pi}     # psi_i: gripper angle minus disc angle [rad]
ELBOW = {1: -1, 2: 1}                         # IK branch: sign of q2
PEERS = {1: (2,), 2: (1,)}                    # communication graph of the paper: each arm hears the other
INITIAL_POSE = (0.2, 0.8, 0.0)                # disc at t = 0 on the circle [x m, y m, R rad]


def _arm(table: dict, arm: int, what: str):
    if arm not in table:
        raise ValueError(f"no default {what} for arm {arm}: the paper has arms {sorted(table)}; set it explicitly")
    return table[arm]


def believed_base(arm: int) -> tuple:
    return _arm(BELIEVED_BASE, arm, "believed base")


def true_base(arm: int) -> tuple:
    return _arm(TRUE_BASE, arm, "true base")


def grasp_angle_offset(arm: int) -> float:
    return _arm(GRASP_ANGLE_OFFSET, arm, "grasp angle offset")


def elbow(arm: int) -> int:
    return _arm(ELBOW, arm, "elbow branch")


def peers(arm: int) -> tuple:
    return _arm(PEERS, arm, "peer list")


def load_share(n_arms: int = len(ARMS)) -> tuple:
    """ERC's f_d: each arm's equal share of the disc weight, as the reaction on the arm [N, N, N m]."""
    return (0.0, -OBJECT_MASS * GRAVITY / n_arms, 0.0)
