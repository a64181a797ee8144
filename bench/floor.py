"""Transport floor: the lockstep message pattern of the graph with no physics and no control law.

A hub (the sim's role) publishes a JointState per arm and waits for both answers; two echo nodes
(the controllers' role) answer each state with a JointState, optionally after exchanging an estimate
(coop_msgs/ArmEstimate) with the peer exactly as the controllers do (estimate k-1 is needed to answer
k). An optional sink (the recorder's role) subscribes, raw, to every topic. The executor comes from
coop_common.runtime, the QoS is the graph's, so the only thing missing is the work.

  python bench/floor.py run --steps 3000 [--exchange] [--sink] [--hub-us 70 --echo-us 50]   # prints JSON

The numbers say how fast the graph could step if its own Python work cost nothing; --hub-us and
--echo-us put a busy wait of that length where the plant step and the control law would run.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

from coop_common.ddsthreads import local_discovery_range

QOS_DEPTH = 100


def _qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
    return QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=QOS_DEPTH)


def _busy(us: float):
    end = time.perf_counter() + us * 1e-6
    while time.perf_counter() < end:
        pass


def hub(steps: int, sink: bool, work_us: float = 0.0, telemetry: int = 0) -> int:
    import rclpy
    from sensor_msgs.msg import JointState
    from coop_common import runtime as spin
    spin.init()
    node = rclpy.create_node("floor_hub")
    pubs = [node.create_publisher(JointState, f"/floor/arm{i}/joint_states", _qos()) for i in (1, 2)]
    tele = [node.create_publisher(JointState, f"/floor/telemetry{j}", _qos()) for j in range(telemetry)]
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
        for p in tele:                                      # the sim's ground-truth topics, after the states
            p.publish(m)

    def on_cmd(a, m):
        k = m.header.stamp.sec * 250 + m.header.stamp.nanosec // 4_000_000
        got[a] = k
        if got[0] == got[1] == state["k"]:
            _busy(work_us)                                  # where the plant step would run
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


def echo(arm: int, exchange: bool, work_us: float = 0.0, telemetry: int = 0) -> int:
    import rclpy
    from sensor_msgs.msg import JointState
    from coop_msgs.msg import ArmEstimate
    from coop_common import runtime as spin
    spin.init()
    node = rclpy.create_node(f"floor_echo{arm}")
    peer = 3 - arm
    pub = node.create_publisher(JointState, f"/floor/arm{arm}/effort_command", _qos())
    pub_est = node.create_publisher(ArmEstimate, f"/floor/arm{arm}/estimate", _qos())
    pub_status = node.create_publisher(JointState, f"/floor/arm{arm}/status", _qos()) if telemetry else None
    have = set()
    pending = []

    def answer():
        if not pending:
            return
        k, stamp = pending[0]
        if exchange and k > 0 and (k - 1) not in have:
            return
        pending.clear()
        _busy(work_us)                                      # where the estimate and the control law would run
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
        if pub_status is not None:                          # the controller's status, last
            pub_status.publish(c)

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


def sink(telemetry: int = 0) -> int:
    import rclpy
    from sensor_msgs.msg import JointState
    from coop_msgs.msg import ArmEstimate
    from coop_common import runtime as spin
    spin.init()
    node = rclpy.create_node("floor_sink")
    n = [0]
    for arm in (1, 2):
        for topic, cls in (("joint_states", JointState), ("effort_command", JointState), ("estimate", ArmEstimate)):
            node.create_subscription(cls, f"/floor/arm{arm}/{topic}", lambda d: n.__setitem__(0, n[0] + 1), _qos(),
                                     raw=True)
    extra = [f"/floor/telemetry{j}" for j in range(telemetry)] + (["/floor/arm1/status", "/floor/arm2/status"] if telemetry else [])
    for topic in extra:
        node.create_subscription(JointState, topic, lambda d: n.__setitem__(0, n[0] + 1), _qos(), raw=True)
    return spin.spin_node(node)


def run(steps: int = 3000, exchange: bool = False, with_sink: bool = False, timeout: float = 300.0,
        hub_us: float = 0.0, echo_us: float = 0.0, telemetry: int = 0) -> dict:
    """Start echo x2 (+ sink) + hub as separate processes; return the hub's JSON line."""
    me = [sys.executable, os.path.abspath(__file__)]
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", local_discovery_range(env))
    tel = ["--telemetry", str(telemetry)]
    procs = [subprocess.Popen(me + ["echo", str(a), "--echo-us", str(echo_us), *tel] + (["--exchange"] if exchange else []), env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for a in (1, 2)]
    if with_sink:
        procs.append(subprocess.Popen(me + ["sink", *tel], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    try:
        out = subprocess.run(me + ["hub", str(steps), "--hub-us", str(hub_us), *tel] + (["--sink"] if with_sink else []), env=env,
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
    res.update({"exchange": exchange, "sink": with_sink, "hub_us": hub_us, "echo_us": echo_us, "telemetry": telemetry,
                "messages_per_step": 4 + (2 if exchange else 0) + (telemetry + 2 if telemetry else 0)})
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("role", choices=("run", "hub", "echo", "sink"))
    ap.add_argument("arg", nargs="?", default="3000", help="hub: steps; echo: arm index")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--exchange", action="store_true", help="echo nodes exchange estimates like the controllers")
    ap.add_argument("--sink", action="store_true", help="a 4th process records every topic (raw)")
    ap.add_argument("--hub-us", type=float, default=0.0, help="busy work per step in the hub (the plant step), µs")
    ap.add_argument("--echo-us", type=float, default=0.0, help="busy work per answer in each echo node (the law), µs")
    ap.add_argument("--telemetry", type=int, default=0,
                    help="extra topics the hub publishes per step (the sim's ground truth: 6), plus one status per echo node")
    a = ap.parse_args(argv)
    if a.role == "run":
        print(json.dumps(run(a.steps, a.exchange, a.sink, hub_us=a.hub_us, echo_us=a.echo_us, telemetry=a.telemetry)))
        return 0
    if a.role == "hub":
        return hub(int(a.arg), a.sink, a.hub_us, a.telemetry)
    if a.role == "echo":
        return echo(int(a.arg), a.exchange, a.echo_us, a.telemetry)
    return sink(a.telemetry)


if __name__ == "__main__":
    sys.exit(main())
