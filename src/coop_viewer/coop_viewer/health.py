"""The live viewer's /diagnostics, without ROS (coop_common.diagnostics), from its LiveServer's counters."""
from __future__ import annotations

from coop_common import diagnostics as D


class ViewerHealth:
    def __init__(self, live, name: str = "viewer"):
        self.live = live
        self.name = name
        self.rises = D.Rises()

    def reports(self) -> list:
        """WARN when messages could not be sent to the clients in the last period (the last error named)."""
        lv = self.live
        sent = sum(lv.sent.values())
        risen = self.rises(not_sent=lv.failed)
        if risen:
            level, msg = D.WARN, f"{D.rose(risen)} (last: {lv.last_error})"
        else:
            level, msg = D.OK, f"serving {len(lv.channels)} topics"
        period = max(lv.min_period_ns.values(), default=0)
        return [D.report(f"{self.name}: live view", "viewer", level, msg, port=lv.port if lv.server else 0,
                         topics=len(lv.channels), sent=sent, not_sent=lv.failed, latched_resends=lv.resends,
                         decimated=sum(lv.skipped.values()), per_step_forward_hz=1e9 / period if period else 0.0)]
