"""What a controller does about the run around it, without ROS (docs/architecture.md, "Faults and restarts"):

- identity: bind to the first run id seen (coop_common.identity.RunBinding); the sim's RunState of that run
  only is taken;
- the coordinated hold: while the sim holds the graph, x_d is frozen (trajectory time stops) and the law's
  adapted state is not changed (each step's update is undone), so a held arm never winds up its integrators;
  afterwards the law follows the re-timed trajectory x_d(t - held_time);
- resume: the law's state is checkpointed every `checkpoint_period` s of sim time into `checkpoint_file`
  (atomically), and a controller restarted in the same run resumes from it (a checkpoint of another run, arm
  or law is ignored, with a log line).
"""
from __future__ import annotations

import os
import time

import numpy as np

from coop_common.contract import step_time
from coop_common.identity import RunBinding
from coop_common.spec import Spec

from .laws import get_state, set_state

SPECS = [
    Spec("checkpoint_file", "", "write the law's adapted state here every checkpoint_period (atomically); a "
         "controller restarted in the same run resumes from it; empty = no checkpoints (a restart starts from the "
         "believed base and zero integrators)"),
    Spec("checkpoint_period", 0.2, "sim time between checkpoints", "s", lo=0.0, lo_open=True, hi=3600.0),
    Spec("exit_with_sim", True, "exit (code 0) when the sim says the run is over (/sim/run_state finished); false = "
         "stay for the next run"),
]


class Supervisor:
    def __init__(self, ctrl, rate: float, checkpoint_file: str = "", checkpoint_period: float = 0.2, log=None,
                 max_law_failures: int = 3, exit_with_sim: bool = True):
        self.ctrl, self.rate, self.file, self.log = ctrl, float(rate), checkpoint_file, log
        self.failures, self.max_failures = 0, int(max_law_failures)
        self.exit_with_sim, self.finished = bool(exit_with_sim), False
        if checkpoint_file and not os.path.isdir(os.path.dirname(os.path.abspath(checkpoint_file))):
            raise ValueError(f"checkpoint_file '{checkpoint_file}': its directory does not exist")
        self.every = max(1, int(round(checkpoint_period * rate)))
        self.run = RunBinding()
        self.hold, self.hold_step, self.held_time, self.holds = False, 0, 0.0, 0
        self.state_known = False          # a RunState of the bound run has come: the hold is known (see ready())
        self.resumed_from = None          # step of the checkpoint this controller resumed from
        self.final_step, self.finished_at = None, None   # the run's last step, and when 'finished' came
        self.saved = 0

    # -- run state -------------------------------------------------------------------------
    def on_run_state(self, run_id: str, step: int, hold: bool, held_time: float, holds: int,
                     finished: bool = False) -> bool:
        """The sim's latched RunState; False (ignored, counted) if it is of another run."""
        if not self.run.accept(run_id):
            return False
        self.hold, self.hold_step, self.held_time, self.holds = bool(hold), int(step), float(held_time), int(holds)
        self.state_known = True
        if finished and not self.finished and self.log is not None:
            self.log.info(f"the sim says run {run_id} is over (step {step})"
                          + ("; exiting (exit_with_sim)" if self.exit_with_sim else "; staying (exit_with_sim: false)"))
        if finished and not self.finished:
            self.final_step, self.finished_at = int(step), time.monotonic()
        self.finished = self.finished or bool(finished)
        return True

    def leave(self, answered) -> bool:
        """The run is over, this node was asked to leave with it, and it has answered the run's last state (step
        `answered`; that state and the 'finished' run state come on different topics, in either order), or 1 s
        has passed without it."""
        if not (self.finished and self.exit_with_sim):
            return False
        return answered is not None and answered >= self.final_step or time.monotonic() - self.finished_at > 1.0

    def trajectory_time(self, k: int) -> float:
        """Trajectory time of step k: t_k - held_time; frozen at the hold's first step while the sim holds."""
        if self.hold:
            return step_time(min(k, self.hold_step), self.rate) - self.held_time
        return step_time(k, self.rate) - self.held_time

    # -- the step --------------------------------------------------------------------------
    def step(self, k: int, law_step):
        """Run `law_step()` (the law's step at step k): during a hold its state change is undone; otherwise
        a checkpoint is written every `every` steps."""
        if self.hold:
            before = get_state(self.ctrl)
            res = law_step()
            set_state(self.ctrl, before)
        else:
            res = law_step()
        if not np.all(np.isfinite(res.tau)):          # a failure like a raise: it must not reset the count below
            raise ValueError(f"non-finite torque {res.tau.tolist()}")
        if not self.hold and self.file and k % self.every == 0:
            self.save(k)
        self.failures = 0
        return res

    def law_failed(self, k: int, exc) -> bool:
        """The law raised at step k (singular, non-finite torque): log; True once it failed `max_law_failures`
        steps in a row, i.e. it has diverged (the node exits 3 and the sim's watchdog holds the arm)."""
        self.failures += 1
        if self.log is not None:
            self.log.error(f"step {k}: control law failed ({exc}); not answering this state ({self.failures} in a row)",
                           throttle_duration_sec=1.0)
        if self.failures < self.max_failures:
            return False
        if self.log is not None:
            self.log.error(f"the control law has failed {self.failures} times in a row: it has diverged; exiting "
                           "(code 3) so that the sim holds the arm")
        return True

    # -- checkpoints -----------------------------------------------------------------------
    def _meta(self) -> dict:
        c = self.ctrl
        return dict(run_id=self.run.run_id or "", arm=c.arm, law=c.law, variant=c.variant)

    def save(self, k: int):
        if not self.file:                       # no checkpoints (never set, or stopped after a failed write)
            return
        tmp = f"{self.file}.tmp.npz"
        meta = {f"meta_{n}": np.array(v) for n, v in self._meta().items()}
        try:
            np.savez(tmp, step=np.array(k), **meta, **{f"state_{n}": v for n, v in get_state(self.ctrl).items()})
            os.replace(tmp, self.file)          # atomic: a kill -9 leaves the previous checkpoint or this one
        except OSError as exc:                  # e.g. a full disk: control goes on, checkpoints stop
            if os.path.exists(tmp):
                os.remove(tmp)
            self._say(f"checkpoint {self.file} not written ({exc}); no more checkpoints in this run")
            self.file = ""
            return
        self.saved += 1

    def save_last(self, k):
        """On shutdown: the state after the last answered step k (None: nothing answered, nothing written)."""
        if self.file and k is not None:
            self.save(k)

    def resume(self):
        """Load this run's checkpoint, if there is one: the step it was written at, or None."""
        if not self.file or not os.path.exists(self.file):
            return None
        try:
            with np.load(self.file) as z:
                meta = {n: z[f"meta_{n}"].item() for n in self._meta()}
                state = {n: z[f"state_{n}"] for n in self.ctrl.STATE}
                step = int(z["step"])
        except (OSError, KeyError, ValueError) as exc:
            self._say(f"checkpoint {self.file} unreadable ({exc}); starting from the believed base")
            return None
        if meta != self._meta():
            self._say(f"checkpoint {self.file} is of {meta}, not of this {self._meta()}; starting from the believed base")
            return None
        set_state(self.ctrl, state)
        self.resumed_from = step
        self._say(f"resumed the law's state from checkpoint {self.file} (step {step})")
        return step

    def _say(self, msg: str):
        if self.log is not None:
            self.log.warning(msg)
