"""The sim's and the object tracker's /diagnostics, without ROS (coop_common.diagnostics): for the sim one status
for the run and one per arm's commands, from the Stepper's counters; for the tracker one for its sensor."""
from __future__ import annotations

from coop_common import diagnostics as D


class SimHealth:
    def __init__(self, stepper, name: str = "plant_sim"):
        self.stepper = stepper
        self.name = name
        self.rises = [D.Rises() for _ in stepper.labels]

    def reports(self) -> list:
        return [self.run()] + [self.arm(a) for a in range(len(self.stepper.labels))]

    def run(self) -> D.Report:
        s = self.stepper
        if s.diverged:
            level, msg = D.ERROR, "the plant diverged; the run stopped"
        elif s.lost:
            level, msg = D.ERROR, "an arm sent no valid command for silence_timeout; the run stopped"
        elif not s.started:
            level, msg = D.WARN, "waiting for the graph"
        elif s.safe.active:
            level, msg = D.WARN, "safe hold: every arm holds its pose"
        elif s.done:
            level, msg = D.OK, "finished"
        else:
            level, msg = D.OK, "stepping"
        return D.report(f"{self.name}: run", "sim", level, msg, mode=s.mode, step=s.plant.k, holds=s.safe.holds,
                        held_time_s=float(s.held_time), overruns=s.overruns, resends=s.resends)

    def arm(self, a: int) -> D.Report:
        """ERROR while the watchdog holds the graph because of this arm (its commands stopped, or came beyond the
        delay margin: the arm is not driven by its controller); WARN while commands are rejected, clipped by the
        drives, late or missing (in the last period)."""
        s = self.stepper
        label = s.labels[a]
        counts = dict(rejected=s.gate.rejected[a], saturated=s.plant.saturated[a], late=s.gate.late[a],
                      missing=s.watchdog.missing[a])
        risen = self.rises[a](**counts)
        held = bool(s.safe.hold[a])
        if held:
            level, msg = D.ERROR, "held: no fresh commands in time; the watchdog holds the graph"
        else:
            level, msg = (D.WARN if risen else D.OK), D.rose(risen) or "every command valid and in time"
        return D.report(f"{self.name}: {label} commands", label, level, msg, held=held, **counts,
                        duplicates=s.gate.duplicates[a], rebinds=s.gate.instances.rebinds[a],
                        bound_instance=f"{s.gate.instances.bound[a] or 0:#x}")


class TrackerHealth:
    """The object tracker's node: its `tracker` (tracker.Tracker), `run` (identity.RunBinding), `last_step` (the
    newest state sampled, -1 before the first) and `finished` (the sim said the run is over)."""

    def __init__(self, node, name: str = "object_tracker"):
        self.node = node
        self.name = name
        self.rises = D.Rises()

    def reports(self) -> list:
        """WARN before the first state of the sim, and while samples are lost to dropout bursts or states of
        another run come in (in the last period); OK otherwise."""
        n = self.node
        t = n.tracker
        risen = self.rises(dropped=t.dropped, other_run_states=n.run.rejected)
        if n.last_step < 0:
            level, msg = D.WARN, "waiting for the sim's states"
        elif risen:
            level, msg = D.WARN, D.rose(risen)
        else:
            level, msg = D.OK, "finished" if n.finished else "measuring"
        return [D.report(f"{self.name}: sensor", "tracker", level, msg, step=n.last_step, measurements=t.taken,
                         outliers=t.outliers, dropped=t.dropped, undelivered=len(t.pending),
                         other_run_states=n.run.rejected)]
