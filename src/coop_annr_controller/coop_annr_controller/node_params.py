"""The controller node's parameter specs (one per parameter; gains and trajectory specs live with their cores:
factory.gain_specs, trajectory.SPECS)."""
from __future__ import annotations

from coop_common import defaults as D, liveness
from coop_common.runtime import REALTIME_PRIORITY
from coop_common.spec import ParameterError, Spec

from .factory import LAWS

HEAD_SPECS = [
    Spec("arm", 1, "this arm's id (its namespace is /arm<id>)", lo=1, hi=255),
    Spec("law", "annr", "control law", choices=LAWS),
    Spec("variant", "", "law variant: annr: working (default) | literal; pid, erc: paper"),
    Spec("mode", "lockstep", "lockstep (wait for the peer estimate) | realtime (use the newest)",
         choices=("lockstep", "realtime")),
    Spec("rate", D.RATE_HZ, "control rate; must match the sim", "Hz", lo=0.0, lo_open=True, hi=10_000.0),
    Spec("object_radius", D.OBJECT_RADIUS, "disc radius known to the controller", "m", lo=0.0, lo_open=True),
    Spec("extra_subscribers", 0, "extra subscribers (e.g. a recorder) to wait for before answering", lo=0, hi=1000),
    REALTIME_PRIORITY,
    Spec("max_law_failures", 3, "the law failing (singular, non-finite torque) this many steps in a row means it has "
         "diverged: the controller exits with code 3 and the sim's watchdog holds the arm", lo=1, hi=1_000_000),
    *liveness.specs("sim", 5.0),
]


def arm_specs(arm: int):
    """Per-arm settings; their defaults are the paper's for arms 1 and 2 (coop_common.defaults)."""
    if arm not in D.ARMS:
        raise ParameterError(f"arm {arm}: the two-arm plant and laws know arms {list(D.ARMS)}")
    return [Spec("peers", list(D.peers(arm)), "ids of the arms whose estimates this arm uses for e_s (Eq. 12)",
                 length=-1, elem="int"),
            Spec("believed_base", list(D.believed_base(arm)), "believed (nominal, inaccurate) base [x, y]", "m"),
            Spec("grasp_angle_offset", D.grasp_angle_offset(arm), "gripper angle minus disc angle psi_i", "rad")]


def check_peers(arm: int, peers):
    if len(peers) != 1 or arm in peers:
        raise ParameterError(f"peers = {list(peers)}: the two-arm laws take exactly one other arm")
