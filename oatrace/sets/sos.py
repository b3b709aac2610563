"""Sum-of-squares constraints via Gram matrices in cvxpy: the SOS adapter of ``oatrace.sets``.

With :mod:`oatrace.sets.lmi` the only module of ``oatrace.sets`` importing a solver (cvxpy;
import-linter keeps it off the check path). The polynomial algebra it stands on is
:mod:`oatrace.sets.poly` (numpy).

p(x) is SOS iff p = m(x)^T G m(x) with G >= 0 (Parrilo 2003). :func:`sos_constraint`
states it for a polynomial whose coefficients are affine cvxpy expressions
(:class:`PolyExpr`, e.g. s (1 - Psi(F)) - sigma (1 - xi^T P xi) of seed 000 (46)-(47)
with s, P, sigma's Gram as variables): a symmetric variable G (N, N), G >= margin I, and
the coefficient matching as ONE sparse linear equation

    S_G A vec(G) == S_p c,

A (K, N^2) the exact :class:`~oatrace.sets.poly.GramMap` of the basis, S_G, S_p scatter
matrices onto the union of the monomials of m^T G m and of p, c (T,) the coefficients of
p. Products of two decision-dependent polynomials are not affine and are refused
(bilinearity is the caller's to remove, e.g. by fixing one factor and line-searching).
:class:`SosProgram` collects them, solves with Clarabel, optionally maximising the least
eigenvalue margin of every Gram (strict feasibility, for exact rational re-checks), and
returns numpy certificates (name, basis, gram) ready for ``trace.SosCertificate``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np
from scipy import sparse

from oatrace.core import FloatArray, SolverStats, SolveStatus
from oatrace.sets.poly import (
    IntArray,
    Poly,
    canonical_exponents,
    compose_map,
    diagonal_prune,
    gram_map,
    half_degree_basis,
    monomials,
    newton_prune,
    quadratic_form_map,
)


def _scatter(E_from: IntArray, inv: IntArray, n_out: int) -> Any:
    """Sparse 0/1 matrix (n_out, T) sending term t of E_from to row inv[t]."""
    T = E_from.shape[0]
    return sparse.csr_array((np.ones(T), (inv, np.arange(T))), shape=(n_out, T))


def _union(E1: IntArray, E2: IntArray) -> tuple[IntArray, IntArray, IntArray]:
    """Canonical union U of the rows of E1, E2 and each row's index in U."""
    U, inv = canonical_exponents(np.vstack([E1, E2]))
    return U, inv[: E1.shape[0]], inv[E1.shape[0] :]


