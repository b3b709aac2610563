"""Certificates of the mobile modular manipulator (seed 003), recomputed from the recording.

The platform's constraint matrix A(xi) of (3)-(4), S(xi), the DH forward kinematics of the
arm and the geometry of links, platform box and balls are re-derived here in numpy from
`Li2005Params` and the logged states; nothing imports the model, the controller,
Pinocchio or a solver.

- `li2005_clearance`: every arm link (a capsule of radius ``link_radius`` around the
  segment between consecutive DH frames) and the platform body box clear of every ball at
  every sample (all of the robot's links, not only the planner's critical points);
- `li2005_nonholonomic`: the five constraints A(xi)^T xi' = 0 hold along the logged states
  (xi' by the midpoint rule between samples) within ``check.constraint_tol``;
- `li2005_tracking`: ||x - x_d|| ultimately bounded: the bound over the last
  ``check.settle_s`` at most ``check.track_tol``, with the entry time; x recomputed from the
  logged configuration, x_d as logged;
- `li2005_singularity`: sigma_min(J) of the recomputed Jacobian J = dx/dzeta S_bar at least
  ``check.sigma_min`` at every sample (Theorem 2 stands on J full rank);
- `li2005_torques`: |tau| <= tau_max at every step, the peak magnitudes reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import (
    fmt_hi,
    fmt_lo,
    fmt_t,
    frame,
    input_matrices,
    make,
    robots,
    state_matrix,
)
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive
from oatrace.core import FloatArray
from oatrace.trace._params import Li2005Params

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

N_XI = 7
CONSISTENCY_TOL = 1e-6
"""Largest difference [m] between a logged end-effector position and the one recomputed
here (float64 round-off is ~1e-15; another geometry is off by far more)."""
FD_STEP = 1e-6
"""Central-difference step of the recomputed Jacobian [rad, m]."""


# --------------------------------------------------------------------------- geometry


@dataclass(frozen=True)
class _Robot:
    robot: str
    p: Li2005Params
    t_ns: np.ndarray
    t: FloatArray
    Z: FloatArray  # (N, 7 + n + n + 2)

    @property
    def n(self) -> int:
        return int(np.asarray(self.p.geometry.dh).reshape(-1, 4).shape[0])


def _load(rec: Recording) -> list[_Robot] | str:
    out: list[_Robot] = []
    for r in robots(rec):
        model = (rec.models or {}).get(r)
        p = getattr(model, "params", None)
        if not isinstance(p, Li2005Params):
            continue
        sm = state_matrix(rec, r)
        if sm is None:
            return f"{r}: no states recorded"
        t_ns, t, Z, _ = sm
        out.append(_Robot(r, p, t_ns, t, Z))
    return out if out else "no li2005 parameters recorded"


def frames(p: Li2005Params, zeta: FloatArray) -> FloatArray:
    """Arm frame origins (N, n + 1, 3): frame 0 (the mount) .. the end effector [m], for
    configurations zeta (N, 7 + n)."""
    g = p.geometry
    dh = np.asarray(g.dh, float).reshape(-1, 4)
    zeta = np.atleast_2d(zeta)
    N = zeta.shape[0]
    c, s = np.cos(zeta[:, 2]), np.sin(zeta[:, 2])
    T = np.zeros((N, 4, 4))
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
    T[:, 2, 2] = T[:, 3, 3] = 1.0
    T[:, 0, 3], T[:, 1, 3] = zeta[:, 0], zeta[:, 1]
    M = np.eye(4)
    M[:3, 3] = np.asarray(g.mount, float)
    T = T @ M
    pts = [T[:, :3, 3].copy()]
    for i, (d, a, alpha, off) in enumerate(dh):
        th = zeta[:, N_XI + i] + off
        ct, st, ca, sa = np.cos(th), np.sin(th), math.cos(alpha), math.sin(alpha)
        A = np.zeros((N, 4, 4))
        A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = ct, -st * ca, st * sa, a * ct
        A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = st, ct * ca, -ct * sa, a * st
        A[:, 2, 1], A[:, 2, 2], A[:, 2, 3], A[:, 3, 3] = sa, ca, d, 1.0
        T = T @ A
        pts.append(T[:, :3, 3].copy())
    return np.stack(pts, axis=1)


def S_matrix(p: Li2005Params, xi: FloatArray) -> FloatArray:
    """S(xi) (N, 7, 2) of (4), from the recorded geometry."""
    g = p.geometry
    phi, beta = xi[:, 2], xi[:, 4]
    rf, dm, lr, dr, rr = g.r_f, g.d_m, g.l_r, g.d_r, g.r_r
    cm, sm, cr, sr = np.cos(phi), np.sin(phi), np.cos(beta), np.sin(beta)
    kr = dr - lr * cr
    S = np.zeros((xi.shape[0], 7, 2))
    S[:, 0, :] = (rf * cm / 2)[:, None]
    S[:, 1, :] = (rf * sm / 2)[:, None]
    S[:, 2, 0], S[:, 2, 1] = -rf / dm, rf / dm
    S[:, 3, 0] = rf * (dm * cr + 2 * lr * sr) / (2 * dm * rr)
    S[:, 3, 1] = rf * (dm * cr - 2 * lr * sr) / (2 * dm * rr)
    S[:, 4, 0] = rf * (dm * sr + 2 * kr) / (2 * dm * dr)
    S[:, 4, 1] = rf * (dm * sr - 2 * kr) / (2 * dm * dr)
    S[:, 5, 0] = S[:, 6, 1] = 1.0
    return S


def constraint_residual(p: Li2005Params, xi0: FloatArray, xi1: FloatArray,
                        dt: FloatArray) -> FloatArray:
    """A(xi_mid)^T (xi1 - xi0) / dt (N - 1, 5): the five constraints (3)-(4) [m/s]."""
    g = p.geometry
    xm = (xi0 + xi1) / 2
    v = (xi1 - xi0) / dt[:, None]
    phi, beta = xm[:, 2], xm[:, 4]
    cm, sm = np.cos(phi), np.sin(phi)
    crm, srm = np.cos(beta + phi), np.sin(beta + phi)
    kr = g.d_r - g.l_r * np.cos(beta)
    base = cm * v[:, 0] + sm * v[:, 1]
    return np.column_stack([
        base - g.d_m / 2 * v[:, 2] - g.r_f * v[:, 5],
        base + g.d_m / 2 * v[:, 2] - g.r_f * v[:, 6],
        -sm * v[:, 0] + cm * v[:, 1],
        crm * v[:, 0] + srm * v[:, 1] - g.l_r * np.sin(beta) * v[:, 2] - g.r_r * v[:, 3],
        -srm * v[:, 0] + crm * v[:, 1] + kr * v[:, 2] + g.d_r * v[:, 4],
    ])  # fmt: skip


def jacobian_sigma_min(p: Li2005Params, zeta: FloatArray) -> FloatArray:
    """sigma_min of J = dx/dzeta S_bar (N,), dx/dzeta by central differences of `frames`."""
    N, nz = zeta.shape
    n = nz - N_XI
    dx = np.zeros((N, 3, nz))
    for k in range(nz):
        e = np.zeros(nz)
        e[k] = FD_STEP
        dx[:, :, k] = (frames(p, zeta + e)[:, -1] - frames(p, zeta - e)[:, -1]) / (2 * FD_STEP)
    Sb = np.zeros((N, nz, n + 2))
    Sb[:, :N_XI, :2] = S_matrix(p, zeta[:, :N_XI])
    Sb[:, N_XI:, 2:] = np.eye(n)
    J = dx @ Sb
    out: FloatArray = np.asarray(np.linalg.svd(J, compute_uv=False)[:, -1], dtype=np.float64)
    return out


def _segment_distance(c: FloatArray, A: FloatArray, B: FloatArray) -> FloatArray:
    """Distance (N,) from point c (3,) to segments A-B (N, 3)."""
    d = B - A
    L2 = np.einsum("ij,ij->i", d, d)
    s = np.clip(np.einsum("ij,ij->i", c[None, :] - A, d) / np.where(L2 > 0, L2, 1.0), 0, 1)
    out: FloatArray = np.linalg.norm(A + s[:, None] * d - c[None, :], axis=1)
    return out


def _box_distance(p: Li2005Params, zeta: FloatArray, c: FloatArray) -> FloatArray:
    """Distance (N,) from point c (3,) to the platform box (0 inside)."""
    g = p.geometry
    phi = zeta[:, 2]
    dx, dy = c[0] - zeta[:, 0], c[1] - zeta[:, 1]
    local = np.column_stack([np.cos(phi) * dx + np.sin(phi) * dy,
                             -np.sin(phi) * dx + np.cos(phi) * dy, np.full(len(phi), c[2])])
    lo, hi = np.asarray(g.box_lower, float), np.asarray(g.box_upper, float)
    out: FloatArray = np.linalg.norm(local - np.clip(local, lo, hi), axis=1)
    return out


def clearances(p: Li2005Params, zeta: FloatArray) -> tuple[FloatArray, list[str]]:
    """Clearance (N, bodies x balls) [m] of every body (platform box, links 1..n) to every
    ball (body surface to ball surface), with the labels ``body|ball``."""
    F = frames(p, zeta)
    cols, labels = [], []
    rho = float(p.geometry.link_radius)
    for ball in p.obstacles:
        c = np.asarray(ball.center, float)
        cols.append(_box_distance(p, zeta, c) - ball.radius)
        labels.append(f"platform|{ball.name}")
        for i in range(F.shape[1] - 1):
            cols.append(_segment_distance(c, F[:, i], F[:, i + 1]) - ball.radius - rho)
            labels.append(f"link{i + 1}|{ball.name}")
    return np.column_stack(cols) if cols else np.zeros((len(zeta), 0)), labels


# --------------------------------------------------------------------------- certificates


def li2005_clearance(rec: Recording) -> Certificate:
    """Every link and the platform clear of every ball at every sample."""
    name = "li2005_clearance"
    loaded = _load(rec)
    if isinstance(loaded, str):
        return inconclusive(name, loaded)
    worst, where, rows = math.inf, None, []
    for r in loaded:
        if not r.p.obstacles:
            continue
        C, labels = clearances(r.p, r.Z[:, : N_XI + r.n])
        i, j = np.unravel_index(int(np.argmin(C)), C.shape)
        rows.append(pd.DataFrame({"t": r.t, "robot": r.robot, "clearance": C.min(axis=1)}))
        if C[i, j] < worst:
            worst, where = float(C[i, j]), f"{fmt_t(r.t[i])}, {r.robot}, {labels[j]}"
    if not rows:
        return inconclusive(name, "no ball obstacles recorded")
    ev = pd.concat(rows, ignore_index=True)
    n = len(ev)
    return make(name, worst, 0.0, where,
                f"every link and the platform clear of every ball at all {n} samples "
                f"(closest {fmt_lo(worst)} m)",
                f"a body enters a ball: clearance {fmt_lo(worst)} m", ev,
                {"min_clearance_m": worst})


def li2005_nonholonomic(rec: Recording) -> Certificate:
    """A(xi)^T xi' = 0 along the logged states within ``check.constraint_tol``."""
    name = "li2005_nonholonomic"
    loaded = _load(rec)
    if isinstance(loaded, str):
        return inconclusive(name, loaded)
    worst, where, tol = -math.inf, None, math.inf
    for r in loaded:
        if len(r.t) < 2:
            return inconclusive(name, f"{r.robot}: fewer than two states")
        xi = r.Z[:, :N_XI]
        R = np.abs(constraint_residual(r.p, xi[:-1], xi[1:], np.diff(r.t)))
        i, j = np.unravel_index(int(np.argmax(R)), R.shape)
        tol = min(tol, float(r.p.check.constraint_tol))
        if R[i, j] > worst:
            kind = ("left rolling", "right rolling", "axle lateral", "castor rolling",
                    "castor lateral")[j]
            worst, where = float(R[i, j]), f"{fmt_t(r.t[i])}, {r.robot}, {kind}"
    return make(name, tol - worst, 0.0, where,
                f"largest constraint residual {fmt_hi(worst)} m/s <= {tol:g}",
                f"the platform slips: residual {fmt_hi(worst)} m/s > {tol:g}",
                values={"max_residual_mps": worst, "tol_mps": tol})


