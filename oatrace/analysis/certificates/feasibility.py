"""Feasibility: online programs re-checked, solver statuses, offline set certificates.

SPEC §5, fourth bullet; seed 000 (55)-(57) and §4. Everything is recomputed from the
recorded numbers:

- `online_feasibility`: at each ONLINE_QP step, with d = [z - c; u - u_eq] for the
  claimed set T_k = E(c, P) and its extended ellipsoid W_k,
  q = d^T W_k^{-1} d <= gamma_z <= 1, u^T R_u u <= gamma_u, lower <= u <= upper, at the
  recorded z, u and decision values (q <= 1 is checked even when gamma_z is not logged:
  it is what puts the successor in T_{k-1}); at each LOCAL_GAIN step the law
  u = u_eq + K (z - c) of the claimed set is recomputed and compared.
- `solver_status`: every step optimal / not_solved (inaccurate, or not_solved in an
  online step, accepted only when the re-check above holds); any fallback (mode, flag or
  a ``solver_failure`` / ``fallback`` event) or failed status is a violation.
- `offline_sets`: each set's own claims (P, W, half-spaces, input range, obstacle
  separation) and its certificates ``rpi``, ``one_step``, ``containment`` re-verified:
  LMIs by their exact smallest eigenvalue at the recorded multiplier, and every
  certificate tied to the set, the recorded model and the neighbouring sets it names.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from scipy.linalg import solve_triangular

from oatrace.analysis.certificates._common import (
    cert_tol,
    check_tol,
    fmt_lo,
    fmt_num,
    fmt_t,
    frame,
    input_matrices,
    lam_min,
    mat,
    model_for_dim,
    obstacles,
    robots,
    scalar,
    set_name,
    state_matrix,
    times,
    vec,
)
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive

__all__ = ["offline_sets", "online_feasibility", "solver_status"]

_OK_STATUS = {"optimal", "not_solved"}
_FAILED_STATUS = {"infeasible", "error"}
_FAILURE_EVENTS = {"solver_failure", "fallback"}


# --------------------------------------------------------------------------- online


def _recheck(rec: Any) -> tuple[pd.DataFrame | None, list[str]]:
    """Per-step re-check of ONLINE_QP and LOCAL_GAIN steps: slack and failed constraint."""
    sets = getattr(rec, "sets", {}) or {}
    by_key = {(f, int(s.index)): s for f, ss in sets.items() for s in ss}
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
        extra = model.extra if model is not None else {}
        R = mat(extra["controller.R_u"]) if "controller.R_u" in extra else None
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

        def add(v: np.ndarray, label: str, where: np.ndarray, cols=cols, labels=labels,
                applies=applies) -> None:  # noqa: ANN001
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
    out = np.einsum("ij,ij->j", Y, Y)
    out[~np.all(np.isfinite(D), axis=1)] = np.nan
    return out


@per_sample("state", "input", "step")
def online_feasibility(rec: Any) -> Certificate:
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


@per_sample("step")
def solver_status(rec: Any) -> Certificate:
    """Every step solved (or no solve needed); any fallback or failed status is a violation."""
    name = "solver_status"
    tol = check_tol(rec)
    frames: list[pd.DataFrame] = []
    for robot in robots(rec):
        steps = frame(rec, "steps", robot)
        if steps is None:
            continue
        t_ns, t = times(steps)
        frames.append(pd.DataFrame({
            "t": t, "t_ns": t_ns, "robot": robot,
            "mode": steps["mode"].astype(str).to_numpy(dtype=object),
            "status": steps["status"].astype(str).to_numpy(dtype=object),
            "fallback": steps["fallback"].to_numpy(dtype=bool),
            "solver": steps["solver"].astype(str).to_numpy(dtype=object),
            "family": steps["family"].astype(str).to_numpy(dtype=object),
        }))
    if not frames:
        return inconclusive(name, "no controller steps recorded")
    ev = pd.concat(frames, ignore_index=True)
    status, mode = ev["status"].to_numpy(dtype=object), ev["mode"].to_numpy(dtype=object)
    needs_recheck = (status == "inaccurate") | ((status == "not_solved") & (mode == "online_qp"))
    recheck_ok = np.ones(len(ev), dtype=bool)
    recheck_margin = np.full(len(ev), np.nan)
    if needs_recheck.any():
        rc, _ = _recheck(rec)
        key = pd.MultiIndex.from_arrays([ev["robot"], ev["t_ns"]])
        if rc is not None and len(rc):
            s = pd.Series(rc["slack"].to_numpy(),
                          index=pd.MultiIndex.from_arrays([rc["robot"], rc["t_ns"]]))
            s = s[~s.index.duplicated()]
            recheck_margin = s.reindex(key).to_numpy(dtype=np.float64)
        recheck_ok = ~needs_recheck | (recheck_margin >= -tol)
    reason = np.full(len(ev), "", dtype=object)
    known = np.isin(status, ["optimal", "not_solved", "inaccurate", "infeasible", "error"])
    reason[~known] = "unknown status"
    # A step must not opt out of the set checks by its own labels.
    reason[~np.isin(mode, ["online_qp", "local_gain", "fallback"])] = "unknown mode"
    reason[(ev["family"].to_numpy(dtype=object) == "") & (mode != "fallback")] = (
        "no membership claim")
    reason[np.isin(status, list(_FAILED_STATUS))] = "failed status"
    reason[needs_recheck & ~recheck_ok] = "status not optimal and the re-check fails"
    reason[mode == "fallback"] = "fallback mode"
    reason[ev["fallback"].to_numpy(dtype=bool)] = "fallback flag"
    try:
        evs = rec.events()
    except (KeyError, AttributeError):
        evs = None
    n_events = 0
    first_event: float | None = None
    if evs is not None and len(evs):
        kinds = evs["kind"].astype(str).to_numpy(dtype=object)
        fe = np.isin(kinds, list(_FAILURE_EVENTS))
        n_events = int(fe.sum())
        if n_events:
            first_event = float(evs["t"].to_numpy()[fe].min())
            ev_t = set(evs["t_ns"].to_numpy(dtype=np.int64)[fe].tolist())
            hit = np.isin(ev["t_ns"].to_numpy(dtype=np.int64), list(ev_t))
            reason[hit & (reason == "")] = "a solver_failure event at this step"
    ev["recheck_slack"] = recheck_margin
    ev["problem"] = reason
    bad = reason != ""
    n_bad = int(bad.sum())
    n_inacc = int(needs_recheck.sum())
    if n_bad == 0 and n_events == 0:
        rm = recheck_margin[needs_recheck]
        margin = float(np.min(rm)) if len(rm) else 0.0
        extra = (f"; {n_inacc} inaccurate/unsolved online steps accepted after re-check"
                 if n_inacc else "")
        return Certificate(name, Verdict.HOLDS, margin, None,
                           f"{len(ev)} steps: every status optimal or no solve needed{extra}",
                           ev, {"failures": 0.0})
    if n_bad:
        i = int(np.flatnonzero(bad)[0])
        w = ev.iloc[i]
        where = (f"{fmt_t(w['t'])} robot {w['robot']}: {w['problem']} (status {w['status']}, "
                 f"mode {w['mode']})")
        first = float(w['t'])
    else:
        where = f"{fmt_t(first_event)}: solver_failure event"  # type: ignore[arg-type]
        first = float(first_event)  # type: ignore[arg-type]
    n_fb = int(np.sum((mode == "fallback") | ev["fallback"].to_numpy(dtype=bool)))
    return Certificate(
        name, Verdict.VIOLATED, -float(max(n_bad, n_events)), where,
        f"{n_bad} of {len(ev)} steps failed or fell back ({n_fb} fallbacks, {n_events} failure "
        f"events); first at {fmt_t(first)}", ev,
        {"failures": float(max(n_bad, n_events)), "first_failure_s": first},
    )


# --------------------------------------------------------------------------- offline


class _Rows:
    """Accumulates (set, check, slack, tol) rows; a row holds when slack >= -tol."""

    def __init__(self) -> None:
        self.rows: list[tuple[str, int, str, float, float, bool, bool]] = []
        self.unverified: list[str] = []

    def add(self, s: Any, check: str, slack: float, tol: float, strict: bool = False,
            equality: bool = False) -> None:
        slack = float(slack) if slack == slack else -math.inf  # NaN -> -inf
        ok = slack > 0 if strict else slack >= -tol
        self.rows.append((s.family, int(s.index), check, slack, tol, ok, equality))

    def equal(self, s: Any, check: str, a: Any, b: Any, tol: float) -> None:
        """Recorded a == b: slack -max|a - b| / max(1, max|b|)."""
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        if a.size != b.size:
            self.add(s, check + " (shape mismatch)", -math.inf, tol)
            return
        a, b = a.reshape(b.shape) if a.shape != b.shape else a, b
        scale = max(1.0, float(np.max(np.abs(b))) if b.size else 1.0)
        self.add(s, check, -float(np.max(np.abs(a - b))) / scale if a.size else 0.0, tol,
                 equality=True)


def _psd_cover(G: np.ndarray, Gw: np.ndarray, w_bound: float) -> float:
    """lambda_min(G G^T - w_bound^2 G_w G_w^T): >= 0 iff {G_w w : ||w|| <= w_bound} is inside
    {G v : ||v|| <= 1} (so the certificate's disturbance covers the model's)."""
    return lam_min(G @ G.T - (w_bound**2) * (Gw @ Gw.T))


def _check_set(rec: Any, s: Any, rows: _Rows, by_key: dict, all_sets: list, polys: list,
               tol0: float) -> None:
    c = vec(s.center)
    n = c.size
    model = model_for_dim(rec, n)
    world = getattr(rec, "world", None)
    P = mat(s.P) if s.P is not None else np.full((n, n), np.nan)
    # P symmetric positive definite
    if P.shape != (n, n):
        rows.add(s, "P shape", -math.inf, tol0)
        return
    scale = max(1.0, float(np.max(np.abs(P))))
    rows.add(s, "P symmetric", -float(np.max(np.abs(P - P.T))) / scale, tol0, equality=True)
    rows.add(s, "P positive definite (lambda_min)", lam_min(P), tol0, strict=True)
    Ps = 0.5 * (P + P.T)
    ueq = vec(s.u_eq)
    m = ueq.size
    W = mat(s.W) if s.W is not None else None
    if W is not None:
        if W.shape != (n + m, n + m):
            rows.add(s, "W shape", -math.inf, tol0)
            W = None
        else:
            sw = max(1.0, float(np.max(np.abs(W))))
            rows.add(s, "W symmetric", -float(np.max(np.abs(W - W.T))) / sw, tol0, equality=True)
            rows.add(s, "W positive semidefinite (lambda_min)", lam_min(W), tol0)
            rows.equal(s, "P == W_zz (projection)", P, W[:n, :n], tol0)
    K = mat(s.K) if s.K is not None else None
    if K is not None and K.shape != (m, n):
        rows.add(s, "K shape", -math.inf, tol0)
        K = None
    if s.local_gain and K is None:
        rows.add(s, "local-gain set has a gain K", -math.inf, tol0)
    # half-spaces: h^T c + sqrt(h^T P h) <= b
    hs = mat(s.halfspaces) if s.halfspaces is not None and np.size(s.halfspaces) else None
    labels = list(s.halfspace_labels)
    if hs is not None:
        if hs.shape[1] != n + 1:
            rows.add(s, "halfspaces shape", -math.inf, tol0)
            hs = None
        else:
            H, b = hs[:, :n], hs[:, n]
            ext = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", H, Ps, H), 0.0))
            sl = b - (H @ c + ext)
            for i in range(len(b)):
                lab = labels[i] if i < len(labels) else f"row {i}"
                rows.add(s, f"halfspace {i} ({lab})", sl[i], tol0)
    if model is not None:
        _check_model_rows(s, c, Ps, model, world, rows, tol0)
        _check_input_range(s, ueq, W, K, Ps, model, rows, tol0)
    # obstacle rows: true separation, and one per obstacle of the set's scenario
    if world is not None:
        _check_obstacles(rec, s, hs, labels, n, model, world, polys, rows, tol0)
    # certificates
    kinds = [cd.kind for cd in s.certificates]
    if s.local_gain and "rpi" not in kinds:
        rows.add(s, "local-gain set has an rpi certificate", -math.inf, tol0)
    lowest = min(int(x.index) for x in rec.sets.get(s.family, (s,)))
    if not s.local_gain and int(s.index) > lowest and "one_step" not in kinds:
        rows.add(s, "one-step set has a one_step certificate", -math.inf, tol0)
    if s.local_gain and int(s.index) > lowest and "containment" not in kinds:
        # a new local pair (OCSP step 6) keeps the index falling only if it lies in T_{N_m}
        rows.add(s, "new local pair has a containment certificate", -math.inf, tol0)
    for cd in s.certificates:
        tol = cert_tol(rec, cd.tolerance)
        d = cd.data
        try:
            if cd.kind == "rpi":
                _cert_rpi(s, d, c, Ps, K, ueq, model, rows, tol)
            elif cd.kind == "one_step":
                _cert_one_step(s, d, c, ueq, W, model, by_key, rows, tol)
            elif cd.kind == "containment":
                _cert_containment(s, d, c, Ps, by_key, all_sets, rows, tol)
            else:
                rows.unverified.append(f"{set_name(s.family, int(s.index))}: unknown "
                                       f"certificate kind {cd.kind!r}")
        except (KeyError, ValueError, np.linalg.LinAlgError) as e:
            rows.add(s, f"{cd.kind}: malformed data ({type(e).__name__}: {e})", -math.inf, tol)


def _check_model_rows(s, c, Ps, model, world, rows: _Rows, tol) -> None:  # noqa: ANN001
    if model.state_H is not None and np.size(model.state_H):
        H = mat(model.state_H)
        g = vec(model.state_g)
        ext = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", H, Ps, H), 0.0))
        sl = g - (H @ c + ext)
        for i in range(len(g)):
            rows.add(s, f"model state row {i}", sl[i], tol)
    pos = list(model.position_index)
    if world is not None and len(pos) == vec(world.lower).size:
        lo, hi = vec(world.lower), vec(world.upper)
        for j, p in enumerate(pos):
            ext = math.sqrt(max(Ps[p, p], 0.0))
            rows.add(s, f"environment box {model.state_names[p]} <= {hi[j]:g}",
                     hi[j] - (c[p] + ext), tol)
            rows.add(s, f"environment box {model.state_names[p]} >= {lo[j]:g}",
                     (c[p] - ext) - lo[j], tol)


def _check_input_range(s, ueq, W, K, Ps, model, rows: _Rows, tol) -> None:  # noqa: ANN001
    """u_eq +- sqrt(W_uu,ii) (or of K P K^T for a local-gain set) within the model's box."""
    ul, uu = vec(model.u_lower), vec(model.u_upper)
    m = ueq.size
    if ul.size != m:
        return
    n = Ps.shape[0]
    spreads: list[tuple[str, np.ndarray]] = []
    if W is not None:
        spreads.append(("W_uu", np.diag(W)[n:]))
    if s.local_gain and K is not None:
        spreads.append(("K P K^T", np.diag(K @ Ps @ K.T)))
    for what, dg in spreads:
        ext = np.sqrt(np.maximum(dg, 0.0))
        for i in range(m):
            nm = model.input_names[i] if i < len(model.input_names) else f"u{i}"
            rows.add(s, f"input {nm} <= {uu[i]:g} ({what})", (uu[i] - ueq[i]) - ext[i], tol)
            rows.add(s, f"input {nm} >= {ul[i]:g} ({what})", (ueq[i] - ul[i]) - ext[i], tol)


