"""Plant simulator node: the ROS wiring of a Plant (the physics, `engine` builtin or mujoco: engines.py)
and a Stepper (the stepping policies).

Publishes (absolute names, coop_common.contract):
  /arm<i>/joint_states     sensor_msgs/JointState   (stamp = k * period; effort = torque applied over the last step)
  /arm<i>/grasp_wrench     geometry_msgs/WrenchStamped  (wrench the grasp applies TO the disc, frame plane)
  /object/pose             geometry_msgs/PoseStamped    (planar; yaw R as a quaternion about z)
  /object/internal_force   coop_msgs/InternalForce
  /sim/status              coop_msgs/SimStatus          (ground truth incl. true bases; rejection counters)
  /clock                   rosgraph_msgs/Clock          (publish_clock: true)    N arms: n_arms, armK.* params
  /sim/telemetry           coop_msgs/MessageBatch with telemetry_batch > 1: the grasp wrenches, the pose,
                           the internal force (and in realtime the status and /clock) in batches
  /sim/run, /sim/run_state coop_msgs/RunInfo, RunState (latched: the run id; on change: safe hold, held time)
  /sim/progress            coop_msgs/RunProgress (latched, once per simulated second: how far the run is)
  /tf, /tf_static, /markers, /arm<i>/robot_description  3D views at viz_rate (frames.SimView, tfout)
Subscribes:
  /arm<i>/effort_command   coop_msgs/EffortCommand (effort [N m]; header.stamp = the answered state's)
  /arm<i>/effort_controller/commands  std_msgs/Float64MultiArray instead, with interface: ros2_control
  /sim/run                 another sim's RunInfo: before step 0 both refuse (exit 5), one domain = one graph
  /recorder/progress       coop_msgs/RecorderProgress (lockstep flow control)
"""

from __future__ import annotations

import os
import socket
import sys
import time

from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from coop_common import auth, contract as C, defaults as D, diagout, messages as M, qos, runtime, tfout
from coop_common.telemetry import TELEMETRY_BATCH, batch_problem
from coop_common.telemetry_out import TelemetryOut
from coop_common.identity import new_run_id
from coop_common.params import check_overrides, declare, watch
from coop_common.spec import ParameterError, Spec, specs_of
from coop_msgs.msg import (EffortCommand, InternalForce, RecorderProgress, RunInfo, RunProgress, RunState,
                           SimStatus)

from .frames import SimView, urdfs
from .health import SimHealth
from .engines import ENGINE, make_plant
from .params import PlantParams
from .policies import graph_missing
from .stepper import SPECS as STEPPER_SPECS, Stepper, StepperSettings

SETTLE_S = 1.0  # the graph must look ready this long before step 0: every endpoint of another sim is seen
LINGER_S = 2.0  # a refusing sim stays visible this long, so that the other one sees it and refuses too
MAX_DURATION_S = 1e7  # 116 days of sim time: longer runs are `duration: 0` (forever)
NODE_SPECS = STEPPER_SPECS + auth.SPECS + [
    Spec(
        "rate",
        D.RATE_HZ,
        "control (zero-order-hold) rate; every controller must use the same",
        "Hz",
        lo=0.0,
        lo_open=True,
        hi=10_000.0,
    ),
    Spec(
        "duration",
        D.DURATION_S,
        "simulated time to run, then exit; <= 0 runs forever",
        "s",
        hi=MAX_DURATION_S,
    ),
    Spec(
        "n_arms",
        2,
        "arms in the layout (2: the paper's; 3..6: coop_common.defaults, each armK.* settable)",
        lo=2,
        hi=D.MAX_ARMS,
    ),
    Spec(
        "initial_pose",
        list(D.INITIAL_POSE),
        "initial disc pose [x, y, R]; must be the trajectory's start",
        "m, m, rad",
    ),
    Spec("publish_clock", True, "publish /clock (sim time)"),
    Spec("interface", "coop", "command interface per arm: coop (armN/effort_command, EffortCommand with "
         "run identity) | ros2_control (armN/effort_controller/commands, Float64MultiArray: it answers the "
         "newest state; realtime only, no run key)", choices=C.INTERFACES),
    Spec(
        "extra_subscribers",
        0,
        "subscribers beyond the controllers (e.g. a recorder) to wait for before step 0",
        lo=0,
        hi=1000,
    ),
    TELEMETRY_BATCH,
    ENGINE,
    runtime.REALTIME_PRIORITY,
    runtime.CPU_AFFINITY,
    *tfout.SPECS,
]


