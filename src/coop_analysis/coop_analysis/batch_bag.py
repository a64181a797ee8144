"""Write a batch run into the same bag format the recorder writes (same topics, types and schemas),
so `coop_bag summary` and `plot` work on it unchanged. Uses rclpy.serialization only (no node)."""
from __future__ import annotations

import math

import numpy as np
from rclpy.serialization import serialize_message
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from sensor_msgs.msg import JointState

from coop_msgs.msg import ArmEstimate, ControllerStatus, InternalForce, SimStatus

from .bagio import BagWriter
from .schema import full_text

TYPES = {
    "/arm1/joint_states": "sensor_msgs/msg/JointState", "/arm2/joint_states": "sensor_msgs/msg/JointState",
    "/arm1/effort_command": "sensor_msgs/msg/JointState", "/arm2/effort_command": "sensor_msgs/msg/JointState",
    "/arm1/estimate": "coop_msgs/msg/ArmEstimate", "/arm2/estimate": "coop_msgs/msg/ArmEstimate",
    "/arm1/status": "coop_msgs/msg/ControllerStatus", "/arm2/status": "coop_msgs/msg/ControllerStatus",
    "/arm1/grasp_wrench": "geometry_msgs/msg/WrenchStamped", "/arm2/grasp_wrench": "geometry_msgs/msg/WrenchStamped",
    "/object/pose": "geometry_msgs/msg/PoseStamped", "/object/internal_force": "coop_msgs/msg/InternalForce",
    "/sim/status": "coop_msgs/msg/SimStatus",
}


def write_bag(rec: dict, bag_dir: str) -> str:
    bag = BagWriter(bag_dir)
    for topic, typ in TYPES.items():
        bag.add_topic(topic, typ, full_text(typ))
    period_ns = int(round(1e9 / rec["rate_hz"]))
    try:
        for k in range(len(rec["t"])):
            ns = k * period_ns
            st = Time(sec=ns // 10**9, nanosec=ns % 10**9)
            w = lambda topic, msg: bag.write(topic, serialize_message(msg), ns)   # noqa: E731 (log time = sim time)
            for a in (1, 2):
                js = JointState(name=[f"arm{a}_joint{j}" for j in (1, 2, 3)], position=rec[f"q{a}"][k].tolist(),
                                velocity=rec[f"qd{a}"][k].tolist(), effort=np.asarray(rec[f"applied{a}"][k]).tolist())
                js.header.stamp = st
                w(f"/arm{a}/joint_states", js)
                r, e = rec[f"res{a}"][k], rec[f"est{a}"][k]
                cmd = JointState(name=list(js.name), effort=r.tau.tolist())
                cmd.header.stamp = st
                w(f"/arm{a}/effort_command", cmd)
                em = ArmEstimate(arm=a, step=k, pose=e.pose.tolist(), pose_rate=e.pose_rate.tolist(), base_estimate=e.base.tolist())
                em.header.stamp = st
                w(f"/arm{a}/estimate", em)
                sm = ControllerStatus(arm=a, step=k, peer_step=int(rec["peer_step"][k]), law=rec["law"], variant=rec["variant"],
                                      x_desired=r.x_desired.tolist(), x_estimate=r.x_estimate.tolist(), e=r.e.tolist(),
                                      e_s=r.e_s.tolist(), varsigma=r.varsigma.tolist(), s=r.s.tolist(), effort=r.tau.tolist(),
                                      nn_weight_norm=float(r.nn_weight_norm), base_estimate=[float(v) for v in r.base])
                sm.header.stamp = st
                w(f"/arm{a}/status", sm)
                wr = WrenchStamped()
                wr.header.stamp, wr.header.frame_id = st, "world"
                f = rec[f"wrench{a}"][k]
                wr.wrench.force.x, wr.wrench.force.y, wr.wrench.torque.z = float(f[0]), float(f[1]), float(f[2])
                w(f"/arm{a}/grasp_wrench", wr)
            p = PoseStamped()
            p.header.stamp, p.header.frame_id = st, "world"
            x = rec["pose"][k]
            p.pose.position.x, p.pose.position.y = float(x[0]), float(x[1])
            p.pose.orientation.z, p.pose.orientation.w = math.sin(x[2] / 2), math.cos(x[2] / 2)
            w("/object/pose", p)
            fi = rec["internal"][k]
            m = InternalForce(step=k, squeeze=float(fi[0]), shear=float(fi[1]), moment=float(fi[2]), magnitude=float(fi[3]))
            m.header.stamp, m.header.frame_id = st, "world"
            w("/object/internal_force", m)
            s = SimStatus(step=k, mode="batch", true_base_1=list(map(float, rec["true_base"][0])),
                          true_base_2=list(map(float, rec["true_base"][1])),
                          object_twist=np.concatenate((x, rec["twist"][k])).tolist())
            s.header.stamp = st
            w("/sim/status", s)
    finally:
        bag.close({"source": "coop_analysis.batch"})
    return bag.dir
