"""Certificates of the SOS one-step chain (seed 000, Proposition 2 on the v-form; issue 11).

A recorded chain (``oatrace.trace._sos``: T_0, then E_1 ... E_n as `PolynomialSet`s with
their ``sos_one_step`` data) claims, for every k >= 1 and every w in
E_k = {d^T P_k d <= 1}, d = w - (xi_c, tau_c), that the successor F(w) by the set's recorded
map (Euler v-form or trim rotation, below) lies in T_{k-1}. The trim (xi_c, tau_c) is the
recorded ``centre`` and ``tau_c`` (2,) [N m]: a rest chain records no tau_c (read as 0, and
its v_c is 0); a moving chain (``oatrace offline franze2015 --moving``, the guide chains of
``--families`` and of the franze2015 run) has v_c != 0 and tau_c != 0 on its ramps. Each
claim is re-derived here from the recorded numbers alone:

- `sos_one_step`: the identity
  s (1 - Psi_{k-1}(F(w))) - (1 + d^T R d)(1 - d^T P_k d) = m(d)^T G m(d)
  is rebuilt with this module's own map F, the one the set's data names (``step_map``, a
  name recorded as character codes; none recorded: "euler", the map of every chain before
  the guide chains; any other name: inconclusive), from the recorded T, m, r, I, R:
  "euler", x+ = x + T v c, y+ = y + T v s, s+ = s + T c theta', c+ = c - T s theta',
  v+ = v + T (tau1 + tau2)/(m r), theta'+ = theta' + T R (tau1 - tau2)/(I r);
  "trim_rotation" (``oatrace.controllers.sos.guide``), phi = T theta'_c of the recorded
  centre, (s, c)+ = Rot(phi)(s, c) + T (theta' - theta'_c) Rot(phi)(c, -s),
  (x, y)+ = (x, y) + T v Rot(phi/2)(c, s), v+ and theta'+ as Euler, with
  Rot(a)(p, q) = (p cos a + q sin a, q cos a - p sin a) and cos, sin of phi, phi/2 taken
  in floats (exact mode: those floats as rationals; the identity is proven for that map) in
  `oatrace.analysis.sos.Polynomial` arithmetic (nothing of the design's assembly), then
  G is re-checked with `check_gram` (float) or `check_gram_exact` (exact); also P_k PD,
  s > 0, R PSD (so that on E_k the right side and (1 + d^T R d)(1 - d^T P d) are >= 0 and
  Psi(F) <= 1 follows) and the recorded polynomial equal to d^T P_k d, level 1;
- `sos_chain_links`: {Psi_{k-1} <= 1} lies in T_{k-1}: psi_centre is T_{k-1}'s centre and
  psi - L^T P_{k-1} L is PSD, L = [I; K_{k-1}] (xi in {Psi <= 1} puts (xi, K xi) in
  E_{k-1}, so xi is in its projection T_{k-1}); psi - Q_0 PSD for k = 1;
- `sos_limits`: |tau_c,i + d_tau_i| <= tau_max, |v_c + d_v| <= v_max and the recorded caps
  |u_i^T d| <= b on E_k: u_i^T P_k^{-1} u_i <= b^2 with the reduced bounds
  b = tau_max - |tau_c,i|, v_max - |v_c| (exact, E_k being symmetric about its centre; a
  centre with b <= 0 is violated), judged relative to b^2 with the recorded tolerance;
  u_i = e_i, or, when the data's ``caps_frame`` is "heading" (a moving set), e_i turned by
  the centre's heading atan2(s_c, c_c) ((x, y) and (c, s) rotated, as the design does;
  any other frame name: inconclusive);
- `sos_chain_complete`: every index 0..N declared by the metadata (``sos.sets``) is there
  once, and the ``end`` event closes the file.

Float or exact: `exact_mode` (``oatrace check --exact``) makes the same certificates prove
their matrices in rational arithmetic (python-flint, else `fractions`): the Gram matrix
rounded, projected exactly onto the coefficient equations and proved PSD by an exact
congruence or LDL^T; the link matrices by the exact LDL^T; the limits by the exact inverse.
In both modes a recorded Gram matrix whose coefficient residual exceeds the recorded
tolerance is violated (the evidence must match its identity). Missing or malformed
evidence is inconclusive, never holds.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import cert_tol, is_truncated
from oatrace.analysis.certificates._grid import end_times
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive
from oatrace.analysis.sos import (
    Definiteness,
    GramVerdict,
    Polynomial,
    backend,
    check_gram,
    check_gram_exact,
    ldl_psd,
)
from oatrace.trace import ONE_STEP_KIND, SOS_FAMILY, TERMINAL_KIND, PolynomialSet

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

N_STATE = 6
N_EXT = 8
IV, IT1, IT2 = 4, 6, 7

_EXACT: ContextVar[bool] = ContextVar("oatrace_sos_exact", default=False)


@contextmanager
def exact_mode(on: bool = True) -> Iterator[None]:
    """Within the block, the SOS certificates prove their matrices exactly."""
    token = _EXACT.set(on)
    try:
        yield
    finally:
        _EXACT.reset(token)


def is_exact() -> bool:
    """True inside `exact_mode`."""
    return _EXACT.get()


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class _Link:
    """One recorded set: index, message, its data (None when missing) and why."""

    k: int
    msg: PolynomialSet
    data: dict[str, Any] | None
    tol: float
    problem: str = ""


_SHAPES_STEP = {"centre": (N_STATE,), "P": (N_EXT, N_EXT), "K": (2, N_STATE),
                "psi": (N_STATE, N_STATE), "psi_centre": (N_STATE,), "s": (1,),
                "R": (N_EXT, N_EXT), "dt": (1,), "mass": (1,), "wheel_radius": (1,),
                "inertia": (1,), "arm": (1,), "tau_max": (1,), "v_max": (1,)}
_SHAPES_TERMINAL = {"centre": (N_STATE,), "Q": (N_STATE, N_STATE)}


def _family(rec: Recording) -> str:
    return str((getattr(rec, "meta", None) or {}).get("sos.family") or SOS_FAMILY)


def _read(rec: Recording) -> list[_Link] | str:
    """The chain's sets in index order, or why there is none."""
    fam = _family(rec)
    sets = (getattr(rec, "sets", None) or {}).get(fam)
    if not sets:
        return f"no SOS chain recorded (no /sets/{fam})"
    out: list[_Link] = []
    for msg in sets:
        if not isinstance(msg, PolynomialSet):
            out.append(_Link(msg.index, msg, None, math.nan,
                             "not a polynomial sublevel set"))
            continue
        kind, shapes = (TERMINAL_KIND, _SHAPES_TERMINAL) if msg.index == 0 else (
            ONE_STEP_KIND, _SHAPES_STEP)
        cds = [c for c in msg.certificates if c.kind == kind]
        if not cds:
            out.append(_Link(msg.index, msg, None, math.nan, f"no {kind} data"))
            continue
        raw = cds[0].data
        data: dict[str, Any] = {}
        problem = ""
        for key, shape in shapes.items():
            a = raw.get(key)
            if a is None:
                problem = f"{kind} data lacks {key}"
                break
            a = np.asarray(a, dtype=np.float64)
            if a.shape != shape:
                problem = f"{kind} {key} has shape {a.shape}, not {shape}"
                break
            if not np.all(np.isfinite(a)):
                problem = f"{kind} {key} is not finite"
                break
            data[key] = a
        if not problem and kind == ONE_STEP_KIND:
            tc = raw.get("tau_c")  # a moving centre's trim input; none recorded: a rest centre
            tc_a = np.zeros(2) if tc is None else np.asarray(tc, np.float64)
            if tc_a.shape != (2,) or not np.all(np.isfinite(tc_a)):
                problem = f"{kind} tau_c is not 2 finite numbers"
            data["tau_c"] = tc_a
        if not problem and kind == ONE_STEP_KIND:
            for key, default, known in (("step_map", "euler", STEP_MAPS),
                                        ("caps_frame", "axes", CAPS_FRAMES)):
                name = recorded_name(raw.get(key), default)
                if name not in known:
                    problem = (f"{kind} {key} {name!r} is not one this checker can rebuild "
                               f"({', '.join(known)})")
                    break
                data[key] = name
        caps = raw.get("caps")
        if not problem and kind == ONE_STEP_KIND:
            c = np.zeros((0, 2)) if caps is None else np.asarray(caps, np.float64).reshape(-1, 2)
            if not np.all(np.isfinite(c)) or np.any(c[:, 1] <= 0) or np.any(
                    (c[:, 0] != np.round(c[:, 0])) | (c[:, 0] < 0) | (c[:, 0] >= N_EXT)):
                problem = "caps are not rows [index of w, bound > 0]"
            data["caps"] = c
        tol = cert_tol(rec, cds[0].tolerance)
        out.append(_Link(msg.index, msg, None if problem else data, tol, problem))
    return sorted(out, key=lambda x: x.k)