def plant_params(values: dict) -> PlantParams:
    """PlantParams from the declared `name` and `armK.name` parameters."""
    d = {}
    for name, v in values.items():
        arm, _, key = name.rpartition(".")
        (d.setdefault(arm, {}) if arm else d)[key] = v
    return PlantParams.from_dict(d)


class SimNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__("plant_sim", **node_kwargs)
        runtime.build_or_destroy(self, self.build)

    def build(self):
        p = declare(self, NODE_SPECS)
        plant_values = declare(self, specs_of(PlantParams.for_arms(p["n_arms"])))
        check_overrides(self)                                  # every parameter is declared by now
        self.auth = auth.from_file(p["auth_key_file"])
        self.plant = make_plant(
            p["engine"], plant_params({"n_arms": p["n_arms"], **plant_values}), p["initial_pose"], p["rate"]
        )
        self.plant.warm_up()
        self.arms = [a for a, _ in self.plant.params.arms]
        self.realtime_priority = p["realtime_priority"]
        self.cpu_affinity = p["cpu_affinity"]
        runtime.check_cpu_affinity(self.cpu_affinity)
        self.extra_subs = p["extra_subscribers"]
        self.run_id = new_run_id()
        self.domain = self.context.get_domain_id()
        self.start_ns = time.time_ns()
        self.others = {}  # RunInfo of every other sim seen on this domain
        self.refused = None  # monotonic time this sim refused to start (another graph is here)
        self.ready_at = None
        settings = StepperSettings(**{s.name: p[s.name] for s in STEPPER_SPECS})
        self.standard = p["interface"] == "ros2_control"
        if self.standard and (settings.mode != "realtime" or self.auth.enabled):
            why = "its commands carry no step and no MAC: run it in mode:=realtime, without auth_key_file"
            raise ParameterError(f"interface 'ros2_control': {why}")
        if why := batch_problem(settings.mode, settings.flow_window, p["telemetry_batch"]):
            raise ParameterError(why)
        n_steps = int(round(p["duration"] * p["rate"])) if p["duration"] > 0 else -1
        self.stepper = Stepper(
            self.plant,
            [C.joint_names(a) for a in self.arms],
            settings,
            C.period_ns(p["rate"]),
            n_steps,
            self.publish_state,
            self.ready,
            self.get_logger(),
            run_id=self.run_id,
            on_run_state=self.publish_run_state,
            on_run_progress=self.publish_progress,
            auth=self.auth,
            writers=self.command_writers,
        )
        watch(self, STEPPER_SPECS, self.stepper.set)
        self.tf = tfout.TfOut(self, p["rate"], p["viz_rate"], True, urdfs(self.plant.params))
        self.diag = diagout.DiagnosticsOut(self, SimHealth(self.stepper, self.get_name()).reports)
        self.view = SimView(self.plant)
        self.create_identity(p)
        self.create_state_publishers(p["publish_clock"], p["telemetry_batch"])
        self.create_command_subscriptions()
        if settings.mode == "lockstep":
            runtime.wall_timer(self, 0.01, self.stepper.lockstep_tick)  # never on its own sim time
        if not self.auth.enabled:
            self.get_logger().warning(auth.UNAUTHENTICATED_WARNING)
        self.get_logger().info(
            f"plant sim: engine={p['engine']} mode={settings.mode} rate={p['rate']} Hz "
            f"duration={p['duration']} s "
            f"initial pose={list(p['initial_pose'])} steps={n_steps} arms={self.arms} "
            f"run id={self.run_id} ROS_DOMAIN_ID={self.domain}"
        )

    def create_identity(self, p: dict):
        """The latched run identity and state, and the watch for another sim on this domain."""
        self.pub_run = self.create_publisher(RunInfo, C.RUN_INFO, qos.LATCHED)
        self.pub_run_state = self.create_publisher(RunState, C.RUN_STATE, qos.LATCHED)
        self.pub_progress = self.create_publisher(RunProgress, C.RUN_PROGRESS, qos.LATCHED)
        self.create_subscription(RunInfo, C.RUN_INFO, self.on_run_info, qos.LATCHED)
        info = M.run_info(
            self.run_id,
            self.domain,
            p["mode"],
            p["rate"],
            self.arms,
            socket.gethostname(),
            os.getpid(),
            self.start_ns,
            p["initial_pose"],
            p["duration"],
            self.auth.enabled,
        )
        self.pub_run.publish(info)

    def create_state_publishers(self, publish_clock: bool, batch: int):
        """Every per-step topic: the joint states on their own (the controllers' critical path), the rest as
        telemetry, batched when batch > 1. A lockstep graph steps on /clock (its time source) and on
        /sim/status (the tracker's input, whose samples the controllers wait for): those are never batched."""
        self.pub_js = [
            self.create_publisher(JointState, C.arm_topic(a, C.JOINT_STATES), qos.STEP) for a in self.arms
        ]
        self.wrench_topics = [C.arm_topic(a, C.GRASP_WRENCH) for a in self.arms]
        telemetry = {t: WrenchStamped for t in self.wrench_topics}
        telemetry[C.OBJECT_POSE] = PoseStamped
        telemetry[C.OBJECT_INTERNAL_FORCE] = InternalForce
        telemetry[C.SIM_STATUS] = SimStatus
        if publish_clock:
            telemetry[C.CLOCK] = Clock
        live = (C.CLOCK, C.SIM_STATUS) if self.stepper.mode == "lockstep" else ()
        self.tele = TelemetryOut(self, C.SIM_TELEMETRY, telemetry, batch, self.stepper.period_ns, live)
        self.publish_clock = publish_clock
        self.msg_js = [JointState(name=C.joint_names(a)) for a in self.arms]  # built once, refilled
        bases = [arm.base for _, arm in self.plant.params.arms]
        self.msg_status = M.true_bases(SimStatus(run_id=self.run_id, mode=self.stepper.mode), bases)
        self.pair_ids = [(self.arms[i], self.arms[j]) for i, j in self.plant.pairs]

    def create_command_subscriptions(self):
        """The arms' commands (the stepper's command gate checks each) and the recorder's progress."""
        standard = (Float64MultiArray, C.STANDARD_COMMAND, self.on_standard_command)
        typ, name, on = standard if self.standard else (EffortCommand, C.EFFORT_COMMAND, self.on_command)
        self.subs = [
            self.create_subscription(typ, C.arm_topic(a, name), lambda m, i=i: on(i, m), qos.COMMAND)
            for i, a in enumerate(self.arms)
        ]
        self.create_subscription(RecorderProgress, C.RECORDER_PROGRESS, self.on_progress, qos.STEP)

    def command_writers(self, a: int) -> int:
        """How many command writers of arm index `a` the middleware sees (the command gate's rebinding rule)."""
        return self.subs[a].get_publisher_count()

    # the stepper's state, for callers that only know the node
    done = property(lambda self: self.stepper.done)
    diverged = property(lambda self: self.stepper.diverged)
    rejected = property(lambda self: self.stepper.rejected)
    reject_kinds = property(lambda self: self.stepper.reject_kinds)
    poll = property(lambda self: self.stepper.poll)

    def on_run_info(self, m: RunInfo):
        if m.run_id == self.run_id or m.run_id in self.others:
            return
        self.others[m.run_id] = m
        who = f"run {m.run_id} of {m.host} pid {m.pid}"
        if self.stepper.started and (m.start_wall_ns, m.run_id) < (self.start_ns, self.run_id):
            self.refuse()  # it was there first (we missed it before step 0): we yield
            self.stepper.finish()
        elif self.stepper.started:
            self.get_logger().warning(
                f"another plant sim appeared on ROS_DOMAIN_ID {self.domain} ({who}); it must "
                "refuse to start; this run goes on"
            )

    def refuse(self):
        if self.refused is not None:
            return
        who = (
            ", ".join(f"run {m.run_id} of {m.host} pid {m.pid}" for m in self.others.values())
            or "not identified"
        )
        self.get_logger().error(
            f"another plant sim is on ROS_DOMAIN_ID {self.domain} ({who}): refusing to start, two "
            "graphs on one domain would mix their messages; give each graph its own "
            "ROS_DOMAIN_ID (exit 5)"
        )
        self.refused = time.monotonic()

    def ready(self) -> bool:
        if self.others or self.count_publishers(C.RUN_INFO) > 1:  # one domain, one graph: both sims refuse
            self.refuse()
            return False
        subs = [p.get_subscription_count() for p in self.pub_js]
        cmd_pubs = [s.get_publisher_count() for s in self.subs]       # exactly one: the first command binds it
        telemetry = self.tele.publishers(without=(C.CLOCK,))         # /clock: a time source, not data
        others = [p.get_subscription_count() for p in telemetry]
        missing = graph_missing(self.arms, subs, cmd_pubs, int(self.extra_subs), others)
        if missing:
            self.get_logger().info(
                f"waiting for the graph: {'; '.join(missing)} (joint_states subscribers {subs}, "
                f"command publishers {cmd_pubs})",
                throttle_duration_sec=2.0,
            )
            self.ready_at = None
            return False
        self.ready_at = self.ready_at or time.monotonic()
        return time.monotonic() - self.ready_at >= SETTLE_S

    def on_command(self, i: int, msg: EffortCommand):
        self.stepper.command(i, M.ns_of(msg.header.stamp), msg.effort, msg.name, msg.run_id, msg.instance, msg.mac)

    def on_standard_command(self, i: int, msg: Float64MultiArray):
        """ros2_control: efforts with no stamp or identity answer the newest state (its step is their stamp)."""
        st = self.stepper
        stamp = C.step_ns(st.plant.k, st.period_ns)
        st.command(i, stamp, msg.data, (), self.run_id, C.STANDARD_INSTANCE, newest=True)

    def on_progress(self, m: RecorderProgress):
        if m.run_id == self.run_id:
            self.stepper.on_progress(m.step)

    def publish_run_state(self, k, hold, held_time, holds, finished=False, bound=(), rebinds=()):
        st = M.stamp(C.step_ns(k, self.stepper.period_ns))
        if finished:
            self.tele.flush()                           # the last steps' telemetry before the end of the run
        m = M.run_state(st, self.run_id, k, hold, held_time, holds, finished, bound, rebinds)
        self.pub_run_state.publish(m)

    def publish_progress(self, k, steps, held_time, finished):
        st = M.stamp(C.step_ns(k, self.stepper.period_ns))
        self.pub_progress.publish(M.run_progress(st, self.run_id, k, steps, held_time, finished))

    def publish_state(self):
        wall_ns = time.time_ns()
        k = self.plant.k
        st = M.stamp(C.step_ns(k, self.stepper.period_ns))
        for i, pub in enumerate(self.pub_js):  # straight from the state vector: the critical path
            q, qd = self.plant.joint_state(i + 1)  # encoder angles (base_yaw)
            pub.publish(
                M.joint_state(self.msg_js[i], st, q.tolist(), qd.tolist(), self.plant.last_tau[i].tolist())
            )
        out = self.plant.output()  # ground truth for the record (nothing waits for it)
        for i, topic in enumerate(self.wrench_topics):
            self.tele.publish(k, topic, M.wrench(st, out.wrench_on_object[i]))
        self.tele.publish(k, C.OBJECT_POSE, M.object_pose(st, out.object_pose))
        fint = M.internal_force(st, k, out.internal, out.internal_norm, self.pair_ids, out.pair_squeeze)
        self.tele.publish(k, C.OBJECT_INTERNAL_FORCE, fint)
        status = M.sim_status(
            self.msg_status,
            st,
            k,
            out.object_pose,
            out.object_twist,
            self.stepper.counters(),
            self.stepper.last_wall,
            wall_ns,
        )
        self.tele.publish(k, C.SIM_STATUS, status)
        if self.publish_clock:
            self.tele.publish(k, C.CLOCK, M.clock(st))
        self.tele.end_step()
        self.tf.send(
            k, st, self.view.frames, lambda: self.view.markers(out)
        )  # every 1/viz_rate s of sim time

    def stop_now(self) -> bool:
        if self.refused is not None:
            return time.monotonic() - self.refused > LINGER_S
        return self.done

    def on_stop(self):
        """Ctrl-C or the end: the run is over (the other nodes leave with it)."""
        if self.stepper.started:
            self.stepper.finish()
        self.tele.flush()
        self.diag.publish()                             # the final counts

    def exit_code(self) -> int:
        if self.refused is not None:
            return C.Exit.REFUSED
        if self.diverged:
            return C.Exit.DIVERGED
        if self.stepper.lost:
            return C.Exit.LOST
        return C.Exit.OK


def main(args=None):
    node = runtime.make_node(
        SimNode, "coop_plant_sim: invalid parameters", args, realtime_name="plant_sim"
    )
    if node is None:
        return C.Exit.BAD_INPUT
    # spin_node flushes the publishers before exit, so the last states reach every reliable subscriber.
    return runtime.spin_node(
        node,
        stop_when=node.stop_now,
        poll=node.poll,
        realtime_priority=node.realtime_priority,
        cpu_affinity=node.cpu_affinity,
        on_stop=node.on_stop,
        exit_code=node.exit_code,
    )


if __name__ == "__main__":
    sys.exit(main())
