"""The sim's stepping policies, each a small object on one typed settings object (no rclpy). `stepper.Stepper` composes
them around one Plant; every policy takes its clock readings as arguments, so each is unit-tested alone.

- `StepperSettings`: every parameter of the policies, documented once (its specs are `SPECS`);
- `CommandGate`: the boundary: a command is taken only with this run's id, from the controller instance the arm is
  bound to, answering a step on the grid, with three finite efforts for the arm's joints; everything else is counted;
- `FlowControl`: lockstep never runs more than `flow_window` steps ahead of the recorder's progress;
- `Watchdog`: realtime: missing and late commands per arm, and when they put an arm in the safe hold or release it;
- `SafeHold`: the coordinated safe hold (every arm keeps its pose at the fault, with gravity feed-forward) and the
  bumpless release ramp;
- `SilenceDetector`: an arm without a valid command for `silence_timeout` s is lost;
- `graph_missing`: before the start, what the graph still lacks, in words a user can act on.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coop_common.auth import Authenticator
from coop_common.contract import DELAY_MARGIN_S, step_of_ns
from coop_common.flow import FLOW_WINDOW, WRITER_DEPTH
from coop_common.identity import REBIND_AFTER_S, InstanceGate
from coop_common.spec import doc, specs_of

REJECT_KINDS = ("non_finite", "wrong_length", "unknown_arm", "stale", "future", "foreign_run", "foreign_instance")
MODES = ("lockstep", "realtime")


@dataclass
class StepperSettings:
    """The stepping policy's parameters (the sim node declares them; all but `mode` can change at run time)."""
    mode: str = field(default="lockstep", metadata=doc(
        "lockstep (deterministic, waits for every command) | realtime (wall clock)", choices=MODES))
    resend_period: float = field(default=0.5, metadata=doc(
        "lockstep, and realtime until every arm has answered step 0: re-publish the current state after this long "
        "without every command", "s", lo=0.0, lo_open=True,
        read_only=False))
    watchdog_timeout: float = field(default=0.032, metadata=doc(
        "realtime: time without a fresh command before the safe hold; meanwhile the plant keeps the last command (the "
        "burst margin: 32 ms moves the disc 0.02 mm under ANNR and PID, docs/control.md)", "s", lo=0.0, lo_open=True,
        hi=10.0, read_only=False))
    command_delay_margin: float = field(default=DELAY_MARGIN_S, metadata=doc(
        "realtime: how much older than the step it is applied at a command's state may be and still be within the "
        "delay margin, a time whatever the rate (every law tracks with 8 ms of extra delay at 250 Hz and at 1 kHz, PID "
        "fails at 12 ms: scripts/delay_margin.py, docs/control.md); older commands are applied and counted",
        "s", lo=0.0, hi=10.0, read_only=False))
    late_timeout: float = field(default=0.02, metadata=doc(
        "realtime: commands beyond the delay margin for this long in a row put the graph in the safe hold", "s",
        lo=0.0, lo_open=True, hi=10.0, read_only=False))
    release_ramp: int = field(default=50, metadata=doc(
        "realtime: periods over which the torque is blended from the hold to the commands after a release (bumpless "
        "transfer; 0 = switch at once)", lo=0, hi=100_000, read_only=False))
    rebind_after: float = field(default=REBIND_AFTER_S, metadata=doc(
        "a command from a new controller instance of an arm is taken (a restart) only once the bound instance has sent "
        "nothing for this long; before, it is rejected (foreign_instance)", "s", lo=0.0, read_only=False))
    release_periods: int = field(default=10, metadata=doc(
        "realtime: periods of fresh, in-margin commands before a hold is released", lo=1, hi=1_000_000,
        read_only=False))
    silence_timeout: float = field(default=10.0, metadata=doc(
        "an arm with no valid command for this long is lost; 0 = never", "s", lo=0.0, read_only=False))
    on_silence: str = field(default="wait", metadata=doc(
        "when an arm is lost: wait (hold, log once, go on when it is back) | stop (end the run, exit code 4)",
        choices=("wait", "stop"), read_only=False))
    flow_window: int = field(default=FLOW_WINDOW, metadata=doc(
        "lockstep: never publish a step more than this many steps ahead of the recorder's progress "
        "(/recorder/progress), so no writer history overwrites a sample it has not received; must stay below the "
        f"writers' depth {WRITER_DEPTH}; 0 = off", "steps", lo=0, hi=WRITER_DEPTH - 1))
    flow_timeout: float = field(default=5.0, metadata=doc(
        "lockstep: a recorder without progress for this long is given up on (logged once; the run goes on and its "
        "losses are counted in the bag)", "s", lo=0.0, lo_open=True, read_only=False))
    hold_stiffness: tuple = field(default=(3000.0, 3000.0, 1000.0), metadata=doc(
        "safe hold: joint stiffness about the pose at the fault", "N m/rad", lo=0.0, read_only=False))
    hold_damping: tuple = field(default=(60.0, 60.0, 30.0), metadata=doc(
        "safe hold: joint damping (stable down to 100 Hz, test_linear)", "N m s/rad", lo=0.0, read_only=False))

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got '{self.mode}'")
        self.hold_stiffness = tuple(float(v) for v in self.hold_stiffness)
        self.hold_damping = tuple(float(v) for v in self.hold_damping)

    @property
    def realtime(self) -> bool:
        return self.mode == "realtime"