STEP_MAPS = ("euler", "trim_rotation")
"""The one-step maps the identity can be rebuilt with (``step_map`` of the data)."""
CAPS_FRAMES = ("axes", "heading")
"""How the recorded caps are turned (``caps_frame``): along the axes of d, or with the
centre's heading ((x, y) and (c, s) rotated by atan2(s_c, c_c))."""


def recorded_name(raw: Any, default: str) -> str:
    """A name recorded as its character codes (floats); ``default`` when not recorded,
    '?' when the numbers are not character codes."""
    if raw is None:
        return default
    a = np.asarray(raw, dtype=np.float64).reshape(-1)
    if a.size == 0 or not np.all(np.isfinite(a)) or np.any(a != np.round(a)) or np.any(
            (a < 32) | (a > 126)):
        return "?"
    return "".join(chr(int(x)) for x in a)


# --------------------------------------------------------------------------- exact helpers


def _q(x: float, exact: bool) -> Any:
    return Fraction(float(x)) if exact else float(x)


def _qmat(A: np.ndarray) -> list[list[Fraction]]:
    return [[Fraction(float(x)) for x in row] for row in np.asarray(A, np.float64).tolist()]


def _psd_exact(A: list[list[Fraction]]) -> Definiteness:
    return ldl_psd(A).definiteness


