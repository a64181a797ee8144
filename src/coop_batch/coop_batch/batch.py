"""In-process batch runner: the plant core and N controller loops (coop_annr_controller.loop, the node's own step
protocol) stepped directly, with the same order and exchange timing as the lockstep DDS graph
(docs/architecture.md, "timing"):

    step k: the sim has state k -> each arm computes its estimate k from its own joints,
            then its torque using the PEER estimate of step max(k-1, 0) -> the sim integrates
            with both torques held for one period -> state k+1.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass, field

import numpy as np

from coop_common import defaults as D, topology, view as V
from coop_common import contract as C
from coop_common.contract import step_time
from coop_plant_sim.frames import SimView, urdfs
from coop_plant_sim.params import PlantParams
from coop_plant_sim.engines import make_plant as engine_plant
from coop_plant_sim.plant import Plant, check_layout
from coop_plant_sim.tracker import Tracker, TrackerParams
from coop_annr_controller import trajectory as trajectories
from coop_annr_controller.factory import make_controller
from coop_annr_controller.loop import Answered, CommandOut, ControlLoop
from coop_annr_controller.supervision import Supervisor

from .record import Record, RecordBuilder

BATCH_RUN_ID = "batch"      # the run id every batch loop is bound to (a batch bag's RunInfo says mode 'batch')


@dataclass
class Scenario:
    trajectory: str | dict = "circle"
    law: str = "annr"
    variant: str = ""
    duration: float = D.DURATION_S
    rate_hz: float = D.RATE_HZ
    engine: str = "builtin"         # the plant engine (coop_plant_sim.engines): builtin | mujoco
    gains: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)
    initial_pose: tuple | None = None
    command_delay: int = 0          # extra periods between a command and the state it is applied to (delay margin)
    command_gaps: tuple = ()        # (every, length) in steps: from step `every` on, every `every` steps the commands
                                    # of `length` steps in a row are lost and the plant keeps the last one it applied
                                    # (a realtime sim's zero-order hold over missing commands; the burst margin)
    arms: int = 2                   # N arms (the plant's layout: coop_common.defaults, or plant.armK)
    topology: str = "complete"      # the communication graph (coop_common.topology): complete, ring, line, "1-2,.."
    believed_bases: dict = field(default_factory=dict)   # arm -> believed base [x, y]; default: defaults.py
    object_sensor: dict | None = None   # the object tracker's TrackerParams fields ({} = its defaults); None = off
    believed_yaws: dict = field(default_factory=dict)    # arm -> believed base yaw (rad; D9); default 0
    calibration: dict | None = None     # ANNR: calibrate the absolute base from the sensor (CalibrationParams fields,
                                        # {} = defaults; docs/control.md D8); None = the sensor is only recorded
    viz_rate: float = V.VIZ_RATE        # recorded runs: the 3D views (/tf, /markers) every 1/viz_rate s; 0 = none
    set_at: tuple = ()                  # run-time gain changes: (step, arm or 0 for every arm, {gain: value}), applied
                                        # as a running controller applies them (ControlLoop.retune, at state `step`)

    def start_pose(self):
        if self.initial_pose is not None:
            return tuple(self.initial_pose)
        x, _, _ = trajectories.make(self.trajectory)(0.0)
        return tuple(float(v) for v in x)

    def believed_base(self, arm: int):
        return tuple(self.believed_bases.get(arm, self.believed_bases.get(str(arm), D.believed_base(arm))))


def layout_poses(sc: Scenario, samples: int = 301):
    """(t, desired pose) along the run, for plant.check_layout."""
    traj = trajectories.make(sc.trajectory)
    return [(t, traj(t)[0]) for t in np.linspace(0.0, max(sc.duration, 1.0 / sc.rate_hz), samples)]


def make_plant(sc: Scenario) -> Plant:
    """The scenario's plant, its layout checked along the whole trajectory first."""
    params = PlantParams.from_dict({"n_arms": int(sc.arms), **sc.plant})
    check_layout(params, layout_poses(sc))
    return engine_plant(sc.engine, params, sc.start_pose(), sc.rate_hz)