class PolyExpr:
    """p(x) = sum_t c_t x^{e_t} with c (T,) an affine cvxpy expression (decision-dependent
    coefficients); exponents (T, n) distinct, canonical order. Closed under + and - with
    PolyExpr, :class:`Poly` and scalars, and under * by a numeric Poly or scalar (linear in
    c); a product of two PolyExpr is bilinear and refused."""

    __slots__ = ("coefficients", "exponents")

    def __init__(self, exponents: IntArray, coefficients: cp.Expression) -> None:
        U, inv = canonical_exponents(np.asarray(exponents, dtype=np.int64))
        if U.shape[0] != exponents.shape[0] or np.any(inv != np.arange(inv.size)):
            raise ValueError("PolyExpr exponents must be distinct and in canonical order")
        if coefficients.shape != (exponents.shape[0],):
            raise ValueError(
                f"{exponents.shape[0]} exponents but coefficients of shape {coefficients.shape}"
            )
        self.exponents: IntArray = U
        self.coefficients: cp.Expression = coefficients

    @staticmethod
    def from_poly(p: Poly) -> PolyExpr:
        """A numeric polynomial as a (constant) expression."""
        return PolyExpr(p.exponents, cp.Constant(p.coefficients))

    @property
    def n_vars(self) -> int:
        return int(self.exponents.shape[1])

    def _coerce(self, other: object) -> PolyExpr | None:
        if isinstance(other, PolyExpr):
            q = other
        elif isinstance(other, Poly):
            q = PolyExpr.from_poly(other)
        elif isinstance(other, int | float | np.integer | np.floating):
            q = PolyExpr.from_poly(Poly.constant(float(other), self.n_vars))
        elif isinstance(other, cp.Expression) and other.size == 1:
            e = np.zeros((1, self.n_vars), dtype=np.int64)
            q = PolyExpr(e, cp.reshape(other, (1,), order="F"))
        else:
            return None
        if q.n_vars != self.n_vars:
            raise ValueError(f"polynomials in {self.n_vars} and {q.n_vars} variables")
        return q

    def __add__(self, other: object) -> PolyExpr:
        q = self._coerce(other)
        if q is None:
            return NotImplemented
        if q.exponents.shape[0] == 0:
            return self
        if self.exponents.shape[0] == 0:
            return q
        U, i1, i2 = _union(self.exponents, q.exponents)
        S1 = _scatter(self.exponents, i1, U.shape[0])
        S2 = _scatter(q.exponents, i2, U.shape[0])
        return PolyExpr(U, S1 @ self.coefficients + S2 @ q.coefficients)

    __radd__ = __add__

    def __neg__(self) -> PolyExpr:
        return PolyExpr(self.exponents, -self.coefficients)

    def __sub__(self, other: object) -> PolyExpr:
        q = self._coerce(other)
        if q is None:
            return NotImplemented
        return self + (-q)

    def __rsub__(self, other: object) -> PolyExpr:
        q = self._coerce(other)
        if q is None:
            return NotImplemented
        return q + (-self)

    def __mul__(self, other: object) -> PolyExpr:
        if isinstance(other, PolyExpr):
            raise TypeError("product of two decision-dependent polynomials is not affine")
        if isinstance(other, int | float | np.integer | np.floating):
            return PolyExpr(self.exponents, float(other) * self.coefficients)
        if isinstance(other, cp.Expression) and other.size == 1:
            if not (other.is_constant() or self.coefficients.is_constant()):
                raise TypeError("product of two decision-dependent factors is not affine")
            return PolyExpr(self.exponents, self.coefficients * cp.reshape(other, (), order="F"))
        if not isinstance(other, Poly):
            return NotImplemented
        if other.n_vars != self.n_vars:
            raise ValueError(f"polynomials in {self.n_vars} and {other.n_vars} variables")
        T, Q = self.exponents.shape[0], other.n_terms
        if T == 0 or Q == 0:
            return PolyExpr(self.exponents[:0], cp.Constant(np.zeros(0)))
        E = (self.exponents[:, None, :] + other.exponents[None, :, :]).reshape(-1, self.n_vars)
        U, inv = canonical_exponents(E)
        src = np.repeat(np.arange(T), Q)
        w = np.tile(other.coefficients, T)
        M = sparse.csr_array((w, (inv, src)), shape=(U.shape[0], T))
        return PolyExpr(U, M @ self.coefficients)

    __rmul__ = __mul__

    def compose(self, subs: Sequence[Poly | float]) -> PolyExpr:
        """p(f_0(z), ..., f_{n-1}(z)) for numeric polynomials f_i in m variables (linear in
        p's coefficients: :func:`~oatrace.sets.poly.compose_map`)."""
        U, M = compose_map(self.exponents, subs)
        return PolyExpr(U, M @ self.coefficients)

    def value(self) -> Poly:
        """The polynomial at the current values of the decision variables (after a solve)."""
        v = self.coefficients.value
        if v is None:
            raise ValueError("PolyExpr.value(): the decision variables have no value yet")
        return Poly(self.exponents, np.asarray(v, dtype=np.float64).reshape(-1))


def scaled(p: Poly, s: cp.Expression) -> PolyExpr:
    """s p(x) for a numeric polynomial p and a scalar cvxpy expression s (e.g. the level
    s of seed 000's (46)); ``s * p`` itself would be taken over by cvxpy."""
    return PolyExpr.from_poly(p) * s


def quadratic_form(
    P: cp.Expression, n_vars: int, *, variables: Sequence[int] | None = None,
    center: Any = None,
) -> PolyExpr:
    """(xi - c)^T P (xi - c), xi = x[variables] (k,), for a (k, k) cvxpy expression P (e.g.
    the shape matrix of an ellipsoid being designed); affine in P."""
    U, M = quadratic_form_map(n_vars, variables, center)
    return PolyExpr(U, M @ cp.vec(P, order="F"))


