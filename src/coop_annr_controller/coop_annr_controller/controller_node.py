"""Per-arm controller node: a thin ROS shell around one control-law core and the peer exchange. Run one per arm,
in its namespace: ros2 run coop_annr_controller controller --ros-args -r __ns:=/arm1 --params-file ..

Inputs (the only ones): own joint_states, the peers' estimates (/arm<peer>/estimate), the trajectory, the run's
identity and state (/sim/run, /sim/run_state, latched), opt-in the measured object pose (sensor_input.py). Outputs
every step: effort_command (stamp = the answered state's, run id, instance id), estimate, status.
"""
from __future__ import annotations

import collections
import sys
import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
from sensor_msgs.msg import JointState

from coop_common import contract as C, flow, liveness, messages as M, runtime, tfout, view as V
from coop_common.exchange import PeerExchange
from coop_common.identity import new_instance
from coop_common.params import declare
from coop_msgs.msg import ArmEstimate, ControllerStatus, EffortCommand, RunInfo, RunState

from . import trajectory
from .factory import gain_specs, make_controller
from .laws import Estimate
from .node_params import HEAD_SPECS, arm_specs, gain_values, law_options, layout_error, namespace_problem
from .sensor_input import SPECS as SENSOR_SPECS, SensorInput
from .supervision import SPECS as SUPERVISION_SPECS, Supervisor

QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=flow.WRITER_DEPTH)


class ControllerNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__("controller", **node_kwargs)
        p = declare(self, HEAD_SPECS)
        p.update(declare(self, arm_specs(p["arm"]) + SUPERVISION_SPECS + SENSOR_SPECS + tfout.SPECS))
        gains = gain_values(declare(self, gain_specs(p["law"], p["variant"], "gains.", p["n_arms"])))
        self.arm, self.mode, self.rate, self.period_ns = p["arm"], p["mode"], p["rate"], C.period_ns(p["rate"])
        self.realtime_priority, self.extra_subs = p["realtime_priority"], p["extra_subscribers"]
        self.ctrl = make_controller(self.arm, p["law"], p["variant"], gains, p["believed_base"], trajectory.from_params(
            declare(self, trajectory.SPECS)), self.rate, **law_options(p))
        self.layout, self.instance, self.refused = (p["peers"], p["n_arms"]), new_instance(), None
        self.sup = Supervisor(self.ctrl, self.rate, p["checkpoint_file"], p["checkpoint_period"], self.get_logger(),
                              p["max_law_failures"], p["exit_with_sim"])
        self.exchange = PeerExchange(p["peers"], realtime=self.mode == "realtime")
        self.sensor = SensorInput.attach(self, self.ctrl, self.period_ns, QOS, self.on_state)   # None: no sensor
        self.tf = tfout.TfOut(self, self.rate, p["viz_rate"])      # armN_base_estimate for 3D views
        if why := namespace_problem(self.get_namespace(), self.arm):
            self.get_logger().warning(why)
        self.pub_cmd = self.create_publisher(EffortCommand, C.EFFORT_COMMAND, QOS)
        self.pub_est = self.create_publisher(ArmEstimate, C.ESTIMATE, QOS)
        self.pub_status = self.create_publisher(ControllerStatus, C.STATUS, QOS)
        self.sub_state = self.create_subscription(JointState, C.JOINT_STATES, self.on_state, QOS)
        self.create_subscription(RunInfo, C.RUN_INFO, self.bind, runtime.LATCHED_QOS)
        self.create_subscription(RunState, C.RUN_STATE, lambda m: self.sup.on_run_state(
            m.run_id, m.step, m.hold, m.held_time, m.holds, m.finished) or self.reject(f"run state of {m.run_id}"),
            runtime.LATCHED_QOS)
        self.sub_peer = [self.create_subscription(ArmEstimate, C.arm_topic(j, C.ESTIMATE), self.on_peer, QOS)
                         for j in p["peers"]]
        self.joint_names, self.msg_status = C.joint_names(self.arm), ControllerStatus(
            arm=self.arm, law=self.ctrl.law, variant=self.ctrl.variant, peers=list(p["peers"]))
        self.pending = self.unsent_est = None   # (k, stamp, q, qd, own) waiting for the peer; its ArmEstimate until sent
        self.sent_est = collections.deque(maxlen=2)   # the last two published (k-1, k): a restarted peer needs them
        self.last_answer, self.rejected, self.steps = None, 0, 0   # (k, command) for idempotent re-answers
        self.started = self.diverged = False          # graph readiness is checked before the first answer only
        self.sim_beat, self.on_sim_lost, self.sim_lost = liveness.Heartbeat(p["sim_timeout"]), p["on_sim_lost"], False
        runtime.wall_timer(self, 0.5, self.check_sim)
        self.get_logger().info(f"arm {self.arm}: law={self.ctrl.law} variant={self.ctrl.variant} mode={self.mode} peers="
                               f"{list(p['peers'])} believed base={self.ctrl.theta[:2].tolist()} id={self.instance:#x}")

    def bind(self, m: RunInfo):
        if self.refused is None and (why := layout_error(self.arm, *self.layout, list(m.arms))):
            self.refused = why                             # a controller that is not part of this layout: exit 2
            return self.get_logger().error(f"run {m.run_id}: {why}; exiting")
        if not self.sup.run.bind(m.run_id):
            return self.reject(f"run info of run {m.run_id} (bound to {self.sup.run.run_id}): another sim on this domain")
        self.msg_status.run_id = m.run_id

    def ready(self, k: int) -> bool:       # joining after step 0 (a restart): the hold must be known first
        ok = self.sup.run.bound and (k == 0 or self.sup.state_known)
        ok = ok and self.pub_cmd.get_subscription_count() >= 1 + self.extra_subs
        ok = ok and self.pub_status.get_subscription_count() >= self.extra_subs and (not self.sensor or self.sensor.ready())
        if self.ctrl.needs_peer:
            ok = ok and self.pub_est.get_subscription_count() >= len(self.sub_peer) + self.extra_subs
            ok = ok and all(s.get_publisher_count() >= 1 for s in self.sub_peer)
        return ok

    def check_sim(self):
        """Liveness of the sim: one clear line when its joint states stop; exit (code 4) or wait, by parameter."""
        if self.sub_state.get_publisher_count() > 1:
            self.get_logger().error("2+ publishers on joint_states: another sim on this domain?", throttle_duration_sec=10)
        if self.sim_beat.beats and self.sim_beat.check():
            last = self.last_answer[0] if self.last_answer else None
            self.get_logger().error(f"no joint state for {self.sim_beat.timeout:g} s after step {last}: the sim stopped "
                                    f"or died; {'exiting' if self.on_sim_lost == 'exit' else 'waiting for it'} "
                                    f"(on_sim_lost: {self.on_sim_lost})")
            self.sim_lost = self.on_sim_lost == "exit"

    def reject(self, what: str):
        self.rejected += 1
        self.get_logger().warning(f"rejected {what}", throttle_duration_sec=5.0)

    # -- inputs -------------------------------------------------------------------------------
    def on_state(self, msg: JointState):
        self.sim_beat.beat()
        q, qd = np.asarray(msg.position, float), np.asarray(msg.velocity, float)
        if q.shape != (3,) or qd.shape != (3,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return self.reject(f"joint state: position {list(msg.position)}, velocity {list(msg.velocity)}")
        k = C.step_of_ns(M.ns_of(msg.header.stamp), self.period_ns)
        if k is None:
            return self.reject(f"joint state stamped {M.ns_of(msg.header.stamp)} ns: not on this controller's "
                               f"{self.period_ns} ns grid (is the sim's rate {self.rate} Hz too?)")
        again = self.pending is not None and self.pending[0] == k or self.last_answer and k == self.last_answer[0]
        if again or self.last_answer is not None and k < self.last_answer[0]:
            if again and self.last_answer and k == self.last_answer[0]:   # the sim re-sent state k: answer again if
                self.pub_cmd.publish(self.last_answer[1])     # we did, and (also while waiting for the peer) re-send our
            for e in self.sent_est if again else ():          # last estimates for a peer that (re)started
                self.pub_est.publish(e)
            return
        self.started = self.started or self.ready(k)
        if not self.started:
            return self.get_logger().info("waiting for the graph (run id+state, peer, recorder)", throttle_duration_sec=2)
        if self.sensor and self.sensor.blocks(k, self.mode == "lockstep", msg):
            return                                             # lockstep: a sample due by step k is not in yet
        if self.steps == 0 and self.pending is None and self.sup.resumed_from is None:
            self.sup.resume()                                  # a restart in the same run: the law's last state
        own = self.ctrl.estimate(k, q, qd)                     # Eqs. 3-4
        self.publish_estimate()                                # realtime: never drop an unsent estimate
        self.pending = (k, msg.header.stamp, q, qd, own)
        self.unsent_est = M.arm_estimate(self.arm, k, msg.header.stamp, own, self.sup.run.run_id, self.instance)
        if k == 0 or not self.ctrl.needs_peer:
            self.publish_estimate()                            # step 0: the peer waits for this one
        self.try_answer()

    def publish_estimate(self):
        if self.unsent_est is not None:
            self.pub_est.publish(self.unsent_est)
            self.sent_est.append(self.unsent_est)
            self.unsent_est = None

    def on_peer(self, msg: ArmEstimate):
        if not self.exchange.accepts(msg.arm) or not (np.all(np.isfinite(msg.pose)) and np.all(np.isfinite(msg.pose_rate))):
            return self.reject(f"peer estimate (arm {msg.arm}, step {msg.step})")
        if not self.sup.run.accept(msg.run_id):
            return self.reject(f"peer estimate of run {msg.run_id} (bound to {self.sup.run.run_id})")
        if not self.exchange.put(Estimate(msg.arm, msg.step, np.asarray(msg.pose, float), np.asarray(msg.pose_rate, float),
                                          np.asarray(msg.base_estimate, float)), msg.instance):
            return self.reject(f"estimate of arm {msg.arm} from instance {msg.instance:#x}: not the peer bound to")
        self.try_answer()

    # -- the step -------------------------------------------------------------------------------
    def try_answer(self):
        if self.pending is None:
            return
        k, stamp, q, qd, own = self.pending
        peers = self.exchange.pick(k)                          # {peer: estimate}: the law takes them all (D7)
        if peers is None and self.ctrl.needs_peer:
            self.publish_estimate()                            # never hold ours back while we wait
            return                                             # lockstep: wait for the peer's estimate
        t0 = time.perf_counter()
        try:
            res = self.sup.step(k, lambda: self.ctrl.step(self.sup.trajectory_time(k), q, qd, own, peers))  # checked
        except (ValueError, np.linalg.LinAlgError) as exc:      # never send garbage, never crash the graph
            self.pending = self.unsent_est = None
            self.diverged = self.sup.law_failed(k, exc)
            return
        dt = time.perf_counter() - t0
        cmd = M.effort_command(self.joint_names, stamp, res.tau, self.sup.run.run_id, self.instance)
        self.pub_cmd.publish(cmd)                              # the sim's critical path first,
        self.publish_estimate()                                # then estimate k (the peer needs it at k+1)
        self.pending, self.last_answer, self.steps = None, (k, cmd), self.steps + 1
        self.pub_status.publish(M.controller_status(self.msg_status, stamp, k, min(e.step for e in (peers or {
            k: own}).values()), res, dt))
        self.tf.send(k, stamp, lambda: [(C.PLANE, C.arm_frame(self.arm, "base_estimate"), *res.base, res.yaw)],
                     lambda: V.controller_marks(self.arm, res, self.ctrl.traj, self.sup.trajectory_time(k), self.tf.sent))

    def report(self):
        """On shutdown: what this controller did and what it rejected (realtime users need the stale count)."""
        self.sup.save_last(self.last_answer[0] if self.last_answer else None)
        self.get_logger().info(f"arm {self.arm}: answered {self.steps} steps; rejected inputs {self.rejected} (of other "
                               f"runs {self.sup.run.rejected}); steps that used an older peer estimate {self.exchange.stale}"
                               f"; steps a restarted peer skipped {self.exchange.skipped}; holds seen {self.sup.holds}"
                               + (self.sensor.summary() if self.sensor else ""))


def main(args=None):
    node = runtime.make_node(ControllerNode, "coop_annr_controller: invalid parameters", args)
    if node is None:
        return 2
    runtime.spin_node(node, stop_when=lambda: node.refused or node.sim_lost or node.diverged or node.sup.leave(
        node.last_answer[0] if node.last_answer else None), on_stop=node.report,
                      realtime_priority=node.realtime_priority)
    return 2 if node.refused else 3 if node.diverged else 4 if node.sim_lost else 0


if __name__ == "__main__":
    sys.exit(main())