def _inverse_quads_exact(A: list[list[Fraction]], us: Sequence[Sequence[Fraction]]
                        ) -> list[Fraction]:
    """u^T A^{-1} u for u in us, exactly (Gauss-Jordan on rationals); A PD."""
    n = len(A)
    M = [row[:] + [Fraction(int(i == j)) for j in range(n)] for i, row in enumerate(A)]
    for c in range(n):
        p = next(r for r in range(c, n) if M[r][c] != 0)
        M[c], M[p] = M[p], M[c]
        inv = 1 / M[c][c]
        M[c] = [x * inv for x in M[c]]
        for r in range(n):
            if r != c and M[r][c] != 0:
                f = M[r][c]
                M[r] = [x - f * y for x, y in zip(M[r], M[c], strict=True)]
    Ainv = [row[n:] for row in M]
    return [sum((u[i] * Ainv[i][j] * u[j] for i in range(n) for j in range(n)), Fraction(0))
            for u in us]


# --------------------------------------------------------------------------- the identity


def _const(c: Any) -> Polynomial[Any]:
    return Polynomial(N_EXT, {(0,) * N_EXT: c})


def _var(i: int, one: Any) -> Polynomial[Any]:
    e = [0] * N_EXT
    e[i] = 1
    return Polynomial(N_EXT, {tuple(e): one})


def step_polys(data: dict[str, Any], *, exact: bool) -> list[Polynomial[Any]]:
    """The set's one-step map F (6 polynomials of the 8 deviations d = w - w_c, w = (xi (6,),
    tau (2,)), w_c = (centre, tau_c)) by its recorded ``step_map`` ("euler" or
    "trim_rotation", module docstring) from the recorded T, m, r, I, R, float or exact
    coefficients. Raises ValueError on another map name (``_read`` refuses those first)."""
    one = _q(1.0, exact)
    T = _q(data["dt"][0], exact)
    m, r = _q(data["mass"][0], exact), _q(data["wheel_radius"][0], exact)
    inertia, arm = _q(data["inertia"][0], exact), _q(data["arm"][0], exact)
    kv, kw = one / (m * r), arm / (inertia * r)
    tau_c = data.get("tau_c", np.zeros(2))
    wc = [_q(c, exact) for c in data["centre"]] + [_q(t, exact) for t in tau_c]
    x, y, s, c, v, th, t1, t2 = (_var(i, one) + _const(wc[i]) for i in range(N_EXT))
    step_map = data.get("step_map", "euler")
    if step_map == "euler":
        return [x + (v * c).scale(T), y + (v * s).scale(T), s + (c * th).scale(T),
                c - (s * th).scale(T), v + (t1 + t2).scale(T * kv),
                th + (t1 - t2).scale(T * kw)]
    if step_map == "trim_rotation":
        # F_phi, phi = T theta'_c: (s, c) turned by phi exactly at the trim (module docstring)
        phi = float(data["dt"][0]) * float(data["centre"][5])
        cp, sp = _q(math.cos(phi), exact), _q(math.sin(phi), exact)
        ch, sh = _q(math.cos(0.5 * phi), exact), _q(math.sin(0.5 * phi), exact)
        dth = _var(5, one)
        return [x + (v * (c.scale(ch) - s.scale(sh))).scale(T),
                y + (v * (s.scale(ch) + c.scale(sh))).scale(T),
                s.scale(cp) + c.scale(sp) + (dth * (c.scale(cp) - s.scale(sp))).scale(T),
                c.scale(cp) - s.scale(sp) - (dth * (s.scale(cp) + c.scale(sp))).scale(T),
                v + (t1 + t2).scale(T * kv), th + (t1 - t2).scale(T * kw)]
    raise ValueError(f"unknown step map {step_map!r}")


