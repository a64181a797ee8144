"""MuJoCo as a second plant engine: the same N arms and disc, integrated by MuJoCo, behind the `Plant` interface
(no rclpy). docs/physics.md, "MuJoCo as a second plant".

The model (`mjcf`) is generated from the same PlantParams that generate the arms' URDFs:

* each arm: three hinge joints about z in the plane, its first body at the true base [x, y] and yawed by base_yaw,
  each link's mass, centre of mass and inertia as in `frames.urdf`, the reflected rotor inertia as the joint's
  armature and the viscous friction as its damping; a massless `armN_gripper` body at the tip;
* the disc: a body on slide x, slide y and hinge z joints (planar), its mass and inertia;
* each grasp: a weld equality constraint from the arm's gripper to the disc at the grasp pose (the rim point, the
  gripper angle R + psi_i), instead of the builtin's spring-damper (P6);
* gravity along -y of the plane, as the builtin.

What the builtin has and MuJoCo's model does not carry is applied as joint forces every MuJoCo step
(`qfrc_applied`): the commanded torques (held over the period, after the same drive limits), the smoothed Coulomb
friction -Fc tanh(q_d / eps) and the disturbance d(t). MuJoCo integrates with RK4 at the builtin's sub-step
(`substeps` per period).

A weld is a soft constraint: its stiffness and damping are accelerations per unit violation (solref's direct form
-k, -b), acting on the effective mass 1 / A of the constrained bodies (A: MuJoCo's diagonal of J M^-1 J^T), which
changes with the configuration. A soft constraint's acceleration is a = (1 - d) a0 + d (-k r - b v), a0 the
unconstrained one; with d = 0.5 and k = K A, b = C A (A of the weld's translational rows at the initial state,
`match_grasps`), a steady load deflects the weld by F / K, as it does the builtin's grasp spring, while its free
oscillation is 1/sqrt(2) of the spring's (no (d, k) matches both). A weld has one solref, so its rotational rows get
the same k and b: a moment stiffness k / A_rot instead of the builtin's K_R. docs/physics.md gives what this leaves.

The state is mirrored into the builtin's layout `y` after every period, so everything that reads a Plant (the joint
states, the safe hold, the outputs) reads this one the same way; the grasp wrenches come from the welds' constraint
forces.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from . import dynamics as dyn
from .params import PlantParams
from .plant import Plant

SOLIMP = (0.5, 0.5, 0.001, 0.5, 2.0)   # impedance d = 0.5 at every violation: a steady load deflects as the spring


def _vec(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in v)


def _yaw_quat(angle: float):
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


def mjcf(params: PlantParams, psis, timestep: float) -> str:
    """The MJCF of the plant, each gripper welded to the disc at its grasp pose (the rim point, the gripper angle
    R + psi_i); the state (the joints, the disc's pose) is the caller's (MujocoPlant sets it)."""
    root = ET.Element("mujoco", model="coop_annr")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep=f"{timestep:.17g}", gravity=_vec((0.0, -params.gravity, 0.0)),
                  integrator="RK4", jacobian="dense")
    world = ET.SubElement(root, "worldbody")
    r = params.object_radius
    for i, arm in params.arms:
        parent = world
        pos, quat = (arm.base[0], arm.base[1], 0.0), _yaw_quat(arm.base_yaw)
        for j in range(3):
            body = ET.SubElement(parent, "body", name=f"arm{i}_link{j + 1}", pos=_vec(pos), quat=_vec(quat))
            izz = arm.inertias[j]
            ET.SubElement(body, "inertial", pos=_vec((arm.com[j], 0.0, 0.0)), mass=f"{arm.masses[j]:.17g}",
                          diaginertia=_vec((izz / 100, izz, izz)))
            fv = arm.viscous_friction[j] if params.friction_on else 0.0
            ET.SubElement(body, "joint", name=f"arm{i}_joint{j + 1}", type="hinge", axis="0 0 1",
                          armature=f"{arm.rotor_inertias[j]:.17g}", damping=f"{fv:.17g}", ref="0")
            parent, pos, quat = body, (arm.lengths[j], 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
        ET.SubElement(parent, "body", name=f"arm{i}_gripper", pos=_vec(pos))
    disc = ET.SubElement(world, "body", name="disc")
    ET.SubElement(disc, "inertial", pos="0 0 0", mass=f"{params.object_mass:.17g}",
                  diaginertia=_vec((params.object_inertia, params.object_inertia, params.object_inertia)))
    for name, kind, axis in (("disc_x", "slide", "1 0 0"), ("disc_y", "slide", "0 1 0"), ("disc_R", "hinge", "0 0 1")):
        ET.SubElement(disc, "joint", name=name, type=kind, axis=axis)
    eq = ET.SubElement(root, "equality")
    for (i, arm), psi in zip(params.arms, psis):
        k = arm.grasp_stiffness or params.grasp_stiffness
        b = (arm.grasp_damping if arm.grasp_damping >= 0 else params.grasp_damping) if params.grasp_damping_on else 0.0
        # the disc's pose in the gripper's frame at the grasp: its centre at -r u, turned by -psi
        alpha = -psi
        u = (math.cos(arm.grasp_angle - psi), math.sin(arm.grasp_angle - psi))
        rel = (-r * u[0], -r * u[1], 0.0, *_yaw_quat(alpha))
        ET.SubElement(eq, "weld", name=f"grasp{i}", body1=f"arm{i}_gripper", body2="disc", relpose=_vec(rel),
                      solref=_vec((-k, -b)), solimp=_vec(SOLIMP))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


class MujocoPlant(Plant):
    """Plant integrated by MuJoCo (module doc); `y`, `k`, `t`, the drive limits and the outputs as `Plant`'s."""

    engine = "mujoco"

    def __init__(self, params: PlantParams, initial_object_pose=(0.2, 0.8, 0.0), rate_hz: float = 250.0):
        super().__init__(params, initial_object_pose, rate_hz)
        import mujoco
        self._mj = mujoco
        self.xml = mjcf(params, self.psi, self.dt / self.nsub)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        jid = lambda name: self.model.joint(name).id                     # noqa: E731
        self.arm_qpos = [np.array([self.model.jnt_qposadr[jid(f"arm{i}_joint{j}")] for j in (1, 2, 3)])
                         for i, _ in params.arms]
        self.arm_dof = [np.array([self.model.jnt_dofadr[jid(f"arm{i}_joint{j}")] for j in (1, 2, 3)])
                        for i, _ in params.arms]
        self.disc_qpos = np.array([self.model.jnt_qposadr[jid(n)] for n in ("disc_x", "disc_y", "disc_R")])
        self.disc_dof = np.array([self.model.jnt_dofadr[jid(n)] for n in ("disc_x", "disc_y", "disc_R")])
        self.welds = [self.model.equality(f"grasp{i}").id for i, _ in params.arms]
        self._push_state()
        self.match_grasps()

    def match_grasps(self):
        """Scale each weld's solref (the grasp's K and C, as mjcf wrote them) by A of its translational rows at the
        current state: the force per unit violation is then K and C there (module doc)."""
        d, mj = self.data, self._mj
        nv = self.model.nv
        J = d.efc_J[:d.nefc * nv].reshape(d.nefc, nv)
        eq = np.flatnonzero(d.efc_type[:d.nefc] == mj.mjtConstraint.mjCNSTR_EQUALITY)
        for w in self.welds:
            rows = J[eq[d.efc_id[eq] == w][:2]]               # x and y of the weld's position residual
            MinvJt = np.empty((2, nv))
            mj.mj_solveM(self.model, d, MinvJt, rows)
            A = float(np.mean(np.einsum("ij,ij->i", rows, MinvJt)))
            self.model.eq_solref[w] *= A
        mj.mj_forward(self.model, d)

    # -- the mirror between MuJoCo's state and the builtin layout y --------------------------------
    def _push_state(self):
        d = self.data
        for a in range(self.n):
            q, qd = self.views(a)
            d.qpos[self.arm_qpos[a]] = q - self.encoder_offset[a]
            d.qvel[self.arm_dof[a]] = qd
        xo, xod = self.object_state
        d.qpos[self.disc_qpos] = xo
        d.qvel[self.disc_dof] = xod
        d.time = self.t
        self._mj.mj_forward(self.model, d)

    def _pull_state(self):
        d = self.data
        y = np.empty_like(self.y)
        for a in range(self.n):
            y[3 * a:3 * a + 3] = d.qpos[self.arm_qpos[a]] + self.encoder_offset[a]
            v = self.no + 3 + 3 * a
            y[v:v + 3] = d.qvel[self.arm_dof[a]]
        y[self.no:self.no + 3] = d.qpos[self.disc_qpos]
        y[2 * self.no + 3:2 * self.no + 6] = d.qvel[self.disc_dof]
        self.y = y

    def set_state(self, y, t=0.0, k=0):
        super().set_state(y, t, k)
        self._push_state()

    def warm_up(self):
        self.output()

    # -- stepping ------------------------------------------------------------------------------------
    def _joint_forces(self, taus, t: float):
        """qfrc_applied: the held torques, the smoothed Coulomb friction and the disturbance (P7, Sec. 4.1)."""
        p, d = self.params, self.data
        d.qfrc_applied[:] = 0.0
        dist = dyn.disturbance(t, self.gp) if p.disturbance_on else None
        for a in range(self.n):
            f = np.array(taus[a], float)
            if p.friction_on:
                fc = self.aps[a][dyn.A_FC:dyn.A_FC + 3]
                f -= fc * np.tanh(d.qvel[self.arm_dof[a]] / p.friction_smoothing)
            if dist is not None:
                f += dist
            d.qfrc_applied[self.arm_dof[a]] = f

    def integrate(self, taus, t0: float):
        """One period of MuJoCo steps from t0 (Plant.advance has saturated the torques and set k and t)."""
        h = self.dt / self.nsub
        warnings = self._mj.mjtWarning
        bad = [warnings.mjWARN_BADQPOS, warnings.mjWARN_BADQVEL, warnings.mjWARN_BADQACC]
        before = sum(int(self.data.warning[w].number) for w in bad)
        for s in range(self.nsub):
            self._joint_forces(taus, t0 + s * h)
            self._mj.mj_step(self.model, self.data)
        self.data.time = self.t
        self._pull_state()
        if sum(int(self.data.warning[w].number) for w in bad) > before:   # MuJoCo reset a blown-up state
            self.y[:] = np.nan
            return
        self._mj.mj_forward(self.model, self.data)            # the constraint forces of the new state

    def rhs(self, t, y, *taus):
        raise NotImplementedError("the MuJoCo plant has no right-hand side of its own: MuJoCo integrates it")

    def energy(self, y=None) -> float:
        raise NotImplementedError("the MuJoCo plant's grasps are constraints, not springs: no spring energy")

    # -- outputs -------------------------------------------------------------------------------------
    def weld_forces(self) -> list:
        """Per grasp: the generalised force its weld applies to the disc's joints [F_x, F_y, M_z about the centre]
        at the current state."""
        d = self.data
        out = []
        rows = np.arange(d.nefc)
        eq = rows[d.efc_type[:d.nefc] == self._mj.mjtConstraint.mjCNSTR_EQUALITY]
        J = d.efc_J[:d.nefc * self.model.nv].reshape(d.nefc, self.model.nv) if d.nefc else np.zeros((0, self.model.nv))
        for w in self.welds:
            mine = eq[d.efc_id[eq] == w]
            q = J[mine].T @ d.efc_force[mine] if mine.size else np.zeros(self.model.nv)
            out.append(q[self.disc_dof])
        return out

    def grasp_wrenches(self, y=None):
        """Per arm: (wrench on the arm tip, rim point, tip Jacobian), the wrench from the weld's constraint force:
        the force it puts on the disc at the rim point and its couple, reversed."""
        if y is not None and not np.array_equal(y, self.y):
            raise ValueError("the MuJoCo plant gives its grasp wrenches at its own state only")
        xo, _ = self.object_state
        out = []
        for a, q_disc in enumerate(self.weld_forces()):
            ux, uy = dyn.rim_direction(xo[2], self.aps[a])
            rim = np.array([xo[0] + self.params.object_radius * ux, xo[1] + self.params.object_radius * uy])
            F = q_disc[:2]
            couple = q_disc[2] - ((rim[0] - xo[0]) * F[1] - (rim[1] - xo[1]) * F[0])
            q, qd = self.views(a)
            _, J, _ = dyn.arm_tip(q, qd, self.aps[a])
            out.append((-np.array([F[0], F[1], couple]), rim, J))
        return out
