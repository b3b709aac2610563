"""Re-check one SOS certificate ``target(x) = m(x)^T G m(x), G >= 0`` from recorded numbers.

Two modes on the same inputs (target polynomial, basis exponents, Gram matrix):

- `check_gram` (float): the largest coefficient residual of ``target - m^T G m`` and the
  smallest eigenvalue of ``(G + G^T) / 2``, judged with a tolerance;
- `check_gram_exact`: the data rationalised exactly, ``G`` projected exactly onto the
  coefficient equations, and ``G'`` proved PD / PSD (or refuted with a witness) exactly:
  an exact congruence or float-guided witness when they succeed, the exact LDL^T
  otherwise.

The verdict is a `GramVerdict` (same values as the checker's ``Verdict``; this module does
not import the certificates it serves, the family maps it) and `GramStatus` says why.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import Enum
from fractions import Fraction
from typing import Literal

import numpy as np
import numpy.typing as npt

from oatrace.analysis.sos._ldl import (
    Definiteness,
    ldl_pd_flint,
    ldl_psd,
    pd_by_congruence,
    quadratic_form,
)
from oatrace.analysis.sos._poly import (
    FloatArray,
    IntArray,
    Monomial,
    Polynomial,
    gram_form,
    products,
    reach,
)
from oatrace.analysis.sos._rational import Rat, backend, to_fraction


class GramVerdict(Enum):
    """Does the recorded Gram matrix prove its identity? (values of ``Verdict``)."""

    HOLDS = "holds"
    VIOLATED = "violated"
    INCONCLUSIVE = "inconclusive"


class GramStatus(Enum):
    """Why: the outcome of one Gram check."""

    PD = "proved positive definite"  # float: residual and eigenvalue margins clear
    PSD = "proved positive semidefinite"  # exact only: zero pivots with zero columns
    NOT_PSD = "not positive semidefinite"  # a witness v, v^T G v < 0 exactly
    RESIDUAL = "coefficient residual above tolerance"  # float only
    UNREACHABLE = "coefficient equations unsatisfiable"  # a target monomial no b_i + b_j reaches
    NEAR_SINGULAR = "smallest eigenvalue within tolerance of 0"  # float cannot decide
    NONFINITE = "nan or inf in the data"
    MALFORMED = "shapes or exponents do not fit together"


_VERDICT = {
    GramStatus.PD: GramVerdict.HOLDS,
    GramStatus.PSD: GramVerdict.HOLDS,
    GramStatus.NOT_PSD: GramVerdict.VIOLATED,
    GramStatus.RESIDUAL: GramVerdict.VIOLATED,
    GramStatus.UNREACHABLE: GramVerdict.VIOLATED,
    GramStatus.NEAR_SINGULAR: GramVerdict.INCONCLUSIVE,
    GramStatus.NONFINITE: GramVerdict.INCONCLUSIVE,
    GramStatus.MALFORMED: GramVerdict.INCONCLUSIVE,
}


@dataclass(frozen=True)
class GramCheck:
    """The outcome of one Gram check.

    status: why (the verdict follows from it). reason: one line.
    margin: the worst slack, < 0 when violated. Float mode:
    ``lambda_min - n_basis * max_residual`` (a lower bound on the smallest eigenvalue of
    the exactly matching Gram matrix ``G + R``, ``R`` the residual spread over its entries,
    ``||R||_2 <= n_basis * max_residual``), or ``tol - max_residual`` when the residual
    fails. Exact mode: the smallest pivot (PD by LDL^T) or the lower bound on
    ``lambda_min(G')`` (PD by congruence), 0 (PSD), the Rayleigh quotient
    ``v^T G' v / v^T v`` of the witness (NOT_PSD), ``-max |c_a|`` over unreachable target
    monomials (UNREACHABLE). nan when nothing could be computed.
    max_residual: ``max_a |target_a - (m^T G m)_a|`` of the recorded (symmetrised) G.
    lambda_min: smallest eigenvalue of ``(G + G^T) / 2`` (float mode; nan in exact mode).
    tol: the tolerance of the float mode (None in exact mode).
    exact: which mode. backend: ``"float"``, ``"flint"`` or ``"fractions"``.
    pivots: exact mode, the LDL^T pivots of ``G'`` computed before stopping.
    projection: exact mode, ``max_ij |G'_ij - G_ij|`` as a float (what rounding moved).
    witness, witness_value: NOT_PSD only, ``v`` and ``v^T G v`` exactly (float mode: the
    eigenvector of ``lambda_min`` read as exact rationals, against the recorded ``G``;
    exact mode: against the projected ``G'``).
    unreachable: target monomials (with a nonzero coefficient) that no ``b_i + b_j`` reaches.
    """

    status: GramStatus
    reason: str
    margin: float
    max_residual: float
    lambda_min: float
    n_basis: int
    exact: bool
    backend: str
    tol: float | None = None
    pivots: tuple[Fraction, ...] = ()
    projection: float = math.nan
    witness: tuple[Fraction, ...] | None = None
    witness_value: Fraction | None = None
    unreachable: tuple[Monomial, ...] = ()

    @property
    def verdict(self) -> GramVerdict:
        return _VERDICT[self.status]

    @property
    def holds(self) -> bool:
        return self.verdict is GramVerdict.HOLDS


@dataclass(frozen=True)
class _Data:
    basis: IntArray
    gram: FloatArray


def _validate(target: Polynomial[float] | Polynomial[Fraction], basis: npt.ArrayLike,
              gram: npt.ArrayLike) -> _Data | str:
    """The inputs as arrays, or the one-line reason they do not fit together."""
    try:
        B = np.asarray(basis)
        G = np.asarray(gram, dtype=np.float64)
    except (TypeError, ValueError) as e:
        return f"basis or gram is not numeric: {e}"
    if B.ndim != 2 or B.shape[0] == 0:
        return f"basis must be (n_basis >= 1, n_vars), got shape {B.shape}"
    if B.shape[1] != target.n_vars:
        return f"basis has {B.shape[1]} variables, the target {target.n_vars}"
    if not np.issubdtype(B.dtype, np.number) or not np.all(np.isfinite(B)):
        return "basis exponents must be finite integers"
    if np.any(B != np.round(B)) or np.any(B < 0):
        return "basis exponents must be integers >= 0"
    if G.shape != (B.shape[0], B.shape[0]):
        return f"gram {G.shape} does not match a basis of {B.shape[0]} monomials"
    return _Data(B.astype(np.int64), G)


def _nonfinite(target: Polynomial[float] | Polynomial[Fraction], G: FloatArray) -> str | None:
    bad_t = sum(1 for _, c in target if isinstance(c, float) and not math.isfinite(c))
    bad_g = int(np.count_nonzero(~np.isfinite(G)))
    if bad_t or bad_g:
        return (f"{bad_t} target coefficient(s) and {bad_g} Gram entr(y/ies) are nan or inf: "
                "the certificate cannot be checked")
    return None


def _fail(status: GramStatus, reason: str, n: int, *, exact: bool, name: str,
          tol: float | None) -> GramCheck:
    return GramCheck(status, reason, math.nan, math.nan, math.nan, n, exact, name, tol)


def check_gram(target: Polynomial[float], basis: npt.ArrayLike, gram: npt.ArrayLike,
               tol: float) -> GramCheck:
    """Float re-check of ``target(x) = m(x)^T G m(x)`` with ``G`` PSD.

    target: the polynomial the certificate claims SOS. basis: (n_basis, n_vars) exponents
    of ``m(x)``. gram: ``G`` (n_basis, n_basis); only ``(G + G^T) / 2`` matters. tol: the
    absolute tolerance of the coefficient residuals and of the eigenvalue (> 0 finite).

    Verdict, in this order: inconclusive on malformed or non-finite data; violated when a
    target monomial with ``|c_a| > tol`` lies outside the basis' reach ``{b_i + b_j}``, when
    the largest residual exceeds ``tol``, or when ``lambda_min < -tol`` (with the
    eigenvector as a witness, ``v^T G v < 0`` re-verified in exact rationals); holds when
    ``lambda_min - n_basis * max_residual > tol`` (then ``G + R``, with the residual ``R``
    spread over the Gram entries as the exact mode does, is PD and matches ``target``
    exactly, up to the rounding of the eigenvalue); inconclusive otherwise (near singular:
    the exact mode may decide).
    """
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be finite and > 0, got {tol}")
    data = _validate(target, basis, gram)
    n = int(np.asarray(basis).shape[0]) if np.ndim(basis) == 2 else 0
    if isinstance(data, str):
        return _fail(GramStatus.MALFORMED, data, n, exact=False, name="float", tol=tol)
    bad = _nonfinite(target, data.gram)
    if bad is not None:
        return _fail(GramStatus.NONFINITE, bad, n, exact=False, name="float", tol=tol)
    target = Polynomial(target.n_vars, {a: float(c) for a, c in target})
    Gs = 0.5 * (data.gram + data.gram.T)
    eig, V = np.linalg.eigh(Gs)
    lam = float(eig[0])
    max_res = max((abs(c) for _, c in target - gram_form(data.basis, Gs)), default=0.0)
    reachable = reach(data.basis)
    outside = tuple(sorted(a for a, c in target if a not in reachable and abs(c) > tol))
    base = GramCheck(GramStatus.PD, "", math.nan, max_res, lam, n, False, "float", tol)
    if outside:
        worst = max(abs(target.terms[a]) for a in outside)
        return replace(
            base, status=GramStatus.UNREACHABLE, margin=tol - max_res, unreachable=outside,
            reason=f"{len(outside)} target monomial(s) outside the basis' reach, e.g. "
            f"x^{outside[0]} (largest |c| {worst:.3g} > tol {tol:.3g}): no Gram matrix on "
            "this basis matches the target")
    if max_res > tol:
        return replace(
            base, status=GramStatus.RESIDUAL, margin=tol - max_res,
            reason=f"largest coefficient residual {max_res:.3g} > tol {tol:.3g}")
    margin = lam - n * max_res
    if lam < -tol:
        v = tuple(Fraction(float(x)) for x in V[:, 0])
        value = _exact_form(data.gram, v)
        if value < 0:  # else (rounding of v): near singular, below
            return replace(
                base, status=GramStatus.NOT_PSD, margin=margin, witness=v, witness_value=value,
                reason=f"smallest eigenvalue {lam:.3g} < -tol {tol:.3g}; its eigenvector v "
                f"gives v^T G v = {float(value):.3g} < 0 exactly")
    if margin > tol:
        return replace(
            base, status=GramStatus.PD, margin=margin,
            reason=f"residual {max_res:.3g} <= tol and lambda_min {lam:.3g} > tol + {n} * "
            "residual")
    return replace(
        base, status=GramStatus.NEAR_SINGULAR, margin=margin,
        reason=f"lambda_min {lam:.3g} within tol {tol:.3g} (+ {n} * residual {max_res:.3g}) "
        "of 0: float cannot decide, the exact mode may")


def _project(p: dict[Monomial, Rat], pairs: dict[Monomial, list[tuple[int, int]]],
             Gs: list[list[Rat]]) -> tuple[list[list[Rat]], float, float]:
    """``G'_ij = G_s,ij + (p_a - s_a) / n_a`` (step 2 of `check_gram_exact`), with the
    largest residual ``max_a |p_a - s_a|`` and the largest change, as floats."""
    Gp = [row[:] for row in Gs]
    max_res = moved = 0.0
    for a, ij in pairs.items():
        r = p.get(a, 0) - sum(Gs[i][j] for i, j in ij)
        if r != 0:
            step = r / len(ij)
            max_res = max(max_res, abs(float(to_fraction(r))))
            moved = max(moved, abs(float(to_fraction(step))))
            for i, j in ij:
                Gp[i][j] = Gs[i][j] + step
    return Gp, max_res, moved


def _float_witness(Gp: list[list[Rat]], exact: Callable[[float], Rat],
                   ) -> tuple[tuple[Fraction, ...], Fraction] | None:
    """``(v, v^T G' v)`` when the float eigenvector of the smallest eigenvalue of
    ``float(G')``, read as exact rationals, has ``v^T G' v < 0`` exactly; else None."""
    eig, V = np.linalg.eigh(np.array([[float(x) for x in row] for row in Gp]))
    if not eig[0] < 0:
        return None
    v = [exact(float(x)) for x in V[:, 0]]
    value = quadratic_form(Gp, v)
    if not value < 0:
        return None
    return tuple(to_fraction(x) for x in v), to_fraction(value)


def project_gram(target: Polynomial[float] | Polynomial[Fraction], basis: npt.ArrayLike,
                 gram: npt.ArrayLike) -> list[list[Fraction]]:
    """The exact projection ``G'`` of `check_gram_exact` (rows of Fractions), to inspect.

    target, basis, gram as in `check_gram_exact`; target monomials outside the basis'
    reach are ignored here (they make the equations unsatisfiable). Raises ValueError on
    malformed or non-finite data.
    """
    data = _validate(target, basis, gram)
    if isinstance(data, str):
        raise ValueError(data)
    bad = _nonfinite(target, data.gram)
    if bad is not None:
        raise ValueError(bad)
    R = backend("fractions")
    n = data.gram.shape[0]
    Gq = [[Fraction(x) for x in row] for row in data.gram.tolist()]
    Gs = [[(Gq[i][j] + Gq[j][i]) / 2 for j in range(n)] for i in range(n)]
    Gp, _, _ = _project({a: R.exact(c) for a, c in target}, products(data.basis), Gs)
    return Gp


def _exact_form(G: FloatArray, v: tuple[Fraction, ...]) -> Fraction:
    """``v^T G v`` with the float entries of ``G`` read as exact rationals."""
    rows = [[Fraction(x) for x in row] for row in G.tolist()]
    return Fraction(quadratic_form(rows, list(v)))


def check_gram_exact(target: Polynomial[float] | Polynomial[Fraction], basis: npt.ArrayLike,
                     gram: npt.ArrayLike, *, rational: str | None = None,
                     method: Literal["auto", "ldl"] = "auto") -> GramCheck:
    """Exact re-check: prove ``target = m^T G' m`` with ``G'`` PSD, in rational arithmetic.

    target: float coefficients are read as the rationals they are (a float is a dyadic
    rational p / 2^k, converted without rounding); a `fractions.Fraction` target (e.g.
    recomputed exactly from recorded floats by the family) is used as is. basis:
    (n_basis, n_vars) exponents. gram: (n_basis, n_basis) floats, read exactly, then
    symmetrised exactly, ``G_s = (G + G^T) / 2``. rational: ``"flint"`` (python-flint),
    ``"fractions"``, or None (flint when installed). method: ``"auto"`` first lets floats
    guide two exact shortcuts: a witness from the eigenvector of ``float(G')``'s smallest
    eigenvalue, ``v^T G' v < 0`` verified exactly, or the congruence proof of PD
    (`pd_by_congruence`: no pivots reported, the margin is its rigorous lower bound on
    ``lambda_min(G')``); ``"ldl"`` always runs the LDL^T (its pivots reported).

    1. Coefficient equations: for each monomial ``a`` of ``{b_i + b_j}``,
       ``sum_{(i,j): b_i + b_j = a} G_ij = p_a`` (``p_a = 0`` when ``a`` is not in the
       target). A target monomial with ``p_a != 0`` outside that set: unsatisfiable
       (violated).
    2. Projection onto them (Frobenius-orthogonal, closed form because each entry is in
       exactly one equation): ``G'_ij = G_s,ij + (p_a - s_a) / n_a``, with ``s_a`` the
       current sum and ``n_a`` the number of ordered pairs of ``a``. ``G'`` is symmetric
       and matches the target exactly.
    3. PD / PSD of ``G'``: with ``method="auto"``, the float-guided witness (not PSD) or
       `pd_by_congruence` (an exact congruence to a diagonally dominant matrix: proved
       PD) first; then `ldl_psd`
       (with flint, `ldl_pd_flint` first: its PD case in C): all pivots > 0, proved PD;
       pivots >= 0 with a zero column under each zero pivot, proved PSD (both hold);
       otherwise not PSD, with a rational witness ``v``, ``v^T G' v < 0`` (violated: the
       certificate, so rounded and projected, proves nothing).

    Non-finite or malformed data: inconclusive.
    """
    R = backend(rational)
    data = _validate(target, basis, gram)
    n = int(np.asarray(basis).shape[0]) if np.ndim(basis) == 2 else 0
    if isinstance(data, str):
        return _fail(GramStatus.MALFORMED, data, n, exact=True, name=R.name, tol=None)
    bad = _nonfinite(target, data.gram)
    if bad is not None:
        return _fail(GramStatus.NONFINITE, bad, n, exact=True, name=R.name, tol=None)

    p = {a: R.exact(c) for a, c in target}
    Gq = [[R.exact(x) for x in row] for row in data.gram.tolist()]
    half = R.ratio(1, 2)
    Gs = [[(Gq[i][j] + Gq[j][i]) * half for j in range(n)] for i in range(n)]
    pairs = products(data.basis)
    outside = tuple(sorted(a for a in p if a not in pairs))
    base = GramCheck(GramStatus.PD, "", math.nan, math.nan, math.nan, n, True, R.name)
    if outside:
        worst = max(abs(float(to_fraction(p[a]))) for a in outside)
        return replace(
            base, status=GramStatus.UNREACHABLE, margin=-worst, max_residual=worst,
            unreachable=outside,
            reason=f"coefficient equations unsatisfiable: {len(outside)} target monomial(s) "
            f"outside the basis' reach, e.g. x^{outside[0]} (largest |c| {worst:.3g})")

    Gp, max_res, moved = _project(p, pairs, Gs)
    base = replace(base, max_residual=max_res, projection=moved)
    if method not in ("auto", "ldl"):
        raise ValueError(f"method must be 'auto' or 'ldl', got {method!r}")
    if method == "auto":
        refuted = _float_witness(Gp, R.exact)
        if refuted is not None:
            v, value = refuted
            return replace(
                base, status=GramStatus.NOT_PSD, margin=float(value / sum(x * x for x in v)),
                witness=v, witness_value=value,
                reason=f"the projected Gram matrix is not PSD: the eigenvector v of the "
                f"smallest eigenvalue of float(G') gives v^T G' v = {float(value):.3g} < 0 "
                "exactly")
        bound = pd_by_congruence(Gp)
        if bound is not None:
            return replace(
                base, status=GramStatus.PD, margin=float(bound),
                reason=f"projected by at most {moved:.3g} onto the coefficient equations; "
                f"W G' W^T strictly diagonally dominant (exact): proved PD, lambda_min >= "
                f"{float(bound):.3g}")
    res = (ldl_pd_flint(Gp) if R.name == "flint" else None) or ldl_psd(Gp)
    pivots = tuple(to_fraction(d) for d in res.pivots)
    base = replace(base, pivots=pivots)
    if res.definiteness is Definiteness.NOT_PSD:
        assert res.witness is not None and res.value is not None
        v = tuple(to_fraction(x) for x in res.witness)
        value = to_fraction(res.value)
        k = len(pivots)
        why = (f"pivot {k} is {float(pivots[-1]):.3g}" if pivots[-1] < 0
               else f"pivot {k} is 0 with a nonzero column below it")
        return replace(
            base, status=GramStatus.NOT_PSD, margin=float(value / sum(x * x for x in v)),
            witness=v, witness_value=value,
            reason=f"the projected Gram matrix is not PSD: {why}; witness v with v^T G' v = "
            f"{float(value):.3g} < 0 exactly")
    if res.definiteness is Definiteness.PD:
        dmin = min(pivots)
        return replace(
            base, status=GramStatus.PD, margin=float(dmin),
            reason=f"projected by at most {moved:.3g} onto the coefficient equations, all {n} "
            f"LDL^T pivots > 0 (smallest {float(dmin):.3g}): proved PD")
    zeros = sum(1 for d in pivots if d == 0)
    return replace(
        base, status=GramStatus.PSD, margin=0.0,
        reason=f"projected by at most {moved:.3g}; LDL^T pivots >= 0 with {zeros} zero "
        "pivot(s), each with a zero column: proved PSD")


__all__ = ["GramCheck", "GramStatus", "GramVerdict", "Rat", "check_gram", "check_gram_exact",
           "project_gram"]