def identity_target(data: dict[str, Any], *, exact: bool) -> Polynomial[Any]:
    """s (1 - Psi(F(w_c + d))) - (1 + d^T R d)(1 - d^T P d) in the 8 deviations d, from the
    recorded numbers (module docstring), float or exact (Fraction) coefficients; the trim
    w_c = (centre, tau_c) (tau_c = 0 when the data has none: a rest centre); F is
    :func:`step_polys`."""
    n = N_EXT
    zero, one = _q(0.0, exact), _q(1.0, exact)
    const = _const

    def var(i: int) -> Polynomial[Any]:
        return _var(i, one)

    F = step_polys(data, exact=exact)
    e = [F[a] - const(_q(data["psi_centre"][a], exact)) for a in range(N_STATE)]
    psi = data["psi"]
    quad = const(zero)
    for a in range(N_STATE):
        for b in range(N_STATE):
            if psi[a, b] != 0.0:
                quad = quad + (e[a] * e[b]).scale(_q(psi[a, b], exact))
    d = [var(i) for i in range(n)]
    P, R = data["P"], data["R"]
    vq, rq = const(zero), const(one)
    for i in range(n):
        for j in range(n):
            if P[i, j] != 0.0:
                vq = vq + (d[i] * d[j]).scale(_q(P[i, j], exact))
            if R[i, j] != 0.0:
                rq = rq + (d[i] * d[j]).scale(_q(R[i, j], exact))
    return (const(one) - quad).scale(_q(data["s"][0], exact)) - rq * (const(one) - vq)


def _shape_matches(msg: PolynomialSet, M: np.ndarray) -> str:
    """'' when the recorded polynomial is x^T M x exactly at level 1, else why not."""
    n = M.shape[0]
    if len(msg.variables) != n or msg.level != 1.0:
        return f"the recorded shape is not a quadratic in {n} deviations at level 1"
    want: dict[tuple[int, ...], float] = {}
    for i in range(n):
        for j in range(i, n):
            a = [0] * n
            a[i] += 1
            a[j] += 1
            val = float(M[i, i]) if i == j else float(M[i, j]) + float(M[j, i])
            if val != 0.0:
                want[tuple(a)] = val
    got: dict[tuple[int, ...], float] = {}
    E = np.asarray(msg.exponents)
    if E.ndim != 2 or E.shape[0] != len(msg.coefficients) or (E.size and E.shape[1] != n):
        return "the recorded polynomial's exponents and coefficients do not fit"
    for row, cf in zip(E.tolist(), np.asarray(msg.coefficients).tolist(), strict=True):
        key = tuple(int(x) for x in row)
        got[key] = got.get(key, 0.0) + float(cf)
    got = {k: v for k, v in got.items() if v != 0.0}
    if got != want:
        return "the recorded polynomial is not d^T P d of the recorded P"
    return ""


# --------------------------------------------------------------------------- certificates


def _verdict(rows: list[dict[str, Any]]) -> Verdict:
    vs = {r["verdict"] for r in rows}
    if "violated" in vs:
        return Verdict.VIOLATED
    if "inconclusive" in vs or not rows:
        return Verdict.INCONCLUSIVE
    return Verdict.HOLDS


def _finish(name: str, rows: list[dict[str, Any]], what: str, t0: float,
            tol: float | None, rational: str = "fractions") -> Certificate:
    exact = is_exact()
    mode = f"exact ({rational})" if exact else "float"
    ev = pd.DataFrame(rows)
    verdict = _verdict(rows)
    margins = [r["margin"] for r in rows if math.isfinite(r["margin"])]
    margin = min(margins) if margins else math.nan
    elapsed = time.perf_counter() - t0
    values = {"sets": float(len(rows)), "seconds": elapsed, "exact": float(exact)}
    if verdict is Verdict.HOLDS:
        reason = (f"{what} for all {len(rows)} sets ({mode}; worst margin {margin:.3g}, "
                  f"{elapsed:.2f} s)")
        where = None
    else:
        bad = next(r for r in rows if r["verdict"] == verdict.value)
        n_bad = sum(1 for r in rows if r["verdict"] == verdict.value)
        reason = (f"{n_bad} of {len(rows)} sets {verdict.value} ({mode}); first, set "
                  f"{bad['k']}: {bad['reason']}")
        where = f"set {bad['k']}"
    return Certificate(name, verdict, margin, where, reason, ev, values, tol)


