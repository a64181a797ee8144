"""The sim's /diagnostics, without ROS (coop_common.diagnostics): one status for the run and one per arm's
commands, from the Stepper's counters."""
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
        """WARN while commands are rejected, clipped by the drives, late or missing (in the last period)."""
        s = self.stepper
        label = s.labels[a]
        counts = dict(rejected=s.gate.rejected[a], saturated=s.plant.saturated[a], late=s.gate.late[a],
                      missing=s.watchdog.missing[a])
        risen = self.rises[a](**counts)
        msg = D.rose(risen) or "every command valid and in time"
        return D.report(f"{self.name}: {label} commands", label, D.WARN if risen else D.OK, msg, **counts,
                        duplicates=s.gate.duplicates[a], rebinds=s.gate.instances.rebinds[a],
                        bound_instance=f"{s.gate.instances.bound[a] or 0:#x}")
