"""Plant simulator node: a thin ROS shell around coop_plant_sim.plant.Plant.

Publishes (absolute names):
  /arm{1,2}/joint_states   sensor_msgs/JointState   (stamp = k * period; effort = torque applied over the last step)
  /arm{1,2}/grasp_wrench   geometry_msgs/WrenchStamped  (wrench the grasp applies TO the disc, world frame)
  /object/pose             geometry_msgs/PoseStamped    (planar; yaw R as a quaternion about z)
  /object/internal_force   coop_msgs/InternalForce
  /sim/status              coop_msgs/SimStatus          (ground truth incl. true bases; rejection counters)
  /clock                   rosgraph_msgs/Clock          (publish_clock: true)
Subscribes:
  /arm{1,2}/effort_command sensor_msgs/JointState (effort [N m]; header.stamp = stamp of the state it answers)

Modes: lockstep (default; integrate k -> k+1 only when both commands answering step k are in) and
realtime (wall-clock steps, zero-order hold of the latest command, late/missing counters, watchdog).
"""
from __future__ import annotations

import collections
import math
import sys
import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy, DurabilityPolicy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from coop_msgs.msg import InternalForce, SimStatus

from . import spin
from .params import PlantParams, ParameterError
from .plant import Plant
from .ros_params import declare

STATE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100,
                       durability=DurabilityPolicy.VOLATILE)
REJECT_KINDS = ("non_finite", "wrong_length", "unknown_arm", "stale", "future")

ARM_DESCRIPTIONS = {
    "base": "true base position [x, y] (m); the controllers never see it",
    "lengths": "link lengths l1..l3 (m)",
    "masses": "link masses (kg)",
    "com": "centre of mass of each link from its proximal joint (m)",
    "inertias": "link inertia about its centre of mass (kg m^2)",
    "rotor_inertias": "reflected actuator (rotor) inertia per joint (kg m^2)",
    "viscous_friction": "viscous joint friction coefficients (N m s/rad)",
    "coulomb_friction": "Coulomb joint friction levels (N m)",
    "elbow": "inverse-kinematics branch: sign of q2 (-1 or +1)",
}
PLANT_DESCRIPTIONS = {
    "gravity": "gravitational acceleration along -y (m/s^2)",
    "object_mass": "disc mass (kg)",
    "object_inertia": "disc rotational inertia (kg m^2)",
    "object_radius": "disc radius (m)",
    "grasp_stiffness": "translational grasp spring stiffness (N/m)",
    "grasp_rot_stiffness": "rotational grasp spring stiffness (N m/rad)",
    "grasp_damping": "translational grasp damping (N s/m)",
    "grasp_rot_damping": "rotational grasp damping (N m s/rad)",
    "friction_smoothing": "sgn(v) is replaced by tanh(v/eps); eps (rad/s)",
    "disturbance_amplitude": "joint disturbance amplitude a in d = a sin(w t) + o (N m)",
    "disturbance_offset": "joint disturbance offset o (N m)",
    "disturbance_frequency": "joint disturbance angular frequency w (rad/s)",
    "friction_on": "apply joint friction",
    "disturbance_on": "apply the joint disturbance",
    "grasp_damping_on": "apply grasp damping",
    "substeps": "RK4 sub-steps per control period",
}