def _row(k: int, verdict: str, margin: float, reason: str, **extra: Any) -> dict[str, Any]:
    return {"k": k, "verdict": verdict, "margin": float(margin), "reason": reason, **extra}


def _checkable(links: list[_Link], rows: list[dict[str, Any]],
               tols: list[float]) -> Iterator[tuple[_Link, dict[str, Any]]]:
    """The sets k >= 1 whose data could be read, with it (their tolerance appended to
    ``tols``); an unreadable one becomes an inconclusive row of ``rows``."""
    for ln in links:
        if ln.k == 0:
            continue
        if ln.data is None:
            rows.append(_row(ln.k, "inconclusive", math.nan, ln.problem))
            continue
        tols.append(ln.tol)
        yield ln, ln.data


def sos_one_step(rec: Recording) -> Certificate:
    """Every E_k's identity (Proposition 2 with the multiplier (1 + d^T R d)/s) re-proven
    from the recorded numbers (module docstring)."""
    name = "sos_one_step"
    t0 = time.perf_counter()
    links = _read(rec)
    if isinstance(links, str):
        return inconclusive(name, links)
    exact = is_exact()
    rows: list[dict[str, Any]] = []
    tols: list[float] = []
    for ln, d in _checkable(links, rows, tols):
        grams = [g for g in ln.msg.sos if g.name == "step"]
        if len(grams) != 1:
            rows.append(_row(ln.k, "inconclusive", math.nan,
                             f"{len(grams)} Gram certificates named 'step' (one expected)"))
            continue
        bad = _shape_matches(ln.msg, d["P"])
        if bad:
            rows.append(_row(ln.k, "violated", -1.0, bad))
            continue
        if not d["s"][0] > 0:
            rows.append(_row(ln.k, "violated", float(d["s"][0]),
                             f"successor scale s = {d['s'][0]:.3g} is not > 0"))
            continue
        if exact:
            p_ok = _psd_exact(_qmat(d["P"])) is Definiteness.PD
            r_ok = _psd_exact(_qmat(0.5 * (d["R"] + d["R"].T))) is not Definiteness.NOT_PSD
            r_ok = r_ok and bool(np.array_equal(d["R"], d["R"].T))
        else:
            p_ok = bool(np.linalg.eigvalsh(0.5 * (d["P"] + d["P"].T))[0] > 0)
            r_ok = bool(np.linalg.eigvalsh(0.5 * (d["R"] + d["R"].T))[0] >= -ln.tol)
        if not p_ok:
            rows.append(_row(ln.k, "violated", -1.0, "P is not positive definite"))
            continue
        if not r_ok:
            rows.append(_row(ln.k, "violated", -1.0, "the multiplier shape R is not PSD"))
            continue
        g = grams[0]
        try:
            target = identity_target(d, exact=exact)
        except (ValueError, ZeroDivisionError, OverflowError) as e:
            rows.append(_row(ln.k, "inconclusive", math.nan, f"identity not rebuilt: {e}"))
            continue
        if exact:
            r = check_gram_exact(target, g.basis, g.gram)
            verdict = r.verdict.value
            reason = r.reason
            if r.verdict is GramVerdict.HOLDS and not r.max_residual <= ln.tol:
                verdict = "violated"
                reason = (f"the recorded Gram matrix misses its identity by "
                          f"{r.max_residual:.3g} > tol {ln.tol:.3g} (the projection would "
                          "prove another matrix)")
        else:
            r = check_gram(target, g.basis, g.gram, ln.tol)
            verdict, reason = r.verdict.value, r.reason
        rows.append(_row(ln.k, verdict, r.margin, reason, status=r.status.value,
                         max_residual=r.max_residual, lambda_min=r.lambda_min,
                         n_basis=r.n_basis))
    tol = max(tols) if tols else None
    return _finish(name, rows, "s (1 - Psi_{k-1}(F(w))) - (1 + d^T R d)(1 - d^T P_k d) is "
                   "SOS (Gram PSD, residual within tol), P_k PD, s > 0, R PSD", t0, tol,
                   backend().name)


