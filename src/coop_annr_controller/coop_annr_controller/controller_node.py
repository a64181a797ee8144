"""Per-arm controller node: a thin ROS shell around one control-law core.

Run one per arm, in the arm's namespace:
  ros2 run coop_annr_controller controller --ros-args -r __ns:=/arm1 --params-file <annr_arm1.yaml>

Inputs (the only ones):  joint_states (own arm), the peer's estimate (peer_estimate_topic), the
desired trajectory (a parameter). Outputs every step: effort_command (sensor_msgs/JointState,
header.stamp = the answered state's stamp), estimate (coop_msgs/ArmEstimate), status
(coop_msgs/ControllerStatus). Never reads the other arm's joints or the true object pose.

Timing (docs/architecture.md): at step k the arm publishes its estimate k, then computes its torque
with the peer estimate of step max(k-1, 0) (laws.peer_step_for, shared with the batch runner), waiting for it in
lockstep; in realtime it uses the newest peer estimate it has.
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
from sensor_msgs.msg import JointState

from coop_msgs.msg import ArmEstimate, ControllerStatus
from coop_plant_sim import spin
from coop_plant_sim.ros_params import declare

from .factory import make_controller, LAWS
from .laws import Estimate, peer_step_for, step_time

QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100)


class ControllerNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__("controller", **node_kwargs)
        self.arm = declare(self, "arm", 1, "arm index, 1 or 2")
        law = declare(self, "law", "annr", f"control law: {' | '.join(LAWS)}")
        variant = declare(self, "variant", "", "law variant: annr: working | literal; pid, erc: paper")
        gains_json = declare(self, "gains", "{}", "gain overrides as a JSON object, e.g. {\"K_P\": [8000, 8000, 3000]}")
        base = declare(self, "believed_base", (float("nan"), float("nan")),
                       "believed (nominal, inaccurate) base [x, y] (m); NaN = the paper's value for this arm")
        traj = declare(self, "trajectory", "circle", "circle | straight | hold, or a JSON object (see trajectory.py)")
        rate = declare(self, "rate", 250.0, "control rate (Hz); must match the sim")
        radius = declare(self, "object_radius", 0.2, "disc radius known to the controller (m)")
        psi = declare(self, "grasp_angle_offset", float("nan"),
                      "gripper angle minus disc angle (rad); NaN = 0 for arm 1, pi for arm 2")
        self.mode = declare(self, "mode", "lockstep", "lockstep (wait for the peer estimate) | realtime (use the newest)")
        peer_topic = declare(self, "peer_estimate_topic", "", "peer estimate topic; empty = /arm{peer}/estimate")
        self.realtime_priority = spin.declare_realtime_priority(self)
        self.extra_subs = declare(self, "extra_subscribers", 0, "extra subscribers (e.g. a recorder) to wait for before answering")
        if self.arm not in (1, 2):
            raise ValueError(f"arm must be 1 or 2, got {self.arm}")
        try:
            gains = json.loads(gains_json) if gains_json else {}
            traj_spec = json.loads(traj) if traj.strip().startswith("{") else traj
        except json.JSONDecodeError as exc:
            raise ValueError(f"gains/trajectory: invalid JSON: {exc}") from None
        believed = None if any(np.isnan(base)) else tuple(base)
        self.ctrl = make_controller(self.arm, law, variant, gains, believed, traj_spec, rate, radius=radius,
                                    psi=None if np.isnan(psi) else psi)
        self.period_ns = int(round(1e9 / rate))
        self.rate = rate
        self.peer = 3 - self.arm
        expected_ns = f"/arm{self.arm}"
        if self.get_namespace() != expected_ns:
            self.get_logger().warning(f"namespace is '{self.get_namespace()}', expected '{expected_ns}' "
                                      f"(run with -r __ns:={expected_ns})")
        self.pub_cmd = self.create_publisher(JointState, "effort_command", QOS)
        self.pub_est = self.create_publisher(ArmEstimate, "estimate", QOS)
        self.pub_status = self.create_publisher(ControllerStatus, "status", QOS)
        self.create_subscription(JointState, "joint_states", self.on_state, QOS)
        self.sub_peer = self.create_subscription(ArmEstimate, peer_topic or f"/arm{self.peer}/estimate", self.on_peer, QOS)
        self.joint_names = [f"arm{self.arm}_joint{j}" for j in (1, 2, 3)]
        self.msg_status = ControllerStatus(arm=self.arm, law=self.ctrl.law, variant=self.ctrl.variant)
        self.peer_est = {}            # step -> Estimate
        self.pending = None           # (k, stamp, q, qd, own) waiting for the peer
        self.unsent_est = None        # ArmEstimate of the pending step, until it is published
        self.last_answer = None       # (k, JointState) for idempotent re-answers
        self.rejected = 0
        self.steps = 0
        self.stale_peer = 0
        self.started = False          # graph readiness is checked before the first answer only
        self.get_logger().info(f"arm {self.arm}: law={law} variant={self.ctrl.variant} mode={self.mode} "
                               f"believed base={self.ctrl.theta[:2].tolist()}")

    def ready(self) -> bool:
        ok = self.pub_cmd.get_subscription_count() >= 1 + self.extra_subs
        ok = ok and self.pub_status.get_subscription_count() >= self.extra_subs
        if self.ctrl.needs_peer:
            ok = ok and self.pub_est.get_subscription_count() >= 1 + self.extra_subs
            ok = ok and self.sub_peer.get_publisher_count() >= 1
        return ok

    # -- inputs -------------------------------------------------------------------------------
    def on_state(self, msg: JointState):
        q = np.asarray(msg.position, float)
        qd = np.asarray(msg.velocity, float)
        if q.shape != (3,) or qd.shape != (3,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            self.rejected += 1
            self.get_logger().warning(f"rejected joint state: position {list(msg.position)}, velocity {list(msg.velocity)}",
                                      throttle_duration_sec=5.0)
            return
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        k = ns // self.period_ns
        if self.last_answer is not None and k <= self.last_answer[0]:
            if k == self.last_answer[0]:
                self.pub_cmd.publish(self.last_answer[1])     # the sim re-sent state k: answer again
            return
        self.started = self.started or self.ready()
        if not self.started:
            self.get_logger().info("waiting for the graph (sim, peer, recorder) before answering",
                                   throttle_duration_sec=2.0)
            return
        own = self.ctrl.estimate(k, q, qd)                     # Eqs. 3-4
        e = ArmEstimate()
        e.header.stamp = msg.header.stamp
        e.arm, e.step = self.arm, k
        e.pose, e.pose_rate, e.base_estimate = own.pose.tolist(), own.pose_rate.tolist(), own.base.tolist()
        self.publish_estimate()                                # realtime: never drop an unsent estimate
        self.pending, self.unsent_est = (k, msg.header.stamp, q, qd, own), e
        if k == 0 or not self.ctrl.needs_peer:
            self.publish_estimate()                            # step 0: the peer waits for this one
        self.try_answer()

    def publish_estimate(self):
        if self.unsent_est is not None:
            self.pub_est.publish(self.unsent_est)
            self.unsent_est = None

    def on_peer(self, msg: ArmEstimate):
        if msg.arm != self.peer or not (np.all(np.isfinite(msg.pose)) and np.all(np.isfinite(msg.pose_rate))):
            self.rejected += 1
            self.get_logger().warning(f"rejected peer estimate (arm {msg.arm}, step {msg.step})", throttle_duration_sec=5.0)
            return
        self.peer_est[msg.step] = Estimate(msg.arm, msg.step, np.asarray(msg.pose, float),
                                           np.asarray(msg.pose_rate, float), np.asarray(msg.base_estimate, float))
        for old in [s for s in self.peer_est if s < msg.step - 50]:
            del self.peer_est[old]
        self.try_answer()

    # -- the step -------------------------------------------------------------------------------
    def pick_peer(self, k: int):
        if not self.ctrl.needs_peer:
            return self.peer_est.get(peer_step_for(k))
        j = peer_step_for(k)
        if j in self.peer_est:
            return self.peer_est[j]
        if self.mode == "realtime":
            older = [s for s in self.peer_est if j - 40 <= s < j]
            if older:
                self.stale_peer += 1
                return self.peer_est[max(older)]
        return None

    def try_answer(self):
        if self.pending is None:
            return
        k, stamp, q, qd, own = self.pending
        peer = self.pick_peer(k)
        if peer is None and self.ctrl.needs_peer:
            self.publish_estimate()                            # never hold ours back while we wait
            return                                             # lockstep: wait for the peer's estimate
        t0 = time.perf_counter()
        try:
            res = self.ctrl.step(step_time(k, self.rate), q, qd, own, peer)
        except (ValueError, np.linalg.LinAlgError) as exc:      # never take the graph down with us
            self.pending = self.unsent_est = None
            self.rejected += 1
            self.get_logger().error(f"step {k}: control law failed ({exc}); not answering this state",
                                    throttle_duration_sec=1.0)
            return
        dt = time.perf_counter() - t0
        cmd = JointState()
        cmd.header.stamp = stamp
        cmd.name = self.joint_names
        cmd.effort = [float(v) for v in res.tau]
        self.pub_cmd.publish(cmd)                              # the sim's critical path first,
        self.publish_estimate()                                # then estimate k (the peer needs it at k+1)
        self.pending = None
        self.last_answer = (k, cmd)
        st = self.msg_status                                   # built once, refilled (rclpy converts on publish)
        st.header.stamp = stamp
        st.step = k
        st.peer_step = peer.step if peer is not None else k
        st.x_desired, st.x_estimate = res.x_desired.tolist(), res.x_estimate.tolist()
        st.e, st.e_s, st.varsigma, st.s = res.e.tolist(), res.e_s.tolist(), res.varsigma.tolist(), res.s.tolist()
        st.effort = cmd.effort
        st.nn_weight_norm = float(res.nn_weight_norm)
        st.base_estimate = [float(v) for v in res.base]
        st.compute_time = dt
        self.pub_status.publish(st)
        self.steps += 1

    def report(self):
        """On shutdown: what this controller did and what it rejected (realtime users need the stale count)."""
        self.get_logger().info(f"arm {self.arm}: answered {self.steps} steps; rejected inputs {self.rejected}; "
                               f"steps that used an older peer estimate {self.stale_peer}")


def main(args=None):
    node = spin.make_node(ControllerNode, "coop_annr_controller: invalid parameters", args)
    if node is None:
        return 2
    return spin.spin_node(node, on_stop=node.report, realtime_priority=node.realtime_priority)


if __name__ == "__main__":
    sys.exit(main())