def _check_obstacles(rec, s, hs, labels, n, model, world, polys, rows: _Rows, tol) -> None:  # noqa: ANN001
    r = float(world.robot_radius)
    pos = list(model.position_index) if model is not None else [0, 1]
    scen_ok = not len(world.scenarios) or int(s.scenario) in {int(x) for x in world.scenarios}
    if not scen_ok:
        rows.add(s, f"scenario {s.scenario} is a world scenario", -math.inf, tol)
    names_all = {p.name for p in polys}
    covered: set[str] = set()
    if hs is not None:
        for i, lab in enumerate(labels[: hs.shape[0]]):
            if not lab.startswith("obstacle:"):
                continue
            ob = lab[len("obstacle:"):]
            h, b = hs[i, :n], hs[i, n]
            off = np.delete(h, pos)
            if off.size and np.max(np.abs(off)) > tol:
                rows.add(s, f"obstacle row {i} ({ob}) acts on the position only", -math.inf, tol)
                continue
            hp = h[pos]
            nh = float(np.linalg.norm(hp))
            if nh == 0:
                rows.add(s, f"obstacle row {i} ({ob}) has a direction", -math.inf, tol)
                continue
            if ob not in names_all:
                rows.add(s, f"obstacle row {i} names a recorded obstacle ({ob})", -math.inf, tol)
                continue
            for p in polys:
                if p.name != ob:
                    continue
                # the inflated obstacle lies in {hp^T p >= b}: min over the obstacle of
                # hp^T p, minus b, in metres, minus the robot radius
                sl = (p.min_along(hp) - b) / nh - r
                rows.add(s, f"obstacle row {i} separates {ob} (radius {r:g} m)", sl, tol)
                if p.scenario == int(s.scenario):
                    covered.add(ob)
    for p in polys:
        if p.scenario == int(s.scenario) and p.name not in covered:
            rows.add(s, f"obstacle {p.name} of scenario {p.scenario} has a separating row",
                     -math.inf, tol)


