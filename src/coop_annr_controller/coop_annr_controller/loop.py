"""The controller's step protocol, without ROS: the one object the controller node and the batch runner both drive.

A loop owns one control-law core, its Supervisor (run identity, the coordinated hold, checkpoints) and the
PeerExchange (the timing rule of coop_common.exchange). Its inputs are events: a joint state (`on_state`), a peer's
estimate (`on_peer`) and an object-sensor sample (`on_sample`). Each returns the list of things to send, in the
order they must go out:

- `EstimateOut`: this arm's estimate of a step (Eqs. 3-4), for the peers' e_s (Eq. 12);
- `CommandOut`: the torque answering a step (its stamp is the answered state's);
- `Answered`: a step was computed (for the status, the 3D views and the batch runner's record).

The rules (docs/architecture.md, "Timing" and "Faults and restarts"):

1. Nothing is answered before the graph is ready (`graph_ready()`, the run bound and, when joining after step 0, the
   hold known). The check is made until the first answer only.
2. State k is answered once. A re-sent state k that was answered gets the same command again; a re-sent state
   (answered or still waiting for a peer) also re-sends this arm's last two estimates, which a restarted peer needs.
   An older state is ignored.
3. At step k the arm publishes its estimate k, and answers with each peer's estimate of step max(k-1, 0). In
   lockstep it waits for it; an estimate not yet sent is never held back while it waits. At step 0, and for a law
   that uses no peer, the estimate goes out before the command.
4. Lockstep waits for every object-sensor sample due by step k (the law's calibration says which); a sample that
   arrives resumes the waiting state.
5. The first step of a controller restarted in the same run resumes the law's state from its checkpoint.
6. A law that raises or returns a non-finite torque sends nothing for that step; `max_law_failures` failures in a
   row set `diverged`.
7. No command leaves beyond the drives' limits: a torque beyond `torque_limit` is clipped to it (per joint) and the
   command is counted in `clipped`; the sim's own clipping stays as the last line.
8. A change of the law's run-time gains (`retune`) waits for the next new state: that step and every later one are
   computed with it. The step is logged and kept in `retuned`, so a batch run can apply the same change at the same
   step (`batch run --set-at`) and give the same run.
9. Realtime: the law integrates its consensus terms (Eq. 25, D9) over the estimate pairs completed since its last
   step, each pair once (exchange.SyncLedger, docs/control.md D5c), not over the e_s of the pair it answered with.
"""
from __future__ import annotations

import collections
import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from coop_common.auth import Authenticator
from coop_common.contract import step_of_ns
from coop_common.exchange import PeerExchange, SyncLedger

from .factory import check_retune, retune
from .laws import Estimate, StepResult


@dataclass(frozen=True)
class EstimateOut:
    k: int
    stamp: object
    estimate: Estimate


@dataclass(frozen=True)
class CommandOut:
    k: int
    stamp: object
    tau: np.ndarray


@dataclass(frozen=True)
class Answered:
    k: int
    stamp: object
    own: Estimate
    result: StepResult
    peer_step: int          # the oldest peer step the answer used (k itself for a law without peers)
    compute_s: float        # wall time of the law's step


@dataclass
class _Pending:
    k: int
    stamp: object
    q: np.ndarray
    qd: np.ndarray
    own: Estimate


class NullLog:
    """A logger that says nothing (the batch runner's)."""

    def info(self, msg, **kw):
        pass

    def warning(self, msg, **kw):
        pass

    def error(self, msg, **kw):
        pass


def _text(v) -> str:
    return str(list(v)) if isinstance(v, (tuple, list)) else f"{v:g}" if isinstance(v, float) else str(v)


