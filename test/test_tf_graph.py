"""TF for 3D views over the real graph (issue #16, part 1): the sim's /tf and /tf_static and the controllers'
estimated bases, recorded in the bag, composed back into the chain world -> gripper: it lands on the disc."""
import math
from collections import defaultdict

import numpy as np


def _yaw(q):
    return 2 * math.atan2(q.z, q.w)


def test_the_tf_chain_from_the_bag_lands_every_gripper_on_the_disc(tmp_path):
    from coop_analysis import graph
    from coop_analysis.bagio import read_raw
    from coop_analysis.metrics import load_bag
    from coop_analysis.schema import get_message
    from coop_common import contract as C, defaults as D
    from rclpy.serialization import deserialize_message
    bag, codes, _ = graph.run(duration=1.0, name="tf", bag_root=str(tmp_path), timeout=120, progress=False)
    assert all(c == 0 for n, c in codes.items() if n != "graph"), codes
    TF = get_message("tf2_msgs/msg/TFMessage")
    tf, static = defaultdict(dict), []
    for topic, _, _, data in read_raw(bag):
        if topic in (C.TF, C.TF_STATIC):
            for t in deserialize_message(data, TF).transforms:
                k = (t.header.stamp.sec * 10**9 + t.header.stamp.nanosec) // 4_000_000
                (static.append(t) if topic == C.TF_STATIC else tf[k].__setitem__(t.child_frame_id, t))
    assert [(s.header.frame_id, s.child_frame_id) for s in static] == [("world", "plane")]
    q = static[0].transform.rotation                         # +90 deg about x: the plane's up (y) is world z
    assert np.allclose([q.x, q.y, q.z, q.w], [math.sqrt(0.5), 0, 0, math.sqrt(0.5)])
    sim_steps = sorted(k for k, f in tf.items() if "object" in f)
    assert sim_steps == list(range(0, 251, 5))               # 50 Hz of sim time, never every step
    run = load_bag(bag)
    worst = 0.0
    for k in sim_steps[:-1]:
        f = tf[k]
        for a in (1, 2):
            x = y = ang = 0.0
            for what in ("base", "link1", "link2", "link3", "gripper"):   # plane -> ... -> gripper
                t = f[C.arm_frame(a, what)].transform
                x, y = (x + math.cos(ang) * t.translation.x - math.sin(ang) * t.translation.y,
                        y + math.sin(ang) * t.translation.x + math.cos(ang) * t.translation.y)
                ang += _yaw(t.rotation)
            o = f["object"].transform
            th = _yaw(o.rotation) + D.GRASP_ANGLE[a]
            grasp = (o.translation.x + D.OBJECT_RADIUS * math.cos(th), o.translation.y + D.OBJECT_RADIUS * math.sin(th))
            worst = max(worst, math.hypot(x - grasp[0], y - grasp[1]))
            assert np.allclose((o.translation.x, o.translation.y), run.pose[k, :2], atol=1e-12)
            est = f[C.arm_frame(a, "base_estimate")].transform.translation    # from the controllers
            assert np.allclose((est.x, est.y), run.base[a][k], atol=1e-12)
    assert worst < 1e-3                                     # the grasp springs' deflection only