def _cert_rpi(s, d, c, Ps, K, ueq, model, rows: _Rows, tol) -> None:  # noqa: ANN001
    Q, Kc, A, B, G = mat(d["Q"]), mat(d["K"]), mat(d["A"]), mat(d["B"]), mat(d["G"])
    lam = scalar(d["lam"])
    n, q = Q.shape[0], G.shape[1]
    AQ = (A + B @ Kc) @ Q
    Z = np.zeros((n, q))
    lmi = np.block([[lam * Q, Z, AQ.T], [Z.T, (1 - lam) * np.eye(q), G.T], [AQ, G, Q]])
    rows.add(s, "rpi: LMI lambda_min", lam_min(lmi), tol)
    rows.equal(s, "rpi: Q == P", Q, Ps, tol)
    if K is not None:
        rows.equal(s, "rpi: K == set K", Kc, K, tol)
    else:
        rows.add(s, "rpi: set records its K", -math.inf, tol)
    _tie_model(s, "rpi", A, B, G, c, ueq, model, rows, tol)


def _tie_model(s, kind, A, B, G, c, ueq, model, rows: _Rows, tol) -> None:  # noqa: ANN001
    """The certificate's A, B, G are the recorded model's; c is an equilibrium."""
    if model is None or model.A is None or model.B is None:
        rows.unverified.append(f"{set_name(s.family, int(s.index))}: {kind} not tied to a "
                               "linear model (none recorded)")
        return
    rows.equal(s, f"{kind}: A == model A", A, mat(model.A), tol)
    rows.equal(s, f"{kind}: B == model B", B, mat(model.B), tol)
    Gw = mat(model.G_w) if model.G_w is not None else np.zeros((A.shape[0], 0))
    if Gw.shape[0] == G.shape[0]:
        rows.add(s, f"{kind}: G covers the model disturbance G_w ||w|| <= {model.w_bound:g}",
                 _psd_cover(G, Gw, float(model.w_bound)), tol)
    else:
        rows.add(s, f"{kind}: G shape matches G_w", -math.inf, tol)
    Am, Bm = mat(model.A), mat(model.B)
    if Bm.shape[1] == ueq.size:
        res = Am @ c + Bm @ ueq - c
        rows.add(s, f"{kind}: A c + B u_eq == c (equilibrium)",
                 -float(np.max(np.abs(res))) / max(1.0, float(np.max(np.abs(c)))), tol,
                 equality=True)