def poly_variable(
    n_vars: int,
    degree: int,
    *,
    min_degree: int = 0,
    variables: Sequence[int] | None = None,
    name: str | None = None,
) -> PolyExpr:
    """A free polynomial (e.g. an equality multiplier zeta_i): every monomial of degree in
    [min_degree, degree] in `variables` with its own cvxpy variable as coefficient."""
    E = monomials(n_vars, degree, min_degree=min_degree, variables=variables)
    return PolyExpr(E, cp.Variable(E.shape[0], name=name))


@dataclass(frozen=True, eq=False)
class SosConstraint:
    """poly(x) = m(x)^T gram m(x), gram >= margin I over the basis m.

    name: what it certifies (e.g. ``level``, ``sigma_1``); basis: (N, n) exponents of m;
    gram: the (N, N) symmetric cvxpy variable; poly: the polynomial proven SOS;
    matching: the one sparse coefficient equation (None for a multiplier, whose
    coefficients are A vec(G) by construction); constraints: [matching, gram >= margin I].
    """

    name: str
    basis: IntArray
    gram: cp.Variable
    poly: PolyExpr
    matching: cp.Constraint | None
    constraints: list[cp.Constraint] = field(default_factory=list)


def _gram_psd(G: cp.Variable, margin: float | cp.Expression) -> cp.Constraint:
    """G - margin I >= 0 (G symmetric, so cvxpy's symmetric-part PSD cone is exact)."""
    c: cp.Constraint = G - margin * np.eye(G.shape[0]) >> 0
    return c


def sos_constraint(
    expr: PolyExpr | Poly,
    basis: IntArray | None = None,
    *,
    name: str = "sos",
    prune: bool = True,
    margin: float = 0.0,
) -> SosConstraint:
    """expr is SOS over `basis` (default: all monomials of half its degree range; pruned by
    half the Newton polytope of expr's support and diagonal consistency unless
    prune=False). The matching is one sparse equation S_G A vec(G) == S_p c (see module)."""
    p = PolyExpr.from_poly(expr) if isinstance(expr, Poly) else expr
    if p.exponents.shape[0] == 0:
        raise ValueError(f"SOS constraint {name!r}: the polynomial has no terms")
    B = half_degree_basis(p.exponents) if basis is None else np.asarray(basis, dtype=np.int64)
    if prune:
        B = diagonal_prune(p.exponents, newton_prune(p.exponents, B))
    if B.shape[0] == 0:
        raise ValueError(f"SOS constraint {name!r}: the pruned basis is empty (not SOS)")
    gm = gram_map(B)
    N = gm.size
    G = cp.Variable((N, N), symmetric=True, name=f"G_{name}")
    U, ig, ip = _union(gm.monomials, p.exponents)
    A = _scatter(gm.monomials, ig, U.shape[0]) @ gm.matrix()
    Sp = _scatter(p.exponents, ip, U.shape[0])
    matching = A @ cp.vec(G, order="F") == Sp @ p.coefficients
    return SosConstraint(
        name=name, basis=B, gram=G, poly=p, matching=matching,
        constraints=[matching, _gram_psd(G, margin)],
    )