SPECS = specs_of(StepperSettings)


class CommandGate:
    """The last valid command of each arm (zero-order hold), the step it answers, and every rejection by kind.
    `log` has warning(msg); arms are indexed 0..n-1 in `joint_names` order."""

    def __init__(self, settings: StepperSettings, joint_names, period_ns: int, run_id: str, log, clock, auth=None,
                 writers=None):
        self.settings = settings
        self.auth = auth if auth is not None else Authenticator(None)
        self.names = [list(n) for n in joint_names]
        self.labels = [n[0].rsplit("_", 1)[0] if n else f"arm index {i}" for i, n in enumerate(self.names)]
        self.period_ns = int(period_ns)
        self.run_id = run_id
        self.log = log
        self.instances = InstanceGate(len(self.names), settings.rebind_after, clock, writers)
        n = len(self.names)
        self.cmd = [np.zeros(3) for _ in range(n)]
        self.cmd_step = [-1] * n
        self.fresh = [False] * n
        self.rejected = [0] * n
        self.late = [0] * n
        self.duplicates = [0] * n
        self.kinds = {}

    def reject(self, a: int, kind: str, detail: str):
        self.rejected[a] += 1
        n = self.kinds.get((a, kind), 0) + 1
        self.kinds[(a, kind)] = n
        if n == 1 or n % 1000 == 0:
            self.log.warning(f"{self.labels[a]}: rejected effort command ({kind}, {n} so far): {detail}")

    def validate(self, a: int, stamp_ns: int, effort, names, k: int, newest: bool = False):
        """(step, effort or None), or None to ignore. Effort None: the stamp answers `step` but the content is
        garbage (rejected; in lockstep the arm is then held at its last valid command). `newest`: the command names
        no step and answers the newest state (the ros2_control interface): the last one received replaces one already
        taken for this step, as JointGroupEffortController applies the last command it received."""
        step = step_of_ns(stamp_ns, self.period_ns)
        realtime = self.settings.realtime
        if step is None:
            self.reject(a, "future", f"stamp {stamp_ns} ns is not on the {self.period_ns} ns step grid")
            return None
        if step < k and not realtime:
            if step == self.cmd_step[a]:
                self.duplicates[a] += 1          # a re-answer to a re-sent state that was answered already
            else:
                self.reject(a, "stale", f"answers step {step}, current step {k}")
            return None
        if step > k:
            self.reject(a, "future", f"answers step {step}, current step {k}")
            return None
        if realtime and (step < self.cmd_step[a] or step == self.cmd_step[a] and not newest):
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

    def take(self, a: int, k: int, stamp_ns: int, effort, names=(), run_id="", instance=0, mac=b"",
             newest: bool = False) -> bool:
        """A command of arm `a` while the plant is at step k: True if it is a new valid answer (then `cmd[a]`).
        With a run key, a command without a valid MAC is refused first: it can neither bind nor rebind the arm."""
        if not self.auth.command_ok(run_id, instance, stamp_ns, names, effort, mac):
            self.reject(a, "unauthenticated", f"instance {int(instance):#x}: no valid MAC for this run's key")
            return False
        if run_id != self.run_id:
            self.reject(a, "foreign_run", f"run id '{run_id}', this run is '{self.run_id}'")
            return False
        self.instances.rebind_after = self.settings.rebind_after
        verdict = self.instances.admit(a, instance)      # the sim waits for exactly one publisher per arm, so the
        if verdict == "foreign":                         # first command binds the arm's controller
            self.reject(a, "foreign_instance", f"instance {instance:#x}, the arm is bound to "
                        f"{self.instances.bound[a]:#x}")
            return False
        if verdict == "still_there":
            self.reject(a, "foreign_instance", f"instance {instance:#x}: the bound instance "
                        f"{self.instances.bound[a]:#x} is silent but still on the graph; not rebound")
            return False
        if verdict == "rebound":
            self.log.warning(f"{self.labels[a]}: bound controller silent for {self.settings.rebind_after:g} s or "
                             f"more; now bound to instance {instance:#x} (a restart) at step {k}")
        v = self.validate(a, stamp_ns, effort, names, k, newest)
        if v is None:
            return False
        step, eff = v
        realtime = self.settings.realtime
        if not realtime and self.cmd_step[a] == step:
            self.duplicates[a] += 1                      # one answer per arm per step: the first counts
            self.instances.heard(a)
            return False
        if eff is None:
            if realtime or self.cmd_step[a] == step:
                return False                 # zero-order hold / a valid answer for this step is already in
            eff = self.cmd[a]                # lockstep: answered, but held at the last valid command
        if realtime and step < k:
            self.late[a] += 1
        self.cmd[a] = eff
        self.cmd_step[a] = step
        self.fresh[a] = True
        self.instances.heard(a)
        return True

    def all_answered(self, k: int) -> bool:
        return all(s == k for s in self.cmd_step)


