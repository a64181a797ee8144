"""Per-arm controller node: the ROS wiring of one ControlLoop (loop.py, the step protocol) around one control-
law core. Run one per arm, in its namespace:

    ros2 run coop_annr_controller controller --ros-args -r __ns:=/arm1 --params-file ...

Inputs (the only ones): own joint_states, the peers' estimates (/arm<peer>/estimate), the trajectory, the
run's identity and state (/sim/run, /sim/run_state, latched), opt-in the measured object pose
(/object/pose_measured). Outputs every step: effort_command (stamp = the answered state's, run id, instance
id), estimate, status (with telemetry_batch > 1, batched on `telemetry`: coop_common.telemetry). With
`interface: ros2_control` (standard_io) the joint states come from `joint_states_topic` and the efforts go out
as Float64MultiArray on `command_topic`; no run identity is read."""

from __future__ import annotations

import sys

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from coop_common import auth, contract as C, diagout, liveness, messages as M, qos, runtime, tfout, view as V
from coop_common.identity import Ownership, new_instance
from coop_common.params import check_overrides, declare, watch
from coop_common.telemetry_out import TelemetryOut
from coop_msgs.msg import ArmEstimate, ControllerStatus, EffortCommand, RunInfo, RunState

from . import standard_io, trajectory
from .factory import gain_specs, make_controller
from .health import ControllerHealth
from .laws import Estimate
from .loop import Answered, CommandOut, ControlLoop, EstimateOut
from .node_params import (HEAD_SPECS, arm_specs, gain_values, law_specs, law_options, layout_error,
                          namespace_problem, run_mismatch)
from .sensor_input import SPECS as SENSOR_SPECS
from .supervision import SPECS as SUPERVISION_SPECS, Supervisor


class ControllerNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__("controller", **node_kwargs)
        runtime.build_or_destroy(self, self.build)

    def build(self):
        p = self.declare_all()
        self.arm = p["arm"]
        self.rate = p["rate"]
        self.mode = p["mode"]
        self.period_ns = C.period_ns(self.rate)
        standard = p["interface"] == "ros2_control"
        self.stdio = standard_io.JointStateIn(p["joint_names"], self.period_ns) if standard else None
        self.displaced = False          # ros2_control: another publisher on the command topic
        self.realtime_priority = p["realtime_priority"]
        self.cpu_affinity = p["cpu_affinity"]
        runtime.check_cpu_affinity(self.cpu_affinity)
        self.extra_subs = p["extra_subscribers"]
        self.layout = (p["peers"], p["n_arms"])
        self.instance = new_instance()
        self.ownership = Ownership(self.instance)
        self.run_arms = []
        self.refused = None
        self.sim_lost = False
        self.on_sim_lost = p["on_sim_lost"]
        self.sim_beat = liveness.Heartbeat(p["sim_timeout"], period=liveness.CHECK_PERIOD)
        self.joint_names = C.joint_names(self.arm)
        self.traj = trajectory.from_params(declare(self, trajectory.SPECS))
        check_overrides(self)                                  # every parameter is declared by now
        self.auth = auth.from_file(p["auth_key_file"])
        self.ctrl = make_controller(
            self.arm,
            p["law"],
            p["variant"],
            self.gains,
            p["believed_base"],
            self.traj,
            self.rate,
            **law_options(p),
        )
        self.sup = Supervisor(
            self.ctrl,
            self.rate,
            p["checkpoint_file"],
            p["checkpoint_period"],
            self.get_logger(),
            p["max_law_failures"],
            p["exit_with_sim"],
        )
        self.loop = ControlLoop(
            self.ctrl,
            self.sup,
            p["peers"],
            realtime=p["mode"] == "realtime",
            period_ns=self.period_ns,
            graph_ready=self.graph_ready,
            log=self.get_logger(),
            auth=self.auth,
            torque_limit=p["torque_limit"],
        )
        watch(self, self.gain_specs, self.on_gain)      # the run-time gains: applied at the next new state
        self.msg_status = ControllerStatus(
            arm=self.arm, law=self.ctrl.law, variant=self.ctrl.variant, peers=list(p["peers"])
        )
        self.tf = tfout.TfOut(self, self.rate, p["viz_rate"])
        refused = (lambda: self.stdio.rejected) if self.stdio is not None else dict
        self.health = ControllerHealth(self.loop, self.get_fully_qualified_name().lstrip("/"), refused)
        self.diag = diagout.DiagnosticsOut(self, self.health.reports)
        self.pub_est = self.create_publisher(ArmEstimate, C.ESTIMATE, qos.STEP)
        batch = p["telemetry_batch"]
        self.tele = TelemetryOut(self, C.TELEMETRY, {C.STATUS: ControllerStatus}, batch, self.period_ns)
        state_qos = qos.NEWEST if p["mode"] == "realtime" else qos.STEP     # realtime: never a backlog
        if self.stdio is None:
            self.pub_cmd = self.create_publisher(EffortCommand, C.EFFORT_COMMAND, qos.STEP)
            self.sub_state = self.create_subscription(JointState, C.JOINT_STATES, self.on_state, state_qos)
        else:
            self.pub_cmd = self.create_publisher(Float64MultiArray, p["command_topic"], qos.STEP)
            topic = p["joint_states_topic"]
            self.sub_state = self.create_subscription(JointState, topic, self.on_standard_state, state_qos)
        self.sub_peer = [
            self.create_subscription(ArmEstimate, C.arm_topic(j, C.ESTIMATE), self.on_peer, qos.EXCHANGE)
            for j in p["peers"]
        ]
        self.sub_sensor = None
        if getattr(self.ctrl, "sensor", None) is not None:
            self.sub_sensor = self.create_subscription(
                PoseWithCovarianceStamped, C.OBJECT_POSE_MEASURED, self.on_sample, qos.STEP
            )
        if self.stdio is None:
            self.create_subscription(RunInfo, C.RUN_INFO, self.bind, qos.LATCHED)
            self.create_subscription(RunState, C.RUN_STATE, self.on_run_state, qos.LATCHED)
        else:                                   # no sim names the run: the interface's own, never held
            self.sup.run.bind(standard_io.STANDARD_RUN_ID)
            self.sup.on_run_state(standard_io.STANDARD_RUN_ID, 0, False, 0.0, 0)
            self.msg_status.run_id = standard_io.STANDARD_RUN_ID
        runtime.wall_timer(self, liveness.CHECK_PERIOD, self.check_sim)
        if not self.auth.enabled:
            self.get_logger().warning(auth.UNAUTHENTICATED_WARNING)
        if why := namespace_problem(self.get_namespace(), self.arm):
            self.get_logger().warning(why)
        self.get_logger().info(
            f"arm {self.arm}: law={self.ctrl.law} variant={self.ctrl.variant} mode={p['mode']} "
            f"peers={list(p['peers'])} believed base={self.ctrl.theta[:2].tolist()} "
            f"id={self.instance:#x}"
        )

    def declare_all(self) -> dict:
        """Every parameter, validated (node_params, the law's gains, the supervisor's, the sensor's, the
        views')."""
        p = declare(self, HEAD_SPECS)
        specs = law_specs(p["law"]) + arm_specs(p["arm"]) + standard_io.specs(p["arm"]) + auth.SPECS
        specs += SUPERVISION_SPECS + SENSOR_SPECS + tfout.SPECS
        p.update(declare(self, specs))
        standard_io.check(p)
        self.gain_specs = gain_specs(p["law"], p["variant"], "gains.", p["n_arms"])
        self.gains = gain_values(declare(self, self.gain_specs))
        return p

    def on_gain(self, name: str, value):
        """An accepted run-time gain change (coop_common.params.watch): the loop applies it at the next state."""
        self.loop.retune({name.split(".", 1)[1]: value})

    @property
    def diverged(self) -> bool:
        return self.loop.diverged

    # -- the graph around the loop ------------------------------------------------------------
    def graph_ready(self) -> bool:
        """Every subscriber and publisher this arm's step needs is matched."""
        recorded = 0 if self.stdio is not None else self.extra_subs     # standard commands: the robot takes them
        ok = self.pub_cmd.get_subscription_count() >= 1 + recorded
        ok = ok and all(pub.get_subscription_count() >= self.extra_subs for pub in self.tele.publishers())
        ok = ok and (self.sub_sensor is None or self.sub_sensor.get_publisher_count() >= 1)
        if self.ctrl.needs_peer:
            ok = ok and self.pub_est.get_subscription_count() >= len(self.sub_peer) + self.extra_subs
            ok = ok and all(s.get_publisher_count() >= 1 for s in self.sub_peer)
        return ok

    def bind(self, m: RunInfo):
        if self.refused is None:
            self.refused = layout_error(self.arm, *self.layout, list(m.arms))
            mismatch = run_mismatch(self.rate, self.mode, self.traj, m.rate, m.mode, m.initial_pose)
            self.refused = self.refused or mismatch
            if self.refused:
                self.get_logger().error(f"run {m.run_id}: {self.refused}; exiting")
                return
        if not self.sup.run.bind(m.run_id):
            self.loop.reject(
                f"run info of run {m.run_id} (bound to {self.sup.run.run_id}): another sim on this domain"
            )
            return
        self.msg_status.run_id = m.run_id
        self.run_arms = list(m.arms)

    def on_run_state(self, m: RunState):
        if not self.sup.on_run_state(m.run_id, m.step, m.hold, m.held_time, m.holds, m.finished):
            self.loop.reject(f"run state of {m.run_id}")
            return
        n = len(self.run_arms)
        if self.arm not in self.run_arms or len(m.bound_instances) != n or len(m.rebinds) != n:
            return
        i = self.run_arms.index(self.arm)
        if self.ownership.update(m.bound_instances[i], m.rebinds[i]):
            self.get_logger().error(
                f"arm {self.arm}: the sim now takes its commands from instance {self.ownership.lost_to:#x}, not "
                f"this one ({self.instance:#x}); exiting (code 5)"
            )

    def check_sim(self):
        """Liveness of the sim: one clear line when its joint states stop; exit (code 4) or wait, by
        parameter."""
        if self.sub_state.get_publisher_count() > 1:
            self.get_logger().error(
                "2+ publishers on joint_states: another sim on this domain?", throttle_duration_sec=10
            )
        topic = self.pub_cmd.topic_name
        if self.stdio is not None and self.count_publishers(topic) > 1 and not self.displaced:
            self.get_logger().error(f"{topic}: another publisher commands this arm; stopping (exit 5)")
            self.displaced = True
        if self.sim_beat.beats and self.sim_beat.check():
            action = "exiting" if self.on_sim_lost == "exit" else "waiting for it"
            self.get_logger().error(
                f"no joint state for {self.sim_beat.timeout:g} s after step {self.loop.answered}: "
                f"the sim stopped or died; {action} (on_sim_lost: {self.on_sim_lost})"
            )
            self.sim_lost = self.on_sim_lost == "exit"

    # -- inputs: each hands the loop's outputs to send() --------------------------------------
    def on_state(self, msg: JointState):
        self.sim_beat.beat()
        self.send(self.loop.on_state(M.ns_of(msg.header.stamp), msg.header.stamp, msg.position, msg.velocity))

    def on_standard_state(self, msg: JointState):
        """ros2_control: a JointState of the robot's (standard_io.JointStateIn picks, checks and steps it)."""
        self.sim_beat.beat()
        got = self.stdio.take(M.ns_of(msg.header.stamp), msg.name, msg.position, msg.velocity)
        if isinstance(got, standard_io.Refused):
            if got.first:
                self.get_logger().error(f"refused {got.why} (each kind is logged once, all are counted)")
            return
        k, q, qd = got
        self.send(self.loop.on_state(C.step_ns(k, self.period_ns), msg.header.stamp, q, qd))

    def on_peer(self, msg: ArmEstimate):
        est = Estimate(
            msg.arm,
            msg.step,
            np.asarray(msg.pose, float),
            np.asarray(msg.pose_rate, float),
            np.asarray(msg.base_estimate, float),
        )
        self.send(self.loop.on_peer(est, msg.run_id, msg.instance, msg.mac))

    def on_sample(self, msg: PoseWithCovarianceStamped):
        k = C.step_of_ns(M.ns_of(msg.header.stamp), self.period_ns)
        if k is None:
            self.loop.reject(f"object pose stamped {M.ns_of(msg.header.stamp)} ns: not on the control grid")
            return
        sample = M.planar_measurement(msg)
        self.send(self.loop.on_sample(k, *(sample or (None, None))))

    # -- outputs ------------------------------------------------------------------------------
    def send(self, outputs):
        for out in outputs:
            if isinstance(out, CommandOut) and self.stdio is not None:
                self.pub_cmd.publish(Float64MultiArray(data=[float(v) for v in out.tau]))
            elif isinstance(out, CommandOut):
                self.pub_cmd.publish(
                    M.effort_command(
                        self.joint_names, out.stamp, out.tau, self.sup.run.run_id, self.instance, self.auth
                    )
                )
            elif isinstance(out, EstimateOut):
                self.pub_est.publish(
                    M.arm_estimate(
                        self.arm, out.k, out.stamp, out.estimate, self.sup.run.run_id, self.instance, self.auth
                    )
                )
            elif isinstance(out, Answered):
                self.publish_answered(out)

    def publish_answered(self, a: Answered):
        status = M.controller_status(
            self.msg_status, a.stamp, a.k, a.peer_step, a.result, a.compute_s, self.loop.clipped
        )
        self.tele.publish(a.k, C.STATUS, status)
        self.tele.end_step()
        t = self.sup.trajectory_time(a.k)
        base = (C.PLANE, C.arm_frame(self.arm, "base_estimate"), *a.result.base, a.result.yaw)
        self.tf.send(
            a.k,
            a.stamp,
            lambda: [base],
            lambda: V.controller_marks(self.arm, a.result, self.ctrl.traj, t, self.tf.sent),
        )

    def stop_now(self) -> bool:
        unbound = self.ownership.lost_to is not None or self.displaced
        return bool(self.refused) or unbound or self.sim_lost or self.loop.diverged or self.loop.leave()

    def exit_code(self) -> int:
        if self.refused:
            return C.Exit.BAD_INPUT
        if self.ownership.lost_to is not None or self.displaced:
            return C.Exit.REFUSED
        if self.loop.diverged:
            return C.Exit.DIVERGED
        if self.sim_lost:
            return C.Exit.LOST
        return C.Exit.OK

    def report(self):
        """On shutdown: what this controller did and rejected (realtime users need the stale count)."""
        self.sup.save_last(self.loop.answered)
        sensor = getattr(self.ctrl, "sensor", None)
        extra = f"; sensor samples {self.loop.samples} ({sensor.counters()})" if sensor is not None else ""
        self.get_logger().info(f"arm {self.arm}: {self.loop.summary()}{extra}")
        self.tele.flush()                               # the last steps' status
        self.diag.publish()                             # the final counts


def main(args=None):
    node = runtime.make_node(
        ControllerNode, "coop_annr_controller: invalid parameters", args, realtime_name="controller"
    )
    if node is None:
        return C.Exit.BAD_INPUT
    return runtime.spin_node(
        node, stop_when=node.stop_now, on_stop=node.report, realtime_priority=node.realtime_priority,
        cpu_affinity=node.cpu_affinity, exit_code=node.exit_code,
    )


if __name__ == "__main__":
    sys.exit(main())
