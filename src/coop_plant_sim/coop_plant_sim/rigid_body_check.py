"""The builtin arm dynamics checked against Pinocchio and MuJoCo, each built from the URDF the sim publishes
(docs/physics.md, "Checked against Pinocchio and MuJoCo").

For each arm, the engine's model comes from `frames.urdf` (the same ArmParams: lengths, masses, centres of mass and
inertias) with three additions the URDF does not carry:

* the base placement in the plane, the true base [x, y] and yaw (what the sim's plane -> armN_base transform
  says), as the placement of the first joint (Pinocchio) or of the first link's body (MuJoCo);
* the reflected rotor inertias as the joints' armature (P2; URDF has no armature field);
* gravity along -y of the plane (the builtin's convention), not the engines' default -z.

The builtin (`dynamics.arm_dynamics`) works in absolute link angles, the encoders read q1 from the yawed base (the
plant's `encoder_offset`), so the builtin is evaluated at q + [yaw, 0, 0] and Pinocchio at the encoder angles q.
Compared: the mass matrix M(q) (Pinocchio's CRBA; MuJoCo's mj_fullM), the Coriolis and centrifugal torque
C(q, q_d) q_d (RNEA at zero acceleration, less gravity; MuJoCo's bias force less its value at rest) and the gravity
torque G(q). Joint friction, the disturbance and the grasp are not rigid-body terms, and are not part of the check.

`python -m coop_plant_sim.rigid_body_check [--engine pinocchio|mujoco] [--states 1000] [--arms 6] [--seed 0]` prints
the table.
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from . import dynamics as dyn
from .frames import urdf
from .params import PlantParams
from .plant import pack_arm

YAWS = (0.0, 0.7, -2.3)          # base yaws checked per arm besides the layout's own (rad)


def pinocchio_model(arm_id: int, arm, gravity: float, yaw: float):
    """Pinocchio's model of arm `arm_id` (ArmParams `arm`) with its base at arm.base, yawed by `yaw`."""
    import pinocchio as pin
    model = pin.buildModelFromXML(urdf(arm_id, arm))
    c, s = math.cos(yaw), math.sin(yaw)
    base = pin.SE3(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array([arm.base[0], arm.base[1], 0.0]))
    model.jointPlacements[1] = base * model.jointPlacements[1]
    model.armature = np.asarray(arm.rotor_inertias, float)
    model.gravity.linear = np.array([0.0, -gravity, 0.0])
    return model


def pinocchio_terms(model, data, q, qd):
    """(M, C q_d, G) from Pinocchio at encoder angles q."""
    import pinocchio as pin
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T                # CRBA fills the upper triangle
    G = pin.computeGeneralizedGravity(model, data, q).copy()
    Cqd = pin.rnea(model, data, q, qd, np.zeros(model.nv)) - G
    return M, Cqd, G


def mujoco_model(arm_id: int, arm, gravity: float, yaw: float):
    """MuJoCo's model of arm `arm_id` from its URDF (the base link is fused into the world), its first link's body
    placed at arm.base and yawed by `yaw`."""
    import mujoco
    model = mujoco.MjModel.from_xml_string(urdf(arm_id, arm))
    c, s = math.cos(yaw / 2), math.sin(yaw / 2)
    turn = np.array([c, 0.0, 0.0, s])
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, turn, model.body_quat[1])
    pos = np.zeros(3)
    mujoco.mju_rotVecQuat(pos, model.body_pos[1], turn)
    model.body_pos[1] = pos + np.array([arm.base[0], arm.base[1], 0.0])
    model.body_quat[1] = quat
    model.dof_armature[:] = np.asarray(arm.rotor_inertias, float)
    model.opt.gravity[:] = np.array([0.0, -gravity, 0.0])
    return model


def mujoco_terms(model, data, q, qd):
    """(M, C q_d, G) from MuJoCo at encoder angles q: the bias force at q_d, and at rest."""
    import mujoco
    data.qpos[:] = q
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    G = data.qfrc_bias.copy()
    data.qvel[:] = qd
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M, data.qfrc_bias - G, G