class FlowControl:
    """Lockstep: step k+1 goes out only while k+1 - (the recorder's progress) <= flow_window; a recorder without
    progress for flow_timeout s is given up on, once, loudly."""

    def __init__(self, settings: StepperSettings, log):
        self.settings = settings
        self.log = log
        self.recorder_step = None          # the recorder's progress (None: no recorder heard of)
        self.blocked_since = None
        self.off = False
        self.waits = 0
        self.wait_s = 0.0

    def progress(self, step: int):
        self.recorder_step = max(int(step), self.recorder_step if self.recorder_step is not None else -1)

    def allows(self, k: int, now: float) -> bool:
        """May step k+1 go out now (the plant is at k)?"""
        window = self.settings.flow_window
        ahead = None if self.recorder_step is None else k + 1 - self.recorder_step
        if window > 0 and not self.off and ahead is not None and ahead > window:
            if self.blocked_since is None:
                self.blocked_since = now
                self.waits += 1
            if now - self.blocked_since <= self.settings.flow_timeout:
                return False
            self.off = True
            self.log.error(f"lockstep: the recorder has made no progress for {self.settings.flow_timeout:g} s (it "
                           f"has step {self.recorder_step}, the sim is at {k}); going on without waiting for it: "
                           "what it misses from now on is counted in the bag, not prevented")
        if self.blocked_since is not None:
            self.wait_s += now - self.blocked_since
            self.blocked_since = None
        return True


class Watchdog:
    """Realtime, every period: an arm with no fresh command for `watchdog_timeout` s, or with commands beyond the
    delay margin (`command_delay_margin`) for `late_timeout` s, must be held; `release_periods` fresh in-margin
    periods release it. The settings are times, so the same margin holds at every rate."""

    def __init__(self, settings: StepperSettings, n_arms: int, period_ns: int):
        self.settings = settings
        self.period_ns = int(period_ns)
        self.missing = [0] * n_arms
        self.silent = [0] * n_arms         # periods in a row without a fresh command
        self.late_run = [0] * n_arms       # periods in a row beyond the delay margin
        self.ok_run = [0] * n_arms         # periods in a row within it
        # fresh commands by age in periods: 0 .. the margin's, and in the last bin those beyond it at the start
        self.ages = [[0] * (self.margin_periods() + 2) for _ in range(n_arms)]

    def margin_periods(self) -> int:
        """The oldest command age (periods) within the delay margin: 2 at 250 Hz, 8 at 1 kHz for 8 ms."""
        return round(self.settings.command_delay_margin * 1e9) // self.period_ns

    def tick(self, a: int, k: int, fresh: bool, cmd_step: int, held: bool):
        """One period of arm `a` at step k: 'hold' (with the reason), 'release', or None."""
        s = self.settings
        if fresh:
            self.silent[a] = 0
        else:
            self.missing[a] += 1
            self.silent[a] += 1
        age = k - cmd_step
        if fresh:
            bins = self.ages[a]
            bins[min(age, len(bins) - 1)] += 1
        margin = self.margin_periods()
        in_margin = fresh and age <= margin
        self.late_run[a] = 0 if in_margin else self.late_run[a] + (age > margin)
        self.ok_run[a] = self.ok_run[a] + 1 if in_margin else 0
        if held:
            return ("release", "") if self.ok_run[a] >= s.release_periods else None
        silent_ns = self.silent[a] * self.period_ns
        if silent_ns >= round(s.watchdog_timeout * 1e9):
            return "hold", f"no commands for {silent_ns / 1e6:g} ms ({self.silent[a]} periods)"
        late_ns = self.late_run[a] * self.period_ns
        if self.late_run[a] and late_ns >= round(s.late_timeout * 1e9):
            return "hold", (f"commands {margin + 1}+ periods old for {self.late_run[a]} periods ({late_ns / 1e6:g} "
                            f"ms; beyond the {s.command_delay_margin * 1e3:g} ms delay margin)")
        return None