class ControlLoop:
    """`graph_ready()` says whether the transport around the loop is up (the node: its publishers and subscribers
    are matched); `log` has info/warning/error(msg, **kw)."""

    def __init__(self, ctrl, supervisor, peers, *, realtime: bool = False, period_ns: int, graph_ready=None,
                 log=None, clock=time.perf_counter, auth=None, torque_limit=None):
        self.ctrl = ctrl
        self.torque_limit = None if torque_limit is None else np.asarray(torque_limit, float)
        self.auth = auth if auth is not None else Authenticator(None)
        self.sup = supervisor
        self.exchange = PeerExchange(peers, realtime=realtime)
        self.realtime = bool(realtime)
        self.ledger = SyncLedger(self.exchange) if realtime and ctrl.needs_peer else None   # rule 9
        self.period_ns = int(period_ns)
        self.graph_ready = graph_ready if graph_ready is not None else (lambda: True)
        self.log = log if log is not None else NullLog()
        self.clock = clock
        self.pending = None             # the state waiting for a peer's estimate (or an object-sensor sample)
        self.unsent = None              # this arm's estimate of the pending state, until it is sent
        self.deferred = None            # lockstep: (stamp_ns, stamp, q, qd) waiting for an object-sensor sample
        self.sent = collections.deque(maxlen=2)    # the last two estimates sent (k-1, k): a restarted peer needs them
        self.last_answer = None         # CommandOut of the last answered step (re-sent for a re-sent state)
        self.started = False
        self.diverged = False
        self.steps = 0
        self.rejected = 0
        self.samples = 0
        self.clipped = 0
        self.queued = {}                # run-time gain changes waiting for the next new state (rule 8)
        self.retuned = []               # (step, {gain: (old, new)}) as applied

    @property
    def answered(self):
        """The last answered step, or None."""
        return self.last_answer.k if self.last_answer is not None else None

    def retune(self, changes: dict):
        """Queue new values of the law's run-time gains ({field: value}) for the next new state; a gain that cannot
        change, or a value outside its spec, raises ParameterError here, before anything is queued."""
        self.queued.update(check_retune(self.ctrl.law, self.ctrl.variant, changes))

    def _apply_gains(self, k: int):
        if not self.queued:
            return
        changes = self.queued
        self.queued = {}
        done = retune(self.ctrl, changes)
        self.retuned.append((k, done))
        said = ", ".join(f"gains.{n} = {_text(new)} (was {_text(old)})" for n, (old, new) in done.items())
        self.log.info(f"step {k}: {said}, from this step on")

    def reject(self, what: str) -> list:
        self.rejected += 1
        self.log.warning(f"rejected {what}", throttle_duration_sec=5.0)
        return []

    # -- events ---------------------------------------------------------------------------
    def on_state(self, stamp_ns: int, stamp, q, qd) -> list:
        """The sim's joint state stamped `stamp_ns` (its message stamp `stamp` is handed back in the outputs)."""
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        if q.shape != (3,) or qd.shape != (3,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return self.reject(f"joint state: position {q.tolist()}, velocity {qd.tolist()}")
        k = step_of_ns(stamp_ns, self.period_ns)
        if k is None:
            return self.reject(f"joint state stamped {stamp_ns} ns: not on this controller's {self.period_ns} ns grid "
                               "(does the sim run at the same rate?)")
        waiting = self.pending is not None and self.pending.k == k
        answered = self.answered
        if waiting or answered is not None and k <= answered:
            return self._again(k, waiting)
        self.started = self.started or self._ready(k)
        if not self.started:
            self.log.info("waiting for the graph (run id+state, peer, recorder)", throttle_duration_sec=2.0)
            return []
        sensor = getattr(self.ctrl, "sensor", None)
        if sensor is not None and not self.realtime and sensor.waiting(k):
            self.deferred = (stamp_ns, stamp, q, qd)
            return []
        if self.steps == 0 and self.pending is None and self.sup.resumed_from is None:
            self.sup.resume()
        self._apply_gains(k)
        out = self._flush()
        own = self.ctrl.estimate(k, q, qd)
        self.pending = _Pending(k, stamp, q, qd, own)
        self.unsent = EstimateOut(k, stamp, own)
        if k == 0 or not self.ctrl.needs_peer:
            out += self._flush()
        return out + self._try_answer()

    def on_peer(self, est: Estimate, run_id: str = "", instance: int = 0, mac=b"") -> list:
        """A peer's estimate (its run id, writer instance and MAC). With a run key, one without a valid MAC is
        refused before the exchange sees it, so it can neither bind nor evict the bound peer's estimates."""
        if not self.auth.estimate_ok(run_id, instance, est.arm, est.step, est.pose, est.pose_rate, est.base, mac):
            return self.reject(f"estimate of arm {est.arm} from instance {int(instance):#x}: not authenticated")
        if not self.exchange.accepts(est.arm):
            return self.reject(f"estimate of arm {est.arm}, not a peer of this arm")
        if not (np.all(np.isfinite(est.pose)) and np.all(np.isfinite(est.pose_rate))):
            return self.reject(f"peer estimate (arm {est.arm}, step {est.step}): not finite")
        if not self.sup.run.accept(run_id):
            return self.reject(f"peer estimate of run {run_id} (bound to {self.sup.run.run_id})")
        if not self.exchange.put(est, instance):
            return self.reject(f"estimate of arm {est.arm} from instance {instance:#x}: not the peer bound to")
        return self._try_answer()

    def on_sample(self, k: int, pose, covariance) -> list:
        """An object-sensor sample of step k (pose None: the sensor had no data)."""
        why = self.ctrl.sensor.put(k, pose, covariance)
        if why:
            return self.reject(why)
        self.samples += 1
        if self.deferred is None:
            return []
        deferred = self.deferred
        self.deferred = None
        return self.on_state(*deferred)

    # -- the protocol --------------------------------------------------------------------------
    def _ready(self, k: int) -> bool:
        run = self.sup.run.bound and (k == 0 or self.sup.state_known)
        return run and self.graph_ready()

    def _again(self, k: int, waiting: bool) -> list:
        """State k came again (re-sent by the sim) or an older one came late."""
        out = []
        if self.last_answer is not None and k == self.last_answer.k:
            out.append(self.last_answer)
        if waiting or out:
            out += list(self.sent)
        return out

    def _flush(self) -> list:
        if self.unsent is None:
            return []
        est = self.unsent
        self.unsent = None
        self.sent.append(est)
        if self.ledger is not None:
            self.ledger.sent(est.estimate)
        return [est]

    def _try_answer(self) -> list:
        p = self.pending
        if p is None:
            return []
        peers = self.exchange.pick(p.k)
        if peers is None and self.ctrl.needs_peer:
            return self._flush()
        t = self.sup.trajectory_time(p.k)
        extra = {} if self.ledger is None else {"pairs": self.ledger.new_pairs()}
        t0 = self.clock()
        try:
            res = self.sup.step(p.k, lambda: self.ctrl.step(t, p.q, p.qd, p.own, peers, **extra))
        except (ValueError, np.linalg.LinAlgError) as exc:
            self.pending = None
            self.unsent = None
            self.diverged = self.sup.law_failed(p.k, exc)
            return []
        compute_s = self.clock() - t0
        res = self._within_limits(p.k, res)
        cmd = CommandOut(p.k, p.stamp, res.tau)
        self.pending = None
        self.last_answer = cmd
        self.steps += 1
        peer_step = min(e.step for e in peers.values()) if peers else p.k
        return [cmd, *self._flush(), Answered(p.k, p.stamp, p.own, res, peer_step, compute_s)]

    def _within_limits(self, k: int, res: StepResult) -> StepResult:
        if self.torque_limit is None:
            return res
        tau = np.clip(res.tau, -self.torque_limit, self.torque_limit)
        if np.array_equal(tau, res.tau):
            return res
        self.clipped += 1
        self.log.warning(f"step {k}: torque {np.round(res.tau, 1).tolist()} N m beyond the drive limits "
                         f"{self.torque_limit.tolist()}: clipped ({self.clipped} commands so far)",
                         throttle_duration_sec=5.0)
        return dataclasses.replace(res, tau=tau)

    def leave(self) -> bool:
        """The run is over for this controller (Supervisor.leave)."""
        return self.sup.leave(self.answered)

    def summary(self) -> str:
        ex = self.exchange
        return (f"answered {self.steps} steps; rejected inputs {self.rejected} (of other runs {self.sup.run.rejected}); "
                f"steps that used an older peer estimate {ex.stale}; steps a restarted peer skipped {ex.skipped}; "
                f"holds seen {self.sup.holds}; commands clipped to the drive limits {self.clipped}")
