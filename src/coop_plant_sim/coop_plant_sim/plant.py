"""The plant simulator core: state, zero-order-hold stepping and ground-truth outputs.

No rclpy. The sim node (sim_node.py) and the batch runner both drive this class.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from . import dynamics as dyn
from coop_common import defaults as D

from .params import PlantParams, ParameterError


def _exact(v: float) -> float:
    """cos/sin of a grasp angle with the round-off of the multiples of pi/2 removed (cos pi = -1, sin pi = 0
    exactly), so the paper's two grasps at theta = pi and 0 give signs of exactly -1 and +1."""
    for x in (0.0, 1.0, -1.0):
        if abs(v - x) < 1e-15:
            return x
    return v


def pack_arm(arm, psi: float, p: PlantParams) -> np.ndarray:
    """Pack ArmParams into the float layout dynamics.py expects (A_* offsets); unset grasp values (0 stiffness,
    -1 damping) are the plant's."""
    a = np.zeros(dyn.ARM_SIZE)
    a[dyn.A_CTH], a[dyn.A_STH] = _exact(math.cos(arm.grasp_angle)), _exact(math.sin(arm.grasp_angle))
    a[dyn.A_K] = arm.grasp_stiffness or p.grasp_stiffness
    a[dyn.A_KR] = arm.grasp_rot_stiffness or p.grasp_rot_stiffness
    a[dyn.A_C] = p.grasp_damping if arm.grasp_damping < 0 else arm.grasp_damping
    a[dyn.A_CR] = p.grasp_rot_damping if arm.grasp_rot_damping < 0 else arm.grasp_rot_damping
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


def grasp_target(obj_pose, radius: float, grasp_angle: float):
    """Rim grasp point of a grasp at angle theta, and the gripper angle (pointing from the rim to the centre)."""
    x, y, R = obj_pose
    c, s = _exact(math.cos(grasp_angle)), _exact(math.sin(grasp_angle))
    cR, sR = math.cos(R), math.sin(R)
    point = np.array([x + radius * (c * cR - s * sR), y + radius * (s * cR + c * sR)])
    return point, R + D.psi_of(grasp_angle)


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
    """Ground truth after a step (all SI, world frame); per-arm tuples in arm order."""
    t: float
    q: tuple            # (q_1, .., q_N) joint positions [rad]
    qd: tuple           # (q_1_d, .., q_N_d) joint velocities [rad/s]
    effort: tuple       # (tau_1, .., tau_N) applied (commanded, zero-order-held) torques [N m]
    object_pose: np.ndarray     # [x, y, R]
    object_twist: np.ndarray    # [x_d, y_d, R_d]
    wrench_on_object: tuple     # per grasp [F_x, F_y, M_z] applied BY the grasp TO the object
    grasp_points: tuple         # per grasp rim point [x, y]
    internal: np.ndarray        # N = 2: [squeeze, shear, moment, magnitude] (docs/physics.md P9); N > 2:
    #                             [mean neighbour-pair squeeze, 0, 0, internal_norm] (P10)
    internal_norm: float = 0.0  # ||(I - G+ G) F|| of the stacked grasp wrenches, moments / r (P10) [N]
    pair_squeeze: np.ndarray = None   # squeeze of each neighbouring grasp pair (Plant.pairs), > 0 compresses [N]
    internal_wrenches: np.ndarray = None   # per grasp, the internal (null-space) part of its wrench on the object (P10)


