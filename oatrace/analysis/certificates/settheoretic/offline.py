"""Offline set certificates of the set-theoretic controller (seed 000 §4), re-verified.

`offline_sets`: each set's own claims (P, W, half-spaces, input range, obstacle
separation) and its certificates ``rpi``, ``one_step``, ``containment`` re-verified: LMIs
by their exact smallest eigenvalue at the recorded multiplier, and every certificate tied
to the set, the recorded model and the neighbouring sets it names.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import (
    Polygon,
    cert_tol,
    check_tol,
    ellipsoid_sets,
    fmt_lo,
    fmt_num,
    lam_min,
    linear_dynamics,
    mat,
    model_for_dim,
    model_radius,
    obstacles,
    scalar,
    set_name,
    vec,
)
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive
from oatrace.core import FloatArray

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording
    from oatrace.trace import EllipsoidSet, ModelInfo, World

__all__ = ["offline_sets"]

_ByKey = dict[tuple[str, int], "EllipsoidSet"]
"""(family, index) -> the recorded set."""
_Data = dict[str, FloatArray]
"""The recorded data of one offline certificate."""

class _Rows:
    """Accumulates (set, check, slack, tol) rows; a row holds when slack >= -tol."""

    def __init__(self) -> None:
        self.rows: list[tuple[str, int, str, float, float, bool, bool]] = []
        self.unverified: list[str] = []

    def add(self, s: EllipsoidSet, check: str, slack: float, tol: float, strict: bool = False,
            equality: bool = False) -> None:
        slack = float(slack) if slack == slack else -math.inf  # NaN -> -inf
        ok = slack > 0 if strict else slack >= -tol
        self.rows.append((s.family, int(s.index), check, slack, tol, ok, equality))

    def equal(self, s: EllipsoidSet, check: str, a: Any, b: Any, tol: float) -> None:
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


def _check_set(rec: Recording, s: EllipsoidSet, rows: _Rows, by_key: _ByKey,
               all_sets: list[EllipsoidSet], polys: list[Polygon], tol0: float) -> None:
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
        _check_obstacles(s, hs, labels, n, model, world, polys, rows, tol0)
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


def _check_model_rows(s: EllipsoidSet, c: FloatArray, Ps: FloatArray, model: ModelInfo,
                      world: World | None, rows: _Rows, tol: float) -> None:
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


def _check_input_range(s: EllipsoidSet, ueq: FloatArray, W: FloatArray | None,
                       K: FloatArray | None, Ps: FloatArray, model: ModelInfo, rows: _Rows,
                       tol: float) -> None:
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


def _check_obstacles(s: EllipsoidSet, hs: FloatArray | None, labels: list[str], n: int,
                     model: ModelInfo | None, world: World, polys: list[Polygon],
                     rows: _Rows, tol: float) -> None:
    r = model_radius(model, world)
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


def _cert_rpi(s: EllipsoidSet, d: _Data, c: FloatArray, Ps: FloatArray, K: FloatArray | None,
              ueq: FloatArray, model: ModelInfo | None, rows: _Rows, tol: float) -> None:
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


def _tie_model(s: EllipsoidSet, kind: str, A: FloatArray, B: FloatArray, G: FloatArray,
               c: FloatArray, ueq: FloatArray, model: ModelInfo | None, rows: _Rows,
               tol: float) -> None:
    """The certificate's A, B, G are the recorded model's; c is an equilibrium."""
    ld = linear_dynamics(model)
    if ld is None:
        rows.unverified.append(f"{set_name(s.family, int(s.index))}: {kind} not tied to a "
                               "linear model (none recorded)")
        return
    Am, Bm = mat(ld.A), mat(ld.B)
    rows.equal(s, f"{kind}: A == model A", A, Am, tol)
    rows.equal(s, f"{kind}: B == model B", B, Bm, tol)
    Gw = mat(ld.G_w) if ld.G_w is not None else np.zeros((A.shape[0], 0))
    if Gw.shape[0] == G.shape[0]:
        rows.add(s, f"{kind}: G covers the model disturbance G_w ||w|| <= {ld.w_bound:g}",
                 _psd_cover(G, Gw, float(ld.w_bound)), tol)
    else:
        rows.add(s, f"{kind}: G shape matches G_w", -math.inf, tol)
    if Bm.shape[1] == ueq.size:
        res = Am @ c + Bm @ ueq - c
        rows.add(s, f"{kind}: A c + B u_eq == c (equilibrium)",
                 -float(np.max(np.abs(res))) / max(1.0, float(np.max(np.abs(c)))), tol,
                 equality=True)


def _cert_one_step(s: EllipsoidSet, d: _Data, c: FloatArray, ueq: FloatArray,
                   W: FloatArray | None, model: ModelInfo | None, by_key: _ByKey, rows: _Rows,
                   tol: float) -> None:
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


def _cert_containment(s: EllipsoidSet, d: _Data, c: FloatArray, Ps: FloatArray,
                      by_key: _ByKey, all_sets: list[EllipsoidSet], rows: _Rows,
                      tol: float) -> None:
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


def offline_sets(rec: Recording) -> Certificate:
    """Every recorded ellipsoid's own claims and its offline certificates, re-verified.

    A recorded set of another kind (polytope, polynomial) is not checked: it makes the
    verdict INCONCLUSIVE (never HOLDS), and the message names it.
    """
    name = "offline_sets"
    tol0 = check_tol(rec)
    sel = ellipsoid_sets(rec)
    all_sets = [s for f in sel.by_family for s in sel.by_family[f]]
    if not all_sets:
        return inconclusive(name, f"no ellipsoid sets; {sel.note()}" if sel.unchecked
                            else "no sets recorded")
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
    unchecked = f"; {sel.note()}" if sel.unchecked else ""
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
            f"(slack {fmt_lo(first['slack'])})" + unv + unchecked, ev, values,
        )
    ineq = ev[~ev["equality"].to_numpy(dtype=bool)]
    w = ineq.iloc[int(np.argmin(ineq["slack"].to_numpy()))] if len(ineq) else None
    margin = float(w['slack']) if w is not None else math.inf
    worst = f"{set_name(w['family'], int(w['index']))}: {w['check']}" if w is not None else None
    if rows.unverified:
        return Certificate(name, Verdict.INCONCLUSIVE, margin, worst,
                           f"{n_sets} sets checked, but some claims cannot be verified" + unv
                           + unchecked, ev, values)
    if sel.unchecked:
        return Certificate(name, Verdict.INCONCLUSIVE, margin, worst,
                           f"{n_sets} sets checked, but {sel.note()}", ev, values)
    return Certificate(
        name, Verdict.HOLDS, margin, worst,
        f"{n_sets} sets and {n_cert} certificates re-verified (worst slack {fmt_lo(margin)}, "
        f"worst LMI lambda_min {fmt_num(values['min_lmi_margin'])})",
        ev, values,
    )
