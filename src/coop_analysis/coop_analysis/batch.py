"""In-process batch runner: the plant core and two controller cores stepped directly, with the
same order and exchange timing as the lockstep DDS graph (docs/architecture.md, "timing"):

    step k: the sim has state k -> each arm computes its estimate k from its own joints,
            then its torque using the PEER estimate of step max(k-1, 0) -> the sim integrates
            with both torques held for one period -> state k+1.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass, field

import numpy as np

from coop_common import defaults as D
from coop_common.contract import step_time
from coop_common.exchange import PeerExchange, peer_step_for
from coop_plant_sim.params import PlantParams
from coop_plant_sim.plant import Plant
from coop_annr_controller import trajectory as trajectories
from coop_annr_controller.factory import make_controller


@dataclass
class Scenario:
    trajectory: str | dict = "circle"
    law: str = "annr"
    variant: str = ""
    duration: float = D.DURATION_S
    rate_hz: float = D.RATE_HZ
    gains: dict = field(default_factory=dict)
    believed_base_1: tuple = D.BELIEVED_BASE[1]
    believed_base_2: tuple = D.BELIEVED_BASE[2]
    plant: dict = field(default_factory=dict)
    initial_pose: tuple | None = None
    command_delay: int = 0          # extra periods between a command and the state it is applied to (delay margin)

    def start_pose(self):
        if self.initial_pose is not None:
            return tuple(self.initial_pose)
        x, _, _ = trajectories.make(self.trajectory)(0.0)
        return tuple(float(v) for v in x)


def run(sc: Scenario, record: bool = True):
    plant = Plant(PlantParams.from_dict(sc.plant), sc.start_pose(), sc.rate_hz)
    ctrls = [make_controller(i, sc.law, sc.variant, sc.gains, b, sc.trajectory, sc.rate_hz,
                             radius=plant.params.object_radius, psi=plant.psi[i - 1])
             for i, b in ((1, sc.believed_base_1), (2, sc.believed_base_2))]
    n = int(round(sc.duration * sc.rate_hz))
    keys = ("t", "pose", "twist", "xd", "q1", "q2", "qd1", "qd2", "tau1", "tau2", "applied1", "applied2", "internal",
            "base1", "base2", "res1", "res2", "est1", "est2", "peer_step", "wrench1", "wrench2")
    rec = {k: [] for k in keys} if record else None
    arms = [c.arm for c in ctrls]
    late = [collections.deque([np.zeros(3)] * sc.command_delay) for _ in ctrls]   # commands still in flight
    exchanges = [PeerExchange(D.peers(a)) for a in arms]       # the controller node's exchange, no DDS
    for k in range(n):
        t = step_time(k, sc.rate_hz)
        states = [plant.joint_state(1), plant.joint_state(2)]
        own = [c.estimate(k, *st) for c, st in zip(ctrls, states)]
        for ex in exchanges:                                   # every arm publishes estimate k first
            for o in own:
                ex.put(o)
        j = peer_step_for(k)
        peers = [ex.pick(k)[D.peers(a)[0]] for ex, a in zip(exchanges, arms)]
        res = [c.step(t, st[0], st[1], o, p) for c, st, o, p in zip(ctrls, states, own, peers)]
        out0 = plant.output() if record else None
        taus = [r.tau for r in res]
        if not all(np.all(np.isfinite(x)) for x in taus) or not np.all(np.isfinite(plant.y)):
            break
        if record:
            rec["t"].append(t); rec["pose"].append(out0.object_pose); rec["twist"].append(out0.object_twist)
            rec["xd"].append(res[0].x_desired)
            rec["q1"].append(states[0][0]); rec["q2"].append(states[1][0])
            rec["qd1"].append(states[0][1]); rec["qd2"].append(states[1][1])
            rec["tau1"].append(taus[0]); rec["tau2"].append(taus[1]); rec["internal"].append(out0.internal)
            rec["applied1"].append(out0.effort[0]); rec["applied2"].append(out0.effort[1])
            rec["wrench1"].append(out0.wrench_on_object[0]); rec["wrench2"].append(out0.wrench_on_object[1])
            rec["base1"].append(res[0].base); rec["base2"].append(res[1].base)
            rec["res1"].append(res[0]); rec["res2"].append(res[1]); rec["est1"].append(own[0]); rec["est2"].append(own[1])
            rec["peer_step"].append(j)
        try:
            if sc.command_delay:                       # what a late graph does: the command of step k lands at k+d
                for q, tau in zip(late, taus):
                    q.append(tau)
                taus = [q.popleft() for q in late]
            plant.step(taus[0], taus[1])
        except np.linalg.LinAlgError:
            break
    if record:
        rec = {k: (v if k in ("res1", "res2", "est1", "est2") else np.asarray(v)) for k, v in rec.items()}
        rec["law"], rec["variant"] = ctrls[0].law, ctrls[0].variant
        rec["true_base"] = (tuple(plant.params.arm1.base), tuple(plant.params.arm2.base))
        rec["rate_hz"] = sc.rate_hz
    return plant, ctrls, rec


def diverged(rec, sc: Scenario) -> bool:
    return len(rec["t"]) < int(round(sc.duration * sc.rate_hz))
