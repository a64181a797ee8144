"""The run's progress as data: `ros2 run coop_bringup progress` subscribes to the sim's /sim/progress
(coop_msgs/RunProgress, latched, once per simulated second) and writes each sample as one JSON line to stdout.

`graph` starts it on the sim's network host (with --hosts netns the runner itself is not on the graph's network)
and reads its output file with `latest`, so it times faults from data instead of from the sim's log.
"""
from __future__ import annotations

import json
import sys

from rclpy.node import Node

from coop_common import contract as C, qos, runtime
from coop_common.contract import Exit
from coop_msgs.msg import RunProgress


def as_dict(m: RunProgress) -> dict:
    """One sample: the run, the step, the sim time t = stamp [s], the run's steps (0: open-ended), held time."""
    t = C.join_ns(m.header.stamp.sec, m.header.stamp.nanosec) * 1e-9
    return dict(run_id=m.run_id, step=int(m.step), t=t, steps=int(m.steps), held_time=float(m.held_time),
                finished=bool(m.finished))


def latest(path: str) -> dict | None:
    """The newest complete sample in a file this watcher wrote, or None (none yet, or no such file)."""
    try:
        with open(path) as f:
            lines = f.read().splitlines()
    except FileNotFoundError:
        return None
    for line in reversed(lines):
        if line.startswith("{") and line.endswith("}"):
            return json.loads(line)
    return None


class ProgressNode(Node):
    """Hands every sample (`as_dict`) to `on_sample`; by default writes it as a JSON line to stdout."""

    def __init__(self, on_sample=None):
        super().__init__("progress_watch")
        self.on_sample = on_sample if on_sample is not None else self.write
        self.create_subscription(RunProgress, C.RUN_PROGRESS, self.on_progress, qos.LATCHED)

    def on_progress(self, m: RunProgress):
        self.on_sample(as_dict(m))

    @staticmethod
    def write(sample: dict):
        print(json.dumps(sample), flush=True)


def main(args=None):
    node = runtime.make_node(ProgressNode, "coop_bringup progress", args)
    if node is None:
        return Exit.BAD_INPUT
    runtime.spin_node(node)
    return Exit.OK


if __name__ == "__main__":
    sys.exit(main())
