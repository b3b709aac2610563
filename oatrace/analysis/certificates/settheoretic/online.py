"""Online feasibility of the set-theoretic controller (seed 000 (55)-(57)), re-checked.

At each ONLINE_QP step, with d = [z - c; u - u_eq] for the claimed set T_k = E(c, P) and
its extended ellipsoid W_k: q = d^T W_k^{-1} d <= gamma_z <= 1, u^T R_u u <= gamma_u,
lower <= u <= upper, at the recorded z, u and decision values (q <= 1 is checked even
when gamma_z is not logged: it is what puts the successor in T_{k-1}); at each
LOCAL_GAIN step the law u = u_eq + K (z - c) of the claimed set is recomputed and
compared. `online_recheck` is the same per-step re-check, the one the set-theoretic
solver-status policy accepts an inaccurate or unsolved step by.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from scipy.linalg import solve_triangular

from oatrace.analysis.certificates._common import (
    check_tol,
    ellipsoid_sets,
    ellipsoids_only,
    fmt_lo,
    fmt_num,
    fmt_t,
    frame,
    input_matrices,
    mat,
    robots,
    set_name,
    state_matrix,
    times,
    vec,
)
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive
from oatrace.trace import SetTheoreticParams

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

__all__ = ["online_feasibility", "online_recheck"]

# --------------------------------------------------------------------------- online


def _recheck(rec: Recording) -> tuple[pd.DataFrame | None, list[str]]:
    """Per-step re-check of ONLINE_QP and LOCAL_GAIN steps: slack and failed constraint."""
    by_key = {(f, int(s.index)): s for f, ss in ellipsoid_sets(rec).by_family.items() for s in ss}
    frames: list[pd.DataFrame] = []
    notes: list[str] = []
    for robot in robots(rec):
        steps = frame(rec, "steps", robot)
        st = state_matrix(rec, robot)
        ip = input_matrices(rec, robot)
        if steps is None:
            continue
        mode = steps["mode"].astype(str).to_numpy(dtype=object)
        sel = np.flatnonzero((mode == "online_qp") | (mode == "local_gain"))
        if not len(sel):
            continue
        if st is None or ip is None:
            notes.append(f"{robot}: {len(sel)} steps without recorded states or inputs")
            continue
        steps = steps.iloc[sel].reset_index(drop=True)
        mode = mode[sel]
        s_ns, s_t = times(steps)
        z_ns, _, Z, _ = st
        u_ns, _, U, lo, hi, _ = ip
        zp = np.minimum(np.searchsorted(z_ns, s_ns), len(z_ns) - 1)
        up = np.minimum(np.searchsorted(u_ns, s_ns), len(u_ns) - 1)
        ok = (z_ns[zp] == s_ns) & (u_ns[up] == s_ns)
        if (~ok).any():
            notes.append(f"{robot}: {int((~ok).sum())} steps without a state or input at their "
                         "time (not checked)")
        model = (rec.models or {}).get(robot)
        params = model.params if model is not None else None
        cost = params.cost if isinstance(params, SetTheoreticParams) else None
        R = mat(cost.R_u) if cost is not None else None
        N = len(steps)
        Zs, Us = Z[zp], U[up]
        fam = steps["family"].astype(str).to_numpy(dtype=object)
        k = steps["k"].to_numpy(dtype=np.int64)
        gz = steps["gamma_z"].to_numpy(np.float64) if "gamma_z" in steps else np.full(N, np.nan)
        gu = steps["gamma_u"].to_numpy(np.float64) if "gamma_u" in steps else np.full(N, np.nan)
        q = np.full(N, np.nan)
        law_err = np.full(N, np.nan)
        missing = np.zeros(N, dtype=bool)
        for key in _keys(fam, k):
            rows = np.flatnonzero((fam == key[0]) & (k == key[1]) & ok)
            if not len(rows):
                continue
            s = by_key.get(key)
            if s is None:
                missing[rows] = True
                continue
            c, ueq = vec(s.center), vec(s.u_eq)
            qr = rows[mode[rows] == "online_qp"]
            lr = rows[mode[rows] == "local_gain"]
            if len(qr):
                q[qr] = _ext_level(s.W, np.hstack([Zs[qr] - c, Us[qr] - ueq]))
            if len(lr):
                if not s.local_gain or s.K is None:
                    law_err[lr] = np.inf
                else:
                    K = mat(s.K)
                    law = ueq[None, :] + (Zs[lr] - c) @ K.T
                    law_err[lr] = np.max(np.abs(Us[lr] - law), axis=1)
        is_qp = mode == "online_qp"
        cols: list[np.ndarray] = []
        labels: list[str] = []
        applies: list[np.ndarray] = []

        def add(v: np.ndarray, label: str, where: np.ndarray, cols: list[np.ndarray] = cols,
                labels: list[str] = labels, applies: list[np.ndarray] = applies) -> None:
            cols.append(np.asarray(v, dtype=np.float64))
            labels.append(label)
            applies.append(where)

        add(1.0 - q, "q <= 1", is_qp)
        add(gz - q, "q <= gamma_z", is_qp & np.isfinite(gz))
        add(1.0 - gz, "gamma_z <= 1", is_qp & np.isfinite(gz))
        if R is not None and R.shape == (Us.shape[1], Us.shape[1]):
            uRu = np.einsum("ij,jk,ik->i", Us, R, Us)
            add(gu - uRu, "u^T R_u u <= gamma_u", is_qp & np.isfinite(gu))
        if lo is not None and hi is not None:
            add(np.min(Us - lo[up], axis=1), "u >= lower", is_qp)
            add(np.min(hi[up] - Us, axis=1), "u <= upper", is_qp)
        add(-law_err, "u = u_eq + K (z - c)", ~is_qp)
        S = np.vstack(cols).T
        A_ = np.vstack(applies).T
        checked = ok & ~missing
        # a NaN where a check applies (NaN z, u or gamma) counts as a violation
        S = np.where(A_ & np.isnan(S), -np.inf, S)
        S = np.where(A_, S, np.inf)
        j = np.argmin(S, axis=1)
        slack = S[np.arange(N), j]
        which = np.asarray(labels, dtype=object)[j]
        slack = np.where(missing, -np.inf, slack)
        which = np.where(missing, "claimed set not recorded", which)
        frames.append(pd.DataFrame({
            "t": s_t, "t_ns": s_ns, "robot": robot, "mode": mode, "family": fam, "k": k,
            "q": q, "gamma_z": gz, "gamma_u": gu, "law_error": law_err,
            "slack": slack, "constraint": which, "checked": checked | missing,
        }))
        if R is None:
            notes.append(f"{robot}: no controller.R_u recorded (gamma_u not checked)")
        if not np.isfinite(gz[is_qp]).all():
            notes.append(f"{robot}: gamma_z not logged at every online step")
    if not frames:
        return None, notes
    ev = pd.concat(frames, ignore_index=True)
    return ev[ev["checked"].to_numpy(dtype=bool)].reset_index(drop=True), notes


def _keys(fam: np.ndarray, k: np.ndarray) -> set[tuple[str, int]]:
    df = pd.DataFrame({"f": fam, "k": k}).drop_duplicates()
    return {(str(f), int(kk)) for f, kk in zip(df["f"], df["k"], strict=True)}


def _ext_level(W: Any, D: np.ndarray) -> np.ndarray:
    """d^T W^{-1} d per row of D (own Cholesky of W); +inf if W is missing or not PD."""
    if W is None:
        return np.full(len(D), np.inf)
    W = mat(W)
    if W.shape != (D.shape[1], D.shape[1]) or not np.all(np.isfinite(W)):
        return np.full(len(D), np.inf)
    try:
        L = np.linalg.cholesky(0.5 * (W + W.T))
    except np.linalg.LinAlgError:
        return np.full(len(D), np.inf)
    Y = solve_triangular(L, D.T, lower=True, check_finite=False)
    out = np.asarray(np.einsum("ij,ij->j", Y, Y), dtype=np.float64)
    out[~np.all(np.isfinite(D), axis=1)] = np.nan
    return out


@ellipsoids_only
@per_sample("state", "input", "step")
def online_feasibility(rec: Recording) -> Certificate:
    """Each online program's logged solution meets its constraints; local-gain law recomputed."""
    name = "online_feasibility"
    tol = check_tol(rec)
    ev, notes = _recheck(rec)
    note = f" [{'; '.join(notes)}]" if notes else ""
    if ev is None or not len(ev):
        return inconclusive(name, "no online-program or local-gain step to re-check" + note)
    sl = ev["slack"].to_numpy()
    i = int(np.argmin(sl))
    w = ev.iloc[i]
    margin = float(sl[i])
    where = (f"{fmt_t(w['t'])} robot {w['robot']} {w['mode']} in "
             f"{set_name(w['family'], int(w['k']))}: {w['constraint']}")
    n_qp = int(np.sum(ev["mode"] == "online_qp"))
    n_lg = len(ev) - n_qp
    if margin >= -tol:
        return Certificate(
            name, Verdict.HOLDS, margin, where,
            f"{n_qp} online programs and {n_lg} local-gain steps re-checked (worst slack "
            f"{fmt_lo(margin)})" + note, ev,
        )
    n_bad = int(np.sum(sl < -tol))
    return Certificate(
        name, Verdict.VIOLATED, margin, where,
        f"{n_bad} of {len(ev)} steps fail the re-check; worst {w['constraint']} by "
        f"{fmt_num(-margin)} at {fmt_t(w['t'])}" + note, ev,
    )


def online_recheck(rec: Recording) -> pd.DataFrame | None:
    """Per-step re-check of the online programs and local-gain laws: one row per checked
    step with ``robot``, ``t_ns`` and ``slack`` (worst constraint slack, >= -tol holds);
    None when no step could be re-checked."""
    ev, _notes = _recheck(rec)
    return ev