def _cert_one_step(s, d, c, ueq, W, model, by_key, rows: _Rows, tol) -> None:  # noqa: ANN001
    Wc, M, G, Qp = mat(d["W"]), mat(d["M"]), mat(d["G"]), mat(d["Q_prev"])
    lam = scalar(d["lam"])
    nm, q = Wc.shape[0], G.shape[1]
    MW = M @ Wc
    Z = np.zeros((nm, q))
    lmi = np.block([[lam * Wc, Z, MW.T], [Z.T, (1 - lam) * np.eye(q), G.T], [MW, G, Qp]])
    rows.add(s, "one_step: LMI lambda_min", lam_min(lmi), tol)
    if W is not None:
        rows.equal(s, "one_step: W == set W", Wc, W, tol)
    else:
        rows.add(s, "one_step: set records its W", -math.inf, tol)
    rows.equal(s, "one_step: u_eq == set u_eq", vec(d["u_eq"]), ueq, tol)
    n = c.size
    prev = by_key.get((s.family, int(s.index) - 1))
    if prev is None:
        rows.add(s, f"one_step: target {set_name(s.family, int(s.index) - 1)} is recorded",
                 -math.inf, tol)
    else:
        rows.equal(s, "one_step: Q_prev == P of T_{k-1}", Qp, mat(prev.P), tol)
        rows.equal(s, "one_step: center_prev == center of T_{k-1}", vec(d["center_prev"]),
                   vec(prev.center), tol)
    rows.equal(s, "one_step: center == center_prev", c, vec(d["center_prev"]), tol)
    if M.shape[1] == n + ueq.size:
        _tie_model(s, "one_step", M[:, :n], M[:, n:], G, c, ueq, model, rows, tol)
    else:
        rows.add(s, "one_step: M is [A B]", -math.inf, tol)