class SafeHold:
    """What a drive does on a fault (Plant.hold_torque): a stiff joint PD about the pose at the moment of the fault
    plus gravity feed-forward, so the load stays where it is. Coordinated: while any arm is held, every arm is held
    about its own pose then. On release the torque is blended from the last hold torque to the commands over
    `release_ramp` periods (bumpless transfer)."""

    def __init__(self, settings: StepperSettings, n_arms: int):
        self.settings = settings
        self.n = n_arms
        self.hold = [False] * n_arms
        self.holds = 0                  # coordinated holds engaged so far
        self.held_steps = 0             # steps integrated under the hold
        self.ramp = 0                   # release-ramp periods left
        self.q_hold = None              # per arm: the pose the hold keeps (None: not holding)
        self.hold_tau = None            # per arm: the last hold torque (the release blends from it)

    @property
    def active(self) -> bool:
        return any(self.hold)

    def engage(self, a: int) -> bool:
        """Hold arm `a`; True if this starts a coordinated hold."""
        first = not self.active
        self.hold[a] = True
        self.holds += first
        return first

    def release(self, a: int):
        self.hold[a] = False

    def changed(self, now_held: bool):
        """The coordinated hold was just engaged (hold the pose of this moment, also mid-blend) or released."""
        self.ramp = 0 if now_held else self.settings.release_ramp
        if now_held:
            self.q_hold = None

    def torques(self, plant, cmds) -> list:
        """The commands, or, while any arm is held, the hold of every arm; after a release, for `release_ramp`
        periods, the blend (1 - w) tau_hold + w command with w rising linearly to 1, where tau_hold is the last
        hold torque, frozen at the release: the hold's PD about the old pose would otherwise pull back the arms
        that the controllers move on."""
        if not self.active and (self.ramp <= 0 or self.hold_tau is None):
            self.q_hold = None
            self.hold_tau = None
            self.ramp = 0
            return list(cmds)
        if self.active:
            if self.q_hold is None:                            # the fault just happened: keep this pose
                self.q_hold = [plant.joint_state(a + 1)[0] for a in range(self.n)]
            kp = np.asarray(self.settings.hold_stiffness)
            kd = np.asarray(self.settings.hold_damping)
            self.hold_tau = [plant.hold_torque(a, self.q_hold[a], kp, kd) for a in range(self.n)]
            self.held_steps += 1
            return list(self.hold_tau)
        w = 1.0 - self.ramp / (self.settings.release_ramp + 1.0)   # 1/(N+1), ..., N/(N+1), then the commands
        self.ramp -= 1
        return [(1.0 - w) * h + w * c for h, c in zip(self.hold_tau, cmds)]


class SilenceDetector:
    """An arm without a valid command for `silence_timeout` s is lost; each is reported once until it is heard."""

    def __init__(self, settings: StepperSettings, n_arms: int, now: float):
        self.settings = settings
        self.heard = [now] * n_arms        # clock time of each arm's last valid command
        self.reported = set()

    def restart(self, now: float):
        self.heard = [now] * len(self.heard)

    def new_silent(self, now: float, owed, since: float) -> tuple:
        """(every silent arm, the ones newly silent): among `owed` (the arms that owe an answer), those not heard
        for silence_timeout s since max(their last command, `since`)."""
        timeout = self.settings.silence_timeout
        if timeout <= 0:
            return [], []
        silent = [a for a in owed if now - max(self.heard[a], since) > timeout]
        self.reported &= set(silent)
        new = [a for a in silent if a not in self.reported]
        return silent, new


def graph_missing(arms, state_subs, command_pubs, extra: int, other_subs) -> list[str]:
    """What keeps the sim from starting, [] when nothing: `state_subs` and `command_pubs` per arm (subscribers of its
    joint_states, publishers of its effort_command), `extra` the subscribers expected beyond the controllers
    (`extra_subscribers`, the recorder) and `other_subs` the subscriber count of each of the sim's other topics."""
    out = []
    none = [a for a, n in zip(arms, command_pubs) if n == 0]
    many = [f"arm{a}: {n}" for a, n in zip(arms, command_pubs) if n > 1]
    if none:
        out.append(f"no controller yet on arm {', '.join(map(str, none))} (no command publisher)")
    if many:
        out.append(f"more than one command publisher ({', '.join(many)}): waiting for exactly 1 per arm")
    deaf = [a for a, s, n in zip(arms, state_subs, command_pubs) if n >= 1 and s < 1]
    if deaf:
        out.append(f"arm {', '.join(map(str, deaf))}: a command publisher but no joint_states subscriber yet")
    if extra:
        want = [1 + extra if n >= 1 else extra for n in command_pubs]
        if any(s < w for s, w in zip(state_subs, want)) or any(n < extra for n in other_subs):
            out.append(f"no recorder yet (extra_subscribers:={extra} expects {extra} more subscriber(s) on every topic): "
                       f"start one, or drop extra_subscribers:={extra} to run without one")
    return out
