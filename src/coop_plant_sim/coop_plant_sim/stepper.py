"""The sim's stepping, without ROS: the lockstep and realtime schedulers around one Plant, composed of the policies
of policies.py (the command gate, flow control, the watchdog, the safe hold, silence detection). The clock is
injected, so every rule is unit-tested with a fake clock (test_stepper.py, test_policies.py); the sim node only
feeds it commands and publishes what it asks for.

Lockstep: state k is published; the plant integrates k -> k+1 only when every arm's command answering
k is in; after `resend_period` s without them the state is published again.
Realtime: state 0 is published once the graph is ready, and the wall clock starts only when every arm has answered
it (re-sent every `resend_period` s meanwhile), so no step is integrated before every controller is in the loop.
Then every period the plant integrates with the latest valid command of each arm (zero-order
hold); a command that answers an older step is late, a period without one is missing, and after
`watchdog_timeout` s of missing periods in a row the arm is put in the safe hold until commands resume.
The safe hold is what a drive does on a fault (Plant.hold_torque): a stiff joint PD about the pose at the
moment of the fault plus gravity feed-forward, so the load stays where it is. It is coordinated: while any
arm is held, every arm is held about its own pose then (no arm keeps moving against a held one). Every
change of the hold is reported through `on_run_state` (the sim publishes it latched on /sim/run_state), with the
sim time spent in holds, so the controllers freeze x_d during a hold and resume along x_d(t - held_time). Once per
simulated second and at the end, `on_run_progress` reports how far the run has come (the sim publishes
/sim/progress). On
release the torque is blended from the hold to the commands over `release_ramp` periods (bumpless transfer).
Identity: a command is taken only if it carries this run's id and comes from the controller instance the arm is
bound to (coop_common.identity.InstanceGate); exactly one answer per arm per step counts.
"""
from __future__ import annotations

import collections
import time

import numpy as np

from .policies import (MODES, REJECT_KINDS, SPECS, CommandGate, FlowControl, SafeHold, SilenceDetector,
                       StepperSettings, Watchdog)

__all__ = ["MODES", "REJECT_KINDS", "SPECS", "Stepper", "StepperSettings"]