def sensor_calibration(tracker: dict) -> dict:
    """The controllers' CalibrationParams matched to a tracker (TrackerParams fields): its rate, and an apply delay
    of its latency + 20 ms (the batch runner and the graph runner both use this)."""
    tp = TrackerParams(**tracker)
    return {"rate": tp.rate, "apply_delay": round(tp.latency + 0.02, 9)}


def calibration_for(sc: Scenario):
    """The scenario's CalibrationParams fields (sensor_calibration, then the scenario's own), or None."""
    if sc.calibration is None:
        return None
    if sc.object_sensor is None:
        raise ValueError("calibration needs the object sensor (object_sensor)")
    return {**sensor_calibration(sc.object_sensor), **sc.calibration}


class _Bus:
    """The lockstep graph's message flow in process: each arm's ControlLoop, its estimates delivered to the arms
    that take them the moment they are sent (as DDS would, in order), its command and its answer kept for the sim."""

    def __init__(self, loops):
        self.loops = loops
        self.taus = [None] * len(loops)
        self.answers = [None] * len(loops)

    def dispatch(self, i: int, outputs):
        for out in outputs:
            if isinstance(out, CommandOut):
                self.taus[i] = out.tau
            elif isinstance(out, Answered):
                self.answers[i] = out
            else:
                for j, other in enumerate(self.loops):
                    if j != i and other.exchange.accepts(out.estimate.arm):
                        self.dispatch(j, other.on_peer(out.estimate, BATCH_RUN_ID))

    def step(self, k: int, states):
        """Every arm answers state k; the torques, or None if an arm did not answer (its law failed)."""
        self.taus = [None] * len(self.loops)
        self.answers = [None] * len(self.loops)
        stamp_ns = C.step_ns(k, self.loops[0].period_ns)
        for i, (loop, (q, qd)) in enumerate(zip(self.loops, states)):
            self.dispatch(i, loop.on_state(stamp_ns, None, q, qd))
        if any(t is None for t in self.taus):
            return None
        return list(self.taus)


def make_loop(ctrl, rate_hz: float, peers, torque_limit) -> ControlLoop:
    """The controller node's ControlLoop, bound to the batch run, which never holds; `torque_limit`: the arm's
    drive limits (the controller node's copy, by default the plant's)."""
    sup = Supervisor(ctrl, rate_hz)
    sup.run.bind(BATCH_RUN_ID)
    sup.on_run_state(BATCH_RUN_ID, 0, False, 0.0, 0)
    return ControlLoop(ctrl, sup, peers, period_ns=C.period_ns(rate_hz), torque_limit=torque_limit)