def sos_chain_links(rec: Recording) -> Certificate:
    """{Psi_{k-1} <= 1} in T_{k-1} for every k >= 1 (module docstring)."""
    name = "sos_chain_links"
    t0 = time.perf_counter()
    links = _read(rec)
    if isinstance(links, str):
        return inconclusive(name, links)
    exact = is_exact()
    by_k = {ln.k: ln for ln in links}
    rows: list[dict[str, Any]] = []
    tols: list[float] = []
    for ln in links:
        if ln.k == 0:
            continue
        prev = by_k.get(ln.k - 1)
        if ln.data is None or prev is None or prev.data is None:
            why = ln.problem if ln.data is None else (
                f"set {ln.k - 1} is missing" if prev is None else
                f"set {ln.k - 1}: {prev.problem}")
            rows.append(_row(ln.k, "inconclusive", math.nan, why))
            continue
        tols.append(ln.tol)
        d, p = ln.data, prev.data
        if not np.array_equal(d["psi_centre"], p["centre"]):
            rows.append(_row(ln.k, "violated", -1.0, f"Psi_{ln.k - 1} is centred elsewhere "
                             f"than T_{ln.k - 1}"))
            continue
        if ln.k == 1:
            Q0 = p["Q"]
            bad = _shape_matches(prev.msg, Q0)
            if bad:
                rows.append(_row(ln.k, "violated", -1.0, f"T_0: {bad.replace('P', 'Q_0')}"))
                continue
            if exact:
                M = _qmat(Q0)
            else:
                Mf = Q0
        else:
            K, P = p["K"], p["P"]
            L = np.vstack([np.eye(N_STATE), K])
            if exact:
                Lq, Pq = _qmat(L), _qmat(P)
                PL = [[sum((Pq[a][b] * Lq[b][j] for b in range(N_EXT)), Fraction(0))
                       for j in range(N_STATE)] for a in range(N_EXT)]
                M = [[sum((Lq[a][i] * PL[a][j] for a in range(N_EXT)), Fraction(0))
                      for j in range(N_STATE)] for i in range(N_STATE)]
            else:
                Mf = L.T @ P @ L
        if exact:
            psi = _qmat(d["psi"])
            D = [[psi[i][j] - M[i][j] for j in range(N_STATE)] for i in range(N_STATE)]
            sym = all(D[i][j] == D[j][i] for i in range(N_STATE) for j in range(i))
            res = ldl_psd(D)
            lam = float(np.linalg.eigvalsh(np.array([[float(x) for x in r] for r in D]))[0])
            if sym and res.definiteness is not Definiteness.NOT_PSD:
                rows.append(_row(ln.k, "holds", lam, f"psi - L^T P L proved "
                                 f"{res.definiteness.value} (exact LDL^T)"))
            else:
                why = "not symmetric" if not sym else "not PSD (exact LDL^T witness)"
                rows.append(_row(ln.k, "violated", min(lam, -0.0), f"psi - L^T P L is {why}"))
        else:
            Df = d["psi"] - Mf
            lam = float(np.linalg.eigvalsh(0.5 * (Df + Df.T))[0])
            ok = lam >= -ln.tol
            rows.append(_row(ln.k, "holds" if ok else "violated", lam,
                             f"lambda_min(psi - L^T P L) = {lam:.3g}"
                             + ("" if ok else f" < -tol {ln.tol:.3g}")))
    tol = max(tols) if tols else None
    return _finish(name, rows, "{Psi_{k-1} <= 1} lies in T_{k-1} (psi - L^T P_{k-1} L PSD, "
                   "L = [I; K_{k-1}])", t0, tol)


def _cap_direction(i: int, d: dict[str, Any]) -> np.ndarray:
    """The unit vector u (8,) of a limit on index i of d: e_i, or with ``caps_frame``
    "heading" e_i turned by the centre's heading h = atan2(s_c, c_c) ((x, y) and (c, s)
    rotated, as the moving design turns its caps). The trim limits (tau, v) are never
    turned (the rotation leaves those indices alone)."""
    u = np.zeros(N_EXT)
    u[i] = 1.0
    if d.get("caps_frame", "axes") != "heading":
        return u
    h = math.atan2(float(d["centre"][2]), float(d["centre"][3]))
    ch, sh = math.cos(h), math.sin(h)
    r = u.copy()
    r[0], r[1] = ch * u[0] - sh * u[1], sh * u[0] + ch * u[1]
    r[3], r[2] = ch * u[3] - sh * u[2], sh * u[3] + ch * u[2]
    return r


