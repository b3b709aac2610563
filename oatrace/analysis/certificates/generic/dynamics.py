"""Recorded dynamics consistent with the recorded linear model and disturbance bound.

- `disturbance_bound`: for a linear model z+ = A z + B u + G_w w with ||w||_2 <= w_bound
  (ModelInfo.A, B, G_w, w_bound), the residual r(t) = z(t + dt) - A z(t) - B u(t) of every
  pair of recorded states dt apart (u(t) the input recorded at the same t_ns as z(t)) must
  lie in G_w * {w : ||w||_2 <= w_bound}: w = lstsq(G_w, r) must reproduce r
  (||G_w w - r|| <= tol) and satisfy ||w|| <= w_bound + tol.

The per-step slack is w_bound - ||w|| (in the units of w); a residual outside the range of
G_w (||G_w w - r|| > tol) has slack min(w_bound - ||w||, -||G_w w - r||) < -tol. A step
holds exactly when its slack is >= -tol. Non-finite recorded values count as violations.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import (
    check_tol,
    fmt_hi,
    fmt_num,
    fmt_t,
    input_matrices,
    linear_dynamics,
    make,
    mat,
    robots,
    state_matrix,
)
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import Certificate, inconclusive

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

__all__ = ["disturbance_bound"]


@per_sample("state", "input")
def disturbance_bound(rec: Recording) -> Certificate:
    """Every one-step residual of the recorded states within G_w * {||w||_2 <= w_bound}."""
    name = "disturbance_bound"
    tol = check_tol(rec)
    frames: list[pd.DataFrame] = []
    bounds: dict[str, float] = {}
    notes: list[str] = []
    for robot in robots(rec):
        model = (getattr(rec, "models", {}) or {}).get(robot)
        ld = linear_dynamics(model)
        if model is None or ld is None or ld.G_w is None:
            notes.append(f"{robot}: no linear model (A, B, G_w) recorded")
            continue
        st = state_matrix(rec, robot)
        ins = input_matrices(rec, robot)
        if st is None or ins is None:
            notes.append(f"{robot}: no states or no inputs")
            continue
        z_ns, z_t, Z, _names = st
        u_ns, _u_t, U, _lo, _hi, _unames = ins
        A, B, G = mat(ld.A), mat(ld.B), mat(ld.G_w)
        n, m = Z.shape[1], U.shape[1]
        if A.shape != (n, n) or B.shape != (n, m) or G.shape[0] != n:
            notes.append(f"{robot}: model shapes A{A.shape} B{B.shape} G_w{G.shape} do not "
                         f"match {n} states / {m} inputs")
            continue
        w_bound = float(ld.w_bound)
        bounds[robot] = w_bound
        # pairs (i, i+1) of states dt apart, and the input at z(t_i)
        dt_ns = int(round(model.dt * 1e9)) if model.dt and model.dt > 0 else 0
        i0 = np.arange(len(z_ns) - 1)
        pair = (z_ns[1:] - z_ns[:-1] == dt_ns) if dt_ns else np.ones(len(i0), dtype=bool)
        pos = np.searchsorted(u_ns, z_ns[:-1])
        pos_c = np.minimum(pos, max(len(u_ns) - 1, 0))
        has_u = (pos < len(u_ns)) & (u_ns[pos_c] == z_ns[:-1])
        keep = pair & has_u
        if int((pair & ~has_u).sum()):
            notes.append(f"{robot}: {int((pair & ~has_u).sum())} steps without an input")
        if int((~pair).sum()):
            notes.append(f"{robot}: {int((~pair).sum())} state gaps not equal to dt")
        if not keep.any():
            continue
        i0 = i0[keep]
        Z0, Z1, U0 = Z[i0], Z[i0 + 1], U[pos_c[i0]]
        R = Z1 - Z0 @ A.T - U0 @ B.T  # (N, n)
        finite = np.all(np.isfinite(R), axis=1)
        Rf = np.where(finite[:, None], R, 0.0)
        W = np.linalg.lstsq(G, Rf.T, rcond=None)[0].T  # (N, k)
        fit = np.linalg.norm(W @ G.T - Rf, axis=1)
        w_norm = np.linalg.norm(W, axis=1)
        # in range: w_bound - ||w||; out of range: also at most -(range error) < -tol
        slack = np.where(fit > tol, np.minimum(w_bound - w_norm, -fit), w_bound - w_norm)
        ok = finite & np.isfinite(slack) & math.isfinite(w_bound)
        slack = np.where(ok, slack, -np.inf)
        w_norm = np.where(finite, w_norm, np.inf)
        frames.append(pd.DataFrame({
            "t": z_t[i0], "t_ns": z_ns[i0], "robot": robot,
            "residual_norm": np.linalg.norm(R, axis=1), "w_norm": w_norm,
            "range_error": fit, "slack": slack,
        }))
    if not frames:
        return inconclusive(name, "no linear model with recorded state/input steps to check"
                            + _notes(notes))
    ev = pd.concat(frames, ignore_index=True)
    w = ev.iloc[int(np.argmin(ev["slack"].to_numpy()))]
    where = f"{fmt_t(w['t'])} robot {w['robot']}"
    s = ev["slack"].to_numpy()
    n_bad = int(np.sum(s < -tol))
    max_w = float(ev["w_norm"].max())
    w_bound = bounds[str(w["robot"])]
    return make(
        name, float(w["slack"]), tol, where,
        f"{len(ev)} steps with disturbance within the bound (max ||w|| {fmt_hi(max_w)} <= "
        f"w_bound {fmt_num(w_bound)})" + _notes(notes),
        f"{n_bad} of {len(ev)} steps with disturbance outside G_w*{{||w|| <= "
        f"{fmt_num(w_bound)}}}; worst ||w|| {fmt_num(w['w_norm'])}, range error "
        f"{fmt_num(w['range_error'])} at {fmt_t(w['t'])}" + _notes(notes),
        ev,
        {"max_w_norm": max_w, "w_bound": w_bound},
    )


def _notes(notes: list[str]) -> str:
    return f" [{'; '.join(notes)}]" if notes else ""
