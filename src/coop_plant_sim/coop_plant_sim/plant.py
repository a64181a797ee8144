"""The plant simulator core: state, zero-order-hold stepping and ground-truth outputs.

No rclpy. The sim node (sim_node.py) and the batch runner both drive this class.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from . import dynamics as dyn
from .params import PlantParams, ParameterError


def pack_arm(arm, psi: float) -> np.ndarray:
    """Pack ArmParams into the float layout dynamics.py expects (A_* offsets)."""
    a = np.zeros(dyn.ARM_SIZE)
    a[dyn.A_BASE:dyn.A_BASE + 2] = arm.base
    a[dyn.A_L:dyn.A_L + 3] = arm.lengths
    a[dyn.A_M:dyn.A_M + 3] = arm.masses
    a[dyn.A_RC:dyn.A_RC + 3] = arm.com
    a[dyn.A_I:dyn.A_I + 3] = arm.inertias
    a[dyn.A_IR:dyn.A_IR + 3] = arm.rotor_inertias
    a[dyn.A_FV:dyn.A_FV + 3] = arm.viscous_friction
    a[dyn.A_FC:dyn.A_FC + 3] = arm.coulomb_friction
    a[dyn.A_PSI] = psi
    return a


def pack_global(p: PlantParams) -> np.ndarray:
    gp = np.zeros(dyn.GLOBAL_SIZE)
    gp[dyn.G_G] = p.gravity
    gp[dyn.G_MO] = p.object_mass
    gp[dyn.G_IO] = p.object_inertia
    gp[dyn.G_R] = p.object_radius
    gp[dyn.G_K] = p.grasp_stiffness
    gp[dyn.G_KR] = p.grasp_rot_stiffness
    gp[dyn.G_C] = p.grasp_damping
    gp[dyn.G_CR] = p.grasp_rot_damping
    gp[dyn.G_EPS] = p.friction_smoothing
    gp[dyn.G_DA:dyn.G_DA + 3] = p.disturbance_amplitude
    gp[dyn.G_DO:dyn.G_DO + 3] = p.disturbance_offset
    gp[dyn.G_DW] = p.disturbance_frequency
    gp[dyn.G_FON] = 1.0 if p.friction_on else 0.0
    gp[dyn.G_DON] = 1.0 if p.disturbance_on else 0.0
    return gp


def grasp_target(obj_pose, radius: float, arm_index: int):
    """Rim grasp point and gripper angle (pointing at the disc centre) for arm 1 or 2."""
    x, y, R = obj_pose
    sigma = dyn.SIGMA[arm_index - 1]
    point = np.array([x + sigma * radius * math.cos(R), y + sigma * radius * math.sin(R)])
    angle = R if sigma < 0 else R + math.pi      # gripper points from the rim to the centre
    return point, angle


def inverse_kinematics(base, lengths, tip_point, tip_angle, elbow: int) -> np.ndarray:
    """Closed-form IK of a planar 3R arm for a tip position and absolute tip angle.

    elbow = sign of q2 (the branch). Raises ParameterError when the wrist is out of reach.
    """
    l1, l2, l3 = lengths
    wx = tip_point[0] - l3 * math.cos(tip_angle) - base[0]
    wy = tip_point[1] - l3 * math.sin(tip_angle) - base[1]
    d2 = wx * wx + wy * wy
    c2 = (d2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if not -1.0 < c2 < 1.0:
        raise ParameterError(
            f"grasp out of reach: wrist at distance {math.sqrt(d2):.4f} m from base {tuple(base)}, "
            f"reach is [{abs(l1 - l2):.3f}, {l1 + l2:.3f}] m")
    q2 = elbow * math.acos(c2)
    q1 = math.atan2(wy, wx) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    q3 = tip_angle - q1 - q2
    return np.array([q1, q2, q3])


@dataclass
class StepOutput:
    """Ground truth after a step (all SI, world frame)."""
    t: float
    q: tuple            # (q_1, q_2) joint positions [rad]
    qd: tuple           # (q_1_d, q_2_d) joint velocities [rad/s]
    effort: tuple       # (tau_1, tau_2) applied (commanded, zero-order-held) torques [N m]
    object_pose: np.ndarray     # [x, y, R]
    object_twist: np.ndarray    # [x_d, y_d, R_d]
    wrench_on_object: tuple     # per grasp [F_x, F_y, M_z] applied BY the grasp TO the object
    grasp_points: tuple         # per grasp rim point [x, y]
    internal: np.ndarray        # [squeeze, shear, moment, magnitude] (docs/physics.md P9)


class Plant:
    """Two arms + disc. `step(tau1, tau2)` integrates one control period with the torques held."""

    def __init__(self, params: PlantParams, initial_object_pose=(0.2, 0.8, 0.0), rate_hz: float = 250.0):
        params.validate()
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ParameterError(f"rate_hz must be > 0, got {rate_hz}")
        self.params = params
        self.dt = 1.0 / rate_hz
        self.nsub = int(params.substeps)
        r = params.object_radius
        qs, psis = [], []
        for i, arm in ((1, params.arm1), (2, params.arm2)):
            pt, ang = grasp_target(initial_object_pose, r, i)
            q = inverse_kinematics(arm.base, arm.lengths, pt, ang, arm.elbow)
            qs.append(q)
            psis.append(float(np.sum(q)) - initial_object_pose[2])   # gripper angle = R + psi_i
        self.psi = tuple(psis)
        self.ap1 = pack_arm(params.arm1, psis[0])
        self.ap2 = pack_arm(params.arm2, psis[1])
        self.gp = pack_global(params)
        self.damping_on = bool(params.grasp_damping_on)
        self.y = np.zeros(18)
        self.y[0:3], self.y[3:6] = qs
        self.y[6:9] = initial_object_pose
        self.t = 0.0
        self.k = 0
        self.last_tau = (np.zeros(3), np.zeros(3))
        arms = (params.arm1, params.arm2)
        self.tau_max = [np.asarray(a.torque_limit, float) for a in arms]
        self.dtau_max = [np.asarray(a.torque_rate_limit, float) * self.dt for a in arms]
        self.saturated = [0, 0]            # per arm: steps whose command was clipped by a drive limit
        self._tau_max_f = [tuple(m.tolist()) for m in self.tau_max]
        self._no_slew = [not np.any(s > 0) for s in self.dtau_max]

    def warm_up(self):
        """Load/compile the numba kernels now (a throwaway step on a copy), not inside the first period."""
        y = dyn.rk4_step(self.y.copy(), np.zeros(3), np.zeros(3), 0.0, self.dt, 1, self.ap1, self.ap2, self.gp,
                         self.damping_on)
        dyn.energy(y, self.ap1, self.ap2, self.gp)
        self.output()

    # -- state access ----------------------------------------------------------------------
    def joint_state(self, arm_index: int):
        o = 3 * (arm_index - 1)
        return self.y[o:o + 3].copy(), self.y[9 + o:9 + o + 3].copy()

    def set_state(self, y, t=0.0, k=0):
        self.y = np.asarray(y, float).copy()
        self.t, self.k = float(t), int(k)

    # -- stepping ---------------------------------------------------------------------------
    def step(self, tau1, tau2) -> StepOutput:
        self.advance(tau1, tau2)
        return self.output()

    def saturate(self, a: int, tau) -> np.ndarray:
        """The torque drive `a` (0-based) really applies: clipped to +-torque_limit and, if a slew limit is set,
        to within torque_rate_limit * dt of the last applied torque. A command that is clipped is counted."""
        tau = np.ascontiguousarray(tau, dtype=float)
        if self._no_slew[a]:                                       # the fast path: within limits, no slew limit
            t0, t1, t2 = tau.tolist()
            m0, m1, m2 = self._tau_max_f[a]
            if -m0 <= t0 <= m0 and -m1 <= t1 <= m1 and -m2 <= t2 <= m2:
                return tau
        out = np.clip(tau, -self.tau_max[a], self.tau_max[a])
        if not self._no_slew[a]:
            slew, prev = self.dtau_max[a], self.last_tau[a]
            out = np.where(slew > 0, np.clip(out, prev - slew, prev + slew), out)
        if not np.array_equal(out, tau):
            self.saturated[a] += 1
        return np.ascontiguousarray(out)

    def advance(self, tau1, tau2) -> None:
        """`step` without computing the outputs (the sim node publishes joint states before them). The drives
        saturate first (`saturate`): a finite command beyond the limits is never integrated."""
        tau1 = self.saturate(0, tau1)
        tau2 = self.saturate(1, tau2)
        self.y = dyn.rk4_step(self.y, tau1, tau2, self.t, self.dt, self.nsub,
                              self.ap1, self.ap2, self.gp, self.damping_on)
        self.k += 1
        self.t = self.k * self.dt          # no accumulated round-off in time
        self.last_tau = (tau1.copy(), tau2.copy())

    def rhs(self, t, y, tau1, tau2):
        return dyn.rhs(t, np.asarray(y, float), np.asarray(tau1, float), np.asarray(tau2, float),
                       self.ap1, self.ap2, self.gp, self.damping_on)

    def energy(self, y=None) -> float:
        return float(dyn.energy(self.y if y is None else np.asarray(y, float), self.ap1, self.ap2, self.gp))

    # -- ground-truth outputs ----------------------------------------------------------------
    def grasp_wrenches(self, y=None):
        """Per arm: (wrench on the arm tip, rim point, tip Jacobian)."""
        y = self.y if y is None else y
        out = []
        for i, ap in ((0, self.ap1), (1, self.ap2)):
            q, qd = y[3 * i:3 * i + 3], y[9 + 3 * i:12 + 3 * i]
            pose, J, vel = dyn.arm_tip(q, qd, ap)
            w, rim, _ = dyn.grasp_wrench(pose, vel, y[6:9], y[15:18], ap, self.gp, dyn.SIGMA[i], self.damping_on)
            out.append((w, rim, J))
        return out

    def output(self) -> StepOutput:
        gw = self.grasp_wrenches()
        on_obj = tuple(-w for w, _, _ in gw)
        rims = tuple(rim for _, rim, _ in gw)
        return StepOutput(
            t=self.t,
            q=(self.y[0:3].copy(), self.y[3:6].copy()),
            qd=(self.y[9:12].copy(), self.y[12:15].copy()),
            effort=self.last_tau,
            object_pose=self.y[6:9].copy(),
            object_twist=self.y[15:18].copy(),
            wrench_on_object=on_obj,
            grasp_points=rims,
            internal=internal_force(on_obj[0], on_obj[1], rims[0], rims[1]),
        )

    def hold_torque(self, a: int, q_hold, kp, kd) -> np.ndarray:
        """The safe hold of drive `a` (0-based), what a real drive does on a fault: a stiff joint-space PD about
        the pose `q_hold` it had then, plus gravity feed-forward of its links and of its share of the disc
        weight (1/n of m_o g, carried through the tip Jacobian). It keeps the load where it was."""
        p, ap = self.params, (self.ap1, self.ap2)[a]
        o = 3 * a
        q, qd = self.y[o:o + 3], self.y[9 + o:12 + o]
        _, _, G = dyn.arm_dynamics(q, np.zeros(3), ap, p.gravity)
        _, J, _ = dyn.arm_tip(q, np.zeros(3), ap)
        share = np.array([0.0, p.object_mass * p.gravity / 2.0, 0.0])       # the grasp pushes the disc up
        return np.asarray(kp, float) * (np.asarray(q_hold, float) - q) - np.asarray(kd, float) * qd + G + J.T @ share

    # -- static equilibrium -------------------------------------------------------------------
    def static_hold(self):
        """Equilibrium with the disc hanging in the grasp springs, and the torques that hold it.

        Each grasp carries half the disc weight (symmetric split, zero internal force). Returns
        (y_eq, tau1, tau2); y_eq has the disc lowered by m g / (2 k) from the unloaded pose.
        """
        p = self.params
        y = self.y.copy()
        y[9:] = 0.0
        half = 0.5 * p.object_mass * p.gravity
        y[7] -= half / p.grasp_stiffness
        taus = []
        for i, ap in ((0, self.ap1), (1, self.ap2)):
            q = y[3 * i:3 * i + 3]
            _, _, G = dyn.arm_dynamics(q, np.zeros(3), ap, p.gravity)
            pose, J, vel = dyn.arm_tip(q, np.zeros(3), ap)
            w, _, _ = dyn.grasp_wrench(pose, vel, y[6:9], y[15:18], ap, self.gp, dyn.SIGMA[i], False)
            taus.append(G - J.T @ w)       # M q_dd = tau - G + J^T w = 0
        return y, taus[0], taus[1]


def internal_force(f1, f2, g1, g2) -> np.ndarray:
    """Internal force of a two-grasp object (docs/physics.md P9; Uchiyama & Dauchez 1988).

    f_i: force grasp i applies to the object; g_i: grasp points. f_int = (f_1 - f_2)/2,
    resolved along u = (g_2 - g_1)/|g_2 - g_1| (squeeze, > 0 compresses) and its normal (shear);
    internal moment (m_1 - m_2)/2.
    """
    f1 = np.asarray(f1, float)
    f2 = np.asarray(f2, float)
    u = np.asarray(g2, float) - np.asarray(g1, float)
    u = u / np.linalg.norm(u)
    n = np.array([-u[1], u[0]])
    fi = 0.5 * (f1[:2] - f2[:2])
    squeeze = float(fi @ u)
    shear = float(fi @ n)
    return np.array([squeeze, shear, 0.5 * (f1[2] - f2[2]), math.hypot(squeeze, shear)])
