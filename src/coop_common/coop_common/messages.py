"""Message builders shared by the nodes and the batch bag writer, so a bag written by the batch runner
and one recorded from the DDS graph hold the same messages, field for field."""
from __future__ import annotations

import math

import numpy as np

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from coop_msgs.msg import (ArmEstimate, ControllerStatus, EffortCommand, InternalForce, RecorderProgress, RunInfo,
                           RunProgress, RunState, SimStatus)

from .contract import PLANE_FRAME, join_ns, split_ns


def stamp(ns: int) -> Time:
    sec, nanosec = split_ns(ns)
    return Time(sec=sec, nanosec=nanosec)


def ns_of(t: Time) -> int:
    return join_ns(t.sec, t.nanosec)


def joint_state(msg: JointState, st: Time, position, velocity, effort) -> JointState:
    """Refill a JointState (built once with its names; rclpy converts on publish)."""
    msg.header.stamp = st
    msg.position = list(position)
    msg.velocity = list(velocity)
    msg.effort = list(effort)
    return msg


def effort_command(names, st: Time, tau, run_id: str, instance: int, auth=None) -> EffortCommand:
    """The command answering the state stamped `st` (the stamp names the step, docs/architecture.md), from
    controller `instance` of run `run_id` (coop_common.identity), signed by `auth` (coop_common.auth)."""
    effort = [float(v) for v in tau]
    cmd = EffortCommand(run_id=run_id, instance=int(instance), name=list(names), effort=effort)
    cmd.header.stamp = st
    if auth is not None and auth.enabled:
        cmd.mac = auth.command_mac(run_id, int(instance), ns_of(st), cmd.name, effort)
    return cmd


def arm_estimate(arm: int, step: int, st: Time, est, run_id: str, instance: int = 0, auth=None) -> ArmEstimate:
    """`est`: pose, pose_rate, base (coop_annr_controller.laws.Estimate), signed by `auth` (coop_common.auth)."""
    m = ArmEstimate(run_id=run_id, instance=int(instance), arm=arm, step=step, pose=est.pose.tolist(),
                    pose_rate=est.pose_rate.tolist(), base_estimate=est.base.tolist())
    m.header.stamp = st
    m.header.frame_id = PLANE_FRAME
    if auth is not None and auth.enabled:
        m.mac = auth.estimate_mac(run_id, int(instance), arm, step, m.pose, m.pose_rate, m.base_estimate)
    return m


def controller_status(msg: ControllerStatus, st: Time, step: int, peer_step: int, res, compute_time: float = 0.0,
                      clipped: int = 0):
    """Refill a ControllerStatus from a law's StepResult `res`."""
    msg.header.stamp = st
    msg.header.frame_id = PLANE_FRAME
    msg.step = step
    msg.peer_step = peer_step
    msg.x_desired, msg.x_estimate = res.x_desired.tolist(), res.x_estimate.tolist()
    msg.e, msg.e_s, msg.varsigma, msg.s = res.e.tolist(), res.e_s.tolist(), res.varsigma.tolist(), res.s.tolist()
    msg.effort = [float(v) for v in res.tau]
    msg.nn_weight_norm = float(res.nn_weight_norm)
    msg.base_estimate = [float(v) for v in res.base]
    msg.yaw_estimate = float(res.yaw)
    msg.compute_time = float(compute_time)
    msg.clipped_commands = int(clipped)
    return msg


def wrench(st: Time, f) -> WrenchStamped:
    """Planar wrench [f_x, f_y, m_z] in the plane frame (x right, y up)."""
    w = WrenchStamped()
    w.header.stamp, w.header.frame_id = st, PLANE_FRAME
    w.wrench.force.x, w.wrench.force.y, w.wrench.torque.z = float(f[0]), float(f[1]), float(f[2])
    return w


def object_pose(st: Time, x) -> PoseStamped:
    """Planar pose [x, y, R] as a PoseStamped (yaw R as a quaternion about z)."""
    p = PoseStamped()
    p.header.stamp, p.header.frame_id = st, PLANE_FRAME
    p.pose.position.x, p.pose.position.y = float(x[0]), float(x[1])
    p.pose.orientation.z, p.pose.orientation.w = math.sin(x[2] / 2), math.cos(x[2] / 2)
    return p


