"""Names and the time grid every node agrees on. No rclpy.

Arm ids are data (any positive int), never "1 or 2": N arms and a communication graph build on this.
A step k of a run at period T (integer ns) has the stamp k*T; a stamp off that grid answers no step.
"""
from __future__ import annotations

import enum


class Exit(enum.IntEnum):
    """The exit codes of every node and runner (docs/architecture.md, "Exit codes")."""
    OK = 0
    FAILED = 1          # an internal failure (e.g. the recorder could not write its bag)
    BAD_INPUT = 2       # a bad parameter, argument or layout: refused before anything ran
    DIVERGED = 3        # the plant or a control law diverged
    LOST = 4            # an upstream went silent and the node was told to stop (on_silence, on_*_lost)
    REFUSED = 5         # refused by the graph: another graph is on this domain (sim), the arm is bound to another
                        # controller instance (controller)


RECORDER_DRAIN_S = 5.0   # s the recorder still takes delivered messages after a stop (the longest drain of any node)

# Every law tracks with this much extra delay on its commands, at 250 Hz and at 1 kHz (scripts/delay_margin.py,
# docs/control.md): the sim's default command_delay_margin, and the longest a law integrates over in one step.
DELAY_MARGIN_S = 0.008

OBJECT_POSE = "/object/pose"
OBJECT_INTERNAL_FORCE = "/object/internal_force"
SIM_STATUS = "/sim/status"
RUN_INFO = "/sim/run"              # latched (coop_common.identity)
RUN_STATE = "/sim/run_state"       # latched, on change
RUN_PROGRESS = "/sim/progress"     # latched, once per simulated second (not recorded: data for runners and tests)
CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"         # diagnostic_msgs/DiagnosticArray, once per second of wall time per node
PARAMETER_EVENTS = "/parameter_events"   # rcl_interfaces/ParameterEvent: every declaration and run-time change
# recorded, but not per step and no sign of the graph's life: every node reports on a wall timer, the recorder too,
# and every node announces its parameters as it starts
SIDE_TOPIC_TYPES = {DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
                    PARAMETER_EVENTS: "rcl_interfaces/msg/ParameterEvent"}
SIM_TELEMETRY = "/sim/telemetry"   # the sim's ground truth and /clock, batched (coop_common.telemetry)
RECORDER_PROGRESS = "/recorder/progress"   # coop_common.flow (not recorded: the recorder's own output)
# the command interface: this project's (EffortCommand, with run identity) or ros2_control's standard one
# (sensor_msgs/JointState in, std_msgs/Float64MultiArray efforts out, as effort_controllers/JointGroupEffortController
# named effort_controller takes them, in the arm's namespace)
INTERFACES = ("coop", "ros2_control")
STANDARD_COMMAND = "effort_controller/commands"
STANDARD_INSTANCE = 1              # the writer instance the sim binds a standard command to (it carries none)
STANDARD_RUN_ID = "ros2_control"   # the run a controller on the standard interface binds to (no sim names one);
                                   # the recorder records its estimates and statuses beside the sim's run
OBJECT_POSE_MEASURED = "/object/pose_measured"   # the object tracker (opt-in, its own rate: not per step)
SENSOR_TOPIC_TYPES = {OBJECT_POSE_MEASURED: "geometry_msgs/msg/PoseWithCovarianceStamped"}
TF, TF_STATIC = "/tf", "/tf_static"               # 3D views: at viz_rate in sim time, not per step
MARKERS = "/markers"                               # visualization_msgs/MarkerArray at viz_rate (sim, controllers)
ROBOT_DESCRIPTION = "robot_description"            # per arm, latched: /armN/robot_description, the arm's URDF
VIEW_TOPIC_TYPES = {TF: "tf2_msgs/msg/TFMessage", TF_STATIC: "tf2_msgs/msg/TFMessage",
                    MARKERS: "visualization_msgs/msg/MarkerArray"}
