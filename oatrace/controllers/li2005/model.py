"""The mobile modular manipulator of seed 003 (Li & Liu 2005, section 2): a three-wheeled
nonholonomic platform (two driven wheels, one castor) carrying an n-DOF DH arm.

Coordinates (the paper's):

* xi = (x_m, y_m, phi_m, phi_r, beta_r, phi_L, phi_R) (7,): platform pose, castor wheel
  spin and bar angle, driving wheel angles; zeta = (xi, q_1 .. q_n) (7 + n,);
* q = (phi_L, phi_R, q_1 .. q_n) (n + 2,): the independent coordinates, zeta' = S_bar q'
  (5), S_bar = blockdiag(S(xi), I_n);
* the five constraints (3)-(4): A(xi)^T xi' = 0 with A (7, 5) and A^T S = 0 (the paper
  writes A S = 0 with A printed as its 7 x 5 matrix of columns).

Geometry, reconstructed from Fig. 1(b) and equations (1)-(2): O_m midway between the driving
wheels (left at +Y_m d_m/2, right at -Y_m d_m/2, radius r_f); the castor bar pivots about a
vertical axis at (-l_r, 0) (behind the axle), the castor wheel (radius r_r) sits at distance
d_r from the pivot along the bar, whose direction in the plane is phi_m + beta_r; both wheel
spins are positive when rolling forward along their heading. With these signs (1)-(2) are
reproduced term by term (`tests/controllers/test_li2005_model.py`).

Dynamics (9) come from Pinocchio: the tree universe -PX-PY-RZ- platform, with children the
castor bar (RZ) -> castor wheel (RY), the two driving wheels (RY) and the arm (n RZ joints
placed by the DH table). M(zeta), C(zeta, zeta'), g(zeta) are Pinocchio's CRBA, Coriolis
matrix and generalised gravity (in zeta order); the reduction to q is (10) in the joint
space: M_q = S_bar^T M S_bar, V_q = S_bar^T (M S_bar' + C S_bar), G_q = S_bar^T g, and
S_bar^T B = I_{n+2}, so M_q q'' + V_q q' + G_q = tau (the multipliers drop out since
A^T S = 0).

Pinocchio is imported only here (and only when a model is built).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from oatrace.core import FloatArray

N_XI = 7
"""Size of xi."""
PIN_ORDER = np.array([0, 1, 2, 4, 3, 5, 6])
"""Pinocchio's velocity order of the platform block (x, y, phi, beta_r, phi_r, phi_L,
phi_R) read from xi's order; the swap is its own inverse."""


@dataclass(frozen=True)
class ManipulatorGeometry:
    """Physical parameters (not given in seed 003: a plausible modular robot, reconstructed).

    Lengths in m, masses in kg. ``dh``: (n, 4) standard DH rows (d_i, a_i, alpha_i,
    theta_offset_i) of the arm, joint i rotating about z_{i-1}; ``mount``: the arm's base
    (joint 1 frame origin) in the platform frame O_m X_m Y_m Z_m; ``link_masses`` (n,): each
    link a uniform rod from its joint to the next frame.
    """

    d_m: float = 0.5
    """Track between the driving wheels [m] (eq. (1))."""
    r_f: float = 0.1
    """Driving wheel radius r_f [m]."""
    l_r: float = 0.4
    """Axle midpoint O_m -> castor pivot, behind the axle [m]."""
    d_r: float = 0.05
    """Castor trail d_r: pivot -> castor wheel centre along the bar [m]."""
    r_r: float = 0.05
    """Castor wheel radius r_r [m]."""
    l_G: float = 0.15
    """O_m -> platform centre of mass, behind the axle [m]."""
    platform_mass: float = 30.0
    box_lower: tuple[float, float, float] = (-0.55, -0.3, 0.1)
    """Platform body box, lower corner in the platform frame [m]."""
    box_upper: tuple[float, float, float] = (0.15, 0.3, 0.3)
    """Platform body box, upper corner in the platform frame [m]."""
    wheel_mass: float = 1.0
    castor_mass: float = 0.3
    mount: tuple[float, float, float] = (0.0, 0.0, 0.3)
    """Arm base (frame 0) in the platform frame [m]."""
    dh: tuple[tuple[float, float, float, float], ...] = (
        (0.25, 0.0, np.pi / 2, 0.0),
        (0.0, 0.45, 0.0, 0.0),
        (0.0, 0.40, 0.0, 0.0),
        (0.0, 0.15, 0.0, 0.0),
    )
    """(d_i, a_i, alpha_i, theta_offset_i): waist (yaw), shoulder, elbow, wrist (pitch)."""
    link_masses: tuple[float, ...] = (4.0, 4.0, 3.0, 2.0)
    """Each module (drive + link) as a uniform rod [kg]."""
    payload_mass: float = 1.0
    """Gripper + payload, a point mass at the end effector [kg]."""
    link_radius: float = 0.04
    """Radius of the capsule around each arm link (clearance) [m]."""

    @property
    def n(self) -> int:
        """Arm degrees of freedom."""
        return len(self.dh)

    def __post_init__(self) -> None:
        for f in ("d_m", "r_f", "l_r", "d_r", "r_r", "platform_mass", "wheel_mass",
                  "castor_mass"):
            if not getattr(self, f) > 0:
                raise ValueError(f"{f} must be > 0, got {getattr(self, f)}")
        if len(self.link_masses) != len(self.dh) or not all(m > 0 for m in self.link_masses):
            raise ValueError("link_masses must give one positive mass per DH row")
        if any(len(r) != 4 for r in self.dh):
            raise ValueError("each DH row must be (d, a, alpha, theta_offset)")