def _cert_containment(s, d, c, Ps, by_key, all_sets, rows: _Rows, tol) -> None:  # noqa: ANN001
    ci, Qi, co, Qo = vec(d["c_inner"]), mat(d["Q_inner"]), vec(d["c_outer"]), mat(d["Q_outer"])
    tau = scalar(d["tau"])
    n = ci.size
    try:
        L = np.linalg.cholesky(0.5 * (Qi + Qi.T))
    except np.linalg.LinAlgError:
        rows.add(s, "containment: Q_inner positive definite", -math.inf, tol)
        return
    dd = (ci - co).reshape(n, 1)
    lmi = np.block([
        [Qo, dd, L],
        [dd.T, np.array([[1.0 - tau]]), np.zeros((1, n))],
        [L.T, np.zeros((n, 1)), tau * np.eye(n)],
    ])
    rows.add(s, "containment: LMI lambda_min", lam_min(lmi), tol)
    rows.equal(s, "containment: Q_inner == P", Qi, Ps, tol)
    rows.equal(s, "containment: c_inner == center", ci, c, tol)
    outer = None
    if "outer_index" in d:
        outer = by_key.get((s.family, int(scalar(d["outer_index"]))))
    else:
        cand = [by_key.get((s.family, int(s.index) - 1))] + list(all_sets)
        for o in cand:
            if o is None or o is s or vec(o.center).size != n:
                continue
            sc = max(1.0, float(np.max(np.abs(mat(o.P)))))
            if (np.max(np.abs(vec(o.center) - co)) <= tol * max(1.0, np.max(np.abs(co)))
                    and np.max(np.abs(mat(o.P) - Qo)) <= tol * sc):
                outer = o
                break
    if outer is None:
        rows.add(s, "containment: the outer ellipsoid is a recorded set", -math.inf, tol)
    else:
        rows.equal(s, f"containment: Q_outer == P of {set_name(outer.family, int(outer.index))}",
                   Qo, mat(outer.P), tol)
        rows.equal(s, "containment: c_outer == its center", co, vec(outer.center), tol)