def stamp_of(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def ns_of(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class SimNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__("plant_sim", **node_kwargs)
        self.mode = declare(self, "mode", "lockstep", "lockstep | realtime")
        rate = declare(self, "rate", 250.0, "control (zero-order-hold) rate (Hz)")
        self.duration = declare(self, "duration", 15.0, "simulated time to run, then exit (s); <= 0 runs forever")
        pose0 = declare(self, "initial_pose", (0.2, 0.8, 0.0), "initial disc pose [x (m), y (m), R (rad)]")
        self.publish_clock = declare(self, "publish_clock", True, "publish /clock (sim time)")
        self.extra_subs = declare(self, "extra_subscribers", 0,
                                  "subscribers beyond the controllers (e.g. a recorder) to wait for before step 0")
        self.resend_period = declare(self, "resend_period", 0.5,
                                     "lockstep: re-publish the current state after this long without both commands (s)")
        self.watchdog_periods = declare(self, "watchdog_periods", 3, "realtime: periods without commands before the safe hold")
        self.realtime_priority = spin.declare_realtime_priority(self)
        self.hold_damping = declare(self, "hold_damping", (20.0, 20.0, 5.0), "realtime safe hold: joint damping (N m s/rad)")
        params = self._plant_params()
        if self.mode not in ("lockstep", "realtime"):
            raise ParameterError(f"mode must be 'lockstep' or 'realtime', got '{self.mode}'")
        if len(pose0) != 3:
            raise ParameterError(f"initial_pose needs 3 values, got {list(pose0)}")
        self.plant = Plant(params, tuple(pose0), rate)      # validates, raises ParameterError
        self.plant.warm_up()
        self.period_ns = int(round(1e9 / rate))
        self.n_steps = int(round(self.duration * rate)) if self.duration > 0 else -1
        self.joint_names = [[f"arm{i}_joint{j}" for j in (1, 2, 3)] for i in (1, 2)]

        self.pub_js = [self.create_publisher(JointState, f"/arm{i}/joint_states", STATE_QOS) for i in (1, 2)]
        self.pub_wr = [self.create_publisher(WrenchStamped, f"/arm{i}/grasp_wrench", STATE_QOS) for i in (1, 2)]
        self.pub_pose = self.create_publisher(PoseStamped, "/object/pose", STATE_QOS)
        self.pub_fint = self.create_publisher(InternalForce, "/object/internal_force", STATE_QOS)
        self.pub_status = self.create_publisher(SimStatus, "/sim/status", STATE_QOS)
        self.pub_clock = self.create_publisher(Clock, "/clock", 10) if self.publish_clock else None
        self.msg_js = []
        for a in (0, 1):
            js = JointState()
            js.name = self.joint_names[a]
            self.msg_js.append(js)
        self.msg_status = SimStatus()
        self.msg_status.mode = self.mode
        self.msg_status.true_base_1 = [float(v) for v in self.plant.params.arm1.base]
        self.msg_status.true_base_2 = [float(v) for v in self.plant.params.arm2.base]
        self.subs = [self.create_subscription(JointState, f"/arm{i}/effort_command",
                                              lambda m, a=i - 1: self.on_command(a, m), STATE_QOS) for i in (1, 2)]

        self.cmd = [np.zeros(3), np.zeros(3)]          # last valid command per arm (zero-order hold)
        self.cmd_step = [-1, -1]                        # step answered by that command
        self.rejected = [0, 0]
        self.reject_kinds = {}
        self.late = [0, 0]
        self.missing = [0, 0]
        self.silent = [0, 0]                            # realtime: periods since the last fresh command
        self.fresh = [False, False]
        self.hold = [False, False]
        self.last_wall = 0.0
        self.started = False
        self.done = False
        self.diverged = False
        self.last_pub_wall = time.monotonic()
        self.resends = 0
        self.wall_start = None
        self.period_s = 1.0 / rate
        self.next_deadline = None
        self.overruns = 0
        self.last_tick = None
        self.tick_gaps = collections.deque(maxlen=100_000)   # recent tick intervals (bounded for long runs)
        if self.mode == "lockstep":
            self.timer = self.create_timer(0.01, self.lockstep_tick)
        self.get_logger().info(f"plant sim: mode={self.mode} rate={rate} Hz duration={self.duration} s "
                               f"initial pose={list(pose0)} steps={self.n_steps}")

    # -- parameters -------------------------------------------------------------------------
    def _plant_params(self) -> PlantParams:
        d = PlantParams().to_dict()
        out = {}
        for arm in ("arm1", "arm2"):
            out[arm] = {k: declare(self, f"{arm}.{k}", v, f"{arm}: {ARM_DESCRIPTIONS[k]}") for k, v in d[arm].items()}
        for k, v in d.items():
            if k not in ("arm1", "arm2"):
                out[k] = declare(self, k, v, PLANT_DESCRIPTIONS[k])
        return PlantParams.from_dict(out)

    # -- graph readiness ----------------------------------------------------------------------
    def ready(self) -> bool:
        need = 1 + int(self.extra_subs)
        ok = all(p.get_subscription_count() >= need for p in self.pub_js)
        ok = ok and all(s.get_publisher_count() >= 1 for s in self.subs)
        if self.extra_subs:
            ok = ok and all(p.get_subscription_count() >= self.extra_subs
                            for p in (*self.pub_wr, self.pub_pose, self.pub_fint, self.pub_status))
        return ok

    # -- command validation (boundary) ------------------------------------------------------
    def reject(self, arm: int, kind: str, detail: str):
        self.rejected[arm] += 1
        n = self.reject_kinds.get((arm, kind), 0) + 1
        self.reject_kinds[(arm, kind)] = n
        if n == 1 or n % 1000 == 0:
            self.get_logger().warning(f"arm{arm + 1}: rejected effort command ({kind}, {n} so far): {detail}")

    def validate(self, arm: int, msg: JointState):
        """Returns (step, effort or None); None = ignore. Effort None: the stamp answers `step` but the
        content is garbage (rejected; in lockstep the arm is then held at its last valid command)."""
        ns = ns_of(msg.header.stamp)
        if ns % self.period_ns:
            self.reject(arm, "future", f"stamp {ns} ns is not on the {self.period_ns} ns step grid")
            return None
        step = ns // self.period_ns
        if step < self.plant.k and self.mode == "lockstep":
            self.reject(arm, "stale", f"answers step {step}, current step {self.plant.k}")
            return None
        if step > self.plant.k:
            self.reject(arm, "future", f"answers step {step}, current step {self.plant.k}")
            return None
        if self.mode == "realtime" and step <= self.cmd_step[arm]:
            self.reject(arm, "stale", f"answers step {step}, already have {self.cmd_step[arm]}")
            return None
        eff = np.asarray(msg.effort, float)
        if eff.shape != (3,):
            self.reject(arm, "wrong_length", f"{eff.size} efforts, expected 3")
            return step, None
        if not np.all(np.isfinite(eff)):
            self.reject(arm, "non_finite", f"effort {eff.tolist()}")
            return step, None
        if msg.name and list(msg.name) != self.joint_names[arm]:
            self.reject(arm, "unknown_arm", f"joint names {list(msg.name)}, expected {self.joint_names[arm]}")
            return step, None
        return step, eff

    def on_command(self, arm: int, msg: JointState):
        v = self.validate(arm, msg)
        if v is None or self.done:
            return
        step, eff = v
        if eff is None:
            if self.mode == "realtime":
                return                       # the zero-order hold keeps the last valid command
            if self.cmd_step[arm] == step:
                return                       # a valid answer for this step is already in
            eff = self.cmd[arm]              # lockstep: answered, but held at the last valid command
        if self.mode == "realtime" and step < self.plant.k:
            self.late[arm] += 1
        self.cmd[arm], self.cmd_step[arm], self.fresh[arm] = eff, step, True
        if self.mode == "lockstep" and self.started:
            self.try_advance()

    # -- lockstep -----------------------------------------------------------------------------
    def lockstep_tick(self):
        if self.done:
            return
        if not self.started:
            if self.ready():
                self.started = True
                self.wall_start = time.monotonic()
                self.get_logger().info("lockstep: graph ready, publishing step 0")
                self.publish_state()
            else:
                self.get_logger().info(
                    "waiting for the graph: joint_states subscribers "
                    f"{[p.get_subscription_count() for p in self.pub_js]} (need {1 + self.extra_subs}), "
                    f"command publishers {[s.get_publisher_count() for s in self.subs]} (need 1)",
                    throttle_duration_sec=2.0)
            return
        if time.monotonic() - self.last_pub_wall > self.resend_period:
            self.resends += 1
            self.get_logger().warning(f"lockstep: no commands for step {self.plant.k} yet, re-publishing its state "
                                      f"(commands seen for steps {self.cmd_step})")
            self.publish_state()

    def try_advance(self):
        k = self.plant.k
        if self.cmd_step[0] != k or self.cmd_step[1] != k or self.done:
            return
        self.advance()

    def advance(self):
        """Integrate one period with the held commands, publish the new state (both modes)."""
        self.integrate()
        if self.diverged:
            return
        self.publish_state()
        self.log_progress()
        if self.n_steps >= 0 and self.plant.k >= self.n_steps:
            self.finish()

    def log_progress(self):
        k = self.plant.k
        every = int(round(1e9 / self.period_ns))          # once per simulated second
        if k % every == 0:
            self.get_logger().info(f"progress: t = {k * self.period_ns * 1e-9:.1f} s"
                                   + (f" / {self.duration:.1f} s" if self.n_steps > 0 else ""))

    # -- realtime -------------------------------------------------------------------------------
    def poll(self) -> float:
        """Deadline scheduler (realtime): tick when due; return the time until the next deadline."""
        if self.mode != "realtime" or self.done:
            return 0.05
        now = time.monotonic()
        if self.next_deadline is None:
            self.realtime_tick()
            if self.started:
                self.next_deadline = now + self.period_s
            return 0.005
        if now >= self.next_deadline:
            self.realtime_tick()
            self.next_deadline += self.period_s
            if now - self.next_deadline > self.period_s:       # fell a whole period behind: count, re-phase
                self.overruns += 1
                self.next_deadline = now + self.period_s
        return self.next_deadline - time.monotonic()

    def realtime_tick(self):
        if self.done:
            return
        now = time.monotonic()
        if self.last_tick is not None:
            self.tick_gaps.append(now - self.last_tick)
        self.last_tick = now
        if not self.started:
            if self.ready():
                self.started = True
                self.wall_start = time.monotonic()
                self.publish_state()
            return
        for a in (0, 1):
            if self.fresh[a]:
                self.silent[a] = 0
                if self.hold[a]:
                    self.get_logger().info(f"arm{a + 1}: commands resumed, watchdog hold released")
                self.hold[a] = False
            else:
                self.missing[a] += 1
                self.silent[a] += 1
                if self.silent[a] >= self.watchdog_periods and not self.hold[a]:
                    self.hold[a] = True
                    self.get_logger().warning(f"arm{a + 1}: no commands for {self.silent[a]} periods, safe hold")
            self.fresh[a] = False
        self.advance()

    # -- shared -----------------------------------------------------------------------------------
    def integrate(self):
        taus = []
        for a in (0, 1):
            if self.hold[a]:
                _, qd = self.plant.joint_state(a + 1)
                taus.append(-np.asarray(self.hold_damping) * qd)
            else:
                taus.append(self.cmd[a])
        t0 = time.perf_counter()
        try:
            self.plant.advance(taus[0], taus[1])
        except np.linalg.LinAlgError:
            self.plant.y[:] = np.nan
        self.last_wall = time.perf_counter() - t0
        if not np.all(np.isfinite(self.plant.y)):
            self.diverged = True
            self.get_logger().error(f"plant diverged at step {self.plant.k} (t = {self.plant.t:.3f} s) under torques "
                                    f"{[np.round(t, 1).tolist() for t in taus]} N m; stopping the run")
            self.finish()

    def publish_state(self):
        self.last_pub_wall = time.monotonic()
        wall_ns = time.time_ns()
        st = stamp_of(self.plant.k * self.period_ns)
        # Joint states first, straight from the state vector: they are the controllers' critical path.
        # Their messages are built once and refilled (rclpy converts on publish).
        y = self.plant.y
        for a in (0, 1):
            js = self.msg_js[a]
            js.header.stamp = st
            js.position = y[3 * a:3 * a + 3].tolist()
            js.velocity = y[9 + 3 * a:12 + 3 * a].tolist()
            js.effort = self.plant.last_tau[a].tolist()
            self.pub_js[a].publish(js)
        # Ground truth for the record (nothing waits for it).
        out = self.plant.output()
        for a in (0, 1):
            w = WrenchStamped()
            w.header.stamp = st
            w.header.frame_id = "world"
            f = out.wrench_on_object[a]
            w.wrench.force.x, w.wrench.force.y, w.wrench.torque.z = float(f[0]), float(f[1]), float(f[2])
            self.pub_wr[a].publish(w)
        p = PoseStamped()
        p.header.stamp = st
        p.header.frame_id = "world"
        p.pose.position.x, p.pose.position.y = float(out.object_pose[0]), float(out.object_pose[1])
        p.pose.orientation.z = math.sin(out.object_pose[2] / 2)
        p.pose.orientation.w = math.cos(out.object_pose[2] / 2)
        self.pub_pose.publish(p)
        fi = InternalForce()
        fi.header.stamp = st
        fi.header.frame_id = "world"
        fi.step = self.plant.k
        fi.squeeze, fi.shear, fi.moment, fi.magnitude = (float(v) for v in out.internal)
        self.pub_fint.publish(fi)
        s = self.msg_status
        s.header.stamp = st
        s.step = self.plant.k
        s.object_twist = np.concatenate((out.object_pose, out.object_twist)).tolist()
        s.rejected_commands = list(self.rejected)
        s.late_commands = list(self.late)
        s.missing_commands = list(self.missing)
        s.watchdog_hold = list(self.hold)
        s.step_wall_time = float(self.last_wall)
        s.publish_wall_ns = wall_ns
        self.pub_status.publish(s)
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=st))

    def finish(self):
        if self.done:
            return
        self.done = True
        wall = time.monotonic() - (self.wall_start or time.monotonic())
        self.get_logger().info(
            f"done: {self.plant.k} steps in {wall:.2f} s wall ({self.plant.k / max(wall, 1e-9):.0f} steps/s); "
            f"rejected={self.rejected} late={self.late} missing={self.missing} resends={self.resends} "
            f"overruns={self.overruns}")
        if self.tick_gaps:
            g = np.asarray(self.tick_gaps) * 1e3
            self.get_logger().info(f"realtime tick interval (last {len(g)}): p50 {np.percentile(g, 50):.3f} ms, p99 {np.percentile(g, 99):.3f} ms, "
                                   f"max {g.max():.3f} ms (period {self.period_s * 1e3:.3f} ms)")


def main(args=None):
    node = spin.make_node(SimNode, "coop_plant_sim: invalid parameters", args)
    if node is None:
        return 2
    # spin_node flushes the publishers before exit, so the last states reach every reliable subscriber.
    spin.spin_node(node, stop_when=lambda: node.done, poll=node.poll, realtime_priority=node.realtime_priority)
    return 3 if node.diverged else 0


if __name__ == "__main__":
    sys.exit(main())
