"""The sim's stepping policy, without ROS: the command gate, the lockstep and realtime schedulers and
the realtime watchdog, around one Plant. The clock is injected, so every policy is unit-tested with a
fake clock (test_stepper.py); the sim node only feeds it commands and publishes what it asks for.

Lockstep: state k is published; the plant integrates k -> k+1 only when every arm's command answering
k is in; after `resend_period` s without them the state is published again.
Realtime: every period the plant integrates with the latest valid command of each arm (zero-order
hold); a command that answers an older step is late, a period without one is missing, and after
`watchdog_periods` missing periods in a row the arm is put in the safe hold until commands resume.
The safe hold is what a drive does on a fault (Plant.hold_torque): a stiff joint PD about the pose at the
moment of the fault plus gravity feed-forward, so the load stays where it is. It is coordinated: while any
arm is held, every arm is held about its own pose then (no arm keeps moving against a held one). Every
change of the hold is reported through `on_run_state` (the sim publishes it latched on /sim/run_state), with the
sim time spent in holds, so the controllers freeze x_d during a hold and resume along x_d(t - held_time). On
release the torque is blended from the hold to the commands over `release_ramp` periods (bumpless transfer).
Identity: a command is taken only if it carries this run's id and comes from the controller instance the arm is
bound to (coop_common.identity.InstanceGate); exactly one answer per arm per step counts.
"""
from __future__ import annotations

import collections
import time

import numpy as np

from coop_common.contract import step_of_ns
from coop_common.flow import FLOW_WINDOW, WRITER_DEPTH
from coop_common.identity import REBIND_AFTER_S, REBIND_SPEC, InstanceGate
from coop_common.spec import Spec

REJECT_KINDS = ("non_finite", "wrong_length", "unknown_arm", "stale", "future", "foreign_run", "foreign_instance")
MODES = ("lockstep", "realtime")

# the stepping policy's parameters (the sim node declares them; the last three can change at run time)
SPECS = [
    Spec("mode", "lockstep", "lockstep (deterministic, waits for every command) | realtime (wall clock)",
         choices=MODES),
    Spec("resend_period", 0.5, "lockstep: re-publish the current state after this long without every command", "s",
         lo=0.0, lo_open=True, read_only=False),
    Spec("watchdog_periods", 3, "realtime: periods without commands before the safe hold", lo=1, hi=1_000_000,
         read_only=False),
    Spec("max_command_age", 2, "realtime: a command answering a state this many periods old or older is beyond the "
         "delay margin (2 periods for ANNR and PID, scripts/delay_margin.py)", lo=1, hi=1000, read_only=False),
    Spec("late_periods", 5, "realtime: that many periods in a row beyond max_command_age put the graph in the safe hold",
         lo=1, hi=1_000_000, read_only=False),
    Spec("release_ramp", 50, "realtime: periods over which the torque is blended from the hold to the commands after a "
         "release (bumpless transfer; 0 = switch at once)", lo=0, hi=100_000, read_only=False),
    REBIND_SPEC,
    Spec("release_periods", 10, "realtime: periods of fresh, in-margin commands before a hold is released", lo=1,
         hi=1_000_000, read_only=False),
    Spec("silence_timeout", 10.0, "an arm with no valid command for this long is lost; 0 = never", "s", lo=0.0,
         read_only=False),
    Spec("on_silence", "wait", "when an arm is lost: wait (hold, log once, go on when it is back) | stop (end the run, "
         "exit code 4)", choices=("wait", "stop"), read_only=False),
    Spec("flow_window", FLOW_WINDOW, "lockstep: never publish a step more than this many steps ahead of the recorder's "
         "progress (/recorder/progress), so no writer history overwrites a sample it has not received; must stay below "
         f"the writers' depth {WRITER_DEPTH}; 0 = off", "steps", lo=0, hi=WRITER_DEPTH - 1),
    Spec("flow_timeout", 5.0, "lockstep: a recorder without progress for this long is given up on (logged once; the run "
         "goes on and its losses are counted in the bag)", "s", lo=0.0, lo_open=True, read_only=False),
    Spec("hold_stiffness", [3000.0, 3000.0, 1000.0], "safe hold: joint stiffness about the pose at the fault",
         "N m/rad", lo=0.0, read_only=False),
    Spec("hold_damping", [60.0, 60.0, 30.0], "safe hold: joint damping (stable down to 100 Hz, test_linear)",
         "N m s/rad", lo=0.0, read_only=False),
]


