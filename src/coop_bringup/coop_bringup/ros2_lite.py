"""`ros2 topic` and `ros2 param` for installs without ros2cli (the PyPI wheels), written on rclpy. scripts/shim/ros2
hands these verbs here; on a system Jazzy the real ros2cli is on PATH and this module is not used.

  ros2 topic list [-t]                    topics (with their types)
  ros2 topic info TOPIC [-v]              type, publisher and subscription counts (-v: each endpoint's QoS)
  ros2 topic echo TOPIC [--once]          messages as YAML, each followed by '---'
  ros2 topic hz TOPIC [--window N]        receive rate, once a second
  ros2 param list NODE                    parameter names
  ros2 param get NODE NAME                'String value is: annr', as ros2cli prints it
  ros2 param set NODE NAME VALUE          VALUE read as YAML, as ros2cli does
  ros2 param describe NODE NAME           type, description, read-only, ranges

Output follows ros2cli's layout. Errors are one line on stderr and exit 1 (a missing topic or node) or 2 (usage).
The message layout (`message_dict`) and the rate statistics (`Rate`) are plain functions, tested without a graph.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from collections import deque

import yaml

from coop_common.spec import PARAMETER_VALUE_FIELDS, parameter_value

DISCOVERY_S = 3.0                      # how long the graph is watched before a topic or node is called missing
# A topic and node list that has not changed for this long is the graph: a participant that is busy stepping on a
# loaded host answers discovery late, often by more than a second.
SETTLED_S = 2.0
LIST_S = 8.0                           # the longest `topic list` watches a graph that keeps changing
OWN_TOPICS = {"/parameter_events", "/rosout"}   # what every rclpy node has, this one too


def message_dict(msg):
    """A ROS message as ordered plain data, as `ros2 topic echo` shows it: nested messages as mappings, arrays as
    lists, bytes as lists of integers."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: message_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (bytes, bytearray)):
        return list(msg)
    if isinstance(msg, (list, tuple)) or hasattr(msg, "tolist"):
        items = msg.tolist() if hasattr(msg, "tolist") else msg
        return [message_dict(v) for v in items]
    return msg


def message_yaml(msg) -> str:
    return yaml.safe_dump(message_dict(msg), sort_keys=False, default_flow_style=False, allow_unicode=True)


class Rate:
    """Receive rate over the newest `window` intervals, as `ros2 topic hz` reports it."""

    def __init__(self, window: int = 10000):
        self.last = None
        self.gaps = deque(maxlen=window)

    def tick(self, t: float):
        if self.last is not None:
            self.gaps.append(t - self.last)
        self.last = t

    def text(self) -> str | None:
        if not self.gaps:
            return None
        n = len(self.gaps)
        mean = sum(self.gaps) / n
        std = math.sqrt(sum((g - mean) ** 2 for g in self.gaps) / n)
        return (f"average rate: {1.0 / mean:.3f}\n\tmin: {min(self.gaps):.3f}s max: {max(self.gaps):.3f}s "
                f"std dev: {std:.5f}s window: {n}")


def value_text(value) -> str:
    """rcl_interfaces/ParameterValue as `ros2 param get` prints it ('String value is: annr')."""
    kind = PARAMETER_VALUE_FIELDS.get(int(value.type))
    if kind is None:
        return "Parameter not set."
    name = kind[0].split()[0].capitalize()
    label = f"{name} values are" if int(value.type) >= 5 else f"{name} value is"
    return f"{label}: {parameter_value(value)}"


def describe_text(d) -> str:
    """rcl_interfaces/ParameterDescriptor as `ros2 param describe` prints it."""
    lines = [f"Parameter name: {d.name}", f"  Type: {PARAMETER_VALUE_FIELDS.get(d.type, ('not set',))[0]}"]
    if d.description:
        lines.append(f"  Description: {d.description}")
    lines.append("  Constraints:")
    if d.read_only:
        lines.append("    Read only: true")
    if d.dynamic_typing:
        lines.append("    Dynamic typing: true")
    for r in (*d.floating_point_range, *d.integer_range):
        lines.append(f"    Min value: {r.from_value}")
        lines.append(f"    Max value: {r.to_value}")
        if r.step:
            lines.append(f"    Step: {r.step}")
    if d.additional_constraints:
        lines.append(f"    Additional constraints: {d.additional_constraints}")
    return "\n".join(lines)


