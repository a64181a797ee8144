"""Transport floor: the lockstep message pattern of the graph with no physics and no control law.

A hub (the sim's role) publishes a JointState per arm and waits for both answers; two echo nodes
(the controllers' role) answer each state with a JointState, optionally after exchanging an estimate
(coop_msgs/ArmEstimate) with the peer exactly as the controllers do (estimate k-1 is needed to answer
k). An optional sink (the recorder's role) subscribes, raw, to every topic. The executor comes from
coop_plant_sim.spin, the QoS is the graph's, so the only thing missing is the work.

  python bench/floor.py run --steps 3000 [--exchange] [--sink]     # starts the processes, prints JSON

The numbers say how fast the graph could step if its own Python work cost nothing.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

QOS_DEPTH = 100


def _qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
    return QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=QOS_DEPTH)


def hub(steps: int, sink: bool) -> int:
    import rclpy
    from sensor_msgs.msg import JointState
    from coop_plant_sim import spin
    spin.init()
    node = rclpy.create_node("floor_hub")
    pubs = [node.create_publisher(JointState, f"/floor/arm{i}/joint_states", _qos()) for i in (1, 2)]
    got = [-1, -1]
    state = {"k": 0, "t0": None, "t1": None}

    def publish(k):
        for a in (0, 1):
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = k // 250, (k % 250) * 4_000_000
            m.position = [0.1, 0.2, 0.3]
            m.velocity = [0.0, 0.0, 0.0]
            m.effort = [0.0, 0.0, 0.0]
            pubs[a].publish(m)

    def on_cmd(a, m):
        k = m.header.stamp.sec * 250 + m.header.stamp.nanosec // 4_000_000
        got[a] = k
        if got[0] == got[1] == state["k"]:
            state["k"] += 1
            if state["k"] == steps:
                state["t1"] = time.perf_counter()
                return
            publish(state["k"])

    for a in (0, 1):
        node.create_subscription(JointState, f"/floor/arm{a + 1}/effort_command", lambda m, a=a: on_cmd(a, m), _qos())
    need = 2 if sink else 1

    def ready():
        return all(p.get_subscription_count() >= need for p in pubs)

    ex = spin.make_executor()
    ex.add_node(node)
    deadline = time.monotonic() + 30
    while not ready() and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    time.sleep(1.0)                       # let the echo nodes finish matching their own topics
    state["t0"] = time.perf_counter()
    publish(0)
    while state["t1"] is None and time.monotonic() < deadline + 600:
        ex.spin_once(timeout_sec=0.05)
    wall = (state["t1"] or time.perf_counter()) - state["t0"]
    print(json.dumps({"steps": state["k"], "wall_s": wall, "steps_per_s": state["k"] / wall}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def echo(arm: int, exchange: bool) -> int:
    import rclpy
    from sensor_msgs.msg import JointState
    from coop_msgs.msg import ArmEstimate
    from coop_plant_sim import spin
    spin.init()
    node = rclpy.create_node(f"floor_echo{arm}")
    peer = 3 - arm
    pub = node.create_publisher(JointState, f"/floor/arm{arm}/effort_command", _qos())
    pub_est = node.create_publisher(ArmEstimate, f"/floor/arm{arm}/estimate", _qos())
    have = set()
    pending = []

    def answer():
        if not pending:
            return
        k, stamp = pending[0]
        if exchange and k > 0 and (k - 1) not in have:
            return
        pending.clear()
        c = JointState()
        c.header.stamp = stamp
        c.effort = [1.0, 2.0, 3.0]
        pub.publish(c)
        if exchange:
            e = ArmEstimate()
            e.header.stamp = stamp
            e.arm, e.step = arm, k
            e.pose, e.pose_rate, e.base_estimate = [0.2, 0.8, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0]
            pub_est.publish(e)
            have.discard(k - 2)

    def on_state(m):
        k = m.header.stamp.sec * 250 + m.header.stamp.nanosec // 4_000_000
        pending[:] = [(k, m.header.stamp)]
        answer()

    def on_peer(m):
        have.add(m.step)
        answer()

    node.create_subscription(JointState, f"/floor/arm{arm}/joint_states", on_state, _qos())
    node.create_subscription(ArmEstimate, f"/floor/arm{peer}/estimate", on_peer, _qos())
    return spin.spin_node(node)


def sink() -> int:
    import rclpy
    from sensor_msgs.msg import JointState
    from coop_msgs.msg import ArmEstimate
    from coop_plant_sim import spin
    spin.init()
    node = rclpy.create_node("floor_sink")
    n = [0]
    for arm in (1, 2):
        for topic, cls in (("joint_states", JointState), ("effort_command", JointState), ("estimate", ArmEstimate)):
            node.create_subscription(cls, f"/floor/arm{arm}/{topic}", lambda d: n.__setitem__(0, n[0] + 1), _qos(),
                                     raw=True)
    return spin.spin_node(node)


def run(steps: int = 3000, exchange: bool = False, with_sink: bool = False, timeout: float = 300.0) -> dict:
    """Start echo x2 (+ sink) + hub as separate processes; return the hub's JSON line."""
    me = [sys.executable, os.path.abspath(__file__)]
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    procs = [subprocess.Popen(me + ["echo", str(a)] + (["--exchange"] if exchange else []), env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for a in (1, 2)]
    if with_sink:
        procs.append(subprocess.Popen(me + ["sink"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    try:
        out = subprocess.run(me + ["hub", str(steps)] + (["--sink"] if with_sink else []), env=env,
                             capture_output=True, text=True, timeout=timeout)
        line = [l for l in out.stdout.splitlines() if l.startswith("{")]
        res = json.loads(line[-1]) if line else {"error": out.stderr[-500:]}
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
    res.update({"exchange": exchange, "sink": with_sink,
                "messages_per_step": 4 + (2 if exchange else 0)})
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("role", choices=("run", "hub", "echo", "sink"))
    ap.add_argument("arg", nargs="?", default="3000", help="hub: steps; echo: arm index")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--exchange", action="store_true", help="echo nodes exchange estimates like the controllers")
    ap.add_argument("--sink", action="store_true", help="a 4th process records every topic (raw)")
    a = ap.parse_args(argv)
    if a.role == "run":
        print(json.dumps(run(a.steps, a.exchange, a.sink)))
        return 0
    if a.role == "hub":
        return hub(int(a.arg), a.sink)
    if a.role == "echo":
        return echo(int(a.arg), a.exchange)
    return sink()


if __name__ == "__main__":
    sys.exit(main())
