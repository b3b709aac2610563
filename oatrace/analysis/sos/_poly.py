"""A minimal sparse polynomial arithmetic, written for the SOS re-check alone.

It deliberately shares nothing with ``oatrace.sets`` (the producer of the certificates):
the checker recomputes every coefficient on its own (an import-linter contract says so).

A polynomial in ``n`` variables is ``p(x) = sum_a c_a x^a`` over exponent tuples
``a in N^n``, stored as ``{a: c_a}`` with no zero coefficient. Its coefficients are either
all ``float`` (the float re-check) or all `fractions.Fraction` (an exact target for the
exact re-check); mixing the two raises, because ``Fraction + float`` is a float and would
silently drop the exactness.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from fractions import Fraction
from typing import Generic, TypeVar

import numpy as np
import numpy.typing as npt

Monomial = tuple[int, ...]
"""Exponents ``a`` of ``x^a = prod_i x_i^{a_i}``, one per variable."""

C = TypeVar("C", float, Fraction)

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


class Polynomial(Generic[C]):
    """``p(x) = sum_a c_a x^a`` in ``n_vars`` variables; immutable, zero terms dropped."""

    __slots__ = ("_terms", "n_vars")

    def __init__(self, n_vars: int, terms: Mapping[Monomial, C]) -> None:
        if n_vars < 0:
            raise ValueError(f"a polynomial needs n_vars >= 0, got {n_vars}")
        kinds = {type(c) for c in terms.values()}
        if len(kinds) > 1:
            raise TypeError("a polynomial's coefficients are all float or all Fraction, not both")
        for a in terms:
            if len(a) != n_vars or any(e < 0 for e in a):
                raise ValueError(f"monomial {a} is not a tuple of {n_vars} exponents >= 0")
        self.n_vars = n_vars
        self._terms: dict[Monomial, C] = {a: c for a, c in terms.items() if c != 0}

    @staticmethod
    def from_arrays(exponents: npt.ArrayLike, coefficients: npt.ArrayLike) -> Polynomial[float]:
        """From the recorded form (float coefficients).

        exponents: (n_terms, n_vars) ints; coefficients: (n_terms,). Repeated exponent rows
        are summed.
        """
        E = np.asarray(exponents)
        c = np.asarray(coefficients, dtype=np.float64).reshape(-1)
        if E.ndim != 2 or E.shape[0] != c.shape[0]:
            raise ValueError(f"exponents {E.shape} and coefficients {c.shape} do not match")
        if E.size and not np.all(E == np.round(E)):
            raise ValueError("exponents must be integers")
        terms: dict[Monomial, float] = {}
        for row, ci in zip(E.astype(np.int64).tolist(), c.tolist(), strict=True):
            a = tuple(row)
            terms[a] = terms.get(a, 0.0) + ci
        return Polynomial(E.shape[1], terms)

    @property
    def terms(self) -> Mapping[Monomial, C]:
        return self._terms

    def __iter__(self) -> Iterator[tuple[Monomial, C]]:
        return iter(self._terms.items())

    def __len__(self) -> int:
        return len(self._terms)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Polynomial) and other.n_vars == self.n_vars
                and other._terms == self._terms)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        body = " + ".join(f"{c}*x^{a}" for a, c in sorted(self._terms.items())) or "0"
        return f"Polynomial({self.n_vars}, {body})"

    def coefficient(self, a: Monomial) -> C | int:
        """``c_a`` (0 when absent)."""
        return self._terms.get(a, 0)

    def _check(self, other: Polynomial[C]) -> None:
        if other.n_vars != self.n_vars:
            raise ValueError(f"polynomials in {self.n_vars} and {other.n_vars} variables")
        mine = {type(c) for c in self._terms.values()}
        theirs = {type(c) for c in other._terms.values()}
        if mine and theirs and mine != theirs:
            raise TypeError("cannot mix float and Fraction polynomials (exactness would be lost)")

    def __add__(self, other: Polynomial[C]) -> Polynomial[C]:
        self._check(other)
        out = dict(self._terms)
        for a, c in other._terms.items():
            out[a] = out[a] + c if a in out else c
        return Polynomial(self.n_vars, out)

    def __neg__(self) -> Polynomial[C]:
        return Polynomial(self.n_vars, {a: -c for a, c in self._terms.items()})

    def __sub__(self, other: Polynomial[C]) -> Polynomial[C]:
        return self + (-other)

    def __mul__(self, other: Polynomial[C]) -> Polynomial[C]:
        self._check(other)
        out: dict[Monomial, C] = {}
        for a, c in self._terms.items():
            for b, d in other._terms.items():
                ab = tuple(x + y for x, y in zip(a, b, strict=True))
                out[ab] = out[ab] + c * d if ab in out else c * d
        return Polynomial(self.n_vars, out)

    def scale(self, s: C) -> Polynomial[C]:
        """``s * p``."""
        return Polynomial(self.n_vars, {a: s * c for a, c in self._terms.items()})

    def to_fractions(self) -> Polynomial[Fraction]:
        """The same polynomial with exact rational coefficients (floats are dyadic: exact)."""
        return Polynomial(self.n_vars, {a: Fraction(c) for a, c in self._terms.items()})

    def to_arrays(self) -> tuple[IntArray, list[C]]:
        """``(exponents (n_terms, n_vars), coefficients)`` in lexicographic monomial order."""
        keys = sorted(self._terms)
        E = np.array(keys, dtype=np.int64).reshape(len(keys), self.n_vars)
        return E, [self._terms[a] for a in keys]


def constant(n_vars: int, c: C) -> Polynomial[C]:
    """The constant polynomial ``c``."""
    return Polynomial(n_vars, {(0,) * n_vars: c})


def gram_form(basis: npt.ArrayLike, gram: npt.ArrayLike) -> Polynomial[float]:
    """The coefficients of ``m(x)^T G m(x)`` (float), ``m`` the monomials of ``basis``.

    basis: (n_basis, n_vars) exponents; gram: (n_basis, n_basis). Only the symmetric part
    of ``G`` matters: ``(m^T G m)_a = sum_{(i, j): b_i + b_j = a} G_ij`` over ordered pairs.
    """
    reach, coeffs = _gram_coefficients(basis, gram)
    return Polynomial(reach.shape[1], {tuple(a): float(c) for a, c in
                                       zip(reach.tolist(), coeffs.tolist(), strict=True)})


def _gram_coefficients(basis: npt.ArrayLike, gram: npt.ArrayLike) -> tuple[IntArray, FloatArray]:
    """``(reach, c)``: the distinct monomials ``b_i + b_j`` (n_reach, n_vars) and the
    coefficient of each in ``m^T G m`` (n_reach,), zeros included."""
    B = np.asarray(basis, dtype=np.int64)
    G = np.asarray(gram, dtype=np.float64)
    n, nv = B.shape
    if G.shape != (n, n):
        raise ValueError(f"gram {G.shape} does not match a basis of {n} monomials")
    pairs = (B[:, None, :] + B[None, :, :]).reshape(n * n, nv)
    uniq, inv = np.unique(pairs, axis=0, return_inverse=True)
    coeffs = np.bincount(inv.reshape(-1), weights=G.reshape(-1), minlength=len(uniq))
    return uniq.astype(np.int64), coeffs.astype(np.float64)


def reach(basis: npt.ArrayLike) -> set[Monomial]:
    """The monomials ``{b_i + b_j}`` a Gram form on ``basis`` (n_basis, n_vars) can carry."""
    B = np.asarray(basis, dtype=np.int64)
    n, nv = B.shape
    pairs = (B[:, None, :] + B[None, :, :]).reshape(n * n, nv)
    return {tuple(a) for a in np.unique(pairs, axis=0).tolist()}


def gram_form_exact(basis: npt.ArrayLike, gram: list[list[Fraction]]) -> Polynomial[Fraction]:
    """``m(x)^T G m(x)`` with rational ``G`` (rows of `fractions.Fraction`), exactly."""
    B = [tuple(row) for row in np.asarray(basis, dtype=np.int64).tolist()]
    out: dict[Monomial, Fraction] = {}
    for i, bi in enumerate(B):
        for j, bj in enumerate(B):
            a = tuple(x + y for x, y in zip(bi, bj, strict=True))
            out[a] = out.get(a, Fraction(0)) + gram[i][j]
    return Polynomial(len(B[0]) if B else 0, out)


def products(basis: npt.ArrayLike) -> dict[Monomial, list[tuple[int, int]]]:
    """For each monomial ``a`` reached by ``b_i + b_j``, the ordered pairs ``(i, j)``.

    Each Gram entry ``(i, j)`` appears under exactly one monomial: the coefficient
    equations ``(m^T G m)_a = p_a`` partition the entries of ``G``.
    """
    B = [tuple(row) for row in np.asarray(basis, dtype=np.int64).tolist()]
    out: dict[Monomial, list[tuple[int, int]]] = {}
    for i, bi in enumerate(B):
        for j, bj in enumerate(B):
            out.setdefault(tuple(x + y for x, y in zip(bi, bj, strict=True)), []).append((i, j))
    return out