ENGINES = ("pinocchio", "mujoco")


def engine_terms(engine: str, arm_id: int, arm, gravity: float, yaw: float):
    """terms(q, q_d) -> (M, C q_d, G) of `engine`'s model of the arm, and the engine's version."""
    if engine == "pinocchio":
        import pinocchio as pin
        model = pinocchio_model(arm_id, arm, gravity, yaw)
        data = model.createData()
        return (lambda q, qd: pinocchio_terms(model, data, q, qd)), f"Pinocchio {pin.__version__}"
    import mujoco
    model = mujoco_model(arm_id, arm, gravity, yaw)
    data = mujoco.MjData(model)
    return (lambda q, qd: mujoco_terms(model, data, q, qd)), f"MuJoCo {mujoco.__version__}"


def builtin_terms(ap, gravity: float, yaw: float, q, qd):
    """(M, C q_d, G) from dynamics.arm_dynamics at the absolute link angles of encoder angles q."""
    M, C, G = dyn.arm_dynamics(np.asarray(q, float) + np.array([yaw, 0.0, 0.0]), np.asarray(qd, float), ap, gravity)
    return M, C @ qd, G


def relative(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def worst(terms, ap, gravity: float, yaw: float, n_states: int, rng) -> dict:
    """The largest relative difference of M, C q_d and G between the builtin (packed arm `ap`) and an engine's
    `terms(q, q_d)` over `n_states` random states (q uniform in [-pi, pi], q_d uniform in [-3, 3] rad/s)."""
    out = {"M": 0.0, "Cqd": 0.0, "G": 0.0}
    for _ in range(int(n_states)):
        q = rng.uniform(-math.pi, math.pi, 3)
        qd = rng.uniform(-3.0, 3.0, 3)
        ours = builtin_terms(ap, gravity, yaw, q, qd)
        theirs = terms(q, qd)
        for name, a, b in zip(out, ours, theirs):
            out[name] = max(out[name], relative(a, b))
    return out


def compare(params: PlantParams, n_states: int = 1000, seed: int = 0, yaws=YAWS, engine: str = "pinocchio") -> list:
    """One row per (arm, base yaw): `worst` over `n_states` random states against `engine`."""
    rng = np.random.default_rng(seed)
    rows = []
    for arm_id, arm in params.arms:
        ap = pack_arm(arm, 0.0, params)
        for yaw in sorted({float(arm.base_yaw), *map(float, yaws)}):
            terms, version = engine_terms(engine, arm_id, arm, params.gravity, yaw)
            diff = worst(terms, ap, params.gravity, yaw, n_states, rng)
            rows.append(dict(arm=arm_id, yaw=yaw, states=int(n_states), **diff, engine=version))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--states", type=int, default=1000, help="random states per arm and yaw")
    ap.add_argument("--arms", type=int, default=2, help="the layout's number of arms (2..6)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--engine", default="pinocchio", choices=ENGINES)
    a = ap.parse_args(argv)
    try:
        __import__(a.engine)
    except ImportError as exc:
        print(f"rigid_body_check: {a.engine} is not importable ({exc}); install it with scripts/bootstrap.sh",
              file=sys.stderr)
        return 2
    if a.states < 1:
        print(f"rigid_body_check: --states must be >= 1, got {a.states}", file=sys.stderr)
        return 2
    rows = compare(PlantParams.for_arms(a.arms), a.states, a.seed, engine=a.engine)
    print("| arm | base yaw (rad) | states | M | C q_d | G |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['arm']} | {r['yaw']:+.2f} | {r['states']} | {r['M']:.1e} | {r['Cqd']:.1e} | {r['G']:.1e} |")
    print(f"largest relative difference ({rows[0]['engine']}): "
          f"{max(max(r['M'], r['Cqd'], r['G']) for r in rows):.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