WORLD, PLANE, OBJECT_FRAME = "world", "plane", "object"   # REP-103: world z up; the arms' plane upright in it
PLANE_IN_WORLD = (0.0, 0.0, 0.0), (0.7071067811865476, 0.0, 0.0, 0.7071067811865476)   # +90 deg about x: y up -> z


def arm_frame(arm: int, what: str) -> str:
    """armN_base, armN_link1..3, armN_gripper, armN_base_estimate (docs/architecture.md "Frames")."""
    return f"arm{check_arm(arm)}_{what}"

def robot_description(arm: int) -> str:
    return f"/arm{check_arm(arm)}/{ROBOT_DESCRIPTION}"


def view_topic_types(arms) -> dict:
    """The 3D-view topics of a graph with these arm ids (at viz_rate or latched; never per step): /tf, /tf_static,
    /markers and each arm's /armN/robot_description."""
    return {**VIEW_TOPIC_TYPES, **{robot_description(a): "std_msgs/msg/String" for a in arms}}


def recorded_topic_types(arms) -> dict:
    """What the recorder records by default: every topic of the graph, the sensor's, the 3D views', and the nodes'
    /diagnostics and /parameter_events."""
    return {**topic_types(arms), **SENSOR_TOPIC_TYPES, **view_topic_types(arms), **SIDE_TOPIC_TYPES}


def is_view_topic(topic: str) -> bool:
    return topic in VIEW_TOPIC_TYPES or topic.endswith("/" + ROBOT_DESCRIPTION)


def is_latched_view_topic(topic: str) -> bool:
    """/tf_static and the robot descriptions: reliable, transient local, depth 1 (as robot_state_publisher)."""
    return topic == TF_STATIC or topic.endswith("/" + ROBOT_DESCRIPTION)

# per-arm topics, relative to the arm's namespace /arm<i>
JOINT_STATES = "joint_states"
EFFORT_COMMAND = "effort_command"
ESTIMATE = "estimate"
STATUS = "status"
GRASP_WRENCH = "grasp_wrench"
TELEMETRY = "telemetry"           # a controller's status, batched (coop_common.telemetry)

ARM_TOPIC_TYPES = {
    JOINT_STATES: "sensor_msgs/msg/JointState",
    EFFORT_COMMAND: "coop_msgs/msg/EffortCommand",
    ESTIMATE: "coop_msgs/msg/ArmEstimate",
    STATUS: "coop_msgs/msg/ControllerStatus",
    GRASP_WRENCH: "geometry_msgs/msg/WrenchStamped",
    STANDARD_COMMAND: "std_msgs/msg/Float64MultiArray",     # interface ros2_control only; not recorded (no stamp)
    TELEMETRY: "coop_msgs/msg/MessageBatch",              # telemetry_batch > 1 only; expanded, not recorded itself
}
GLOBAL_TOPIC_TYPES = {
    OBJECT_POSE: "geometry_msgs/msg/PoseStamped",
    OBJECT_INTERNAL_FORCE: "coop_msgs/msg/InternalForce",
    SIM_STATUS: "coop_msgs/msg/SimStatus",
    RUN_INFO: "coop_msgs/msg/RunInfo",
    RUN_STATE: "coop_msgs/msg/RunState",
    CLOCK: "rosgraph_msgs/msg/Clock",
}
PLANE_FRAME = PLANE      # the frame of every planar message (x right, y up, angles about z): upright in `world`
LATCHED_TOPICS = (RUN_INFO, RUN_STATE)   # reliable, transient local, depth 1


def per_step_topics(arms) -> list:
    """The recorded topics that carry one message per step, stamped with the step (all but the latched ones)."""
    return [t for t in topic_types(arms) if t not in LATCHED_TOPICS]


def sim_step_topics(arms) -> list:
    """The per-step topics the sim publishes itself, one message for every step 0, 1, 2, ... whoever answers it: all
    but the controllers' commands, estimates and statuses, which skip a state a controller never answered."""
    theirs = {arm_topic(a, n) for a in arms for n in (EFFORT_COMMAND, ESTIMATE, STATUS)}
    return [t for t in per_step_topics(arms) if t not in theirs]


