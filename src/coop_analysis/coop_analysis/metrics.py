"""Run metrics from plain arrays (no ROS). `load_bag` turns a bag into a `Run`; `summarize` is the
one definition of every number the CLI, the reproduction page and the sweep report.

Definitions (docs/analysis.md):
* error = TRUE object pose (/object/pose) - desired pose x_d (arm 1's ControllerStatus), per step;
* rms / max over the whole run and over the window [2, 15] s;
* settle time: the earliest t after which |error| stays below 1 mm (x, y) / 1 mrad (R); None if never;
* internal force: |f_int| from /object/internal_force;
* chatter: rms over the window of the second difference of each joint velocity, q_d[k+1] - 2 q_d[k] + q_d[k-1]
  (rad/s; a smooth trajectory's own acceleration cancels, step-to-step reversals remain), max over joints;
* base: final estimates per arm and relative B2 - B1, with errors against the true bases in /sim/status;
  N arms: the relative base error of every pair (edges of the communication graph marked) and the common mode;
* internal-force norm: ||(I - G+ G) F|| (docs/physics.md P10) from /object/internal_force null_space_norm.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import gc
import math
import os

import numpy as np

from coop_common import auth, contract as C

WINDOW = (2.0, 15.0)
SCHEMA_VERSION = 1


@dataclass
class Run:
    t: np.ndarray                  # sim time of each step (s)
    pose: np.ndarray               # true object pose [x, y, R]
    xd: np.ndarray                 # desired pose
    internal: np.ndarray           # |f_int| (N)
    squeeze: np.ndarray = None     # f_int along grasp 1 -> 2 (N); > 0 compresses the disc, < 0 is tension
    moment: np.ndarray = None      # internal moment (m_1 - m_2) / 2 (N m)
    q: dict = field(default_factory=dict)        # arm -> (n, 3)
    qd: dict = field(default_factory=dict)
    tau: dict = field(default_factory=dict)
    q_steps: dict = field(default_factory=dict)  # arm -> (n,) the step of each q/qd row (gaps where lost)
    period: float = 0.004                        # step period (s)
    base: dict = field(default_factory=dict)     # arm -> (n, 2) estimates
    yaw: dict = field(default_factory=dict)      # arm -> (n,) base-yaw estimates (D9; 0 in bags from before it)
    true_base: dict = field(default_factory=dict)  # arm -> (2,)
    law: str = ""
    variant: str = ""
    arms: tuple = ()                             # the layout's arm ids
    edges: list = field(default_factory=list)    # the communication graph [(i, j), ...] (from the statuses' peers)
    internal_norm: np.ndarray = None             # ||(I - G+ G) F|| (N), docs/physics.md P10
    timing: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    max_abs_torque: float = None                 # over every recorded status of every arm (not only scored steps)

    def first_pair(self):
        """(i, j): the layout's first two arms with base estimates, whose relative base B_j - B_i is the paper's
        Fig. 6 quantity; None with fewer than two."""
        arms = [a for a in (self.arms or sorted(self.base)) if len(self.base.get(a, ()))]
        return tuple(arms[:2]) if len(arms) >= 2 else None


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else None


def _max(x):
    return float(np.max(np.abs(x))) if len(x) else None


def settle_time(t, err, tol):
    bad = np.nonzero(np.abs(err) >= tol)[0]
    if len(bad) == 0:
        return float(t[0]) if len(t) else None
    last = bad[-1]
    return float(t[last + 1]) if last + 1 < len(t) else None


def _chatter(run: Run, arm: int, window):
    """rms second difference of the joint velocities over the window, from consecutive steps only: a lost sample
    must not look like a jump (a gap made this metric 44x too high). None if no 3 consecutive steps."""
    qd = run.qd[arm]
    k = np.asarray(run.q_steps.get(arm, np.arange(len(qd))))
    if len(qd) < 3:
        return None
    t = k * run.period
    inw = (t >= window[0]) & (t <= window[1])
    inw = inw if inw.any() else np.ones(len(t), bool)
    ok = (k[2:] - k[:-2] == 2) & inw[2:] & inw[:-2]
    if not ok.any():
        return None
    d2 = (qd[2:] - 2 * qd[1:-1] + qd[:-2])[ok]
    return float(np.max(np.sqrt(np.mean(d2 ** 2, axis=0))))


def _gaps(missing) -> str:
    """[3, 4, 5, 9] -> '3-5, 9' (the first 8 gaps, then how many more)."""
    runs, start = [], None
    for i, k in enumerate(missing):
        if start is None:
            start = k
        if i + 1 == len(missing) or missing[i + 1] != k + 1:
            runs.append(f"{start}" if start == k else f"{start}-{k}")
            start = None
    return ", ".join(runs[:8]) + (f" and {len(runs) - 8} more gaps" if len(runs) > 8 else "")


def summarize(run: Run, window=WINDOW) -> dict:
    err = run.pose - run.xd
    m = (run.t >= window[0]) & (run.t <= window[1])
    axes = {"x": (0, 1e-3), "y": (1, 1e-3), "R": (2, 1e-3)}
    tracking = {}
    for name, (j, tol) in axes.items():
        tracking[name] = {"rms_all": _rms(err[:, j]), "max_all": _max(err[:, j]),
                          "rms_window": _rms(err[m, j]), "max_window": _max(err[m, j]),
                          "mean_window": float(np.mean(err[m, j])) if m.any() else None,
                          "settle_time": settle_time(run.t, err[:, j], tol)}
    fi = run.internal
    internal = {"mean_window": float(np.mean(fi[m])) if m.any() else None,
                "max_window": float(np.max(fi[m])) if m.any() else None,
                "std_window": float(np.std(fi[m])) if m.any() else None,
                "mean_all": float(np.mean(fi)) if len(fi) else None, "max_all": float(np.max(fi)) if len(fi) else None}
    for name, v in (("squeeze", run.squeeze), ("moment", run.moment)):   # signed: squeeze > 0 compresses
        v = np.asarray(v if v is not None else [], float)
        w = v[m] if len(v) == len(m) and m.any() else v[:0]
        internal[f"{name}_mean_window"] = float(np.mean(w)) if len(w) else None
        internal[f"{name}_min_window"] = float(np.min(w)) if len(w) else None
        internal[f"{name}_max_window"] = float(np.max(w)) if len(w) else None
        internal[f"{name}_max_abs_all"] = float(np.max(np.abs(v))) if len(v) else None
    nrm = np.asarray(run.internal_norm if run.internal_norm is not None else [], float)
    if len(nrm) == len(m) and m.any():
        internal["norm_mean_window"], internal["norm_max_window"] = float(np.mean(nrm[m])), float(np.max(nrm[m]))
    base = {}
    for arm, b in run.base.items():
        if len(b):
            tb = run.true_base.get(arm)
            base[f"arm{arm}"] = {"final": b[-1].tolist(),
                                 "error": (b[-1] - tb).tolist() if tb is not None else None}
            if len(run.yaw.get(arm, ())):
                base[f"arm{arm}"]["yaw_final"] = float(run.yaw[arm][-1])
    pair = run.first_pair()
    if pair is not None:
        i, j = pair
        n = min(len(run.base[i]), len(run.base[j]))
        rel = run.base[j][:n] - run.base[i][:n]
        truth = (run.true_base[j] - run.true_base[i]) if i in run.true_base and j in run.true_base else None
        entry = {"final": rel[-1].tolist(), "truth": truth.tolist() if truth is not None else None}
        if truth is not None:
            dev = np.max(np.abs(rel - truth), axis=1)
            entry["error"] = (rel[-1] - truth).tolist()
            tb = run.t[:n]
            entry["within_1mm_time"] = settle_time(tb, dev, 1e-3)
            at2 = np.searchsorted(tb, 2.0)
            entry["error_at_2s"] = float(dev[at2]) if at2 < n else None
        base["relative"] = entry
    if len(run.base) > 2 and run.true_base:
        base["pairs"] = _pairs(run)
        errs = [np.asarray(base[f"arm{a}"]["error"]) for a in sorted(run.base) if base.get(f"arm{a}", {}).get("error")]
        base["common_mode_error"] = np.mean(errs, axis=0).tolist() if errs else None
    chatter, max_tau = {}, 0.0
    for arm in sorted(run.qd):
        chatter[f"arm{arm}"] = _chatter(run, arm, window)
    for arm in sorted(run.tau):
        if len(run.tau[arm]):
            max_tau = max(max_tau, float(np.max(np.abs(run.tau[arm]))))
    if run.max_abs_torque is not None:
        max_tau = max(max_tau, run.max_abs_torque)
    bounded = bool(np.all(np.isfinite(run.pose))) and (len(err) == 0 or float(np.max(np.abs(err[:, :2]))) < 0.5)
    return {"schema_version": SCHEMA_VERSION, "law": run.law, "variant": run.variant,
            "steps": int(len(run.t)), "duration": float(run.t[-1]) if len(run.t) else 0.0,
            "window": list(window), "bounded": bounded, "tracking": tracking, "internal_force": internal,
            "base": base, "max_abs_torque": max_tau, "joint_velocity_chatter": chatter, "timing": run.timing,
            "warnings": list(run.warnings)}


def _pairs(run: Run) -> dict:
    """Relative base error B_j - B_i against the truth, for every pair i < j ("i-j"), edges marked."""
    out = {}
    arms = sorted(a for a in run.base if len(run.base[a]) and a in run.true_base)
    for x, i in enumerate(arms):
        for j in arms[x + 1:]:
            n = min(len(run.base[i]), len(run.base[j]))
            dev = np.max(np.abs(run.base[j][:n] - run.base[i][:n] - (run.true_base[j] - run.true_base[i])), axis=1)
            at2 = np.searchsorted(run.t[:n], 2.0)
            out[f"{i}-{j}"] = {"edge": (i, j) in run.edges, "error_final": float(dev[-1]),
                               "error_at_2s": float(dev[at2]) if at2 < n else None,
                               "within_1mm_time": settle_time(run.t[:n], dev, 1e-3)}
    return out


def decode_bag(bag: str, topics=None) -> dict:
    """{topic: [(log_time_ns, message), ...]} of a bag, decoded with mcap_ros2 (no rclpy needed); a bag cut short by
    a kill works too. `topics`: decode only these (default: every topic)."""
    from mcap_ros2.decoder import DecoderFactory
    from coop_recorder.bagio import read_raw, read_schemas

    dec = DecoderFactory()
    schemas = read_schemas(bag)
    cache = {}
    by_topic = {}
    # The decoded messages are ~50,000 small objects per 15 s bag, none in a reference cycle. The cyclic collector's
    # passes over them cost more than the decoding itself (3.4 s against 1.4 s with it paused), so it waits.
    collecting = gc.isenabled()
    gc.disable()
    try:
        for topic, sname, log_ns, data in read_raw(bag):
            if topics is not None and topic not in topics:
                continue
            if sname not in cache:
                cache[sname] = dec.decoder_for("cdr", schemas[sname])
            by_topic.setdefault(topic, []).append((log_ns, cache[sname](data)))
    finally:
        if collecting:
            gc.enable()
    return by_topic


def load_bag(bag: str, key_file: str | None = None) -> Run:
    """A bag (decode_bag) as a Run. `key_file`: the run key (coop_common.auth; default: `<bag>.logs/run.key`, where
    `graph` writes it, if it is there): commands and estimates without a valid MAC are counted and left out (a
    foreign writer)."""
    from coop_recorder.bagio import is_complete

    by_topic = decode_bag(bag)
    default_key = os.path.normpath(bag) + ".logs/run.key"
    key_file = key_file or (default_key if os.path.exists(default_key) else None)
    run = run_from_messages(by_topic, auth.from_file(key_file) if key_file else None)
    meta = os.path.join(bag, "metadata.yaml")
    if os.path.isdir(bag) and os.path.exists(meta):              # what the runner injected (graph --fault)
        import yaml
        note = ((yaml.safe_load(open(meta)) or {}).get("rosbag2_bagfile_information", {}).get("custom_data") or {})
        if note.get("annotations"):
            run.timing["annotations"] = note["annotations"]
    if not is_complete(bag):
        run.warnings.append("incomplete bag: the recorder did not finish it (killed?); what it flushed is analysed "
                            "here; `coop_bag reindex` makes it complete")
    return run


def parameter_changes(events) -> list:
    """Every run-time parameter change a bag's /parameter_events holds (declarations left out), in order:
    [{"t": the node's clock at the change (s; sim time under use_sim_time), "node", "name", "value"}]."""
    from coop_common.spec import parameter_value
    return [{"t": ev.stamp.sec + ev.stamp.nanosec * 1e-9, "node": ev.node, "name": p.name,
             "value": parameter_value(p.value)} for _, ev in events for p in ev.changed_parameters]


def _step_of(stamp, period_ns):
    return C.join_ns(stamp.sec, stamp.nanosec) // period_ns


def _authenticated(by_topic: dict, arms, key: auth.Authenticator) -> dict:
    """Leave out the commands and estimates without a valid MAC of the run key; {topic: how many}."""
    forged = {}
    for a in arms:
        for topic, authentic in ((C.arm_topic(a, C.EFFORT_COMMAND), auth.command_authentic),
                                 (C.arm_topic(a, C.ESTIMATE), auth.estimate_authentic)):
            msgs = by_topic.get(topic, [])
            kept = [(ns, m) for ns, m in msgs if authentic(key, m)]
            if len(kept) < len(msgs):
                forged[topic] = len(msgs) - len(kept)
                by_topic[topic] = kept
    return forged


def run_from_messages(by_topic: dict, key: auth.Authenticator | None = None) -> Run:
    """Assemble a Run from decoded messages keyed by topic: {topic: [(log_time_ns, msg), ...]}. `key`: the run's
    key, to leave out (and count) commands and estimates a foreign writer published."""
    infos = by_topic.get(C.RUN_INFO, [])
    # the layout's arm ids: the RunInfo's, or in a bag without one, those whose status was recorded
    arms = tuple(int(a) for a in infos[-1][1].arms) if infos else C.arms_with(by_topic, C.STATUS)
    forged = _authenticated(by_topic, arms, key) if key is not None and key.enabled else {}
    status = {a: by_topic.get(C.arm_topic(a, C.STATUS), []) for a in arms}
    poses = by_topic.get(C.OBJECT_POSE, [])
    sims = by_topic.get(C.SIM_STATUS, [])
    # The step grid: the controller status carries the step; period from two consecutive stamps.
    ref = next((v for v in status.values() if v), [])
    if not ref or not poses:
        raise ValueError("bag lacks /arm*/status or /object/pose: not a coop_annr run")
    stamps = [C.join_ns(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in ref]
    steps = [m.step for _, m in ref]
    period = (stamps[1] - stamps[0]) // max(steps[1] - steps[0], 1) if len(ref) > 1 else 4_000_000
    xd = {m.step: np.asarray(m.x_desired) for _, m in ref}
    pose = {}
    for _, m in poses:
        k = _step_of(m.header.stamp, period)
        pose[k] = np.array([m.pose.position.x, m.pose.position.y,
                            2.0 * math.atan2(m.pose.orientation.z, m.pose.orientation.w)])
    fmsgs = {m.step: m for _, m in by_topic.get(C.OBJECT_INTERNAL_FORCE, [])}
    ks = sorted(set(xd) & set(pose))
    run = Run(t=np.array([k * period for k in ks], dtype=float) / 1e9, pose=np.array([pose[k] for k in ks]).reshape(-1, 3),
              xd=np.array([xd[k] for k in ks]).reshape(-1, 3),
              internal=np.array([fmsgs[k].magnitude if k in fmsgs else np.nan for k in ks]), period=period * 1e-9,
              squeeze=np.array([fmsgs[k].squeeze if k in fmsgs else np.nan for k in ks]),
              moment=np.array([fmsgs[k].moment if k in fmsgs else np.nan for k in ks]), arms=arms,
              internal_norm=np.array([getattr(fmsgs[k], "null_space_norm", np.nan) if k in fmsgs else np.nan
                                      for k in ks]))
    sent = [np.abs(m.effort).max() for a in arms for _, m in status[a] if len(m.effort)]
    run.max_abs_torque = float(max(sent)) if sent else None
    run.edges = sorted({tuple(sorted((a, int(p)))) for a in arms if status[a]
                        for p in getattr(status[a][0][1], "peers", [])})
    for a in arms:
        st = {m.step: m for _, m in status[a]}
        js = {}
        for _, m in by_topic.get(C.arm_topic(a, C.JOINT_STATES), []):
            js[_step_of(m.header.stamp, period)] = m
        kk = [k for k in ks if k in st]
        run.base[a] = np.array([st[k].base_estimate for k in kk]).reshape(-1, 2)
        run.yaw[a] = np.array([getattr(st[k], "yaw_estimate", 0.0) for k in kk], dtype=float)
        run.tau[a] = np.array([st[k].effort for k in kk]).reshape(-1, 3)
        kj = [k for k in ks if k in js]
        run.q[a], run.q_steps[a] = np.array([js[k].position for k in kj]).reshape(-1, 3), np.array(kj, dtype=int)
        run.qd[a] = np.array([js[k].velocity for k in kj]).reshape(-1, 3)
        if status[a]:
            run.law, run.variant = status[a][0][1].law, status[a][0][1].variant
    if sims:
        last = sims[-1][1]
        tb = list(last.true_bases)
        run.true_base = {a: np.asarray(tb[2 * i:2 * i + 2]) for i, a in enumerate(arms) if 2 * i + 2 <= len(tb)}
        # the loop's wall time: the sim's own wall clock at each publish (a bag's log time is sim time under
        # use_sim_time); the batch runner has no wall clock per step, and its log time is the step's time
        walls = [m.publish_wall_ns for _, m in sims] if all(m.publish_wall_ns for _, m in sims) else [ns for ns, _ in sims]
        dur = (walls[-1] - walls[0]) * 1e-9
        steps = {t: [_step_of(m.header.stamp if hasattr(m, "header") else m.clock, period)
                     for _, m in by_topic[t]] for t in C.per_step_topics(arms) if t in by_topic}
        sim_topics = set(C.sim_step_topics(arms))
        # the run's last step: the sim's own 'finished' run state names it, also when the recorder lost the tail; a
        # recorder that lost that state and the last statuses still has the newest state any sim topic carried
        final = max([int(m.step) for _, m in by_topic.get(C.RUN_STATE, []) if m.finished] + [int(last.step)]
                    + [max(v) for t, v in steps.items() if v and t in sim_topics])
        run.timing = {"mode": last.mode, "sim_steps": final,
                      "wall_time": dur, "steps_per_second": (len(sims) - 1) / dur if dur > 0 else None,
                      "rejected_commands": list(last.rejected_commands), "late_commands": list(last.late_commands),
                      "missing_commands": list(last.missing_commands),
                      "saturated_commands": list(getattr(last, "saturated_commands", [0, 0]))}
        ct = np.array([m.compute_time for a in arms for _, m in status[a]])
        if len(ct):
            run.timing["controller_compute_p50_us"] = float(np.percentile(ct, 50) * 1e6)
            run.timing["controller_compute_p99_us"] = float(np.percentile(ct, 99) * 1e6)
        run.timing["messages"] = {t: len(v) for t, v in by_topic.items()}
        # Losses, from the step numbers: every per-step topic should carry every step 0..sim_steps. The sim publishes
        # each state, so a missing step on its topics (and /clock) was lost on the way to the recorder; on a
        # controller's topics it may also be a state that controller never answered (realtime, start-up, restart).
        expected = set(range(final + 1))
        missing = {t: sorted(expected - set(v)) for t, v in steps.items()}
        run.timing["lost_messages"] = {t: len(v) for t, v in missing.items() if t in sim_topics}
        run.timing["missing_steps"] = {t: _gaps(v) for t, v in missing.items() if v}
        dup = {t: len(v) - len(set(v)) for t, v in steps.items()}
        dup = {t: d for t, d in dup.items() if d}
        if dup:
            run.warnings.append(f"the same step twice on {sorted(dup)} (up to {max(dup.values())} times): states the "
                                "sim re-sent (lockstep resend_period), or another graph on this ROS domain")
        run.timing["parameter_changes"] = parameter_changes(by_topic.get(C.PARAMETER_EVENTS, []))
        runs = {m.run_id for _, m in by_topic.get(C.RUN_INFO, [])} | {getattr(m, "run_id", "") for _, m in sims}
        run.timing["run_id"] = ", ".join(sorted(r for r in runs if r))
        rs = [m for _, m in by_topic.get(C.RUN_STATE, [])]
        run.timing["holds"] = int(rs[-1].holds) if rs else 0
        run.timing["held_time"] = max((m.held_time for m in rs), default=0.0)
        if forged:
            run.timing["unauthenticated"] = forged
            run.warnings.append("foreign writer (no valid MAC of the run key), left out: "
                                + "; ".join(f"{t}: {n} messages" for t, n in forged.items()))
        if not any(m.finished for m in rs):
            planned = float(getattr(infos[-1][1], "duration", 0.0)) if infos else 0.0
            recorded = max((max(v) for v in steps.values() if v), default=-1)
            run.warnings.append(f"run did not finish: t = {final * period * 1e-9:.1f}"
                                + (f" of {planned:g} s" if planned > 0 else " s")
                                + f" (the sim's last status: step {int(last.step)}; the recorder's newest step: "
                                f"{recorded}; no 'finished' run state was recorded)")
        if len([r for r in runs if r]) > 1:
            run.warnings.append(f"messages of {len(runs)} runs in one bag ({run.timing['run_id']}): two graphs, one domain")
        if run.timing["holds"]:
            run.warnings.append(f"the graph was in the safe hold {run.timing['holds']} times (x_d re-timed; "
                                f"{run.timing['held_time']:.3f} s held before the last release)")
        if any(run.timing["lost_messages"].values()):
            run.warnings.append(f"the recorder lost {sum(run.timing['lost_messages'].values())} messages; "
                                "metrics cover only what it kept (chatter from consecutive steps only)")
        if run.timing["missing_steps"]:
            run.warnings.append("steps missing per topic: " + "; ".join(f"{t}: {g}"
                                                                          for t, g in run.timing["missing_steps"].items()))
    return run