def li2005_tracking(rec: Recording) -> Certificate:
    """||x - x_d|| ultimately bounded by ``check.track_tol`` over the last ``settle_s``."""
    name = "li2005_tracking"
    loaded = _load(rec)
    if isinstance(loaded, str):
        return inconclusive(name, loaded)
    r = loaded[0]
    st = frame(rec, "steps", r.robot)
    cols = [f"x_d[{k}]" for k in range(3)]
    if st is None or not all(c in st.columns for c in cols):
        return inconclusive(name, f"{r.robot}: no desired end-effector path x_d recorded")
    t_s = st["t"].to_numpy(float)
    idx = np.searchsorted(r.t, t_s)
    if np.any(idx >= len(r.t)) or np.any(np.abs(r.t[np.minimum(idx, len(r.t) - 1)] - t_s) > 1e-9):
        return inconclusive(name, "controller steps without a state at the same time")
    x = frames(r.p, r.Z[idx, : N_XI + r.n])[:, -1]
    logged = [f"x[{k}]" for k in range(3)]
    if all(c in st.columns for c in logged):
        off = float(np.abs(st[logged].to_numpy(float) - x).max())
        if off > CONSISTENCY_TOL:
            return Certificate(name, Verdict.VIOLATED, -off, None,
                               f"the logged end effector is {fmt_hi(off)} m off the one "
                               "recomputed from the logged configuration")
    e = np.linalg.norm(x - st[cols].to_numpy(float), axis=1)
    tol, settle = float(r.p.check.track_tol), float(r.p.check.settle_s)
    t_end = float(t_s[-1])
    if t_end - float(t_s[0]) < settle:
        return inconclusive(name, f"the run ({t_end:g} s) is shorter than the settling "
                            f"window {settle:g} s")
    tail = t_s >= t_end - settle
    bound = float(e[tail].max())
    above = np.nonzero(e > tol)[0]
    entry = float(t_s[0]) if len(above) == 0 else (
        float(t_s[above[-1] + 1]) if above[-1] + 1 < len(t_s) else math.inf)
    k = int(np.argmax(np.where(tail, e, -np.inf)))
    return make(name, tol - bound, 0.0, f"{fmt_t(t_s[k])}, {r.robot}",
                f"||x - x_d|| <= {fmt_hi(bound)} m over the last {settle:g} s (<= {tol:g}); "
                f"inside {tol:g} m from t={entry:.4g} s",
                f"||x - x_d|| reaches {fmt_hi(bound)} m in the last {settle:g} s (> {tol:g})",
                pd.DataFrame({"t": t_s, "error_m": e}),
                {"ultimate_bound_m": bound, "entry_time_s": entry, "max_error_m": float(e.max()),
                 "final_error_m": float(e[-1])})


