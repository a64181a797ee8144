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
GRASP_ANGLE = {1: math.pi, 2: 0.0}            # theta_i: where arm i grasps the rim, from the disc's x axis [rad]
MAX_ARMS = 6
TORQUE_LIMIT = (300.0, 300.0, 150.0)           # drive saturation |tau_j| per joint [N m]
BASE_LIMIT = 5.0                              # |believed base coordinate| [m]: a base farther out cannot reach
                                              # a disc in the arms' 1.4 m workspace around the origin

# More than two arms (not in the paper; docs/physics.md "N arms"): arm i >= 3 grasps the rim at theta_i and is
# mounted on the ray from the paths' centre (0, 0.8) through its grasp point, 1.2 m out, so that its wrist stays
# 0.6-1.0 m from its base (reach 0-1.2 m) on the whole circle and straight paths. Its believed base is off by 1 cm
# like the paper's two, along y for arms 3 and 4 and along x for 5 and 6, so that (as for the paper's pair) the
# x common mode of the layouts N = 2, 3, 4 and 6 is zero: ΔX then shows the controller, ΔY the unobservable
# common mode (docs/control.md D7).
_PATH_CENTRE, _MOUNT = (0.0, 0.8), 1.2
for _i, _th, _err, _elbow in ((3, math.pi / 2, (0.0, 0.01), 1), (4, -math.pi / 2, (0.0, -0.01), 1),
                              (5, math.pi / 4, (0.01, 0.0), 1), (6, 3 * math.pi / 4, (-0.01, 0.0), -1)):
    _c, _s = round(math.cos(_th), 15), round(math.sin(_th), 15)
    TRUE_BASE[_i] = (round(_PATH_CENTRE[0] + _MOUNT * _c, 12), round(_PATH_CENTRE[1] + _MOUNT * _s, 12))
    BELIEVED_BASE[_i] = (TRUE_BASE[_i][0] + _err[0], TRUE_BASE[_i][1] + _err[1])
    GRASP_ANGLE[_i], ELBOW[_i] = _th, _elbow


def wrap(angle: float) -> float:
    """An angle in (-pi, pi]; exact for the multiples of pi/2 the layouts use (2 pi -> 0, pi -> pi)."""
    a = math.remainder(angle, 2 * math.pi)
    return math.pi if a == -math.pi else a


def psi_of(grasp_angle: float) -> float:
    """psi_i, gripper angle minus disc angle, of a grasp at theta_i: the gripper points at the centre."""
    return wrap(grasp_angle + math.pi)


for _i in GRASP_ANGLE:
    GRASP_ANGLE_OFFSET.setdefault(_i, psi_of(GRASP_ANGLE[_i]))
assert all(GRASP_ANGLE_OFFSET[a] == psi_of(GRASP_ANGLE[a]) for a in ARMS)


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


def grasp_angle(arm: int) -> float:
    return _arm(GRASP_ANGLE, arm, "grasp angle")


def load_share(n_arms: int = len(ARMS)) -> tuple:
    """ERC's f_d: each arm's equal share of the disc weight, as the reaction on the arm [N, N, N m]."""
    return (0.0, -OBJECT_MASS * GRAVITY / n_arms, 0.0)