# --------------------------------------------------------------------------- kinematics


def S_matrix(xi: FloatArray, g: ManipulatorGeometry) -> FloatArray:
    """S(xi) (7, 2) of (4): xi' = S (phi_L', phi_R')."""
    phi, beta = xi[2], xi[4]
    rf, dm, lr, dr, rr = g.r_f, g.d_m, g.l_r, g.d_r, g.r_r
    cm, sm, cr, sr = np.cos(phi), np.sin(phi), np.cos(beta), np.sin(beta)
    kr = dr - lr * cr
    return np.array([
        [rf * cm / 2, rf * cm / 2],
        [rf * sm / 2, rf * sm / 2],
        [-rf / dm, rf / dm],
        [rf * (dm * cr + 2 * lr * sr) / (2 * dm * rr),
         rf * (dm * cr - 2 * lr * sr) / (2 * dm * rr)],
        [rf * (dm * sr + 2 * kr) / (2 * dm * dr), rf * (dm * sr - 2 * kr) / (2 * dm * dr)],
        [1.0, 0.0],
        [0.0, 1.0],
    ])  # fmt: skip


def S_dot(xi: FloatArray, xi_dot: FloatArray, g: ManipulatorGeometry) -> FloatArray:
    """dS/dt (7, 2) along xi' (S depends on phi_m and beta_r only)."""
    phi, beta = xi[2], xi[4]
    dphi, dbeta = xi_dot[2], xi_dot[4]
    rf, dm, lr, dr, rr = g.r_f, g.d_m, g.l_r, g.d_r, g.r_r
    cm, sm, cr, sr = np.cos(phi), np.sin(phi), np.cos(beta), np.sin(beta)
    dkr = lr * sr * dbeta
    out = np.zeros((7, 2))
    out[0] = -rf * sm / 2 * dphi
    out[1] = rf * cm / 2 * dphi
    out[3, 0] = rf * (-dm * sr + 2 * lr * cr) / (2 * dm * rr) * dbeta
    out[3, 1] = rf * (-dm * sr - 2 * lr * cr) / (2 * dm * rr) * dbeta
    out[4, 0] = rf * (dm * cr * dbeta + 2 * dkr) / (2 * dm * dr)
    out[4, 1] = rf * (dm * cr * dbeta - 2 * dkr) / (2 * dm * dr)
    return out


def A_matrix(xi: FloatArray, g: ManipulatorGeometry) -> FloatArray:
    """A(xi) (7, 5) of (4): the constraints A^T xi' = 0 (left and right rolling, lateral
    no-slip of the axle, castor rolling, castor lateral no-slip)."""
    phi, beta = xi[2], xi[4]
    cm, sm = np.cos(phi), np.sin(phi)
    crm, srm = np.cos(beta + phi), np.sin(beta + phi)
    kr = g.d_r - g.l_r * np.cos(beta)
    return np.array([
        [cm, cm, -sm, crm, -srm],
        [sm, sm, cm, srm, crm],
        [-g.d_m / 2, g.d_m / 2, 0.0, -g.l_r * np.sin(beta), kr],
        [0.0, 0.0, 0.0, -g.r_r, 0.0],
        [0.0, 0.0, 0.0, 0.0, g.d_r],
        [-g.r_f, 0.0, 0.0, 0.0, 0.0],
        [0.0, -g.r_f, 0.0, 0.0, 0.0],
    ])  # fmt: skip