class Plant:
    """N arms + disc. `step(tau_1, .., tau_N)` integrates one control period with the torques held."""

    def __init__(self, params: PlantParams, initial_object_pose=(0.2, 0.8, 0.0), rate_hz: float = 250.0):
        params.validate()
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ParameterError(f"rate_hz must be > 0, got {rate_hz}")
        self.params = params
        self.dt = 1.0 / rate_hz
        self.nsub = int(params.substeps)
        r = params.object_radius
        arms = [a for _, a in params.arms]
        self.n = n = len(arms)
        qs, psis = [], []
        for i, arm in params.arms:
            pt, ang = grasp_target(initial_object_pose, r, arm.grasp_angle)
            try:
                q = inverse_kinematics(arm.base, arm.lengths, pt, ang, arm.elbow)
            except ParameterError as exc:
                raise ParameterError(f"arm {i} at the initial pose: {exc}") from None
            qs.append(q)
            psis.append(float(np.sum(q)) - initial_object_pose[2])   # gripper angle = R + psi_i
        self.psi = tuple(psis)
        # the state holds absolute link angles; the encoders read q1 from the base's (yawed) zero direction
        self.encoder_offset = [np.array([arm.base_yaw, 0.0, 0.0]) for arm in arms]
        self.pairs = neighbour_pairs([a.grasp_angle for a in arms])   # (i, j) 0-based, for the pair squeezes
        self.aps = np.ascontiguousarray([pack_arm(a, ps, params) for a, ps in zip(arms, psis)])
        self.gp = pack_global(params)
        self.damping_on = bool(params.grasp_damping_on)
        self.no = 3 * n                    # offset of x_o in y; the velocities start at no + 3
        self.y = np.zeros(6 * n + 6)
        for i, q in enumerate(qs):
            self.y[3 * i:3 * i + 3] = q
        self.y[self.no:self.no + 3] = initial_object_pose
        self.t = 0.0
        self.k = 0
        self.last_tau = tuple(np.zeros(3) for _ in arms)
        self.tau_max = [np.asarray(a.torque_limit, float) for a in arms]
        self.dtau_max = [np.asarray(a.torque_rate_limit, float) * self.dt for a in arms]
        self.saturated = [0] * n           # per arm: steps whose command was clipped by a drive limit
        self._tau_max_f = [tuple(m.tolist()) for m in self.tau_max]
        self._no_slew = [not np.any(s > 0) for s in self.dtau_max]

    @property
    def ap1(self):
        return self.aps[0]

    @property
    def ap2(self):
        return self.aps[1]

    def warm_up(self):
        """Load/compile the numba kernels now (a throwaway step on a copy), not inside the first period."""
        y = dyn.rk4_step(self.y.copy(), np.zeros((self.n, 3)), 0.0, self.dt, 1, self.aps, self.gp, self.damping_on)
        dyn.energy(y, self.aps, self.gp)
        self.output()

    # -- state access ----------------------------------------------------------------------
    def views(self, a: int, y=None):
        """Views of arm a's (0-based) q and q_dot in y."""
        y = self.y if y is None else y
        o, v = 3 * a, self.no + 3 + 3 * a
        return y[o:o + 3], y[v:v + 3]

    def joint_state(self, arm_index: int):
        """What arm `arm_index` (1-based)'s encoders read: q1 from its base's zero direction (base_yaw)."""
        if not 1 <= arm_index <= self.n:
            raise IndexError(f"arm {arm_index}: this plant has arms 1..{self.n}")
        q, qd = self.views(arm_index - 1)
        off = self.encoder_offset[arm_index - 1]
        return (q - off if off[0] else q.copy()), qd.copy()

    @property
    def object_state(self):
        """(x_o, x_o_dot) views."""
        return self.y[self.no:self.no + 3], self.y[2 * self.no + 3:2 * self.no + 6]

    def set_state(self, y, t=0.0, k=0):
        self.y = np.asarray(y, float).copy()
        self.t, self.k = float(t), int(k)

    # -- stepping ---------------------------------------------------------------------------
    def step(self, *taus) -> StepOutput:
        self.advance(*taus)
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

    def advance(self, *taus) -> None:
        """`step` without computing the outputs (the sim node publishes joint states before them). The drives
        saturate first (`saturate`): a finite command beyond the limits is never integrated."""
        if len(taus) != self.n:
            raise ValueError(f"{self.n} torque vectors expected (one per arm), got {len(taus)}")
        taus = tuple(self.saturate(a, t) for a, t in enumerate(taus))
        t0 = self.t
        self.k += 1
        self.t = self.k * self.dt          # no accumulated round-off in time
        self.integrate(taus, t0)
        self.last_tau = tuple(t.copy() for t in taus)

    def integrate(self, taus, t0: float):
        """One period from time t0 under the (saturated) torques, into `y`: the engine's part of `advance`."""
        self.y = dyn.rk4_step(self.y, np.ascontiguousarray(taus), t0, self.dt, self.nsub, self.aps, self.gp,
                              self.damping_on)

    def rhs(self, t, y, *taus):
        return dyn.rhs(t, np.asarray(y, float), np.ascontiguousarray(taus, dtype=float), self.aps, self.gp,
                       self.damping_on)

    def energy(self, y=None) -> float:
        return float(dyn.energy(self.y if y is None else np.asarray(y, float), self.aps, self.gp))

    # -- ground-truth outputs ----------------------------------------------------------------
    def grasp_wrenches(self, y=None):
        """Per arm: (wrench on the arm tip, rim point, tip Jacobian)."""
        y = self.y if y is None else y
        xo, xod = y[self.no:self.no + 3], y[2 * self.no + 3:2 * self.no + 6]
        out = []
        for i in range(self.n):
            q, qd = self.views(i, y)
            pose, J, vel = dyn.arm_tip(q, qd, self.aps[i])
            w, rim, _ = dyn.grasp_wrench(pose, vel, xo, xod, self.aps[i], self.gp, self.damping_on)
            out.append((w, rim, J))
        return out

    def output(self) -> StepOutput:
        gw = self.grasp_wrenches()
        on_obj = tuple(-w for w, _, _ in gw)
        rims = tuple(rim for _, rim, _ in gw)
        xo, xod = self.object_state
        f_int, norm, squeeze = internal_wrenches(on_obj, rims, xo, self.params.object_radius, self.pairs)
        internal = (internal_force(on_obj[0], on_obj[1], rims[0], rims[1]) if self.n == 2 else
                    np.array([float(np.mean(squeeze)), 0.0, 0.0, norm]))
        return StepOutput(
            t=self.t,
            q=tuple(self.views(i)[0].copy() for i in range(self.n)),
            qd=tuple(self.views(i)[1].copy() for i in range(self.n)),
            effort=self.last_tau,
            object_pose=xo.copy(),
            object_twist=xod.copy(),
            wrench_on_object=on_obj,
            grasp_points=rims,
            internal=internal, internal_norm=norm, pair_squeeze=squeeze, internal_wrenches=f_int,
        )

    def hold_torque(self, a: int, q_hold, kp, kd) -> np.ndarray:
        """The safe hold of drive `a` (0-based), what a real drive does on a fault: a stiff joint-space PD about
        the pose `q_hold` it had then (encoder angles, as joint_state reads them), plus gravity feed-forward of its
        links and of its share of the disc weight (1/N of m_o g, carried through the tip Jacobian). It keeps the load
        where it was."""
        p, ap = self.params, self.aps[a]
        q, qd = self.views(a)
        _, _, G = dyn.arm_dynamics(q, np.zeros(3), ap, p.gravity)
        _, J, _ = dyn.arm_tip(q, np.zeros(3), ap)
        share = np.array([0.0, p.object_mass * p.gravity / self.n, 0.0])     # the grasp pushes the disc up
        q_hold = np.asarray(q_hold, float) + self.encoder_offset[a]                # encoder -> absolute angles
        return np.asarray(kp, float) * (q_hold - q) - np.asarray(kd, float) * qd + G + J.T @ share

    # -- static equilibrium -------------------------------------------------------------------
    def static_hold(self):
        """Equilibrium with the disc hanging in the grasp springs, and the torques that hold it.

        Each grasp carries 1/N of the disc weight (equal stiffness: symmetric split, zero internal force).
        Returns (y_eq, tau_1, .., tau_N); y_eq has the disc lowered by m g / (N k) from the unloaded pose.
        """
        p = self.params
        y = self.y.copy()
        y[self.no + 3:] = 0.0
        share = p.object_mass * p.gravity / self.n
        y[self.no + 1] -= share / p.grasp_stiffness
        taus = []
        for i in range(self.n):
            ap = self.aps[i]
            q, _ = self.views(i, y)
            _, _, G = dyn.arm_dynamics(q, np.zeros(3), ap, p.gravity)
            pose, J, vel = dyn.arm_tip(q, np.zeros(3), ap)
            w, _, _ = dyn.grasp_wrench(pose, vel, y[self.no:self.no + 3], y[2 * self.no + 3:], ap, self.gp, False)
            taus.append(G - J.T @ w)       # M q_dd = tau - G + J^T w = 0
        return (y, *taus)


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


