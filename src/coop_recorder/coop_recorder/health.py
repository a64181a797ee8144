"""The recorder's /diagnostics, without ROS (coop_common.diagnostics), from the recorder's counters."""
from __future__ import annotations

import shutil

from coop_common import diagnostics as D

LOW_DISK = 1 << 30                 # bytes free on the bag's file system below which the report warns


class RecorderHealth:
    def __init__(self, rec, name: str = "recorder"):
        """`rec`: the recorder (its bag, received, foreign, batches, failed, lost, cursor and lost_sim_messages)."""
        self.rec = rec
        self.name = name
        self.rises = D.Rises()
        self.rises_lost = D.Rises()

    def reports(self) -> list:
        """ERROR once recording stopped (a write failed, e.g. a full disk) or the graph was lost; WARN when some of
        the sim's messages never arrived (counted from the steps they skip), when messages of another run came in the
        last period, or when the bag's disk is nearly full."""
        r = self.rec
        written = sum(r.bag.counts.values())
        foreign = sum(r.foreign.values())
        free = shutil.disk_usage(r.bag.dir).free if not r.failed else 0
        malformed = r.batches.bad
        lost = sum(r.lost_sim_messages().values())
        risen = self.rises(other_run_messages=foreign, malformed_batches=malformed)
        missed = self.rises_lost(sim_messages_never_received=lost)
        if r.failed:
            level, msg = D.ERROR, f"recording stopped: {r.failed}"
        elif r.lost:
            level, msg = D.ERROR, "no message on any recorded topic for graph_timeout: the sim stopped or died"
        elif missed:
            level, msg = D.WARN, D.rose(missed) + " (the bag lacks those steps)"
        elif risen:
            level, msg = D.WARN, D.rose(risen) + " (not written)"
        elif free < LOW_DISK:
            level, msg = D.WARN, f"{free / 2**20:.0f} MiB free on the bag's disk"
        else:
            level, msg = D.OK, "recording"
        step = r.cursor.progress if r.cursor is not None else -1
        return [D.report(f"{self.name}: bag", "recorder", level, msg, bag=r.bag.dir, received=r.received,
                         written=written, topics=len(r.bag.counts), every_topic_up_to_step=step,
                         sim_messages_never_received=lost,
                         other_run_messages=foreign, telemetry_batches=r.batches.batches,
                         malformed_batches=malformed, disk_free_mib=free // 2**20)]