class Stepper:
    """`publish()` is called whenever a state must go out; `ready()` says whether the graph is up;
    `log` has info/warning/error(msg, **kw). Arms are indexed 0..n-1 in `joint_names` order."""

    def __init__(self, plant, joint_names, settings: StepperSettings, period_ns, n_steps, publish, ready, log, *,
                 run_id="", on_run_state=None, on_run_progress=None, clock=time.monotonic, auth=None, writers=None):
        self.plant = plant
        self.settings = settings
        self.mode = settings.mode
        self.period_ns = int(period_ns)
        self.period_s = period_ns * 1e-9
        self.n_steps = int(n_steps)
        self.publish = publish
        self.ready = ready
        self.log = log
        self.clock = clock
        self.on_run_state = on_run_state
        self.on_run_progress = on_run_progress
        n = len(joint_names)
        self.gate = CommandGate(settings, joint_names, period_ns, run_id, log, clock, auth, writers)
        self.flow = FlowControl(settings, log)
        self.watchdog = Watchdog(settings, n, period_ns)
        self.safe = SafeHold(settings, n)
        self.silence = SilenceDetector(settings, n, clock())
        self.labels = self.gate.labels
        self.deferred = False                           # lockstep: every arm answered, waiting for the recorder
        self.lost = False                               # the run was stopped because an arm went silent
        self.started = False
        self.done = False
        self.diverged = False
        self.resends = 0
        self.overruns = 0
        self.last_wall = 0.0
        self.wall_start = None
        self.next_deadline = None
        self.last_tick = None
        self.last_pub = clock()
        self.step_pub = clock()                         # wall time the current state first went out
        self.tick_gaps = collections.deque(maxlen=100_000)   # recent realtime tick intervals (bounded)

    def set(self, name: str, value):
        """Apply an accepted run-time parameter change (coop_common.params.watch): every policy reads it from the
        one settings object. Each change is logged with the step it takes effect at."""
        if not hasattr(self.settings, name) or name == "mode":
            raise ValueError(f"'{name}' is not a run-time setting of the stepper")
        old = getattr(self.settings, name)
        new = tuple(float(v) for v in value) if name.startswith("hold_") else value
        setattr(self.settings, name, new)
        self.log.info(f"step {self.plant.k}: {name} = {new} (was {old}), from this step on")

    # -- what the node and the tests read -----------------------------------------------------
    rejected = property(lambda self: self.gate.rejected)
    reject_kinds = property(lambda self: self.gate.kinds)
    duplicates = property(lambda self: self.gate.duplicates)
    cmd_step = property(lambda self: self.gate.cmd_step)
    late = property(lambda self: self.gate.late)
    missing = property(lambda self: self.watchdog.missing)
    hold = property(lambda self: self.safe.hold)
    holds = property(lambda self: self.safe.holds)
    q_hold = property(lambda self: self.safe.q_hold)

    @property
    def primed(self) -> bool:
        """Realtime: every arm has answered step 0, so the clock runs (`_prime` set its first deadline)."""
        return self.next_deadline is not None

    @property
    def held_time(self) -> float:
        """Sim time spent under the safe hold so far (s): the controllers' trajectory time is t - held_time."""
        return self.safe.held_steps * self.period_s

    def _report_hold(self):
        if self.on_run_state is not None:
            ids = self.gate.instances
            self.on_run_state(self.plant.k, self.safe.active, self.held_time, self.safe.holds, self.done,
                              list(ids.bound), list(ids.rebinds))

    def _report_progress(self):
        if self.on_run_progress is not None:
            self.on_run_progress(self.plant.k, self.n_steps, self.held_time, self.done)

    def counters(self) -> dict:
        held = self.safe.active                         # the hold is coordinated: every arm is held, or none
        return dict(rejected=self.gate.rejected, late=self.gate.late, missing=self.watchdog.missing,
                    hold=[held] * len(self.safe.hold), saturated=self.plant.saturated)

    # -- inputs ---------------------------------------------------------------------------------
    def command(self, a: int, stamp_ns: int, effort, names=(), run_id="", instance=0, mac=b"", newest=False):
        """One command of arm `a` (CommandGate.take; `newest`: a standard command, it answers the newest state)."""
        if self.done:
            return
        before = self.gate.instances.rebinds[a]
        if not self.gate.take(a, self.plant.k, stamp_ns, effort, names, run_id, instance, mac, newest):
            return
        if self.gate.instances.rebinds[a] != before:    # rebound: every controller learns who owns the arm now
            self._report_hold()
        self.silence.heard[a] = self.clock()
        if self.mode == "realtime" and self.started and not self.primed and self.gate.all_answered(0):
            self._prime()
        if self.mode == "lockstep" and self.started and self.gate.all_answered(self.plant.k):
            self.deferred = True
            self._advance_when_flow_allows()

    def on_progress(self, step: int):
        """The recorder has received every per-step topic up to `step`."""
        self.flow.progress(step)
        self._advance_when_flow_allows()

    def _advance_when_flow_allows(self):
        if not self.deferred or self.done:
            return
        if not self.flow.allows(self.plant.k, self.clock()):
            return                                      # wait: on_progress or the next tick retries
        self.deferred = False
        self.advance()

    # -- schedulers -------------------------------------------------------------------------
    def _start(self) -> bool:
        if self.started:
            return True
        if not self.ready():
            return False
        self.started = True
        self.wall_start = self.clock()
        self.silence.restart(self.wall_start)
        self.step_pub = self.wall_start
        self._report_hold()
        self._publish()
        return True

    def _prime(self):
        """Realtime: every arm has answered state 0; the clock starts now, and the first tick integrates with those
        answers (age 0)."""
        now = self.clock()
        self.log.info(f"realtime: every arm answered step 0 {now - self.wall_start:.3f} s after it went out; "
                      "the clock starts")
        self.wall_start = now
        self.next_deadline = now + self.period_s

    def _resend_if_due(self):
        """A state that not every arm has answered goes out again after `resend_period` s."""
        if self.clock() - self.last_pub <= self.settings.resend_period:
            return
        self.resends += 1
        self.log.warning(f"{self.mode}: no commands for step {self.plant.k} yet, re-publishing its state "
                         f"(commands seen for steps {self.gate.cmd_step})")
        self._publish()

    def check_silence(self):
        """Liveness: an arm without a valid command for `silence_timeout` s is lost. `stop` ends the run (the node
        exits 4); `wait` logs once and keeps the graph as it is (lockstep: frozen; realtime: the safe hold)."""
        if not self.started or self.done:
            return
        arms = range(len(self.labels))
        if self.mode == "lockstep":      # only an arm that owes the current step can be silent, since it was published
            owed = [a for a in arms if self.gate.cmd_step[a] != self.plant.k]
            silent, new = self.silence.new_silent(self.clock(), owed, self.step_pub)
        else:
            silent, new = self.silence.new_silent(self.clock(), list(arms), float("-inf"))
        if not new:
            return
        who = ", ".join(self.labels[a] for a in silent)
        timeout = self.settings.silence_timeout
        if self.settings.on_silence == "stop":
            self.log.error(f"{who}: no valid command for {timeout:g} s (at step {self.plant.k}); "
                           "stopping the run (on_silence: stop)")
            self.lost = True
            self.finish()
        else:
            self.log.warning(f"{who}: no valid command for {timeout:g} s (at step {self.plant.k}); "
                             "waiting for it (on_silence: wait)")
            self.silence.reported |= set(new)

    def _publish(self):
        self.last_pub = self.clock()
        self.publish()

    def lockstep_tick(self):
        """Every few ms in lockstep: start when the graph is ready; re-send a state nobody answered."""
        if self.done:
            return
        if not self.started:
            if self._start():
                self.log.info("lockstep: graph ready, publishing step 0")
            return
        self.check_silence()
        if self.done:
            return
        if self.deferred:                                   # answered by all: only the recorder is waited for
            return self._advance_when_flow_allows()
        self._resend_if_due()

    def poll(self) -> float:
        """Realtime deadline scheduler: tick when due; return the time until the next deadline (s)."""
        if self.mode != "realtime" or self.done:
            return 0.05
        now = self.clock()
        if self.next_deadline is None:                         # not started, or step 0 not answered by every arm
            self.realtime_tick()
            return 0.005
        if now >= self.next_deadline:
            self.realtime_tick()
            self.next_deadline += self.period_s
            if now - self.next_deadline > self.period_s:       # fell a whole period behind: count, re-phase
                self.overruns += 1
                self.next_deadline = now + self.period_s
        return self.next_deadline - self.clock()

    def realtime_tick(self):
        if self.done:
            return
        now = self.clock()
        if self.last_tick is not None:
            self.tick_gaps.append(now - self.last_tick)
        self.last_tick = now
        if not self.started:
            self._start()
            return
        self.check_silence()
        if self.done:
            return
        if not self.primed:
            self._resend_if_due()
            return
        k = self.plant.k
        was_held = self.safe.active
        for a in range(len(self.labels)):                      # the watchdog and the delay-margin guard
            verdict = self.watchdog.tick(a, k, self.gate.fresh[a], self.gate.cmd_step[a], self.safe.hold[a])
            if verdict is not None and verdict[0] == "hold":
                first = self.safe.engage(a)
                self.log.warning(f"{self.labels[a]}: {verdict[1]}, safe hold"
                                 + (" (every arm holds its pose at this moment)" if first else ""))
            elif verdict is not None:
                self.safe.release(a)
                self.log.info(f"{self.labels[a]}: commands resumed, watchdog hold released")
            self.gate.fresh[a] = False
        if self.safe.active != was_held:
            self.safe.changed(self.safe.active)
            if not self.safe.active:
                self.log.info(f"safe hold released at step {k} after {self.held_time:.3f} s of holds in all; "
                              f"blending into the commands over {self.settings.release_ramp} periods")
            self._report_hold()
        self.advance()

    # -- shared -----------------------------------------------------------------------------
    def advance(self):
        """Integrate one period with the held commands (or the safe hold), publish the new state (both modes)."""
        taus = self.safe.torques(self.plant, self.gate.cmd)
        t0 = time.perf_counter()
        try:
            self.plant.advance(*taus)
        except np.linalg.LinAlgError:
            self.plant.y[:] = np.nan
        self.last_wall = time.perf_counter() - t0
        if not np.all(np.isfinite(self.plant.y)):
            self.diverged = True
            self.log.error(f"plant diverged at step {self.plant.k} (t = {self.plant.t:.3f} s) under torques "
                           f"{[np.round(t, 1).tolist() for t in taus]} N m; stopping the run")
            self.finish()
            return
        self.step_pub = self.clock()                          # state k+1 goes out now: every arm owes it
        self._publish()
        if self.plant.k % max(1, int(round(1.0 / self.period_s))) == 0:   # once per simulated second
            self.log.info(f"progress: t = {self.plant.t:.1f} s"
                          + (f" / {self.n_steps * self.period_s:.1f} s" if self.n_steps > 0 else ""))
            self._report_progress()
        if self.n_steps >= 0 and self.plant.k >= self.n_steps:
            self.finish()

    def finish(self):
        if self.done:
            return
        self.done = True
        if self.started:
            self._report_hold()                       # finished: the other nodes may leave (exit_with_sim)
            self._report_progress()
        wall = self.clock() - (self.wall_start if self.wall_start is not None else self.clock())
        f = self.flow
        self.log.info(f"done: {self.plant.k} steps in {wall:.2f} s wall ({self.plant.k / max(wall, 1e-9):.0f} steps/s); "
                      f"rejected={self.gate.rejected} late={self.gate.late} missing={self.watchdog.missing} "
                      f"saturated={self.plant.saturated} resends={self.resends} duplicates={self.gate.duplicates} "
                      f"rebinds={self.gate.instances.rebinds} holds={self.safe.holds} held={self.held_time:.3f} s "
                      f"overruns={self.overruns} recorder waits={f.waits} ({f.wait_s:.2f} s)")
        if self.mode == "realtime":
            self.log.info(f"command ages (periods late, fresh commands per arm; the last bin: "
                          f"{len(self.watchdog.ages[0]) - 1}+, beyond the delay margin): "
                          + "; ".join(f"{lab} {ages}" for lab, ages in zip(self.labels, self.watchdog.ages)))
        if self.tick_gaps:
            g = np.asarray(self.tick_gaps) * 1e3
            self.log.info(f"realtime tick interval (last {len(g)}): p50 {np.percentile(g, 50):.3f} ms, "
                          f"p99 {np.percentile(g, 99):.3f} ms, max {g.max():.3f} ms (period {self.period_s * 1e3:.3f} ms)")
