"""A controller's /diagnostics, without ROS (coop_common.diagnostics), from its ControlLoop's counters."""
from __future__ import annotations

from coop_common import diagnostics as D


class ControllerHealth:
    def __init__(self, loop, name: str, refused=dict):
        """`refused()`: the standard interface's refused joint states by kind (standard_io.JointStateIn.rejected;
        none on the coop interface)."""
        self.loop = loop
        self.name = name
        self.refused = refused
        self.rises = D.Rises()

    def reports(self) -> list:
        """ERROR once the law has diverged; WARN while it waits for the graph, while the sim holds the graph, or
        when inputs were rejected or commands clipped to the drive limits in the last period."""
        lp = self.loop
        sup = lp.sup
        refused = sum(self.refused().values())
        risen = self.rises(rejected_inputs=lp.rejected, clipped_commands=lp.clipped, refused_joint_states=refused)
        if lp.diverged:
            level, msg = D.ERROR, "the control law diverged"
        elif not lp.started:
            level, msg = D.WARN, "waiting for the graph (run id and state, peers, recorder)"
        elif risen:
            level, msg = D.WARN, D.rose(risen)
        elif sup.hold:
            level, msg = D.WARN, "the sim holds the graph (x_d frozen)"
        else:
            level, msg = D.OK, "answering every state"
        ctrl = lp.ctrl
        return [D.report(f"{self.name}: loop", f"arm{ctrl.arm}", level, msg, law=ctrl.law, variant=ctrl.variant,
                         answered_steps=lp.steps, last_answered_step=-1 if lp.answered is None else lp.answered,
                         rejected_inputs=lp.rejected, of_other_runs=sup.run.rejected, clipped_commands=lp.clipped,
                         stale_peer_steps=lp.exchange.stale, steps_a_restarted_peer_skipped=lp.exchange.skipped,
                         holds_seen=sup.holds, law_failures_in_a_row=sup.failures, refused_joint_states=refused)]
