"""3D views over the real graph: the sim's /tf and /tf_static and the controllers' estimated bases,
recorded in the bag, composed back into the chain world -> gripper: it lands on the disc; the markers and the
latched URDFs in the same bag."""
import math
from collections import defaultdict

import numpy as np
import pytest

from coop_common import contract as C, defaults as D


@pytest.fixture(scope="module")
def view_bag(tmp_path_factory):
    from coop_bringup import graph
    bag, codes, _ = graph.run(duration=1.0, name="tf", bag_root=str(tmp_path_factory.mktemp("tf")), timeout=120,
                              progress=False)
    assert all(c == 0 for n, c in codes.items() if n != "graph"), codes
    return bag


def _messages(bag, topic, typ):
    from coop_recorder.bagio import read_raw
    from coop_common.schema import get_message
    from rclpy.serialization import deserialize_message
    cls = get_message(typ)
    return [deserialize_message(data, cls) for t, _, _, data in read_raw(bag) if t == topic]


def test_the_tf_chain_from_the_bag_lands_every_gripper_on_the_disc(view_bag):
    from coop_analysis.metrics import load_bag
    from coop_analysis.tfcheck import chain_residuals, tf_by_step
    tf, static = tf_by_step(view_bag)
    assert [(s.header.frame_id, s.child_frame_id) for s in static] == [("world", "plane")]
    q = static[0].transform.rotation                         # +90 deg about x: the plane's up (y) is world z
    assert np.allclose([q.x, q.y, q.z, q.w], [math.sqrt(0.5), 0, 0, math.sqrt(0.5)])
    sim_steps = sorted(k for k, f in tf.items() if "object" in f)
    assert sim_steps == list(range(0, 251, 5))               # 50 Hz of sim time, never every step
    run = load_bag(view_bag)
    for k in sim_steps[:-1]:
        f = tf[k]
        o = f["object"].transform
        assert np.allclose((o.translation.x, o.translation.y), run.pose[k, :2], atol=1e-12)
        for a in (1, 2):
            est = f[C.arm_frame(a, "base_estimate")].transform.translation    # from the controllers
            assert np.allclose((est.x, est.y), run.base[a][k], atol=1e-12)
    worst = chain_residuals(tf, (1, 2))                      # plane -> armN_base -> ... -> armN_gripper
    assert 0 < max(worst.values()) < 1e-3, worst             # the grasp springs' deflection only


def test_the_bag_has_the_markers_and_each_arms_urdf(view_bag):
    """/markers: the disc (object frame), the trail on the recorded true poses, internal-force arrows at the grasps
    that sum to zero (null space), each arm's estimated object pose = its recorded status, the desired path on the
    paper's circle; /armN/robot_description: the URDF the plant's parameters give."""
    from coop_analysis.metrics import load_bag
    from coop_plant_sim.frames import urdf
    from coop_plant_sim.params import PlantParams
    run = load_bag(view_bag)
    step = lambda h: (h.stamp.sec * 10**9 + h.stamp.nanosec) // 4_000_000       # noqa: E731
    status = {(a, m.step): m for a in (1, 2)
              for m in _messages(view_bag, f"/arm{a}/status", "coop_msgs/msg/ControllerStatus")}
    seen = defaultdict(int)
    for arr in _messages(view_bag, C.MARKERS, "visualization_msgs/msg/MarkerArray"):
        marks = {(m.ns, m.id): m for m in arr.markers}
        k = step(arr.markers[0].header)
        if ("internal_force", 0) in marks:                              # from the sim
            if ("disc", 0) in marks:                                     # every 10th view: the disc and the trail
                assert marks["disc", 0].header.frame_id == C.OBJECT_FRAME and k % 50 == 0
                tip = marks["trail", 0].points[-1]
                assert np.allclose((tip.x, tip.y), run.pose[k, :2], atol=1e-12)
                seen["trail"] += 1
            segs = marks["internal_force", 0].points              # per grasp: the shaft, then two head strokes
            arrows = [(segs[6 * i], segs[6 * i + 1]) for i in range(2)]
            total = sum(np.array([p[1].x - p[0].x, p[1].y - p[0].y]) for p in arrows)
            assert np.abs(total).max() < 1e-9
            for a, (p0, _) in zip((1, 2), arrows):                       # at the grasp point on the rim
                th = run.pose[k, 2] + D.GRASP_ANGLE[a]
                rim = run.pose[k, :2] + D.OBJECT_RADIUS * np.array([math.cos(th), math.sin(th)])
                assert np.hypot(p0.x - rim[0], p0.y - rim[1]) < 1e-9
            seen["sim"] += 1
        for a in (1, 2):
            if ("estimate", a) in marks:                                 # from controller a
                m = marks["estimate", a]
                assert m.header.frame_id == C.PLANE_FRAME
                assert np.allclose((m.pose.position.x, m.pose.position.y), status[a, k].x_estimate[:2], atol=1e-12)
                seen[a] += 1
        if ("desired_path", 0) in marks:
            pts = np.array([(p.x, p.y) for p in marks["desired_path", 0].points])
            assert len(pts) > 100 and np.allclose(np.hypot(pts[:, 0], pts[:, 1] - 0.8), 0.2, atol=1e-12)
            seen["path"] += 1
    assert seen["sim"] == seen[1] == seen[2] == 51 and seen["path"] == 2 * 2   # 50 Hz; the path every 50th view
    assert seen["trail"] == 6                                                    # views 0, 10, .., 50
    for a, arm in PlantParams().arms:
        texts = [m.data for m in _messages(view_bag, C.robot_description(a), "std_msgs/msg/String")]
        assert texts == [urdf(a, arm)]


