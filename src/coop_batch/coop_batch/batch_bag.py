"""Write a batch run into the same bag format the recorder writes (same topics, types, schemas and
message builders as the nodes: coop_common.contract and coop_common.messages), so `coop_bag summary`
and `plot` work on it unchanged, and the 3D views (/tf, /tf_static, /markers, /armN/robot_description) the batch
runner recorded with the sim's and the controllers' own code (frames.SimView, view.controller_marks; built into
messages by coop_common.tfout, as the nodes do). Uses rclpy.serialization only (no node)."""
from __future__ import annotations

from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from coop_common import contract as C, messages as M, tfout
from coop_common.identity import new_run_id
from coop_msgs.msg import ControllerStatus, SimStatus

from coop_recorder.bagio import BagWriter
from coop_common.schema import full_text, type_hash

from .record import Record


def write_bag(rec: Record, bag_dir: str, run_id: str = "") -> str:
    """`run_id`: the id written into every message of the run (a new one if empty)."""
    run_id = run_id or new_run_id()
    bag = BagWriter(bag_dir)
    arms = rec.arms
    measured = {}
    for k, m in rec.measured:
        measured.setdefault(k, []).append(m)
    sensor = C.SENSOR_TOPIC_TYPES if measured else {}
    views = rec.views
    view_topics = C.view_topic_types(arms) if views else {}
    for topic, typ in {**C.topic_types(arms), **sensor, **view_topics}.items():
        if topic == C.CLOCK:                                                  # the batch has no /clock
            continue
        bag.add_topic(topic, typ, full_text(typ), type_hash=type_hash(typ))
    period_ns = C.period_ns(rec.rate_hz)
    names = {a: C.joint_names(a) for a in arms}
    peers = {a: sorted({j for e in rec.edges if a in e for j in e} - {a}) for a in arms}
    status = {a: ControllerStatus(run_id=run_id, arm=a, law=rec.law, variant=rec.variant, peers=peers[a])
              for a in arms}
    sim = M.true_bases(SimStatus(run_id=run_id, mode="batch"), [rec.true_base[a] for a in arms])
    try:
        bag.write(C.RUN_INFO, serialize_message(M.run_info(run_id, -1, "batch", rec.rate_hz, list(arms), "", 0, 0,
                                                          rec.pose[0], rec.duration)),
                  0)
        bag.write(C.RUN_STATE, serialize_message(M.run_state(M.stamp(0), run_id, 0, False, 0.0, 0)), 0)
        if views:                                              # latched, once: as the sim publishes them
            bag.write(C.TF_STATIC, serialize_message(tfout.world_to_plane()), 0)
            for a, text in rec.urdf.items():
                bag.write(C.robot_description(a), serialize_message(String(data=text)), 0)
        views = {v[0]: v[1:] for v in views}
        for k in range(rec.steps):
            ns = C.step_ns(k, period_ns)
            st = M.stamp(ns)
            w = lambda topic, msg: bag.write(topic, serialize_message(msg), ns)   # noqa: E731 (log time = sim time)
            for a in arms:
                tr = rec.arm[a]
                js = M.joint_state(JointState(name=names[a]), st, tr.q[k].tolist(), tr.qd[k].tolist(),
                                   tr.applied[k].tolist())
                w(C.arm_topic(a, C.JOINT_STATES), js)
                r, e = tr.results[k], tr.estimates[k]
                w(C.arm_topic(a, C.EFFORT_COMMAND), M.effort_command(names[a], st, r.tau, run_id, 0))
                w(C.arm_topic(a, C.ESTIMATE), M.arm_estimate(a, k, st, e, run_id))
                w(C.arm_topic(a, C.STATUS), M.controller_status(status[a], st, k, int(rec.peer_step[k]), r))
                w(C.arm_topic(a, C.GRASP_WRENCH), M.wrench(st, tr.wrench[k]))
            x = rec.pose[k]
            w(C.OBJECT_POSE, M.object_pose(st, x))
            w(C.OBJECT_INTERNAL_FORCE, M.internal_force(st, k, rec.internal[k], rec.internal_norm[k], rec.pairs,
                                                        rec.pair_squeeze[k]))
            w(C.SIM_STATUS, M.sim_status(sim, st, k, x, rec.twist[k]))
            if k in views:                                     # the sim's view, then each controller's
                frames, marks, per_arm = views[k]
                w(C.TF, TFMessage(transforms=[tfout.planar(st, *f) for f in frames]))
                w(C.MARKERS, tfout.marker_array(st, marks)[0])
                for a, (frame, cmarks) in per_arm.items():
                    w(C.TF, TFMessage(transforms=[tfout.planar(st, *frame)]))
                    w(C.MARKERS, tfout.marker_array(st, cmarks)[0])
            for m in measured.get(k, []):                       # the object tracker's, delivered at step k
                w(C.OBJECT_POSE_MEASURED, M.pose_measured(M.stamp(C.step_ns(m.step, period_ns)), m.pose, m.covariance,
                                                           m.available))
        last = rec.steps - 1                                # the batch run is over: as the sim's last run state
        end_ns = C.step_ns(max(last, 0), period_ns)
        bag.write(C.RUN_STATE, serialize_message(M.run_state(M.stamp(end_ns), run_id, max(last, 0), False, 0.0, 0,
                                                              True)), end_ns)
    finally:
        bag.close({"source": "coop_batch.batch"})
    return bag.dir