class Missing(Exception):
    """A topic or node that the graph does not show: one line, exit 1."""


class Interrupted(Exception):
    """Ctrl-C or SIGTERM: echo and hz end with 0, as ros2cli's do."""


class Graph:
    """One short-lived rclpy node that watches the graph."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from coop_common import runtime
        self.rclpy = rclpy
        # as every node starts: Ctrl-C only sets runtime.STOP, which `spin` reads between two waits. A
        # KeyboardInterrupt raised wherever the signal lands could land inside a subscription callback's call from
        # C++, where pybind11 turns it into an error (seen: "Unable to convert call argument '0' to Python object");
        # rclpy's own handler shuts the context down under a running spin
        runtime.init()
        self.stop = runtime.STOP
        self.node = rclpy.create_node(f"_ros2_lite_{int(time.time() * 1e6) % 10**9}")
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown()

    def spin(self, seconds: float, until=lambda: False):
        """Spin for `seconds` or until `until()`; Interrupted once Ctrl-C or SIGTERM came."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            if self.stop.is_set():
                raise Interrupted()
            self.ex.spin_once(timeout_sec=0.05)

    def topics(self) -> dict:
        """{topic: [types]} once discovery has settled: neither the topics nor the nodes changed for SETTLED_S once
        another process's topic shows (this node's own, /parameter_events and /rosout, show at once), at most
        LIST_S."""
        seen, stable_since, end = None, time.monotonic(), time.monotonic() + LIST_S
        while time.monotonic() < end:
            now = (dict(self.node.get_topic_names_and_types()), sorted(self.node.get_node_names_and_namespaces()))
            if now != seen:
                seen, stable_since = now, time.monotonic()
            elif set(now[0]) - OWN_TOPICS and time.monotonic() - stable_since >= SETTLED_S:
                break
            self.spin(0.05)
        return seen[0] if seen else {}

    def topic_type(self, topic: str, wait_s: float):
        """The message class of `topic`, waiting up to `wait_s` for a publisher to appear."""
        from coop_common.schema import get_message
        end = time.monotonic() + wait_s
        while True:
            types = dict(self.node.get_topic_names_and_types()).get(topic)
            if types:
                return get_message(types[0])
            if time.monotonic() > end:
                raise Missing(f"topic [{topic}] does not appear to be published yet")
            self.spin(0.1)

    def reader_qos(self, topic: str):
        """A profile every publisher of `topic` can serve, the closest to theirs (as ros2cli's echo adapts)."""
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        pubs = [i.qos_profile for i in self.node.get_publishers_info_by_topic(topic)]
        reliable = bool(pubs) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in pubs)
        latched = bool(pubs) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in pubs)
        return QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE if reliable else
                          ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)

    def params(self, node_name: str):
        from rclpy.parameter_client import AsyncParameterClient
        client = AsyncParameterClient(self.node, node_name)
        end = time.monotonic() + DISCOVERY_S + 3.0
        while not client.services_are_ready():
            if time.monotonic() > end:
                raise Missing(f"Node not found: {node_name}")
            self.spin(0.1)
        return client

    def call(self, future, timeout_s: float = 10.0):
        self.spin(timeout_s, until=future.done)
        if not future.done():
            raise Missing("the node did not answer in time")
        return future.result()