def sos_multiplier(
    n_vars: int,
    degree: int,
    *,
    variables: Sequence[int] | None = None,
    basis: IntArray | None = None,
    name: str = "sigma",
    margin: float = 0.0,
) -> SosConstraint:
    """An SOS multiplier sigma(x) = m(x)^T G m(x), G >= margin I, its coefficients A vec(G)
    (affine in G, no equation needed); m: all monomials of degree <= degree // 2 in
    `variables` (default all), or `basis`. Use ``.poly`` in expressions."""
    if degree < 0 or degree % 2:
        raise ValueError(f"SOS multiplier {name!r}: degree must be even and >= 0, got {degree}")
    B = (monomials(n_vars, degree // 2, variables=variables) if basis is None
         else np.asarray(basis, dtype=np.int64))
    gm = gram_map(B)
    G = cp.Variable((gm.size, gm.size), symmetric=True, name=f"G_{name}")
    poly = PolyExpr(gm.monomials, gm.matrix() @ cp.vec(G, order="F"))
    return SosConstraint(
        name=name, basis=B, gram=G, poly=poly, matching=None, constraints=[_gram_psd(G, margin)]
    )


@dataclass(frozen=True)
class GramCertificate:
    """One solved SOS constraint: poly ~ m^T gram m.

    name; basis: (N, n) int64; gram: (N, N) float64 (symmetrised); min_eig: least
    eigenvalue of gram; residual: max |coefficient of poly - m^T gram m| (0 for a
    multiplier); poly: the polynomial at the solution.
    """

    name: str
    basis: IntArray
    gram: FloatArray
    min_eig: float
    residual: float
    poly: Poly


@dataclass(frozen=True)
class SosResult:
    """The outcome of :meth:`SosProgram.solve`.

    stats: solver, status, iterations, solve time [s] (the last phase), objective;
    compile_time_s: cvxpy's compile time [s] summed over the phases; margin: the common
    lower bound t of the Grams' eigenvalues if maximised, else the least min_eig;
    certificates: one per SOS constraint, in insertion order (empty unless solved);
    message: the solver's error, one line ("" unless the status is ERROR).
    """

    stats: SolverStats
    compile_time_s: float
    margin: float
    certificates: tuple[GramCertificate, ...]
    message: str = ""

    @property
    def status(self) -> SolveStatus:
        return self.stats.status

    def certificate(self, name: str) -> GramCertificate:
        """The certificate named `name`."""
        for c in self.certificates:
            if c.name == name:
                return c
        raise KeyError(name)


_STATUS = {
    cp.OPTIMAL: SolveStatus.OPTIMAL,
    cp.OPTIMAL_INACCURATE: SolveStatus.INACCURATE,
    cp.INFEASIBLE: SolveStatus.INFEASIBLE,
    cp.INFEASIBLE_INACCURATE: SolveStatus.INFEASIBLE,
    cp.UNBOUNDED: SolveStatus.INFEASIBLE,
    cp.UNBOUNDED_INACCURATE: SolveStatus.INFEASIBLE,
}


class SosProgram:
    """A set of SOS constraints and ordinary cvxpy constraints, solved together.

    >>> x, y = Poly.variables(2)
    >>> prog = SosProgram()
    >>> _ = prog.add_sos((x - y) ** 2 + 1, name="p")
    >>> res = prog.solve()
    >>> res.status.value, res.certificate("p").residual < 1e-7
    ('optimal', True)
    """

    def __init__(self) -> None:
        self._sos: list[SosConstraint] = []
        self._constraints: list[cp.Constraint] = []

    @property
    def sos(self) -> tuple[SosConstraint, ...]:
        return tuple(self._sos)

    def add_sos(
        self, expr: PolyExpr | Poly, basis: IntArray | None = None, *, name: str,
        prune: bool = True,
    ) -> SosConstraint:
        """Add `expr` is SOS (see :func:`sos_constraint`); names must be unique."""
        self._check_name(name)
        sc = sos_constraint(expr, basis, name=name, prune=prune)
        self._sos.append(sc)
        return sc

    def add_multiplier(
        self, n_vars: int, degree: int, *, name: str, variables: Sequence[int] | None = None,
        basis: IntArray | None = None,
    ) -> PolyExpr:
        """Add an SOS multiplier (see :func:`sos_multiplier`) and return its polynomial."""
        self._check_name(name)
        sc = sos_multiplier(n_vars, degree, variables=variables, basis=basis, name=name)
        self._sos.append(sc)
        return sc.poly

    def add_constraints(self, constraints: Sequence[cp.Constraint]) -> None:
        """Ordinary cvxpy constraints on the decision variables."""
        self._constraints.extend(constraints)

    def _check_name(self, name: str) -> None:
        if any(s.name == name for s in self._sos):
            raise ValueError(f"SOS constraint {name!r} already exists")

    def _base(self) -> list[cp.Constraint]:
        out = list(self._constraints)
        out += [s.matching for s in self._sos if s.matching is not None]
        return out

    def solve(
        self,
        objective: cp.Expression | None = None,
        *,
        maximize: bool = False,
        margin: float = 0.0,
        maximise_margin: bool = False,
        margin_cap: float = 1.0,
        objective_slack: float = 1e-3,
        solver: str = "CLARABEL",
        **solver_options: Any,
    ) -> SosResult:
        """Solve with every Gram G >= margin I; objective minimised (maximize=False) or
        maximised.

        maximise_margin: then maximise t, margin <= t <= margin_cap, every G >= t I (strict
        feasibility); with an objective this is a second phase, keeping the objective
        within objective_slack * max(1, |optimum|) of the first phase's optimum. Never
        raises on a solver failure: the status says it (``INFEASIBLE``, ``ERROR``) and
        the result has no certificates."""
        compile_s = 0.0
        base = self._base()
        stats, msg = SolverStats(solver=solver, status=SolveStatus.NOT_SOLVED), ""
        if objective is not None or not maximise_margin:
            goal = (cp.Minimize(0) if objective is None
                    else cp.Maximize(objective) if maximize else cp.Minimize(objective))
            prob = cp.Problem(goal, base + [_gram_psd(s.gram, margin) for s in self._sos])
            stats, msg = _solve(prob, solver, solver_options)
            compile_s += prob.compilation_time or 0.0
            if stats.status in (SolveStatus.INFEASIBLE, SolveStatus.ERROR):
                return SosResult(stats, compile_s, float("nan"), (), msg)
        t = cp.Variable(name="gram_margin")
        if maximise_margin:
            cons = base + [_gram_psd(s.gram, t) for s in self._sos]
            cons += [t >= margin, t <= margin_cap]
            if objective is not None:
                opt = stats.objective
                tol = objective_slack * max(1.0, abs(opt))
                cons.append(objective >= opt - tol if maximize else objective <= opt + tol)
            prob = cp.Problem(cp.Maximize(t), cons)
            stats, msg = _solve(prob, solver, solver_options)
            compile_s += prob.compilation_time or 0.0
            if stats.status in (SolveStatus.INFEASIBLE, SolveStatus.ERROR):
                return SosResult(stats, compile_s, float("nan"), (), msg)
        certs = tuple(_certificate(s) for s in self._sos)
        m = (float(t.value) if maximise_margin and t.value is not None
             else min((c.min_eig for c in certs), default=float("nan")))
        return SosResult(stats, compile_s, m, certs, msg)


def _solve(prob: cp.Problem, solver: str, options: dict[str, Any]) -> tuple[SolverStats, str]:
    """Solve; (stats, "") or (an ERROR stats, the solver's message) without raising."""
    try:
        prob.solve(solver=solver, **options)
    except cp.error.SolverError as e:
        first = (str(e).strip().splitlines() or ["solver error"])[0]
        return SolverStats(solver=solver, status=SolveStatus.ERROR), first[:200]
    st = prob.solver_stats
    status = _STATUS.get(prob.status, SolveStatus.ERROR)
    stats = SolverStats(
        solver=solver,
        status=status,
        iterations=int(st.num_iters or 0),
        solve_time_s=float(st.solve_time or 0.0),
        objective=float(prob.value) if status in (SolveStatus.OPTIMAL, SolveStatus.INACCURATE)
        else float("nan"),
    )
    return stats, "" if status is not SolveStatus.ERROR else f"cvxpy status {prob.status}"


def _certificate(s: SosConstraint) -> GramCertificate:
    Gv = s.gram.value
    if Gv is None:
        raise ValueError(f"SOS constraint {s.name!r} has no value")
    G = 0.5 * (np.asarray(Gv, dtype=np.float64) + np.asarray(Gv, dtype=np.float64).T)
    p = s.poly.value()
    d = p - gram_map(s.basis).poly(G)
    residual = float(np.abs(d.coefficients).max()) if d.n_terms else 0.0
    return GramCertificate(
        name=s.name, basis=np.array(s.basis, dtype=np.int64), gram=G,
        min_eig=float(np.linalg.eigvalsh(G)[0]), residual=residual, poly=p,
    )


__all__ = [
    "GramCertificate",
    "PolyExpr",
    "SosConstraint",
    "SosProgram",
    "SosResult",
    "poly_variable",
    "quadratic_form",
    "scaled",
    "sos_constraint",
    "sos_multiplier",
]