def pose_measured(st: Time, pose, covariance, available: bool = True) -> PoseWithCovarianceStamped:
    """A planar pose measurement [x, y, R] with its 3 x 3 covariance (x, y, R) as a PoseWithCovarianceStamped
    (6 x 6 row-major over x, y, z, roll, pitch, yaw; the unmeasured z, roll, pitch get 1e6). A sample the sensor
    lost (`available` False) goes out as a "no data" marker: NaN pose, covariance[0] = -1 (the sensor_msgs
    convention for a missing quantity), so a lockstep consumer knows not to wait for it."""
    out = PoseWithCovarianceStamped()
    if not available:
        out.header.stamp, out.header.frame_id = st, PLANE_FRAME
        p = out.pose.pose
        p.position.x = p.position.y = p.orientation.z = p.orientation.w = math.nan
        out.pose.covariance = [-1.0] + [0.0] * 35
        return out
    out.header.stamp, out.header.frame_id = st, PLANE_FRAME
    p = out.pose.pose
    p.position.x, p.position.y = float(pose[0]), float(pose[1])
    p.orientation.z, p.orientation.w = math.sin(pose[2] / 2), math.cos(pose[2] / 2)
    cov = [0.0] * 36
    idx = (0, 1, 5)
    for i in range(3):
        for j in range(3):
            cov[6 * idx[i] + idx[j]] = float(covariance[i][j])
    cov[14] = cov[21] = cov[28] = 1e6
    out.pose.covariance = cov
    return out


def planar_measurement(msg: PoseWithCovarianceStamped):
    """`pose_measured`'s inverse: (pose [x, y, R], 3 x 3 covariance) or None for a "no data" marker."""
    if msg.pose.covariance[0] == -1.0:
        return None
    p, c = msg.pose.pose, msg.pose.covariance
    pose = np.array([p.position.x, p.position.y, 2.0 * math.atan2(p.orientation.z, p.orientation.w)])
    idx = (0, 1, 5)
    return pose, np.array([[c[6 * i + j] for j in idx] for i in idx])


def internal_force(st: Time, step: int, fi, norm=0.0, pairs=(), squeeze=()) -> InternalForce:
    """`fi`: [squeeze, shear, moment, magnitude]; `norm`, `pairs` (arm ids) and `squeeze`: the N-grasp part (P10)."""
    m = InternalForce(step=step, squeeze=float(fi[0]), shear=float(fi[1]), moment=float(fi[2]), magnitude=float(fi[3]),
                      null_space_norm=float(norm), pair_first=[int(i) for i, _ in pairs],
                      pair_second=[int(j) for _, j in pairs], pair_squeeze=[float(v) for v in squeeze])
    m.header.stamp, m.header.frame_id = st, PLANE_FRAME
    return m


def true_bases(msg: SimStatus, bases) -> SimStatus:
    """Set the true bases of every arm (arm order) once: true_bases = [x_1, y_1, x_2, y_2, ..]."""
    msg.true_bases = [float(v) for b in bases for v in b]
    return msg


def sim_status(msg: SimStatus, st: Time, step: int, pose, twist, counters=None, step_wall_time=0.0, wall_ns=0):
    """Refill a SimStatus (mode and true bases are set once by the caller). `counters`: a dict with
    rejected, late, missing, saturated (lists per arm) and hold (bools per arm), or None for the batch runner."""
    msg.header.stamp = st
    msg.step = step
    msg.object_twist = [float(v) for v in pose] + [float(v) for v in twist]
    if counters is not None:
        msg.rejected_commands = list(counters["rejected"])
        msg.late_commands = list(counters["late"])
        msg.missing_commands = list(counters["missing"])
        msg.watchdog_hold = list(counters["hold"])
        msg.saturated_commands = list(counters["saturated"])
    msg.step_wall_time = float(step_wall_time)
    msg.publish_wall_ns = int(wall_ns)
    return msg


def run_info(run_id: str, domain_id: int, mode: str, rate: float, arms, host: str, pid: int,
             wall_ns: int, initial_pose, duration: float = 0.0, authenticated: bool = False) -> RunInfo:
    return RunInfo(run_id=run_id, domain_id=int(domain_id), mode=mode, rate=float(rate), arms=[int(a) for a in arms],
                   host=host, pid=int(pid), start_wall_ns=int(wall_ns), duration=float(max(duration, 0.0)),
                   initial_pose=[float(v) for v in initial_pose], authenticated=bool(authenticated))


def run_state(st: Time, run_id: str, step: int, hold: bool, held_time: float, holds: int,
              finished: bool = False, bound=(), rebinds=()) -> RunState:
    m = RunState(run_id=run_id, step=int(step), hold=bool(hold), held_time=float(held_time), holds=int(holds),
                 finished=bool(finished), bound_instances=[int(b or 0) for b in bound],
                 rebinds=[int(r) for r in rebinds])
    m.header.stamp = st
    return m


def run_progress(st: Time, run_id: str, step: int, steps: int, held_time: float, finished: bool) -> RunProgress:
    m = RunProgress(run_id=run_id, step=int(step), steps=max(0, int(steps)), held_time=float(held_time),
                    finished=bool(finished))
    m.header.stamp = st
    return m


def recorder_progress(st: Time, run_id: str, step: int, received: int) -> RecorderProgress:
    m = RecorderProgress(run_id=run_id, step=int(step), received=int(received))
    m.header.stamp = st
    return m


def clock(st: Time) -> Clock:
    return Clock(clock=st)