def sos_limits(rec: Recording) -> Certificate:
    """|tau_c,i + d_tau_i| <= tau_max, |v_c + d_v| <= v_max and the recorded caps |d_i| <= b
    on every E_k (module docstring); the margin is the worst 1 - (P^{-1})_ii / b^2, b the
    bound less the centre's |tau_c,i| or |v_c|."""
    name = "sos_limits"
    t0 = time.perf_counter()
    links = _read(rec)
    if isinstance(links, str):
        return inconclusive(name, links)
    exact = is_exact()
    rows: list[dict[str, Any]] = []
    tols: list[float] = []
    for ln, d in _checkable(links, rows, tols):
        tau_max, v_max = float(d["tau_max"][0]), float(d["v_max"][0])
        if not (tau_max > 0 and v_max > 0 and np.all(d["caps"][:, 1] > 0)):
            rows.append(_row(ln.k, "inconclusive", math.nan, "a limit is not > 0"))
            continue
        # about the trim w_c: |w_c,i + d_i| <= lim on the centred E_k iff |d_i| <= lim - |w_c,i|
        trim = [(IT1, tau_max, float(d["tau_c"][0]), "tau1"),
                (IT2, tau_max, float(d["tau_c"][1]), "tau2"),
                (IV, v_max, float(d["centre"][IV]), "v")]
        room: list[Any] = [_q(lim, exact) - abs(_q(c, exact)) for _, lim, c, _ in trim]
        out = [lab for (_, _, _, lab), b in zip(trim, room, strict=True) if not b > 0]
        if out:
            rows.append(_row(ln.k, "violated", -1.0, f"the centre itself is at or beyond the "
                             f"{out[0]} limit (|{out[0]}_c| >= its bound)"))
            continue
        limits = [(i, float(b), lab) for (i, _, _, lab), b in zip(trim, room, strict=True)]
        limits += [(int(i), float(b), f"cap d{int(i)}") for i, b in d["caps"]]
        bounds: list[Any] = list(room) + [_q(b, exact) for _, b in d["caps"]]
        P = 0.5 * (d["P"] + d["P"].T)
        if np.linalg.eigvalsh(P)[0] <= 0:
            rows.append(_row(ln.k, "violated", -1.0, "P is not positive definite"))
            continue
        us = [_cap_direction(i, d) for i, _, _ in limits]
        if exact:
            Pq = _qmat(d["P"])
            if ldl_psd(Pq).definiteness is not Definiteness.PD:
                rows.append(_row(ln.k, "violated", -1.0, "P is not positive definite (exact)"))
                continue
            h = _inverse_quads_exact(Pq, [[Fraction(float(x)) for x in u] for u in us])
            slack = [float(1 - hi / Fraction(b) ** 2) for hi, b in zip(h, bounds, strict=True)]
        else:
            W = np.linalg.inv(P)
            slack = [1.0 - float(u @ W @ u) / float(b) ** 2 for u, b in
                     zip(us, bounds, strict=True)]
        j = int(np.argmin(slack))
        ok = slack[j] >= -ln.tol
        lab = limits[j][2]
        moved = j < len(trim) and trim[j][2] != 0.0
        about = f" (the bound less the centre's |{lab}_c|)" if moved else ""
        rows.append(_row(ln.k, "holds" if ok else "violated", slack[j],
                         f"tightest {lab}: max |{lab}| on E_k = "
                         f"{limits[j][1] * math.sqrt(max(1 - slack[j], 0.0)):.4g} against "
                         f"{limits[j][1]:.4g}{about}" + ("" if ok else " (beyond tol)")))
    tol = max(tols) if tols else None
    return _finish(name, rows, "|tau_i| <= tau_max, |v| <= v_max (about each trim) and the "
                   "range caps hold on E_k", t0, tol)