def S_bar(zeta: FloatArray, g: ManipulatorGeometry) -> FloatArray:
    """S_bar (7 + n, n + 2) = blockdiag(S, I_n): zeta' = S_bar q' (5)."""
    n = g.n
    out = np.zeros((N_XI + n, n + 2))
    out[:N_XI, :2] = S_matrix(zeta[:N_XI], g)
    out[N_XI:, 2:] = np.eye(n)
    return out


def S_bar_dot(zeta: FloatArray, qd: FloatArray, g: ManipulatorGeometry) -> FloatArray:
    """dS_bar/dt along q' (the arm block is constant)."""
    out = np.zeros((N_XI + g.n, g.n + 2))
    xi_dot = S_matrix(zeta[:N_XI], g) @ qd[:2]
    out[:N_XI, :2] = S_dot(zeta[:N_XI], xi_dot, g)
    return out


def dh_transform(theta: float, d: float, a: float, alpha: float) -> FloatArray:
    """Standard DH homogeneous transform Rz(theta) Tz(d) Tx(a) Rx(alpha) (4, 4)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------- dynamics


def _skew(r: FloatArray) -> FloatArray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


@dataclass
class MobileManipulator:
    """The integrated model: kinematics (1)-(5), dynamics (9) from Pinocchio, reduction (10).

    State of the simulated robot z = (zeta, q') (7 + n + n + 2,); input tau = (tau_L, tau_R,
    tau_1 .. tau_n) [N m]. Not thread-safe (one Pinocchio data buffer).
    """

    geometry: ManipulatorGeometry = field(default_factory=ManipulatorGeometry)
    gravity: float = 9.81
    _pin: Any = field(init=False, repr=False)
    _model: Any = field(init=False, repr=False)
    _data: Any = field(init=False, repr=False)
    arm_joints: tuple[int, ...] = field(init=False)
    ee_frame: int = field(init=False)

    def __post_init__(self) -> None:
        import pinocchio as pin

        self._pin = pin
        g = self.geometry
        m = pin.Model()
        m.gravity = pin.Motion(np.array([0.0, 0.0, -self.gravity]), np.zeros(3))
        eye = pin.SE3.Identity()
        zero = pin.Inertia.Zero()
        jx = m.addJoint(0, pin.JointModelPX(), eye, "x_m")
        m.appendBodyToJoint(jx, zero, eye)
        jy = m.addJoint(jx, pin.JointModelPY(), eye, "y_m")
        m.appendBodyToJoint(jy, zero, eye)
        jp = m.addJoint(jy, pin.JointModelRZ(), eye, "phi_m")
        lo, hi = np.array(g.box_lower), np.array(g.box_upper)
        box = pin.Inertia.FromBox(g.platform_mass, *(hi - lo))
        com = np.array([-g.l_G, 0.0, (lo[2] + hi[2]) / 2])
        m.appendBodyToJoint(jp, box, pin.SE3(np.eye(3), com))
        # castor: bar about a vertical axis at the pivot, wheel about the bar's y axis
        jb = m.addJoint(jp, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([-g.l_r, 0.0, g.r_r])),
                        "beta_r")
        m.appendBodyToJoint(jb, pin.Inertia.FromBox(0.1 * g.castor_mass, g.d_r, 0.02, 0.02),
                            pin.SE3(np.eye(3), np.array([g.d_r / 2, 0.0, 0.0])))
        jr = m.addJoint(jb, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([g.d_r, 0.0, 0.0])),
                        "phi_r")
        m.appendBodyToJoint(jr, _wheel(pin, g.castor_mass, g.r_r), eye)
        for name, y in (("phi_L", g.d_m / 2), ("phi_R", -g.d_m / 2)):
            jw = m.addJoint(jp, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.0, y, g.r_f])),
                            name)
            m.appendBodyToJoint(jw, _wheel(pin, g.wheel_mass, g.r_f), eye)
        parent, place = jp, pin.SE3(np.eye(3), np.array(g.mount, float))
        joints = []
        for i, ((d, a, alpha, _off), mass) in enumerate(zip(g.dh, g.link_masses, strict=True)):
            j = m.addJoint(parent, pin.JointModelRZ(), place, f"q{i + 1}")
            joints.append(j)
            tail = np.array([a, 0.0, d])
            m.appendBodyToJoint(j, _rod(pin, mass, tail), eye)
            if i == g.n - 1 and g.payload_mass > 0:
                m.appendBodyToJoint(j, pin.Inertia(g.payload_mass, tail, np.zeros((3, 3))), eye)
            rot = pin.utils.rotate("x", alpha)
            place = pin.SE3(rot, tail)
            parent = j
        self.ee_frame = m.addFrame(pin.Frame("ee", parent, place, pin.FrameType.OP_FRAME))
        self.arm_joints = tuple(joints)
        self._model, self._data = m, m.createData()
        if m.nv != N_XI + g.n:
            raise AssertionError(f"model has nv={m.nv}, expected {N_XI + g.n}")

    # ---- orderings
    @property
    def n(self) -> int:
        return self.geometry.n

    @property
    def nz(self) -> int:
        """Size of zeta."""
        return N_XI + self.n

    def _perm(self) -> npt.NDArray[np.intp]:
        return np.concatenate([PIN_ORDER, np.arange(N_XI, self.nz)]).astype(np.intp)

    def _pin_q(self, zeta: FloatArray) -> FloatArray:
        z = np.asarray(zeta, float)[self._perm()].copy()
        off = np.array([0.0] * N_XI + [o for (_d, _a, _al, o) in self.geometry.dh])
        return z + off

    def _to_pin(self, v: FloatArray) -> FloatArray:
        return np.asarray(v, float)[self._perm()]

    def _from_pin_mat(self, M: FloatArray) -> FloatArray:
        p = self._perm()
        out = np.empty_like(M)
        out[np.ix_(p, p)] = M
        return out

    # ---- dynamics in zeta
    def mass(self, zeta: FloatArray) -> FloatArray:
        """M(zeta) (7 + n, 7 + n) of (9), symmetric."""
        pin = self._pin
        M = pin.crba(self._model, self._data, self._pin_q(zeta))
        M = np.triu(M) + np.triu(M, 1).T
        return self._from_pin_mat(M)

    def coriolis(self, zeta: FloatArray, zeta_dot: FloatArray) -> FloatArray:
        """C(zeta, zeta') with M' - 2 C skew (Pinocchio's Coriolis matrix; V of (9))."""
        pin = self._pin
        C = pin.computeCoriolisMatrix(self._model, self._data, self._pin_q(zeta),
                                      self._to_pin(zeta_dot))
        return self._from_pin_mat(np.array(C))

    def gravity_vector(self, zeta: FloatArray) -> FloatArray:
        """G(zeta) (7 + n,) of (9)."""
        pin = self._pin
        g = pin.computeGeneralizedGravity(self._model, self._data, self._pin_q(zeta))
        out = np.empty(self.nz)
        out[self._perm()] = g
        return out

    def rnea(self, zeta: FloatArray, zeta_dot: FloatArray, zeta_ddot: FloatArray) -> FloatArray:
        """M zeta'' + C zeta' + G (7 + n,) by Pinocchio's recursive Newton-Euler."""
        pin = self._pin
        f = pin.rnea(self._model, self._data, self._pin_q(zeta), self._to_pin(zeta_dot),
                     self._to_pin(zeta_ddot))
        out = np.empty(self.nz)
        out[self._perm()] = f
        return out

    def energy(self, zeta: FloatArray, zeta_dot: FloatArray) -> tuple[float, float]:
        """(kinetic, potential) energy [J] of the whole tree (Pinocchio)."""
        pin = self._pin
        q, v = self._pin_q(zeta), self._to_pin(zeta_dot)
        ke = pin.computeKineticEnergy(self._model, self._data, q, v)
        pe = pin.computePotentialEnergy(self._model, self._data, q)
        return float(ke), float(pe)

    # ---- the reduction (10) in q
    def reduced(self, zeta: FloatArray,
                qd: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(M_q, V_q, G_q): M_q = S_bar^T M S_bar (n+2, n+2), V_q = S_bar^T (M S_bar' +
        C S_bar), G_q = S_bar^T G; M_q q'' + V_q q' + G_q = tau."""
        g = self.geometry
        Sb = S_bar(zeta, g)
        Sbd = S_bar_dot(zeta, qd, g)
        M = self.mass(zeta)
        C = self.coriolis(zeta, Sb @ qd)
        return Sb.T @ M @ Sb, Sb.T @ (M @ Sbd + C @ Sb), Sb.T @ self.gravity_vector(zeta)

    def qdd(self, zeta: FloatArray, qd: FloatArray, tau: FloatArray) -> FloatArray:
        """q'' = M_q^{-1} (tau - S_bar^T rnea(zeta, zeta', S_bar' q')) (n + 2,)."""
        g = self.geometry
        Sb = S_bar(zeta, g)
        zd = Sb @ qd
        bias = self.rnea(zeta, zd, S_bar_dot(zeta, qd, g) @ qd)
        Mq = Sb.T @ self.mass(zeta) @ Sb
        out: FloatArray = np.asarray(np.linalg.solve(Mq, np.asarray(tau, float) - Sb.T @ bias),
                                     dtype=np.float64)
        return out

    def deriv(self, z: FloatArray, tau: FloatArray) -> FloatArray:
        """z' for z = (zeta, q'): (S_bar q', q'')."""
        nz = self.nz
        zeta, qd = z[:nz], z[nz:]
        return np.concatenate([S_bar(zeta, self.geometry) @ qd, self.qdd(zeta, qd, tau)])

    def step(self, z: FloatArray, tau: FloatArray, dt: float, substeps: int) -> FloatArray:
        """z after dt [s] under tau held, classical RK4 with ``substeps`` steps."""
        h = dt / substeps
        z = np.asarray(z, float).copy()
        for _ in range(substeps):
            k1 = self.deriv(z, tau)
            k2 = self.deriv(z + h / 2 * k1, tau)
            k3 = self.deriv(z + h / 2 * k2, tau)
            k4 = self.deriv(z + h * k3, tau)
            z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return z

    # ---- kinematics of the arm
    def _kinematics(self, zeta: FloatArray) -> None:
        pin = self._pin
        q = self._pin_q(zeta)
        pin.computeJointJacobians(self._model, self._data, q)
        pin.updateFramePlacements(self._model, self._data)

    def end_effector(self, zeta: FloatArray) -> FloatArray:
        """x = (p_x, p_y, p_z) of the end effector in O_B [m]."""
        pin = self._pin
        pin.framesForwardKinematics(self._model, self._data, self._pin_q(zeta))
        return np.array(self._data.oMf[self.ee_frame].translation)

    def point_jacobians(self, zeta: FloatArray, points: list[tuple[int, FloatArray]]
                        ) -> tuple[FloatArray, FloatArray]:
        """Positions (k, 3) [m] and Jacobians d p / d q (k, 3, n + 2) of points given as
        (joint index in `body_joints`, offset in that joint's frame)."""
        pin = self._pin
        self._kinematics(zeta)
        Sb = S_bar(zeta, self.geometry)
        perm = self._perm()
        P = np.zeros((len(points), 3))
        J = np.zeros((len(points), 3, self.n + 2))
        for k, (joint, offset) in enumerate(points):
            oMi = self._data.oMi[joint]
            p = oMi.act(np.asarray(offset, float))
            Jj = pin.getJointJacobian(self._model, self._data, joint, pin.LOCAL_WORLD_ALIGNED)
            Jz = np.empty((6, self.nz))
            Jz[:, perm] = Jj
            Jp = Jz[:3] - _skew(p - oMi.translation) @ Jz[3:]
            P[k], J[k] = p, Jp @ Sb
        return P, J

    @property
    def platform_joint(self) -> int:
        """Pinocchio index of the platform's joint (RZ phi_m)."""
        return 3

    def ee_point(self) -> tuple[int, FloatArray]:
        """The end effector as (last arm joint, offset in its frame)."""
        d, a, _al, _o = self.geometry.dh[-1]
        return self.arm_joints[-1], np.array([a, 0.0, d])

    def jacobian(self, zeta: FloatArray) -> FloatArray:
        """J (3, n + 2) of (5): x' = J q'."""
        _, J = self.point_jacobians(zeta, [self.ee_point()])
        return J[0]

    def joint_origins(self, zeta: FloatArray) -> FloatArray:
        """(n + 1, 3): the arm's frame origins 0 .. n-1 and the end effector [m]."""
        pin = self._pin
        pin.framesForwardKinematics(self._model, self._data, self._pin_q(zeta))
        pts = [np.array(self._data.oMi[j].translation) for j in self.arm_joints]
        pts.append(np.array(self._data.oMf[self.ee_frame].translation))
        return np.array(pts)


def _wheel(pin: Any, mass: float, radius: float) -> Any:
    """A disc wheel spinning about its y axis."""
    return pin.Inertia.FromCylinder(mass, radius, 0.03).se3Action(
        pin.SE3(pin.utils.rotate("x", np.pi / 2), np.zeros(3)))


def _rod(pin: Any, mass: float, tail: FloatArray) -> Any:
    """A uniform thin rod from the joint origin to ``tail`` (in the joint's frame)."""
    length = float(np.linalg.norm(tail))
    if length < 1e-9:
        return pin.Inertia(mass, np.zeros(3), np.eye(3) * 1e-4 * mass)
    I = mass * length**2 / 12.0
    u = tail / length
    inertia = I * (np.eye(3) - np.outer(u, u)) + 1e-5 * mass * np.eye(3)
    return pin.Inertia(mass, tail / 2, inertia)
