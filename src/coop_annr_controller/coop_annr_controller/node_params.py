"""The controller node's parameter specs (one per parameter; gains and trajectory specs live with their cores:
factory.gain_specs, trajectory.SPECS)."""
from __future__ import annotations

import math

from coop_common import defaults as D, liveness
from coop_common.runtime import CPU_AFFINITY, REALTIME_PRIORITY
from coop_common.spec import ParameterError, Spec
from coop_common.telemetry import TELEMETRY_BATCH

from . import trajectory
from .factory import LAWS, VARIANTS

HEAD_SPECS = [
    Spec("arm", 1, "this arm's id (its namespace is /arm<id>)", lo=1, hi=255),
    Spec("law", "annr", "control law", choices=LAWS),
    Spec("mode", "lockstep", "lockstep (wait for the peer estimate) | realtime (use the newest)",
         choices=("lockstep", "realtime")),
    Spec("rate", D.RATE_HZ, "control rate; must match the sim", "Hz", lo=0.0, lo_open=True, hi=10_000.0),
    Spec("object_radius", D.OBJECT_RADIUS, "disc radius known to the controller", "m", lo=0.0, lo_open=True),
    Spec("extra_subscribers", 0, "extra subscribers (e.g. a recorder) to wait for before answering", lo=0, hi=1000),
    TELEMETRY_BATCH,
    REALTIME_PRIORITY,
    CPU_AFFINITY,
    Spec("max_law_failures", 3, "the law failing (singular, non-finite torque) this many steps in a row means it has "
         "diverged: the controller exits with code 3 and the sim's watchdog holds the arm", lo=1, hi=1_000_000),
    *liveness.specs("sim", 10.0, "exit"),
]


def law_specs(law: str):
    """The law's variant: its default is the law's first, so the parameter always reads the variant that runs."""
    return [Spec("variant", VARIANTS[law][0], "law variant: annr: working (default) | literal | learning; pid, erc: "
                 "paper", choices=VARIANTS[law])]


def arm_specs(arm: int):
    """Per-arm settings; their defaults are the layout's (coop_common.defaults: the paper's for arms 1 and 2)."""
    if not 1 <= arm <= D.MAX_ARMS:
        raise ParameterError(f"arm {arm}: the layouts know arms 1..{D.MAX_ARMS}")
    return [Spec("n_arms", 2, "arms in the sim's layout (checked against its RunInfo): ERC's load share is 1/n_arms",
                 lo=2, hi=D.MAX_ARMS),
            Spec("peers", list(D.peers(arm)) if arm in D.PEERS else [], "ids of the arms whose estimates this arm "
                 "uses for e_s (Eq. 12; N arms: its neighbours in the communication graph, docs/control.md D7)",
                 length=-1, elem="int"),
            Spec("believed_base", list(D.believed_base(arm)), "believed (nominal, inaccurate) base [x, y]", "m",
                 lo=-D.BASE_LIMIT, hi=D.BASE_LIMIT),
            Spec("grasp_angle_offset", D.grasp_angle_offset(arm), "gripper angle minus disc angle psi_i", "rad"),
            Spec("torque_limit", list(D.TORQUE_LIMIT), "this controller's copy of the drives' limits |tau_j|: a "
                 "torque beyond it is clipped before it is sent and counted (ControllerStatus.clipped_commands)",
                 "N m", lo=0.0, lo_open=True),
            Spec("believed_yaw", 0.0, "believed yaw of the base frame (q1's zero direction; docs/control.md D9)", "rad",
                 lo=-0.5, hi=0.5)]


def check_peers(arm: int, peers, n_arms: int = 2):
    """A peer list: at least one other arm of 1..n_arms, no duplicates (topology.check_peers checks the layout)."""
    if not peers or arm in peers or len(set(peers)) != len(peers) or not all(1 <= p <= n_arms for p in peers):
        raise ParameterError(f"arm {arm}: peers = {list(peers)} must be distinct other arms of 1..{n_arms} "
                             f"(n_arms = {n_arms}), at least one")


def layout_error(arm: int, peers, n_arms: int, run_arms) -> str | None:
    """Why this controller cannot take part in a run with these arms (its RunInfo), or None."""
    from coop_common.topology import check_peers as in_layout
    if len(run_arms) != n_arms:
        return f"the sim's layout has {len(run_arms)} arms {list(run_arms)}, this controller was set n_arms = {n_arms}"
    try:
        in_layout(arm, peers, run_arms)
    except ParameterError as exc:
        return str(exc)
    return None


def run_mismatch(rate: float, mode: str, traj, run_rate: float, run_mode: str, run_pose) -> str | None:
    """Why this controller's rate, mode or trajectory `traj` cannot drive the sim's run (its RunInfo), or None: a
    controller at another rate finds half the states off its grid and integrates with the wrong period; one in
    another mode waits where it must answer the newest state, or the reverse; a trajectory that does not start where
    the sim starts the disc (another scenario's file) would first drag the disc onto it."""
    if not math.isclose(rate, run_rate, rel_tol=1e-12):
        return f"the sim runs at rate {run_rate:g} Hz, this controller was set rate = {rate:g} Hz"
    if mode != run_mode:
        return f"the sim runs in mode '{run_mode}', this controller was set mode = '{mode}'"
    off = trajectory.start_mismatch(traj, run_pose)
    return f"{off}: start the sim with the trajectory's scenario file" if off else None


def law_options(p: dict) -> dict:
    """make_controller's keyword options from the declared parameters (the peer list checked first)."""
    from .sensor_input import sensor_params
    check_peers(p["arm"], p["peers"], p["n_arms"])
    return dict(radius=p["object_radius"], psi=p["grasp_angle_offset"], n_arms=p["n_arms"], sensor=sensor_params(p),
                believed_yaw=p["believed_yaw"], realtime=p["mode"] == "realtime")


def namespace_problem(namespace: str, arm: int) -> str | None:
    want = f"/arm{arm}"
    return None if namespace == want else f"namespace is '{namespace}', expected '{want}' (run with -r __ns:={want})"


def gain_values(declared: dict) -> dict:
    """The law's gain overrides by field name, from the declared `gains.*` parameters."""
    return {k.split(".", 1)[1]: v for k, v in declared.items()}