def check_arm(arm) -> int:
    if isinstance(arm, bool) or not isinstance(arm, int) or arm < 1:
        raise ValueError(f"arm id must be a positive integer, got {arm!r}")
    return arm


def arm_namespace(arm: int) -> str:
    return f"/arm{check_arm(arm)}"


def arm_topic(arm: int, name: str) -> str:
    """Absolute name of a per-arm topic, e.g. arm_topic(2, ESTIMATE) == '/arm2/estimate'."""
    if name not in ARM_TOPIC_TYPES:
        raise ValueError(f"unknown per-arm topic '{name}', expected one of {sorted(ARM_TOPIC_TYPES)}")
    return f"{arm_namespace(arm)}/{name}"


def arms_with(topics, name: str) -> tuple:
    """The arm ids whose per-arm topic `name` is among `topics`, in order: arms_with(['/arm2/status'], STATUS) == (2,)."""
    suffix = f"/{name}"
    ids = [t[len("/arm"):-len(suffix)] for t in topics if t.startswith("/arm") and t.endswith(suffix)]
    return tuple(sorted(int(i) for i in ids if i.isdigit() and int(i) >= 1))


def joint_names(arm: int, n_joints: int = 3) -> list:
    return [f"arm{check_arm(arm)}_joint{j}" for j in range(1, n_joints + 1)]


def topic_types(arms) -> dict:
    """Every topic of a graph with these arm ids -> its 'pkg/msg/Type' (what the recorder records)."""
    out = {}
    for name in (JOINT_STATES, EFFORT_COMMAND, ESTIMATE, STATUS, GRASP_WRENCH):
        for a in arms:
            out[arm_topic(a, name)] = ARM_TOPIC_TYPES[name]
    out.update(GLOBAL_TOPIC_TYPES)
    return out


def telemetry_topics(arms) -> dict:
    """The batch topics of a graph with these arm ids (coop_msgs/MessageBatch): /sim/telemetry and each
    /armN/telemetry. A reader expands their entries into the per-step topics they stand for."""
    return {SIM_TELEMETRY: ARM_TOPIC_TYPES[TELEMETRY], **{arm_topic(a, TELEMETRY): ARM_TOPIC_TYPES[TELEMETRY] for a in arms}}


def steps_per_sample(rate_hz: float, control_rate_hz: float, what: str = "sensor") -> int:
    """Control steps per sample of a source on the control grid (the tracker, and the filter expecting it); a rate
    that does not divide the control rate is refused (ParameterError)."""
    from .spec import ParameterError
    every = control_rate_hz / rate_hz
    if abs(every - round(every)) > 1e-9 or round(every) < 1:
        raise ParameterError(f"{what} rate {rate_hz} Hz must divide the control rate {control_rate_hz} Hz")
    return int(round(every))


def period_ns(rate_hz: float) -> int:
    """The step period in integer nanoseconds (the grid all stamps lie on)."""
    if not (isinstance(rate_hz, (int, float)) and rate_hz > 0 and rate_hz < float("inf")):
        raise ValueError(f"rate must be a finite number > 0 Hz, got {rate_hz!r}")
    return int(round(1e9 / rate_hz))


def step_ns(k: int, period: int) -> int:
    return k * period


def step_of_ns(ns: int, period: int):
    """The step a stamp names, or None if the stamp is off the grid (not an answer to any step)."""
    if ns < 0 or ns % period:
        return None
    return ns // period


def split_ns(ns: int) -> tuple:
    """(sec, nanosec) of a stamp, as builtin_interfaces/Time holds it."""
    return ns // 1_000_000_000, ns % 1_000_000_000


def join_ns(sec: int, nanosec: int) -> int:
    return sec * 1_000_000_000 + nanosec


def step_time(k: int, rate_hz: float) -> float:
    """Sim time of step k (s); the one formula for the nodes and the batch runner."""
    return k / rate_hz