class Stepper:
    """`publish()` is called whenever a state must go out; `ready()` says whether the graph is up;
    `log` has info/warning/error(msg, **kw). Arms are indexed 0..n-1 in `joint_names` order."""

    def __init__(self, plant, joint_names, mode, period_ns, n_steps, publish, ready, log, *, resend_period=0.5,
                 watchdog_periods=3, max_command_age=2, late_periods=5, release_periods=10,
                 silence_timeout=10.0, on_silence="wait",
                 hold_stiffness=(3000.0, 3000.0, 1000.0), hold_damping=(60.0, 60.0, 30.0),
                 release_ramp=50, rebind_after=REBIND_AFTER_S, flow_window=0, flow_timeout=5.0, run_id="",
                 on_run_state=None, clock=time.monotonic):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got '{mode}'")
        self.plant, self.names, self.mode = plant, [list(n) for n in joint_names], mode
        self.labels = [n[0].rsplit("_", 1)[0] if n else f"arm index {i}" for i, n in enumerate(self.names)]
        self.period_ns, self.period_s, self.n_steps = int(period_ns), period_ns * 1e-9, int(n_steps)
        self.publish, self.ready, self.log, self.clock = publish, ready, log, clock
        self.resend_period, self.watchdog_periods = float(resend_period), int(watchdog_periods)
        self.silence_timeout, self.on_silence = float(silence_timeout), on_silence
        self.max_command_age, self.late_periods = int(max_command_age), int(late_periods)
        self.release_periods, self.release_ramp = int(release_periods), int(release_ramp)
        self.run_id, self.on_run_state = run_id, on_run_state
        self.gate = InstanceGate(len(self.names), rebind_after, clock)
        self.flow_window, self.flow_timeout = int(flow_window), float(flow_timeout)
        self.recorder_step = None                       # the recorder's progress (None: no recorder heard of)
        self.deferred = False                           # lockstep: every arm answered, waiting for the recorder
        self.blocked_since, self.flow_off, self.flow_waits, self.flow_wait_s = None, False, 0, 0.0
        self.held_steps = self.ramp = 0                 # steps integrated under the hold; ramp periods left
        self.duplicates = [0] * len(self.names)         # lockstep: further answers to an answered step (ignored)
        self.lost = False                               # the run was stopped because an arm went silent
        self.silence_reported = set()
        self.hold_stiffness, self.hold_damping = np.asarray(hold_stiffness, float), np.asarray(hold_damping, float)
        self.q_hold = None                              # per arm: the pose the safe hold keeps (None: not holding)
        self.hold_tau = None                            # per arm: the last hold torque (the release blends from it)
        n = len(self.names)
        self.cmd = [np.zeros(3) for _ in range(n)]     # last valid command per arm (zero-order hold)
        self.cmd_step = [-1] * n                        # step answered by that command
        self.rejected, self.late, self.missing, self.silent = [0] * n, [0] * n, [0] * n, [0] * n
        self.fresh, self.hold = [False] * n, [False] * n
        self.late_run, self.ok_run = [0] * n, [0] * n   # realtime: periods in a row beyond / within the delay margin
        self.holds = 0                                  # coordinated safe holds engaged so far
        self.reject_kinds = {}
        self.started = self.done = self.diverged = False
        self.resends = self.overruns = 0
        self.last_wall = 0.0
        self.wall_start = self.next_deadline = self.last_tick = None
        self.last_pub = clock()
        self.heard = [clock()] * len(self.names)        # wall time of each arm's last valid command
        self.step_pub = clock()                         # wall time the current state first went out
        self.tick_gaps = collections.deque(maxlen=100_000)   # recent realtime tick intervals (bounded)

    def set(self, name: str, value):
        """Apply an accepted run-time parameter change (coop_common.params.watch)."""
        if name == "rebind_after":
            self.gate.rebind_after = float(value)
        else:
            setattr(self, name, np.asarray(value, float) if name.startswith("hold_") else value)

    @property
    def held_time(self) -> float:
        """Sim time spent under the safe hold so far (s): the controllers' trajectory time is t - held_time."""
        return self.held_steps * self.period_s

    def _report_hold(self):
        if self.on_run_state is not None:
            self.on_run_state(self.plant.k, any(self.hold), self.held_time, self.holds, self.done)

    def counters(self) -> dict:
        held = any(self.hold)                           # the hold is coordinated: every arm is held, or none
        return dict(rejected=self.rejected, late=self.late, missing=self.missing, hold=[held] * len(self.hold),
                    saturated=self.plant.saturated)

    # -- command gate (the boundary) --------------------------------------------------------
    def reject(self, a: int, kind: str, detail: str):
        self.rejected[a] += 1
        n = self.reject_kinds.get((a, kind), 0) + 1
        self.reject_kinds[(a, kind)] = n
        if n == 1 or n % 1000 == 0:
            self.log.warning(f"{self.labels[a]}: rejected effort command ({kind}, {n} so far): {detail}")

    def validate(self, a: int, stamp_ns: int, effort, names):
        """(step, effort or None), or None to ignore. Effort None: the stamp answers `step` but the content is
        garbage (rejected; in lockstep the arm is then held at its last valid command)."""
        step = step_of_ns(stamp_ns, self.period_ns)
        k = self.plant.k
        if step is None:
            self.reject(a, "future", f"stamp {stamp_ns} ns is not on the {self.period_ns} ns step grid")
            return None
        if step < k and self.mode == "lockstep":
            if step == self.cmd_step[a]:
                self.duplicates[a] += 1          # a re-answer to a re-sent state that was answered already
            else:
                self.reject(a, "stale", f"answers step {step}, current step {k}")
            return None
        if step > k:
            self.reject(a, "future", f"answers step {step}, current step {k}")
            return None
        if self.mode == "realtime" and step <= self.cmd_step[a]:
            self.reject(a, "stale", f"answers step {step}, already have {self.cmd_step[a]}")
            return None
        eff = np.asarray(effort, float)
        if eff.shape != (3,):
            self.reject(a, "wrong_length", f"{eff.size} efforts, expected 3")
            return step, None
        if not np.all(np.isfinite(eff)):
            self.reject(a, "non_finite", f"effort {eff.tolist()}")
            return step, None
        if names and list(names) != self.names[a]:
            self.reject(a, "unknown_arm", f"joint names {list(names)}, expected {self.names[a]}")
            return step, None
        return step, eff

    def command(self, a: int, stamp_ns: int, effort, names=(), run_id="", instance=0):
        if self.done:
            return
        if run_id != self.run_id:
            return self.reject(a, "foreign_run", f"run id '{run_id}', this run is '{self.run_id}'")
        verdict = self.gate.admit(a, instance)        # the sim waits for exactly one publisher per arm, so the
        if verdict == "foreign":                      # first command binds the arm's controller
            return self.reject(a, "foreign_instance", f"instance {instance:#x}, the arm is bound to "
                               f"{self.gate.bound[a]:#x}")
        if verdict == "rebound":
            self.log.warning(f"{self.labels[a]}: bound controller silent for {self.gate.rebind_after:g} s or more; "
                             f"now bound to instance {instance:#x} (a restart) at step {self.plant.k}")
        v = self.validate(a, stamp_ns, effort, names)
        if v is None:
            return
        step, eff = v
        if self.mode == "lockstep" and self.cmd_step[a] == step:
            self.duplicates[a] += 1                   # one answer per arm per step: the first counts
            self.gate.heard(a)
            return
        if eff is None:
            if self.mode == "realtime" or self.cmd_step[a] == step:
                return                       # zero-order hold / a valid answer for this step is already in
            eff = self.cmd[a]                # lockstep: answered, but held at the last valid command
        if self.mode == "realtime" and step < self.plant.k:
            self.late[a] += 1
        self.cmd[a], self.cmd_step[a], self.fresh[a] = eff, step, True
        self.heard[a] = self.clock()
        self.gate.heard(a)
        if self.mode == "lockstep" and self.started and all(s == self.plant.k for s in self.cmd_step):
            self.deferred = True
            self._advance_when_flow_allows()

    # -- lockstep flow control (coop_common.flow) ------------------------------------------------
    def on_progress(self, step: int):
        """The recorder has received every per-step topic up to `step`."""
        self.recorder_step = max(int(step), self.recorder_step if self.recorder_step is not None else -1)
        self._advance_when_flow_allows()

    def _advance_when_flow_allows(self):
        if not self.deferred or self.done:
            return
        ahead = None if self.recorder_step is None else self.plant.k + 1 - self.recorder_step
        if self.flow_window > 0 and not self.flow_off and ahead is not None and ahead > self.flow_window:
            now = self.clock()
            if self.blocked_since is None:
                self.blocked_since, self.flow_waits = now, self.flow_waits + 1
            if now - self.blocked_since <= self.flow_timeout:
                return                                      # wait: on_progress or the next tick retries
            self.flow_off = True
            self.log.error(f"lockstep: the recorder has made no progress for {self.flow_timeout:g} s (it has step "
                           f"{self.recorder_step}, the sim is at {self.plant.k}); going on without waiting for it: "
                           "what it misses from now on is counted in the bag, not prevented")
        if self.blocked_since is not None:
            self.flow_wait_s += self.clock() - self.blocked_since
            self.blocked_since = None
        self.deferred = False
        self.advance()

    # -- schedulers -------------------------------------------------------------------------
    def _start(self) -> bool:
        if self.started:
            return True
        if not self.ready():
            return False
        self.started, self.wall_start = True, self.clock()
        self.heard = [self.wall_start] * len(self.names)
        self.step_pub = self.wall_start
        self._report_hold()
        self._publish()
        return True

    def check_silence(self):
        """Liveness: an arm without a valid command for `silence_timeout` s is lost. `stop` ends the run (the node
        exits 4); `wait` logs once and keeps the graph as it is (lockstep: frozen; realtime: the safe hold)."""
        if not self.started or self.done or self.silence_timeout <= 0:
            return
        now = self.clock()
        if self.mode == "lockstep":      # only an arm that owes the current step can be silent, since it was published
            owe = [a for a in range(len(self.names)) if self.cmd_step[a] != self.plant.k]
            silent = [a for a in owe if now - max(self.heard[a], self.step_pub) > self.silence_timeout]
        else:
            silent = [a for a in range(len(self.names)) if now - self.heard[a] > self.silence_timeout]
        self.silence_reported &= set(silent)
        new = [a for a in silent if a not in self.silence_reported]
        if not new:
            return
        who = ", ".join(self.labels[a] for a in silent)
        if self.on_silence == "stop":
            self.log.error(f"{who}: no valid command for {self.silence_timeout:g} s (at step {self.plant.k}); "
                           "stopping the run (on_silence: stop)")
            self.lost = True
            self.finish()
        else:
            self.log.warning(f"{who}: no valid command for {self.silence_timeout:g} s (at step {self.plant.k}); "
                             "waiting for it (on_silence: wait)")
            self.silence_reported |= set(new)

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
        if self.clock() - self.last_pub > self.resend_period:
            self.resends += 1
            self.log.warning(f"lockstep: no commands for step {self.plant.k} yet, re-publishing its state "
                             f"(commands seen for steps {self.cmd_step})")
            self._publish()

    def poll(self) -> float:
        """Realtime deadline scheduler: tick when due; return the time until the next deadline (s)."""
        if self.mode != "realtime" or self.done:
            return 0.05
        now = self.clock()
        if self.next_deadline is None:
            self.realtime_tick()
            if self.started:
                self.next_deadline = now + self.period_s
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
        k = self.plant.k
        was_held = any(self.hold)
        for a in range(len(self.names)):                      # the watchdog and the delay-margin guard
            if self.fresh[a]:
                self.silent[a] = 0
            else:
                self.missing[a] += 1
                self.silent[a] += 1
            in_margin = self.fresh[a] and k - self.cmd_step[a] < self.max_command_age
            self.late_run[a] = 0 if in_margin else self.late_run[a] + (k - self.cmd_step[a] >= self.max_command_age)
            self.ok_run[a] = self.ok_run[a] + 1 if in_margin else 0
            if not self.hold[a]:
                why = (f"no commands for {self.silent[a]} periods" if self.silent[a] >= self.watchdog_periods else
                       f"commands {self.max_command_age}+ periods old for {self.late_run[a]} periods (beyond the "
                       "delay margin)" if self.late_run[a] >= self.late_periods else None)
                if why:
                    others = any(self.hold)
                    self.hold[a] = True
                    self.holds += not others                   # coordinated holds engaged (not arms)
                    self.log.warning(f"{self.labels[a]}: {why}, safe hold"
                                     + ("" if others else " (every arm holds its pose at this moment)"))
            elif self.ok_run[a] >= self.release_periods:
                self.hold[a] = False
                self.log.info(f"{self.labels[a]}: commands resumed, watchdog hold released")
            self.fresh[a] = False
        if any(self.hold) != was_held:
            self.ramp = 0 if any(self.hold) else self.release_ramp
            if any(self.hold):
                self.q_hold = None            # engaged (also mid-blend): hold the pose of this moment, not an older one
            if not any(self.hold):
                self.log.info(f"safe hold released at step {k} after {self.held_time:.3f} s of holds in all; "
                              f"blending into the commands over {self.release_ramp} periods")
            self._report_hold()
        self.advance()

    # -- shared -----------------------------------------------------------------------------
    def torques(self) -> list:
        """The commands, or, while any arm is held, the coordinated safe hold of every arm; after a release,
        for `release_ramp` periods, the blend (1 - w) tau_hold + w command with w rising linearly to 1, where
        tau_hold is the last hold torque, frozen at the release (bumpless transfer from the drive's last output):
        the hold's PD about the old pose would otherwise pull back the arms that the controllers move on."""
        held = any(self.hold)
        if not held and (self.ramp <= 0 or self.hold_tau is None):
            self.q_hold = self.hold_tau = None
            self.ramp = 0
            return list(self.cmd)
        if held:
            if self.q_hold is None:                            # the fault just happened: keep this pose
                self.q_hold = [self.plant.joint_state(a + 1)[0] for a in range(len(self.names))]
            self.hold_tau = [self.plant.hold_torque(a, self.q_hold[a], self.hold_stiffness, self.hold_damping)
                             for a in range(len(self.names))]
            self.held_steps += 1
            return list(self.hold_tau)
        w = 1.0 - self.ramp / (self.release_ramp + 1.0)       # 1/(N+1), 2/(N+1), ..., N/(N+1), then the commands
        self.ramp -= 1
        return [(1.0 - w) * h + w * c for h, c in zip(self.hold_tau, self.cmd)]

    def advance(self):
        """Integrate one period with the held commands, publish the new state (both modes)."""
        taus = self.torques()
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
        if self.n_steps >= 0 and self.plant.k >= self.n_steps:
            self.finish()

    def finish(self):
        if self.done:
            return
        self.done = True
        if self.started:
            self._report_hold()                       # finished: the other nodes may leave (exit_with_sim)
        wall = self.clock() - (self.wall_start if self.wall_start is not None else self.clock())
        self.log.info(f"done: {self.plant.k} steps in {wall:.2f} s wall ({self.plant.k / max(wall, 1e-9):.0f} steps/s); "
                      f"rejected={self.rejected} late={self.late} missing={self.missing} "
                      f"saturated={self.plant.saturated} resends={self.resends} duplicates={self.duplicates} "
                      f"rebinds={self.gate.rebinds} holds={self.holds} held={self.held_time:.3f} s "
                      f"overruns={self.overruns} recorder waits={self.flow_waits} ({self.flow_wait_s:.2f} s)")
        if self.tick_gaps:
            g = np.asarray(self.tick_gaps) * 1e3
            self.log.info(f"realtime tick interval (last {len(g)}): p50 {np.percentile(g, 50):.3f} ms, "
                          f"p99 {np.percentile(g, 99):.3f} ms, max {g.max():.3f} ms (period {self.period_s * 1e3:.3f} ms)")