def grasp_matrix(rims, centre) -> np.ndarray:
    """G (3 x 3N): the stacked grasp wrenches [f_x, f_y, m] (applied TO the object at the rim points) to the
    resultant wrench about the disc centre, w_o = G F (docs/physics.md P10)."""
    rims = np.asarray(rims, float)
    G = np.zeros((3, 3 * len(rims)))
    for i, g in enumerate(rims):
        rx, ry = g - np.asarray(centre, float)[:2]
        G[:, 3 * i:3 * i + 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-ry, rx, 1.0]]
    return G


def neighbour_pairs(grasp_angles) -> list:
    """Pairs (i, j), 0-based, of grasps next to each other on the rim, counter-clockwise; N = 2: [(0, 1)]."""
    n = len(grasp_angles)
    if n == 2:
        return [(0, 1)]
    order = sorted(range(n), key=lambda i: math.remainder(grasp_angles[i], 2 * math.pi))
    return [(order[k], order[(k + 1) % n]) for k in range(n)]


def internal_wrenches(on_object, rims, centre, radius: float, pairs):
    """The internal (null-space) part of N grasp wrenches (docs/physics.md P10): F_int = W^-1 (I - G~+ G~) W F,
    G~ = G W^-1, W = diag(1, 1, 1/r) per grasp, so that forces and moments are weighed in one unit (N).
    Returns (F_int (N x 3), ||W F_int|| (N), the squeeze of each pair (i, j): (f_int,i - f_int,j)/2 along the
    unit vector from grasp i to grasp j, > 0 compresses). For N = 2 the squeeze is exactly P9's."""
    F = np.asarray(on_object, float).reshape(-1)
    n = len(F) // 3
    w = np.tile([1.0, 1.0, 1.0 / radius], n)
    Gt = grasp_matrix(rims, centre) / w
    Ft = w * F
    Ft_int = Ft - Gt.T @ np.linalg.solve(Gt @ Gt.T, Gt @ Ft)   # G~+ = G~^T (G~ G~^T)^-1: full row rank, no SVD
    F_int = (Ft_int / w).reshape(n, 3)
    rims = np.asarray(rims, float)
    squeeze = []
    for i, j in pairs:
        u = rims[j] - rims[i]
        u = u / np.linalg.norm(u)
        squeeze.append(float(0.5 * (F_int[i, :2] - F_int[j, :2]) @ u))
    return F_int, float(np.linalg.norm(Ft_int)), np.array(squeeze)


SINGULAR_SIN_Q2 = 0.05     # |sin q2| below this is called singular (elbow stretched or folded)


def check_layout(params: PlantParams, poses) -> None:
    """Refuse a layout that cannot follow the object along `poses` [(t, [x, y, R]), ...]: a grasp out of reach
    or an elbow at a singularity, naming the arm and the first time it happens (ParameterError)."""
    for t, pose in poses:
        for i, arm in params.arms:
            pt, ang = grasp_target(pose, params.object_radius, arm.grasp_angle)
            try:
                q = inverse_kinematics(arm.base, arm.lengths, pt, ang, arm.elbow)
            except ParameterError as exc:
                raise ParameterError(f"arm {i} cannot follow the object at t = {t:.3f} s: {exc}") from None
            if abs(math.sin(q[1])) < SINGULAR_SIN_Q2:
                raise ParameterError(f"arm {i} is singular at t = {t:.3f} s (q2 = {q[1]:.4f} rad, |sin q2| < "
                                     f"{SINGULAR_SIN_Q2}): move its base or change its elbow branch")