def test_a_batch_bag_has_the_graphs_3d_views(view_bag, tmp_path):
    """The batch runner records the same views with the nodes' own code (frames.SimView, view.controller_marks,
    tfout): its bag's /tf, /markers, /tf_static and URDFs equal the lockstep graph's, frame for frame and marker for
    marker (lockstep DDS = batch to round-off)."""
    from coop_batch.batch import Scenario, run
    from coop_batch.batch_bag import write_bag
    _, _, rec = run(Scenario(duration=1.0))
    batch_bag = write_bag(rec, str(tmp_path / "batch"))

    def views(bag):
        t = lambda h: h.stamp.sec * 10**9 + h.stamp.nanosec                     # noqa: E731
        tf = {(t(x.header), x.child_frame_id): (x.transform.translation.x, x.transform.translation.y,
                                                 x.transform.rotation.z, x.transform.rotation.w)
              for m in _messages(bag, C.TF, "tf2_msgs/msg/TFMessage") for x in m.transforms}
        marks = {(t(mk.header), mk.ns, mk.id): (mk.header.frame_id, mk.type, mk.pose.position.x, mk.pose.position.y,
                                                mk.pose.orientation.z, *[v for p in mk.points for v in (p.x, p.y)])
                 for m in _messages(bag, C.MARKERS, "visualization_msgs/msg/MarkerArray") for mk in m.markers}
        latched = [m.transforms[0].child_frame_id for m in _messages(bag, C.TF_STATIC, "tf2_msgs/msg/TFMessage")] + [
            m.data for a in (1, 2) for m in _messages(bag, C.robot_description(a), "std_msgs/msg/String")]
        return tf, marks, latched

    (tf_g, mk_g, lat_g), (tf_b, mk_b, lat_b) = views(view_bag), views(batch_bag)
    last = 250 * 4_000_000                      # the graph also publishes (and answers) the final state 250; a batch
    tf_g, mk_g = ({k: v for k, v in d.items() if k[0] < last} for d in (tf_g, mk_g))   # bag ends at step 249
    assert lat_b == lat_g and len(lat_g) == 3
    assert sorted(tf_b) == sorted(tf_g) and len(tf_g) == 50 * 13          # 50 views x (11 sim + 2 estimated bases)
    assert sorted(mk_b) == sorted(mk_g) and len(mk_g) == 50 * 3 + 5 * 2 + 1   # forces, 2 estimates; 5 x disc, trail;
    #                                                                          the path
    for key, v in tf_g.items():
        assert np.allclose(tf_b[key], v, rtol=0, atol=1e-9), key
    for key, v in mk_g.items():
        assert v[:2] == mk_b[key][:2] and len(v) == len(mk_b[key]), key
        assert np.allclose(mk_b[key][2:], v[2:], rtol=0, atol=1e-9), key
