"""The standard ros2_control interface of a controller, without ROS (docs/architecture.md, "Use it with your robot").

With `interface: ros2_control` a controller reads sensor_msgs/JointState as joint_state_broadcaster publishes it
and answers with std_msgs/Float64MultiArray efforts for effort_controllers/JointGroupEffortController. Neither
message carries a run id, a step or a MAC, so this module supplies what the coop interface gets from the sim:

- `JointStateIn.take`: the arm's three joints picked by name (any order, any other joints beside them), checked
  (every name present, finite, stamps never going backwards), and the step: the state's header stamp on the
  control grid anchored at the first state (k = round((stamp - first stamp) / period)), so trajectory time is
  the robot's own time since its first state. Each refusal is counted by kind; the node logs the first of a kind;
- `STANDARD_RUN_ID`: the run every controller on this interface binds to (there is no sim to name one), so peers
  on it exchange estimates as today;
- `SPECS`: the interface's parameters.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from coop_common import contract as C
from coop_common.spec import ParameterError, Spec

STANDARD_RUN_ID = C.STANDARD_RUN_ID
REJECT_KINDS = ("missing_joints", "non_finite", "stamp_backwards")
JOINT_STATES_TOPIC = "joint_states"                  # joint_state_broadcaster's, in the arm's namespace



def specs(arm: int):
    return [Spec("interface", "coop", "command interface: coop (this project's sim: EffortCommand with run identity) "
                 "| ros2_control (JointState in, Float64MultiArray efforts out; realtime only)", choices=C.INTERFACES),
            Spec("joint_names", list(C.joint_names(arm)), "ros2_control: this arm's joints, in the order of its "
                 "efforts (picked by name from the joint states)", length=3, elem="str"),
            Spec("joint_states_topic", JOINT_STATES_TOPIC, "ros2_control: the JointState topic (relative: in the "
                 "arm's namespace)"),
            Spec("command_topic", C.STANDARD_COMMAND, "ros2_control: the Float64MultiArray effort command topic")]


def check(p: dict) -> None:
    """Refuse what the standard interface cannot run (ParameterError): lockstep (a robot does not wait for its
    controller), repeated or empty joint names."""
    if p["interface"] != "ros2_control":
        return
    if p["mode"] != "realtime":
        raise ParameterError("interface 'ros2_control' runs on the robot's joint states as they arrive: set "
                             "mode:=realtime")
    names = list(p["joint_names"])
    if len(set(names)) != 3 or not all(names):
        raise ParameterError(f"joint_names must be 3 distinct non-empty names, got {names}")


@dataclass(frozen=True)
class Refused:
    kind: str                # one of REJECT_KINDS
    why: str
    first: bool              # the first refusal of its kind (the node logs it)


class JointStateIn:
    def __init__(self, joint_names, period_ns: int):
        self.names = list(joint_names)
        self.period_ns = int(period_ns)
        self.first_ns = None
        self.last_ns = None
        self.rejected = dict.fromkeys(REJECT_KINDS, 0)

    def take(self, stamp_ns: int, names, position, velocity):
        """(k, q, qd) of one JointState, or a Refused (counted in `rejected`)."""
        index = {n: i for i, n in enumerate(names)}
        have = min(len(position), len(velocity))
        missing = [n for n in self.names if index.get(n, have) >= have]
        if missing:
            return self._refuse("missing_joints", f"joint state without position and velocity of {missing} (it names "
                                f"{list(names)})")
        q = [float(position[index[n]]) for n in self.names]
        qd = [float(velocity[index[n]]) for n in self.names]
        if not all(math.isfinite(v) for v in q + qd):
            return self._refuse("non_finite", f"joint state with position {q}, velocity {qd}")
        if self.last_ns is not None and stamp_ns < self.last_ns:
            return self._refuse("stamp_backwards", f"joint state stamped {stamp_ns} ns, before the last one "
                                f"({self.last_ns} ns)")
        self.last_ns = stamp_ns
        if self.first_ns is None:
            self.first_ns = stamp_ns
        return round((stamp_ns - self.first_ns) / self.period_ns), q, qd

    def _refuse(self, kind: str, why: str) -> Refused:
        self.rejected[kind] += 1
        return Refused(kind, why, self.rejected[kind] == 1)