def offline_sets(rec: Any) -> Certificate:
    """Every recorded set's own claims and its offline certificates, re-verified."""
    name = "offline_sets"
    tol0 = check_tol(rec)
    sets = getattr(rec, "sets", {}) or {}
    all_sets = [s for f in sorted(sets) for s in sets[f]]
    if not all_sets:
        return inconclusive(name, "no sets recorded")
    by_key = {(s.family, int(s.index)): s for s in all_sets}
    polys = obstacles(getattr(rec, "world", None))
    rows = _Rows()
    for s in all_sets:
        _check_set(rec, s, rows, by_key, all_sets, polys, tol0)
    ev = pd.DataFrame(rows.rows, columns=["family", "index", "check", "slack", "tol", "ok",
                                          "equality"])
    bad = ev[~ev["ok"]]
    lmi = ev["slack"].to_numpy()[ev["check"].str.contains("LMI").to_numpy(dtype=bool)]
    values = {"min_lmi_margin": float(lmi.min()) if len(lmi) else math.nan}
    n_sets = len(all_sets)
    n_cert = sum(len(s.certificates) for s in all_sets)
    unv = f" [{'; '.join(rows.unverified[:3])}{' ...' if len(rows.unverified) > 3 else ''}]" \
        if rows.unverified else ""
    if len(bad):
        i = int(np.argmin(bad["slack"].to_numpy()))
        w = bad.iloc[i]
        first = bad.iloc[0]
        where = f"{set_name(w['family'], int(w['index']))}: {w['check']}"
        n_bad_sets = len(bad[["family", "index"]].drop_duplicates())
        return Certificate(
            name, Verdict.VIOLATED, float(w['slack']), where,
            f"{len(bad)} failed checks in {n_bad_sets} of {n_sets} sets; first "
            f"{set_name(first['family'], int(first['index']))}: {first['check']} "
            f"(slack {fmt_lo(first['slack'])})" + unv, ev, values,
        )
    ineq = ev[~ev["equality"].to_numpy(dtype=bool)]
    w = ineq.iloc[int(np.argmin(ineq["slack"].to_numpy()))] if len(ineq) else None
    margin = float(w['slack']) if w is not None else math.inf
    where = f"{set_name(w['family'], int(w['index']))}: {w['check']}" if w is not None else None
    if rows.unverified:
        return Certificate(name, Verdict.INCONCLUSIVE, margin, where,
                           f"{n_sets} sets checked, but some claims cannot be verified" + unv, ev,
                           values)
    return Certificate(
        name, Verdict.HOLDS, margin, where,
        f"{n_sets} sets and {n_cert} certificates re-verified (worst slack {fmt_lo(margin)}, "
        f"worst LMI lambda_min {fmt_num(values['min_lmi_margin'])})",
        ev, values,
    )
