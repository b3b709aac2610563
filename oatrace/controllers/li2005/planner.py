"""Redundancy resolution (6)-(8) and the self-motion planner (11)-(14) of seed 003.

* `TaskSpace`: J^+, the null basis J_N and J_E = [J; J_N^T W], J_E^-1 = [J^+, J_N]; the
  basis is a smooth function of q (J_N = P E (E^T P^T W P E)^-1/2 with P = I - J^+ J and a
  fixed E, the basis at the start), so x_N = int J_N^T W q' dt is a consistent coordinate
  along a run (an SVD basis may flip or rotate between steps).
* `candidate_points`: the points on the robot that may become critical (arm links, the
  platform body's outline at mid-height).
* `self_motion`: the distances d_ij, which points are critical (d_ij < d_c), and
  q_sd' = -dPhi/dq of (13)-(14).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oatrace.controllers.li2005.model import MobileManipulator
from oatrace.core import FloatArray


def _inv_sqrt(S: FloatArray) -> FloatArray:
    w, V = np.linalg.eigh((S + S.T) / 2)
    return (V / np.sqrt(w)) @ V.T


@dataclass(frozen=True)
class TaskSpace:
    """J (3, m), J^+ (m, 3), J_N (m, m - 3) and J_E (m, m) at one configuration
    (m = n + 2); with W = I the identities (7) hold: J J_N = 0, J_N^T J^+ = 0,
    J_N^T J_N = I, J_N J_N^T = I - J^+ J."""

    J: FloatArray
    J_pinv: FloatArray
    J_null: FloatArray
    J_E: FloatArray
    J_E_inv: FloatArray
    sigma_min: float


def task_space(J: FloatArray, W: FloatArray, E: FloatArray) -> TaskSpace:
    """The decomposition (6)-(8) of J with weight W (m, m) > 0 and basis seed E (m, m - 3)."""
    Winv = np.linalg.inv(W)
    Jp = Winv @ J.T @ np.linalg.inv(J @ Winv @ J.T)
    P = np.eye(J.shape[1]) - Jp @ J
    N = P @ E
    Jn = N @ _inv_sqrt(N.T @ W @ N)
    JE = np.vstack([J, Jn.T @ W])
    JEi = np.hstack([Jp, Jn])
    smin = float(np.linalg.svd(J, compute_uv=False).min())
    return TaskSpace(J, Jp, Jn, JE, JEi, smin)


def null_seed(J: FloatArray, W: FloatArray) -> FloatArray:
    """A W-orthonormal basis of null(J) (m, m - 3): the seed E of the smooth basis."""
    L = np.linalg.cholesky(W)  # W = L L^T; null(J L^-T) mapped back
    Linv_T = np.linalg.inv(L).T
    _, _, Vt = np.linalg.svd(J @ Linv_T)
    return Linv_T @ Vt[J.shape[0]:].T


@dataclass(frozen=True)
class CandidatePoint:
    """A point that may become critical: ``joint`` (Pinocchio index), ``offset`` in that
    joint's frame [m], ``radius`` of the body around it [m], ``label``."""

    joint: int
    offset: FloatArray
    radius: float
    label: str


def candidate_points(robot: MobileManipulator) -> tuple[CandidatePoint, ...]:
    """Arm links 2..n at 1/2 and the end of each link but the last (the end effector is
    the task: a task-consistent obstacle is off its path, and self-motion cannot move it),
    with the capsule radius ``link_radius``; the platform box outline at mid-height
    (corners and edge midpoints, radius 0)."""
    g = robot.geometry
    out: list[CandidatePoint] = []
    for i in range(1, g.n):
        d, a, _al, _o = g.dh[i]
        for f in (0.5, 1.0) if i < g.n - 1 else (0.5,):
            out.append(CandidatePoint(robot.arm_joints[i], np.array([f * a, 0.0, f * d]),
                                      g.link_radius, f"link{i + 1}@{f:g}"))
    lo, hi = np.array(g.box_lower), np.array(g.box_upper)
    zm = (lo[2] + hi[2]) / 2
    xs, ys = (lo[0], (lo[0] + hi[0]) / 2, hi[0]), (lo[1], 0.0, hi[1])
    for x in xs:
        for y in ys:
            if x == xs[1] and y == 0.0:
                continue
            out.append(CandidatePoint(robot.platform_joint, np.array([x, y, zm]), 0.0,
                                      f"platform({x:+.2f},{y:+.2f})"))
    return tuple(out)


@dataclass(frozen=True)
class SelfMotion:
    """One evaluation of the planner: distances d_ij (N_c, N_o) [m] from each candidate
    point's body surface to each ball's surface, critical flags (d_ij < d_c), the
    potential Phi (12) and q_sd' (m,) of (13) (after the posture term and the scaling)."""

    distances: FloatArray
    critical: FloatArray
    potential: float
    qsd: FloatArray


def self_motion(
    robot: MobileManipulator,
    zeta: FloatArray,
    points: tuple[CandidatePoint, ...],
    centers: FloatArray,
    radii: FloatArray,
    *,
    d_c: float,
    k_phi: float,
    posture_gain: float = 0.0,
    q_arm0: FloatArray | None = None,
    qsd_max: float = np.inf,
) -> SelfMotion:
    """(11)-(14) for ball obstacles (centres (N_o, 3), radii (N_o,)).

    d_ij = ||x_ci - x_oj|| - r_j - rho_i (the nearest distance between the bodies);
    phi_ij = k_phi / 2 (1/d_ij - 1/d_c)^2 when d_ij < d_c; dphi_ij/dq = -k_phi (1/d_ij -
    1/d_c) / d_ij^2 n_ij^T dx_ci/dq with n_ij the unit vector obstacle -> point (14). A
    point inside an obstacle (d_ij <= 0) is held at d_ij = 1e-3 m for the gradient.
    """
    P, Jp = robot.point_jacobians(zeta, [(c.joint, c.offset) for c in points])
    rho = np.array([c.radius for c in points])
    m = Jp.shape[2]
    centers = np.asarray(centers, float).reshape(-1, 3)
    radii = np.asarray(radii, float).reshape(-1)
    diff = P[:, None, :] - centers[None, :, :]
    norm = np.linalg.norm(diff, axis=2)
    d = norm - radii[None, :] - rho[:, None]
    crit = d < d_c
    grad = np.zeros(m)
    pot = 0.0
    for i, j in zip(*np.nonzero(crit), strict=True):
        dij = max(float(d[i, j]), 1e-3)
        pot += 0.5 * k_phi * (1.0 / dij - 1.0 / d_c) ** 2
        n = diff[i, j] / max(float(norm[i, j]), 1e-12)
        grad += -k_phi * (1.0 / dij - 1.0 / d_c) / dij**2 * (n @ Jp[i])
    qsd = -grad
    if posture_gain > 0 and q_arm0 is not None:
        qsd[2:] += -posture_gain * (np.asarray(zeta[7:], float) - q_arm0)
    nq = float(np.linalg.norm(qsd))
    if nq > qsd_max:
        qsd *= qsd_max / nq
    return SelfMotion(d, crit.astype(float), pot, qsd)
