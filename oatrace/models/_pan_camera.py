"""Differential robot with a pan platform carrying a pinhole camera (seed 001, section II).

State z = (x, y, theta_r, theta_p): robot centre O_r [m], robot heading theta_r [rad],
platform angle theta_p [rad] relative to the robot axis. Input Q = (v, omega_r, omega_p):
linear velocity [m/s], robot and platform angular velocities [rad/s].

Kinematics: x' = v cos theta_r, y' = v sin theta_r, theta_r' = omega_r, theta_p' = omega_p.
The pan axis O_p sits Delta_rp ahead of O_r on the robot axis and carries the optical
centre O_c = O_p; the camera state is chi_c = (x_c, y_c, theta_c) with theta_c =
theta_r + theta_p (1).

Camera frame: z_c the optical axis (horizontal, heading theta_c), y_c horizontal to the
right, x_c up (right-handed). A landmark point with camera coordinates (x_j, y_j, z_j)
projects to S_j = (X_j, Y_j) = f (x_j, y_j) / z_j (pinhole, focal length f).

The exact one-step prediction under Q held over T (the paper's (2), derived from the
rigid-body kinematics instead of transcribing the garbled formula): with eta = omega_r T / 2
the robot centre moves along the chord v T sinc(eta) [cos(theta_r + eta), sin(theta_r + eta)]
(a segment when omega_r = 0, an arc of radius v / omega_r otherwise) and the headings
advance by omega_r T and omega_p T. The features follow from the landmark's coordinates
in the current camera frame (measured features and known depth) moved by that rigid
motion, then projected.

The prediction functions take an ``ops`` namespace (numpy by default) so that a solver
adapter can evaluate the same formulas symbolically (`oatrace.controllers.vpc` passes
CasADi's); this module itself imports numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from oatrace.core import ConfigError, FloatArray

SINC_EPS = 1e-4
"""Below |eta| < SINC_EPS, sinc(eta) = sin(eta)/eta is replaced by 1 - eta^2/6 (error < 1e-17)."""

NUMPY_OPS = SimpleNamespace(
    sin=np.sin, cos=np.cos, fabs=np.abs, where=np.where, sqrt=np.sqrt
)
"""The operations the prediction formulas use; a solver adapter passes its symbolic ones."""


def sinc(x: Any, ops: Any = NUMPY_OPS) -> Any:
    """sin(x)/x with the removable singularity at 0 handled (finite derivatives everywhere).

    >>> float(sinc(0.0)), round(float(sinc(np.pi / 2)), 12)
    (1.0, 0.63662)
    """
    small = ops.fabs(x) < SINC_EPS
    xs = ops.where(small, 1.0, x)
    return ops.where(small, 1.0 - x * x / 6.0, ops.sin(xs) / xs)


def arc_step(z: Any, u: Any, T: float, ops: Any = NUMPY_OPS) -> list:
    """Exact successor of z = (x, y, theta_r, theta_p) under u = (v, omega_r, omega_p) over T [s].

    Returns [x+, y+, theta_r+, theta_p+] (a list, so symbolic entries work too):
    chord length v T sinc(eta) at angle theta_r + eta, eta = omega_r T / 2.
    """
    x, y, th, tp = z[0], z[1], z[2], z[3]
    v, wr, wp = u[0], u[1], u[2]
    eta = 0.5 * wr * T
    L = v * T * sinc(eta, ops)
    a = th + eta
    return [x + L * ops.cos(a), y + L * ops.sin(a), th + wr * T, tp + wp * T]


def camera_pose(z: Any, delta_rp: float, ops: Any = NUMPY_OPS) -> list:
    """chi_c = (x_c, y_c, theta_c) of robot state z: O_c = O_r + Delta_rp (cos, sin)(theta_r)."""
    return [
        z[0] + delta_rp * ops.cos(z[2]),
        z[1] + delta_rp * ops.sin(z[2]),
        z[2] + z[3],
    ]


def camera_coordinates(
    cam: Any, points: FloatArray, height: float, ops: Any = NUMPY_OPS
) -> tuple[list, list, list]:
    """(x_j, y_j, z_j) of world points (N_v, 3) in the camera frame of pose cam, height h [m].

    z_j = (P - O_c) . (cos, sin)(theta_c) (depth), y_j = (P - O_c) . (sin, -cos)(theta_c),
    x_j = P_z - h.
    """
    c, s = ops.cos(cam[2]), ops.sin(cam[2])
    xs, ys, zs = [], [], []
    for P in np.asarray(points, dtype=np.float64):
        dx, dy = P[0] - cam[0], P[1] - cam[1]
        zs.append(dx * c + dy * s)
        ys.append(dx * s - dy * c)
        xs.append(P[2] - height)
    return xs, ys, zs


def project_points(
    cam: Any, points: FloatArray, focal: float, height: float, ops: Any = NUMPY_OPS
) -> tuple[list, list]:
    """Features S = (X_1, Y_1, ..., X_Nv, Y_Nv) = f (x_j, y_j) / z_j and the depths z_j."""
    xs, ys, zs = camera_coordinates(cam, points, height, ops)
    S: list = []
    for x, y, zz in zip(xs, ys, zs, strict=True):
        S += [focal * x / zz, focal * y / zz]
    return S, zs


def points_from_features(
    S: Any, depth: Any, theta_p: Any, delta_rp: float, focal: float,
    ops: Any = NUMPY_OPS,
) -> list[tuple]:
    """Landmark points in the current robot frame from measured features and known depths.

    The robot frame: O_r at the origin, heading 0; the camera at (Delta_rp, 0) with heading
    theta_p. Camera coordinates x_j = X_j z_j / f (up), y_j = Y_j z_j / f (right), z_j.
    Returns [(p_x, p_y, x_j)] per point (p the planar point, x_j its height above the camera).
    """
    c, s = ops.cos(theta_p), ops.sin(theta_p)
    out = []
    n = depth.shape[0] if hasattr(depth, "shape") else len(depth)
    for j in range(n):
        zj = depth[j]
        xj = S[2 * j] * zj / focal
        yj = S[2 * j + 1] * zj / focal
        out.append((delta_rp + zj * c + yj * s, zj * s - yj * c, xj))
    return out


def project_local(
    z: Any, pts: list[tuple], delta_rp: float, focal: float, ops: Any = NUMPY_OPS
) -> tuple[list, list]:
    """Features and depths of robot-frame points (from `points_from_features`) seen from z."""
    cam = camera_pose(z, delta_rp, ops)
    c, s = ops.cos(cam[2]), ops.sin(cam[2])
    S: list = []
    zs: list = []
    for px, py, xj in pts:
        dx, dy = px - cam[0], py - cam[1]
        zz = dx * c + dy * s
        yy = dx * s - dy * c
        S += [focal * xj / zz, focal * yy / zz]
        zs.append(zz)
    return S, zs


def predict_features(
    S: Any, depth: Any, theta_p: Any, u: Any, T: float, delta_rp: float, focal: float,
    ops: Any = NUMPY_OPS,
) -> tuple[list, list, Any]:
    """One step of the prediction model (2): (S(t+T), depths(t+T), theta_p(t+T)).

    Inputs u held constant over T; S, depth measured at t; theta_p the platform angle.
    """
    pts = points_from_features(S, depth, theta_p, delta_rp, focal, ops)
    z1 = arc_step([0.0, 0.0, 0.0, theta_p], u, T, ops)
    S1, d1 = project_local(z1, pts, delta_rp, focal, ops)
    return S1, d1, z1[3]


def integrate(z: FloatArray, u: FloatArray, T: float, steps: int = 1000) -> FloatArray:
    """RK4 integration of the kinematics over T with u held (the reference of the tests)."""
    v, wr, wp = (float(a) for a in u)

    def f(q: FloatArray) -> FloatArray:
        return np.array([v * math.cos(q[2]), v * math.sin(q[2]), wr, wp])

    q = np.asarray(z, dtype=np.float64).copy()
    h = T / steps
    for _ in range(steps):
        k1 = f(q)
        k2 = f(q + 0.5 * h * k1)
        k3 = f(q + 0.5 * h * k2)
        k4 = f(q + h * k3)
        q = q + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return q


def equivalent_control(z1: FloatArray, cam2: FloatArray, T: float, delta_rp: float) -> FloatArray:
    """The equivalent control vector (3): the constant Q~ taking the camera from z1 to cam2 in T.

    z1: robot state (x, y, theta_r, theta_p); cam2: target camera pose (x_c, y_c, theta_c).
    With d the displacement of O_c expressed in the robot frame at t1 (d_x forward, d_y
    left), rigid-body kinematics give d = 2 sin(eta) R(eta) (v/omega, Delta_rp),
    eta = omega_r T / 2, whence

        omega_r = (2 / T) arctan(d_y / (d_x + 2 Delta_rp)),
        v       = (d_x cos eta + d_y sin eta) / (T sinc eta),
        omega_p = (theta_c2 - theta_c1) / T - omega_r.

    arctan (not atan2) picks the branch |omega_r T| < pi: the smallest rotation, as in (3).
    v may come out negative (the target lies behind): the caller checks the bounds.
    """
    z1 = np.asarray(z1, dtype=np.float64)
    cam1 = camera_pose(z1, delta_rp)
    dX, dY = float(cam2[0]) - float(cam1[0]), float(cam2[1]) - float(cam1[1])
    c, s = math.cos(z1[2]), math.sin(z1[2])
    dx, dy = dX * c + dY * s, -dX * s + dY * c
    den = dx + 2.0 * delta_rp
    if abs(dy) < 1e-15 and abs(den) < 1e-15:
        eta = 0.0
    else:
        eta = math.atan(dy / den) if den != 0.0 else math.copysign(0.5 * math.pi, dy)
    L = dx * math.cos(eta) + dy * math.sin(eta)
    v = L / (T * float(sinc(eta)))
    wr = 2.0 * eta / T
    wp = (float(cam2[2]) - float(cam1[2])) / T - wr
    return np.array([v, wr, wp])


def arc_distance(p: FloatArray, z: FloatArray, u: FloatArray, T: float) -> float:
    """Shortest distance from the planar point p to the robot-centre path over [0, T].

    The path is the segment (omega_r = 0) or the arc (omega_r != 0) driven from z under u;
    closed form (the closest point of the circle when its angle lies inside the swept
    range, else the nearer end point).
    """
    p = np.asarray(p, dtype=np.float64)
    x, y, th = float(z[0]), float(z[1]), float(z[2])
    v, wr = float(u[0]), float(u[1])
    a = np.array([x, y])
    e = np.asarray(arc_step(z, u, T)[:2], dtype=np.float64)
    d_end = min(float(np.hypot(*(p - a))), float(np.hypot(*(p - e))))
    if abs(v) < 1e-15:
        return d_end
    if abs(wr * T) < 1e-9:  # segment
        ab = e - a
        t = float(np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0))
        return float(np.hypot(*(p - a - t * ab)))
    rho = v / wr
    c = a + rho * np.array([-math.sin(th), math.cos(th)])
    r = abs(rho)
    # the centre's view angle of O_r advances by omega_r t (whatever the sign of v)
    phi0 = math.atan2(a[1] - c[1], a[0] - c[0])
    phip = math.atan2(p[1] - c[1], p[0] - c[0])
    sweep = wr * T
    rel = (phip - phi0) if sweep >= 0 else (phi0 - phip)
    rel = rel % (2.0 * math.pi)
    if abs(sweep) >= 2.0 * math.pi or rel <= abs(sweep):
        return abs(float(np.hypot(*(p - c))) - r)
    return d_end


@dataclass(frozen=True)
class PanCameraRobot:
    """Differential robot + pan platform + pinhole camera looking at a landmark (seed 001).

    dt: sample time T_s [s] (inputs held over it); delta_rp: Delta_rp [m]; focal: f
    (image units per metre of normalised plane; 1 gives normalised coordinates);
    camera_height: height of the optical centre [m]; landmark: (N_v, 3) world points [m];
    u_lower/u_upper: the tight (actuator) bounds of (v, omega_r, omega_p).
    """

    dt: float
    delta_rp: float
    focal: float
    camera_height: float
    landmark: FloatArray
    u_lower: FloatArray
    u_upper: FloatArray
    name: str = "pan_camera_robot"
    state_names: tuple[str, ...] = ("x", "y", "theta_r", "theta_p")
    input_names: tuple[str, ...] = ("v", "omega_r", "omega_p")
    position_index: tuple[int, ...] = (0, 1)
    extra: dict[str, FloatArray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        lm = np.asarray(self.landmark, dtype=np.float64)
        if lm.ndim != 2 or lm.shape[1] != 3 or lm.shape[0] < 1:
            raise ConfigError(f"landmark must be (N_v, 3) points, got shape {lm.shape}")
        if self.dt <= 0 or self.focal <= 0 or self.delta_rp < 0:
            raise ConfigError("pan-camera robot needs dt > 0, focal > 0, delta_rp >= 0")
        lo, hi = np.asarray(self.u_lower, float), np.asarray(self.u_upper, float)
        if lo.shape != (3,) or hi.shape != (3,) or np.any(lo > hi):
            raise ConfigError("tight bounds must be 3 numbers each with lower <= upper")

    @property
    def n_points(self) -> int:
        return int(np.asarray(self.landmark).shape[0])

    def step(self, z: FloatArray, u: FloatArray, w: FloatArray | None = None) -> FloatArray:
        """Exact successor under u held over dt (no disturbance: w is ignored)."""
        return np.asarray(arc_step(np.asarray(z, float), np.asarray(u, float), self.dt), float)

    def camera(self, z: FloatArray) -> FloatArray:
        """chi_c = (x_c, y_c, theta_c) of state z."""
        return np.asarray(camera_pose(np.asarray(z, float), self.delta_rp), float)

    def features(self, z: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(S (2 N_v,), depths (N_v,)) seen from state z."""
        S, d = project_points(self.camera(z), self.landmark, self.focal, self.camera_height)
        return np.asarray(S, float), np.asarray(d, float)

    def features_at_camera(self, cam: FloatArray) -> FloatArray:
        """S seen from camera pose cam = (x_c, y_c, theta_c)."""
        S, _ = project_points(np.asarray(cam, float), self.landmark, self.focal,
                              self.camera_height)
        return np.asarray(S, float)


def pan_camera_robot(
    *,
    dt: float,
    delta_rp: float,
    focal: float,
    camera_height: float,
    landmark: FloatArray,
    v_max: float,
    omega_r_max: float,
    omega_p_max: float,
) -> PanCameraRobot:
    """The robot with tight bounds 0 <= v <= v_max, |omega_r| <= omega_r_max and
    |omega_p| <= omega_p_max."""
    if min(v_max, omega_r_max, omega_p_max) <= 0:
        raise ConfigError("v_max, omega_r_max and omega_p_max must be > 0")
    return PanCameraRobot(
        dt=dt,
        delta_rp=delta_rp,
        focal=focal,
        camera_height=camera_height,
        landmark=np.asarray(landmark, dtype=np.float64),
        u_lower=np.array([0.0, -omega_r_max, -omega_p_max]),
        u_upper=np.array([v_max, omega_r_max, omega_p_max]),
    )
