"""Polynomials in n variables with exact coefficient maps (numpy + scipy; no solver).

A polynomial p(x) = sum_t c_t x^{e_t}, x in R^n, x^e = prod_i x_i^{e_i}, is stored as its
exponents E (T, n) int and coefficients c (T,) float in canonical form: no repeated
exponent, no zero coefficient, terms in graded lexicographic order (total degree
ascending, then x_0's exponent descending, then x_1's, ...), so 1, x0, x1, x0^2, x0 x1, x1^2.

The Gram form (seed 000, section 5; Parrilo 2003): p is SOS iff p(x) = m(x)^T G m(x) with
G >= 0 over a monomial basis m(x) (N,). :func:`gram_map` gives which entries G_ij land on
which monomial of m^T G m, the exact linear map the SOS adapter (:mod:`oatrace.sets.sos`)
turns into one sparse equation. :func:`newton_prune` and :func:`diagonal_prune` shrink the
basis without losing an SOS decomposition (Reznick 1978: the basis of an SOS p lies in half
its Newton polytope, (1/2) conv(supp p)).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import sparse
from scipy.optimize import linprog

from oatrace.core import FloatArray

IntArray = npt.NDArray[np.int64]


def _order(E: IntArray) -> IntArray:
    """Indices putting the rows of E (T, n) in graded lexicographic order."""
    keys = [-E[:, i] for i in range(E.shape[1] - 1, -1, -1)] + [E.sum(axis=1)]
    return np.lexsort(keys).astype(np.int64)


def canonical_exponents(E: IntArray) -> tuple[IntArray, IntArray]:
    """Distinct rows of E (T, n) in canonical order, U (K, n), and inv (T,) with
    E[t] = U[inv[t]]."""
    if E.shape[0] == 0:
        return E.reshape(0, E.shape[1]), np.zeros(0, dtype=np.int64)
    U, inv = np.unique(E, axis=0, return_inverse=True)
    order = _order(U)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return U[order], rank[inv.ravel()]


def index_of(query: IntArray, table: IntArray) -> IntArray:
    """Row index in table (K, n) of each row of query (Q, n); -1 where absent. Rows of
    table must be distinct."""
    both = np.vstack([table, query])
    _, inv = np.unique(both, axis=0, return_inverse=True)
    inv = inv.ravel()
    pos = np.full(both.shape[0], -1, dtype=np.int64)
    pos[inv[: table.shape[0]]] = np.arange(table.shape[0])
    out: IntArray = pos[inv[table.shape[0] :]]
    return out


def _as_exponents(E: Any, n: int | None = None) -> IntArray:
    arr = np.asarray(E)
    if arr.ndim == 1 and n is not None and arr.size == 0:
        arr = arr.reshape(0, n)
    if arr.ndim != 2:
        raise ValueError(f"exponents must be a 2-D (terms, variables) array, got shape {arr.shape}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        if not np.all(arr == np.round(arr)):
            raise ValueError("exponents must be integers")
    out = arr.astype(np.int64)
    if out.size and out.min() < 0:
        raise ValueError("exponents must be non-negative")
    if n is not None and out.shape[1] != n:
        raise ValueError(f"exponents have {out.shape[1]} variables, expected {n}")
    return out


class Poly:
    """p(x) = sum_t coefficients[t] x^{exponents[t]} in canonical form (see the module).

    exponents: (T, n) int64, coefficients: (T,) float64, both read-only. The zero
    polynomial has T = 0. Arithmetic: +, -, * with polynomials and scalars, / by a scalar,
    ** a non-negative integer; p(points) evaluates on (N, n) points.

    >>> x, y = Poly.variables(2)
    >>> p = (x - y) ** 2
    >>> p.exponents.tolist(), p.coefficients.tolist()
    ([[2, 0], [1, 1], [0, 2]], [1.0, -2.0, 1.0])
    >>> float(p(np.array([3.0, 1.0])))
    4.0
    """

    __slots__ = ("_c", "_e")
    __hash__ = None  # type: ignore[assignment]

    def __init__(self, exponents: Any, coefficients: Any, *, n_vars: int | None = None) -> None:
        E = _as_exponents(exponents, n_vars)
        c = np.asarray(coefficients, dtype=np.float64).reshape(-1)
        if c.shape[0] != E.shape[0]:
            raise ValueError(f"{E.shape[0]} exponent rows but {c.shape[0]} coefficients")
        if not np.all(np.isfinite(c)):
            raise ValueError("coefficients must be finite")
        U, inv = canonical_exponents(E)
        merged = np.bincount(inv, weights=c, minlength=U.shape[0]) if E.shape[0] else c
        keep = merged != 0.0
        self._e: IntArray = U[keep]
        self._c: FloatArray = np.asarray(merged[keep], dtype=np.float64)
        self._e.setflags(write=False)
        self._c.setflags(write=False)

    # constructors ---------------------------------------------------------------------------
    @staticmethod
    def zero(n_vars: int) -> Poly:
        """The zero polynomial in n_vars variables."""
        return Poly(np.zeros((0, n_vars), dtype=np.int64), np.zeros(0))

    @staticmethod
    def constant(value: float, n_vars: int) -> Poly:
        """The constant polynomial `value`."""
        return Poly(np.zeros((1, n_vars), dtype=np.int64), [value])

    @staticmethod
    def monomial(exponent: Sequence[int] | IntArray, coefficient: float = 1.0) -> Poly:
        """coefficient * x^exponent; exponent (n,)."""
        return Poly(np.asarray(exponent, dtype=np.int64)[None, :], [coefficient])

    @staticmethod
    def variables(n_vars: int) -> tuple[Poly, ...]:
        """The coordinate polynomials x_0, ..., x_{n-1}."""
        return tuple(Poly(np.eye(n_vars, dtype=np.int64)[i : i + 1], [1.0]) for i in range(n_vars))

    # properties -----------------------------------------------------------------------------
    @property
    def exponents(self) -> IntArray:
        """(T, n) exponents, canonical order."""
        return self._e

    @property
    def coefficients(self) -> FloatArray:
        """(T,) coefficients, none zero."""
        return self._c

    @property
    def n_vars(self) -> int:
        return int(self._e.shape[1])

    @property
    def n_terms(self) -> int:
        return int(self._e.shape[0])

    @property
    def degree(self) -> int:
        """Total degree; -1 for the zero polynomial."""
        return int(self._e.sum(axis=1).max()) if self.n_terms else -1

    def degree_in(self, variables: Sequence[int] | int) -> int:
        """Partial degree: max over terms of the summed exponents of `variables`; -1 for 0."""
        idx = [variables] if isinstance(variables, int) else list(variables)
        return int(self._e[:, idx].sum(axis=1).max()) if self.n_terms else -1

    def coefficient(self, exponent: Sequence[int] | IntArray) -> float:
        """The coefficient of x^exponent (0.0 if absent)."""
        e = np.asarray(exponent, dtype=np.int64).reshape(1, -1)
        i = int(index_of(e, self._e)[0]) if self.n_terms else -1
        return float(self._c[i]) if i >= 0 else 0.0

    # arithmetic -----------------------------------------------------------------------------
    def _coerce(self, other: object) -> Poly | None:
        if isinstance(other, Poly):
            if other.n_vars != self.n_vars:
                raise ValueError(f"polynomials in {self.n_vars} and {other.n_vars} variables")
            return other
        if isinstance(other, int | float | np.integer | np.floating):
            return Poly.constant(float(other), self.n_vars)
        return None

    def __add__(self, other: object) -> Poly:
        q = self._coerce(other)
        if q is None:
            return NotImplemented
        return Poly(np.vstack([self._e, q._e]), np.concatenate([self._c, q._c]))

    __radd__ = __add__

    def __neg__(self) -> Poly:
        return Poly(self._e, -self._c)

    def __sub__(self, other: object) -> Poly:
        q = self._coerce(other)
        if q is None:
            return NotImplemented
        return self + (-q)

    def __rsub__(self, other: object) -> Poly:
        q = self._coerce(other)
        if q is None:
            return NotImplemented
        return q + (-self)

    def __mul__(self, other: object) -> Poly:
        q = self._coerce(other)
        if q is None:
            return NotImplemented
        E = (self._e[:, None, :] + q._e[None, :, :]).reshape(-1, self.n_vars)
        return Poly(E, np.outer(self._c, q._c).ravel(), n_vars=self.n_vars)

    __rmul__ = __mul__

    def __truediv__(self, other: float) -> Poly:
        if not isinstance(other, int | float | np.integer | np.floating):
            return NotImplemented
        return Poly(self._e, self._c / float(other))

    def __pow__(self, k: int) -> Poly:
        if not isinstance(k, int | np.integer) or k < 0:
            raise ValueError(f"power must be a non-negative integer, got {k!r}")
        result, base, k = Poly.constant(1.0, self.n_vars), self, int(k)
        while k:
            if k & 1:
                result = result * base
            k >>= 1
            if k:
                base = base * base
        return result

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Poly):
            return NotImplemented
        return bool(
            self._e.shape == other._e.shape
            and np.array_equal(self._e, other._e)
            and np.array_equal(self._c, other._c)
        )

    def allclose(self, other: Poly, *, atol: float = 1e-9) -> bool:
        """max |coefficient difference| <= atol (over the union of the supports)."""
        d = self - other
        return bool(d.n_terms == 0 or np.abs(d._c).max() <= atol)

    def __repr__(self) -> str:
        if not self.n_terms:
            return "Poly(0)"
        parts = []
        for e, c in zip(self._e, self._c, strict=True):
            mono = " ".join(f"x{i}" + (f"^{k}" if k > 1 else "") for i, k in enumerate(e) if k)
            parts.append(f"{c:g}" + (f" {mono}" if mono else ""))
        return "Poly(" + " + ".join(parts) + ")"

    # evaluation, calculus, substitution -----------------------------------------------------
    def __call__(self, points: Any) -> Any:
        """p at points (N, n) -> (N,); at one point (n,) -> a float."""
        X = np.asarray(points, dtype=np.float64)
        single = X.ndim == 1
        X = X.reshape(1, -1) if single else X
        if X.ndim != 2 or X.shape[1] != self.n_vars:
            raise ValueError(f"points must be (N, {self.n_vars}), got shape {np.shape(points)}")
        if not self.n_terms:
            vals = np.zeros(X.shape[0])
        else:
            monos = np.ones((X.shape[0], self.n_terms))
            for i in range(self.n_vars):
                d = int(self._e[:, i].max())
                if d:
                    powers = X[:, i : i + 1] ** np.arange(d + 1)  # (N, d+1)
                    monos *= powers[:, self._e[:, i]]
            vals = monos @ self._c
        return float(vals[0]) if single else vals

    def diff(self, i: int) -> Poly:
        """Partial derivative dp/dx_i."""
        e = self._e.copy()
        c = self._c * e[:, i]
        e[:, i] = np.maximum(e[:, i] - 1, 0)
        return Poly(e, c, n_vars=self.n_vars)

    def compose(self, subs: Sequence[Poly | float]) -> Poly:
        """p(f_0(z), ..., f_{n-1}(z)): substitute x_i by the polynomial f_i (all in the same m
        variables z; a float is a constant). E.g. V(F(z, u)) for a one-step map F."""
        U, M = compose_map(self._e, subs)
        return Poly(U, M @ self._c)


def compose_map(exponents: IntArray, subs: Sequence[Poly | float]) -> tuple[IntArray, Any]:
    """The linear map of substitution x_i -> f_i(z) on polynomials with support exponents
    (T, n): sum_t c_t x^{e_t} -> sum_k (M c)_k z^{U_k}; returns U (K, m) and M scipy.sparse
    (K, T). Each f_i is a Poly in the same m variables (a float is a constant)."""
    E = _as_exponents(exponents)
    n = E.shape[1]
    if len(subs) != n:
        raise ValueError(f"{len(subs)} substitutes for {n} variables")
    polys = [f for f in subs if isinstance(f, Poly)]
    if not polys:
        raise ValueError("compose needs at least one polynomial substitute (to know m)")
    m = polys[0].n_vars
    fs = [f if isinstance(f, Poly) else Poly.constant(float(f), m) for f in subs]
    if any(f.n_vars != m for f in fs):
        raise ValueError("all substitutes must be polynomials in the same variables")
    one = Poly.constant(1.0, m)
    powers: list[list[Poly]] = []
    for i, f in enumerate(fs):
        pw = [one]
        for _ in range(int(E[:, i].max()) if E.shape[0] else 0):
            pw.append(pw[-1] * f)
        powers.append(pw)
    Es: list[IntArray] = [np.zeros((0, m), dtype=np.int64)]
    ws: list[FloatArray] = [np.zeros(0)]
    src: list[IntArray] = [np.zeros(0, dtype=np.int64)]
    for t, e in enumerate(E):
        term = one
        for i, k in enumerate(e):
            if k:
                term = term * powers[i][k]
        Es.append(term.exponents)
        ws.append(term.coefficients)
        src.append(np.full(term.n_terms, t, dtype=np.int64))
    U, inv = canonical_exponents(np.vstack(Es))
    M = sparse.csr_array((np.concatenate(ws), (inv, np.concatenate(src))),
                         shape=(U.shape[0], E.shape[0]))
    return U, M


def quadratic_form_map(
    n_vars: int, variables: Sequence[int] | None = None, center: Any = None
) -> tuple[IntArray, Any]:
    """The linear map P -> (xi - c)^T P (xi - c), xi = x[variables] (k,), c (k,) (default 0):
    coefficients = M @ vec(P) (vec column-major) on exponents U; returns U (K, n_vars) and
    M scipy.sparse (K, k*k)."""
    idx = list(range(n_vars)) if variables is None else list(variables)
    k = len(idx)
    c = np.zeros(k) if center is None else np.asarray(center, dtype=np.float64).reshape(k)
    xs = Poly.variables(n_vars)
    shifted = [xs[v] - float(ci) for v, ci in zip(idx, c, strict=True)]
    Es, ws, cols = [], [], []
    for j in range(k):
        for i in range(k):
            term = shifted[i] * shifted[j]
            Es.append(term.exponents)
            ws.append(term.coefficients)
            cols.append(np.full(term.n_terms, j * k + i, dtype=np.int64))
    U, inv = canonical_exponents(np.vstack(Es))
    M = sparse.csr_array((np.concatenate(ws), (inv, np.concatenate(cols))),
                         shape=(U.shape[0], k * k))
    return U, M


def quadratic_form(
    P: Any, n_vars: int, *, variables: Sequence[int] | None = None, center: Any = None
) -> Poly:
    """(xi - c)^T P (xi - c) as a polynomial in n_vars variables, xi = x[variables];
    P (k, k) numeric (see :func:`quadratic_form_map`)."""
    U, M = quadratic_form_map(n_vars, variables, center)
    return Poly(U, M @ np.asarray(P, dtype=np.float64).ravel(order="F"))


def monomials(
    n_vars: int,
    degree: int,
    *,
    min_degree: int = 0,
    variables: Sequence[int] | None = None,
) -> IntArray:
    """Exponents (K, n_vars) of every monomial of total degree in [min_degree, degree] in the
    given variables (default all; the others have exponent 0), canonical order.

    >>> monomials(2, 2).tolist()
    [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]
    """
    idx = list(range(n_vars)) if variables is None else list(variables)
    rows = []
    for d in range(max(min_degree, 0), degree + 1):
        for combo in itertools.combinations_with_replacement(idx, d):
            e = np.zeros(n_vars, dtype=np.int64)
            for i in combo:
                e[i] += 1
            rows.append(e)
    E = np.array(rows, dtype=np.int64).reshape(-1, n_vars)
    U, _ = canonical_exponents(E)
    return U


@dataclass(frozen=True)
class GramMap:
    """The exact coefficient map of s(x) = m(x)^T G m(x) over a basis m (N,).

    basis: (N, n) exponents of m; monomials: (K, n) every exponent basis[i] + basis[j],
    canonical order; index: (N, N) int, monomial index of the entry G_ij, so
    coefficient_k(s) = sum over {(i, j) : index[i, j] = k} of G_ij.
    """

    basis: IntArray
    monomials: IntArray
    index: IntArray

    @property
    def size(self) -> int:
        """N, the basis size."""
        return int(self.basis.shape[0])

    def matrix(self) -> Any:
        """scipy.sparse CSR A (K, N*N) with coefficients(s) = A @ vec(G), vec column-major
        (vec(G)[j N + i] = G_ij; for symmetric G row- and column-major coincide)."""
        N = self.size
        i, j = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
        cols = (j * N + i).ravel()
        rows = self.index.ravel()
        return sparse.csr_array(
            (np.ones(rows.size), (rows, cols)), shape=(self.monomials.shape[0], N * N)
        )

    def coefficients(self, G: FloatArray) -> FloatArray:
        """Coefficients (K,) of m^T G m on `monomials`, for G (N, N)."""
        w = np.asarray(G, dtype=np.float64).ravel()
        out = np.bincount(self.index.ravel(), weights=w, minlength=self.monomials.shape[0])
        return np.asarray(out, dtype=np.float64)

    def poly(self, G: FloatArray) -> Poly:
        """m^T G m as a polynomial."""
        return Poly(self.monomials, self.coefficients(G))


def gram_map(basis: IntArray) -> GramMap:
    """The :class:`GramMap` of the basis (N, n) (distinct rows)."""
    B = _as_exponents(basis)
    N, n = B.shape
    sums = (B[:, None, :] + B[None, :, :]).reshape(-1, n)
    U, inv = canonical_exponents(sums)
    return GramMap(basis=B, monomials=U, index=inv.reshape(N, N))


def gram_residual(p: Poly, basis: IntArray, gram: FloatArray) -> float:
    """max_k |coefficient_k(p - m^T G m)|: how far the Gram form is from p (0 if exact)."""
    d = p - gram_map(basis).poly(gram)
    return float(np.abs(d.coefficients).max()) if d.n_terms else 0.0


def _support(p: Poly | IntArray) -> IntArray:
    return p.exponents if isinstance(p, Poly) else _as_exponents(p)


def newton_prune(support: Poly | IntArray, basis: IntArray) -> IntArray:
    """The rows m of basis (N, n) with 2m in the Newton polytope conv(support) (support:
    a polynomial or the (T, n) exponents its coefficients may be nonzero on). Every SOS
    decomposition of p uses only those monomials (Reznick 1978, Thm 1), so pruning keeps a
    feasible Gram problem feasible. Membership is one small LP per candidate (HiGHS)
    after a bounding-box test."""
    S = _support(support)
    B = _as_exponents(basis)
    if S.shape[0] == 0:
        return B[:0]
    lo, hi = S.min(axis=0), S.max(axis=0)
    dS = S.sum(axis=1)
    keep = np.zeros(B.shape[0], dtype=bool)
    A_eq = np.vstack([S.T.astype(np.float64), np.ones((1, S.shape[0]))])
    for r, m in enumerate(B):
        t = 2 * m
        if np.any(t < lo) or np.any(t > hi) or not dS.min() <= t.sum() <= dS.max():
            continue
        if (S == t).all(axis=1).any():
            keep[r] = True
            continue
        res = linprog(
            np.zeros(S.shape[0]), A_eq=A_eq, b_eq=np.append(t, 1.0).astype(np.float64),
            bounds=(0, None), method="highs",
        )
        keep[r] = res.status == 0
    out: IntArray = B[keep]
    return out


def diagonal_prune(support: Poly | IntArray, basis: IntArray) -> IntArray:
    """Drop basis rows m_i whose square x^{2 m_i} is not in the support and is produced by
    no off-diagonal product m_j m_k (j != k) of the remaining basis: then G_ii = 0, so row i
    of a PSD G vanishes and m_i can go. Repeated until nothing changes."""
    S = _support(support)
    B = _as_exponents(basis)
    while B.shape[0]:
        in_support = index_of(2 * B, S) >= 0 if S.shape[0] else np.zeros(B.shape[0], bool)
        gm = gram_map(B)
        sq = np.diag(gm.index)
        off = gm.index.copy()
        np.fill_diagonal(off, -1)
        produced = np.isin(sq, off)
        keep = in_support | produced
        if keep.all():
            break
        B = B[keep]
    return B


def half_degree_basis(support: Poly | IntArray) -> IntArray:
    """All monomials m with 2|m| between the least and greatest total degree of support,
    before pruning: degrees ceil(d_min/2) .. floor(d_max/2)."""
    S = _support(support)
    d = S.sum(axis=1)
    return monomials(S.shape[1], int(d.max()) // 2, min_degree=(int(d.min()) + 1) // 2)


__all__ = [
    "GramMap",
    "IntArray",
    "Poly",
    "canonical_exponents",
    "compose_map",
    "diagonal_prune",
    "gram_map",
    "gram_residual",
    "half_degree_basis",
    "index_of",
    "monomials",
    "newton_prune",
    "quadratic_form",
    "quadratic_form_map",
]