def li2005_singularity(rec: Recording) -> Certificate:
    """sigma_min(J) >= ``check.sigma_min`` at every sample (J recomputed)."""
    name = "li2005_singularity"
    loaded = _load(rec)
    if isinstance(loaded, str):
        return inconclusive(name, loaded)
    worst, where, thr = math.inf, None, math.inf
    for r in loaded:
        sig = jacobian_sigma_min(r.p, r.Z[:, : N_XI + r.n])
        i = int(np.argmin(sig))
        m = float(sig[i]) - float(r.p.check.sigma_min)
        if m < worst:
            worst, where, thr = m, f"{fmt_t(r.t[i])}, {r.robot}", float(r.p.check.sigma_min)
    smin = worst + thr
    return make(name, worst, 0.0, where,
                f"sigma_min(J) >= {fmt_lo(smin)} >= {thr:g} at every sample",
                f"J near singular: sigma_min(J) = {fmt_lo(smin)} < {thr:g}",
                values={"sigma_min": smin, "threshold": thr})


def li2005_torques(rec: Recording) -> Certificate:
    """|tau_k| <= tau_max_k at every step; the peak magnitude of each actuator reported."""
    name = "li2005_torques"
    loaded = _load(rec)
    if isinstance(loaded, str):
        return inconclusive(name, loaded)
    worst, where, values = math.inf, None, {}
    for r in loaded:
        d = input_matrices(rec, r.robot)
        if d is None:
            return inconclusive(name, f"{r.robot}: no inputs recorded")
        _, t, U, _, _, names = d
        tmax = np.asarray(r.p.tau_max, float)
        if tmax.size != U.shape[1]:
            return inconclusive(name, f"{r.robot}: tau_max has {tmax.size} entries, inputs "
                                f"{U.shape[1]}")
        slack = tmax[None, :] - np.abs(U)
        i, j = np.unravel_index(int(np.argmin(slack)), slack.shape)
        for k, nm in enumerate(names):
            values[f"peak_{nm}_Nm"] = float(np.abs(U[:, k]).max())
        if slack[i, j] < worst:
            worst, where = float(slack[i, j]), f"{fmt_t(t[i])}, {r.robot}, {names[j]}"
    peaks = ", ".join(f"{k[5:-3]} {v:.3g}" for k, v in values.items())
    return make(name, worst, 0.0, where, f"every torque within its limit; peaks [N m]: {peaks}",
                f"a torque exceeds its limit by {fmt_hi(-worst)} N m; peaks: {peaks}",
                values=values)


LI2005_CERTIFICATES = (li2005_clearance, li2005_nonholonomic, li2005_tracking,
                       li2005_singularity, li2005_torques)
"""The li2005 family's own certificates, in display order."""