def sos_chain_complete(rec: Recording) -> Certificate:
    """Every declared set 0..N of the chain is recorded once and an end event closes the
    file; missing sets of a cut file are inconclusive, of a whole one violated."""
    name = "sos_chain_complete"
    meta = getattr(rec, "meta", None) or {}
    try:
        n = int(meta["sos.sets"])
    except (KeyError, TypeError, ValueError):
        return inconclusive(name, "the metadata declares no set count (sos.sets)")
    fam = _family(rec)
    sets = (getattr(rec, "sets", None) or {}).get(fam, ())
    idx = [s.index for s in sets]
    missing = sorted(set(range(n + 1)) - set(idx))
    extra = sorted({i for i in idx if not 0 <= i <= n} | {i for i in idx if idx.count(i) > 1})
    ended = len(end_times(rec)) == 1
    if not missing and not extra and ended:
        return Certificate(name, Verdict.HOLDS, 0.0, None,
                           f"sets 0..{n} of /sets/{fam} each recorded once, end event present",
                           None, {"sets": float(n + 1)})
    what = []
    if missing:
        what.append(f"{len(missing)} set(s) missing (first {missing[0]})")
    if extra:
        what.append(f"unexpected or repeated index(es) {extra[:5]}")
    if not ended:
        what.append("no single end event")
    if is_truncated(rec):
        return inconclusive(name, "the file is cut short: " + "; ".join(what) + " (the sets "
                            "that are whole are checked by the other certificates)",
                            sets=float(len(idx)))
    return Certificate(name, Verdict.VIOLATED, -float(len(missing) + len(extra)), None,
                       "; ".join(what), None, {"sets": float(len(idx))})


# --------------------------------------------------------------------------- several families
# An artefact of several families (``oatrace offline franze2015 --families``) names them in
# ``sos.families`` (comma-separated) with ``sos.sets.<name>`` each; every certificate above
# then runs once per family on a view of the recording whose ``sos.family`` / ``sos.sets``
# are that family's, and the verdicts combine (any violated: violated; else any
# inconclusive: inconclusive). A recording without ``sos.families`` is checked as before.


class _FamilyView:
    """The recording with its metadata replaced (everything else delegated)."""

    def __init__(self, rec: Any, meta: dict[str, str]) -> None:
        self._rec, self.meta = rec, meta

    def __getattr__(self, name: str) -> Any:
        return getattr(self._rec, name)


def _combine(name: str, certs: list[tuple[str, Certificate]]) -> Certificate:
    order = (Verdict.VIOLATED, Verdict.INCONCLUSIVE)
    bad = next((v for v in order if any(c.verdict is v for _, c in certs)), None)
    finite = [(c.margin, n, c) for n, c in certs if math.isfinite(c.margin)]
    margin = min(m for m, _, _ in finite) if finite else math.nan
    if bad is None:
        verdict = Verdict.HOLDS
        n_w, worst = (min(finite, key=lambda x: x[0])[1:] if finite else certs[0])
        reason = (f"all {len(certs)} families hold ({', '.join(n for n, _ in certs)}); "
                  f"worst, {n_w}: {worst.reason}")
    else:
        verdict = bad
        n_w, worst = next((n, c) for n, c in certs if c.verdict is bad)
        k = sum(c.verdict is bad for _, c in certs)
        reason = f"{k} of {len(certs)} families {bad.value}; first, {n_w}: {worst.reason}"
    where = f"{n_w}: {worst.where}" if worst.where else n_w
    frames = [c.evidence.assign(family=n) for n, c in certs if c.evidence is not None]
    values: dict[str, float] = {}
    for _, c in certs:
        for key, v in c.values.items():
            values[key] = values.get(key, 0.0) + v if key in ("sets", "seconds") else \
                values.get(key, v)
    tols = [c.tol for _, c in certs if c.tol is not None]
    return Certificate(name, verdict, margin, where, reason,
                       pd.concat(frames, ignore_index=True) if frames else None, values,
                       max(tols) if tols else None)


def _per_family(fn: Any) -> Any:
    """``fn`` run once per family of a several-family artefact (section comment)."""
    import functools

    @functools.wraps(fn)
    def run(rec: Recording) -> Certificate:
        meta = getattr(rec, "meta", None) or {}
        names = [n for n in str(meta.get("sos.families", "")).split(",") if n]
        if not names:
            return fn(rec)  # type: ignore[no-any-return]
        certs = [(n, fn(_FamilyView(rec, {**meta, "sos.family": n,
                                          "sos.sets": meta.get(f"sos.sets.{n}", "")})))
                 for n in names]
        return _combine(fn.__name__, certs)

    return run


sos_one_step = _per_family(sos_one_step)
sos_chain_links = _per_family(sos_chain_links)
sos_limits = _per_family(sos_limits)
sos_chain_complete = _per_family(sos_chain_complete)

SOS_CHAIN_CERTIFICATES = (sos_chain_complete, sos_one_step, sos_chain_links, sos_limits)
"""The certificates of a recorded SOS chain, in display order."""

__all__ = [
    "SOS_CHAIN_CERTIFICATES",
    "exact_mode",
    "identity_target",
    "is_exact",
    "sos_chain_complete",
    "sos_chain_links",
    "sos_limits",
    "sos_one_step",
    "step_polys",
]