def topic_main(a, g: Graph) -> int:
    if a.verb == "list":
        for name, types in sorted(g.topics().items()):
            print(f"{name} [{', '.join(types)}]" if a.show_types else name)
        return 0
    if a.verb == "info":
        types = g.topics().get(a.topic)
        if not types:
            raise Missing(f"Unknown topic '{a.topic}'")
        pubs = g.node.get_publishers_info_by_topic(a.topic)
        subs = g.node.get_subscriptions_info_by_topic(a.topic)
        print(f"Type: {', '.join(types)}\nPublisher count: {len(pubs)}\nSubscription count: {len(subs)}")
        if a.verbose:
            for kind, infos in (("Publisher", pubs), ("Subscription", subs)):
                for i in infos:
                    q = i.qos_profile
                    print(f"\nNode name: {i.node_name}\nNode namespace: {i.node_namespace}\nEndpoint type: "
                          f"{kind.upper()}\nQoS profile:\n  Reliability: {q.reliability.name}\n  History (Depth): "
                          f"{q.history.name} ({q.depth})\n  Durability: {q.durability.name}")
        return 0
    cls = g.topic_type(a.topic, a.wait)
    qos = g.reader_qos(a.topic)
    if a.verb == "echo":
        got = []

        def show(m):
            got.append(m)
            print(message_yaml(m) + "---", flush=True)
        g.node.create_subscription(cls, a.topic, show, qos)
        while not (a.once and got):
            g.spin(0.2, until=lambda: a.once and bool(got))
        return 0
    rate = Rate(a.window)
    g.node.create_subscription(cls, a.topic, lambda m: rate.tick(time.monotonic()), qos)
    while True:
        g.spin(1.0)
        text = rate.text()
        if text:
            print(text, flush=True)


def param_main(a, g: Graph) -> int:
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rclpy.parameter import Parameter, get_parameter_value
    client = g.params(a.node)
    if a.verb == "list":
        names = g.call(client.list_parameters()).result.names
        print("\n".join(f"  {n}" for n in sorted(names)))
        return 0
    if a.verb == "get":
        values = g.call(client.get_parameters([a.name])).values
        print(value_text(values[0]) if values else "Parameter not set.")
        return 0
    if a.verb == "describe":
        ds = g.call(client.describe_parameters([a.name])).descriptors
        if not ds or not ds[0].name:
            raise Missing(f"Parameter not set: {a.name}")
        print(describe_text(ds[0]))
        return 0
    value = get_parameter_value(a.value)
    param = Parameter.from_parameter_msg(ParameterMsg(name=a.name, value=value))
    result = g.call(client.set_parameters([param])).results[0]
    if result.successful:
        print("Set parameter successful" + (f": {result.reason}" if result.reason else ""))
        return 0
    print(f"Setting parameter failed: {result.reason}")
    return 1


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ros2", description=__doc__.split("\n\n")[0])
    top = ap.add_subparsers(dest="cmd", required=True)
    topic = top.add_parser("topic").add_subparsers(dest="verb", required=True)
    p = topic.add_parser("list")
    p.add_argument("-t", "--show-types", action="store_true")
    p = topic.add_parser("info")
    p.add_argument("topic")
    p.add_argument("-v", "--verbose", action="store_true")
    for verb in ("echo", "hz"):
        p = topic.add_parser(verb)
        p.add_argument("topic")
        p.add_argument("--wait", type=float, default=30.0, help="s to wait for a publisher (default 30)")
        if verb == "echo":
            p.add_argument("--once", action="store_true")
        else:
            p.add_argument("-w", "--window", type=int, default=10000)
    param = top.add_parser("param").add_subparsers(dest="verb", required=True)
    param.add_parser("list").add_argument("node")
    for verb in ("get", "describe", "set"):
        p = param.add_parser(verb)
        p.add_argument("node")
        p.add_argument("name")
        if verb == "set":
            p.add_argument("value")
    return ap


def main(argv=None) -> int:
    from rclpy.executors import ExternalShutdownException
    a = parser().parse_args(argv)
    g = Graph()
    try:
        return topic_main(a, g) if a.cmd == "topic" else param_main(a, g)
    except Missing as exc:
        print(f"ros2 {a.cmd} {a.verb}: {exc}", file=sys.stderr)
        return 1
    except (Interrupted, ExternalShutdownException):          # Ctrl-C ends echo and hz
        return 0
    finally:
        g.close()


if __name__ == "__main__":
    sys.exit(main())