def run(sc: Scenario, record: bool = True):
    plant = make_plant(sc)
    arms = [a for a, _ in plant.params.arms]
    nbrs = topology.neighbours(len(arms), sc.topology)
    cal = calibration_for(sc)
    ctrls = [make_controller(a, sc.law, sc.variant, sc.gains, sc.believed_base(a), sc.trajectory, sc.rate_hz,
                             radius=plant.params.object_radius, psi=plant.psi[a - 1], elbow=arm.elbow,
                             n_arms=len(arms), sensor=cal,
                             believed_yaw=float(sc.believed_yaws.get(a, sc.believed_yaws.get(str(a), 0.0))))
             for a, arm in plant.params.arms]
    loops = [make_loop(c, sc.rate_hz, nbrs[a], arm.torque_limit) for (a, arm), c in zip(plant.params.arms, ctrls)]
    bus = _Bus(loops)
    n = int(round(sc.duration * sc.rate_hz))
    rec = RecordBuilder(arms) if record else None
    viz_every = max(1, int(round(sc.rate_hz / sc.viz_rate))) if record and sc.viz_rate > 0 else 0
    sim_view = SimView(plant) if viz_every else None           # what the sim and the controllers' TfOut publish
    late = [collections.deque([np.zeros(3)] * sc.command_delay) for _ in ctrls]   # commands still in flight
    applied = None                                             # the commands the plant applied last
    tracker = Tracker(TrackerParams(**sc.object_sensor), sc.rate_hz) if sc.object_sensor is not None else None
    measured = []                                              # (delivery step, Measurement), as the node sends them
    for k in range(n):
        if tracker is not None:                                # the tracker node samples /sim/status of state k
            tracker.sample(k, plant.object_state[0])
            for m in tracker.deliver(k):
                measured.append((k, m))
                for i, loop in enumerate(loops if sc.calibration is not None else ()):   # the controllers' inboxes
                    bus.dispatch(i, loop.on_sample(m.step, m.pose if m.available else None, m.covariance))
        if not np.all(np.isfinite(plant.y)):
            break
        t = step_time(k, sc.rate_hz)
        for step, arm, changes in sc.set_at:
            for a, loop in zip(arms, loops):
                if step == k and arm in (0, a):
                    loop.retune(changes)
        states = [plant.joint_state(a) for a in arms]
        taus = bus.step(k, states)
        if taus is None:
            break
        if record:
            _record_step(rec, k, t, plant, arms, states, taus, bus.answers, ctrls, sim_view, viz_every)
        try:
            if sc.command_delay:                       # what a late graph does: the command of step k lands at k+d
                for q, tau in zip(late, taus):
                    q.append(tau)
                taus = [q.popleft() for q in late]
            if applied is not None and in_gap(k, sc.command_gaps):
                taus = applied
            applied = taus
            plant.advance(*taus)                               # (the outputs are read at the next step)
        except np.linalg.LinAlgError:
            break
    if tracker is not None and plant.k == n:                    # the sim also publishes its final state n
        tracker.sample(n, plant.object_state[0])
        measured += [(n, m) for m in tracker.deliver(n)]
    if record:
        rec = rec.finish({a: loop.clipped for a, loop in zip(arms, loops)},
                         law=ctrls[0].law, variant=ctrls[0].variant,
                         edges=topology.edges(len(arms), sc.topology),
                         pairs=[(arms[i], arms[j]) for i, j in plant.pairs],
                         true_base={a: tuple(arm.base) for a, arm in plant.params.arms},
                         true_yaw={a: float(arm.base_yaw) for a, arm in plant.params.arms},
                         rate_hz=sc.rate_hz, duration=sc.duration, measured=measured,
                         urdf=urdfs(plant.params) if viz_every else {})
    return plant, ctrls, rec


def in_gap(k: int, gaps) -> bool:
    """Is step k inside one of Scenario.command_gaps' periodic gaps?"""
    if not gaps:
        return False
    every, length = gaps
    return k >= every and k % every < length


def _record_step(rec: RecordBuilder, k, t, plant, arms, states, taus, answers, ctrls, sim_view, viz_every):
    """Step k into the record: the plant's outputs, each arm's state, command and law result, and the 3D views."""
    out0 = plant.output()
    rec.add(t=t, pose=out0.object_pose, twist=out0.object_twist, xd=answers[0].result.x_desired,
            internal=out0.internal, internal_norm=out0.internal_norm, pair_squeeze=out0.pair_squeeze,
            peer_step=min(a.peer_step for a in answers))
    if viz_every and k % viz_every == 0:
        n_views = k // viz_every
        rec.views.append((k, sim_view.frames(), sim_view.markers(out0), {
            a: ((C.PLANE, C.arm_frame(a, "base_estimate"), *ans.result.base, ans.result.yaw),
                V.controller_marks(a, ans.result, c.traj, t, n_views))
            for a, c, ans in zip(arms, ctrls, answers)}))
    for i, a in enumerate(arms):
        ans = answers[i]
        rec.add_arm(a, q=states[i][0], qd=states[i][1], tau=taus[i], applied=out0.effort[i],
                    wrench=out0.wrench_on_object[i], base=ans.result.base, results=ans.result, estimates=ans.own)


def diverged(rec: Record, sc: Scenario) -> bool:
    return rec.steps < int(round(sc.duration * sc.rate_hz))
