"""What the nodes report on /diagnostics, without ROS (docs/architecture.md, "Diagnostics").

Each node turns its core's counters into `Report`s once per `PERIOD` s of wall time and once more when it stops
(the final counts); `diagout.diagnostic_array` makes the standard diagnostic_msgs/DiagnosticArray of them, so
rqt_robot_monitor, Foxglove's diagnostics panel and diagnostic_aggregator show them. Levels are the standard ones
(REP-107): OK, WARN, ERROR, STALE. A WARN is about the last period (a counter that rose since the last report),
an ERROR about the run (a diverged law, a lost arm), so a graph that recovers from a burst of late commands goes
back to OK.
"""
from __future__ import annotations

from dataclasses import dataclass

OK, WARN, ERROR, STALE = 0, 1, 2, 3
PERIOD = 1.0                       # s of wall time between reports (as diagnostic_updater's default)


@dataclass(frozen=True)
class Report:
    """One DiagnosticStatus: `values` are (key, value) pairs, formatted by `text`."""
    name: str
    hardware_id: str
    level: int
    message: str
    values: tuple


def text(v) -> str:
    """A value as diagnostic_msgs/KeyValue carries it: a string (bools true/false, floats to 6 digits)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def report(name: str, hardware_id: str, level: int, message: str, **values) -> Report:
    return Report(name, hardware_id, int(level), message, tuple((k, text(v)) for k, v in values.items()))


class Rises:
    """How much each counter rose since the last call (from 0 at the first)."""

    def __init__(self):
        self.last = {}

    def __call__(self, **counts) -> dict:
        risen = {k: v - self.last.get(k, 0) for k, v in counts.items() if v > self.last.get(k, 0)}
        self.last.update(counts)
        return risen


def rose(risen: dict) -> str:
    """'3 rejected, 1 clipped since the last report' (empty if nothing rose)."""
    if not risen:
        return ""
    return ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in risen.items()) + " since the last report"
