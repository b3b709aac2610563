"""Exact proofs that a symmetric rational matrix is PD / PSD, or a witness against.

`ldl_psd`: the exact LDL^T (any backend), the reference, decides all three cases;
`ldl_pd_flint`: its PD case in C (Bareiss); `pd_by_congruence`: a float-guided exact
congruence to a diagonally dominant matrix, fast for well-conditioned PD matrices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from fractions import Fraction

import numpy as np

from oatrace.analysis.sos._poly import FloatArray
from oatrace.analysis.sos._rational import Rat


class Definiteness(Enum):
    """What the exact LDL^T proved."""

    PD = "positive definite"  # every pivot > 0
    PSD = "positive semidefinite"  # pivots >= 0, each zero pivot with a zero column
    NOT_PSD = "not positive semidefinite"  # a witness v with v^T A v < 0


@dataclass(frozen=True)
class LdlResult:
    """definiteness; pivots: the diagonal of D computed before stopping (rationals);
    witness: v with v^T A v < 0 (NOT_PSD only), value: v^T A v recomputed from A."""

    definiteness: Definiteness
    pivots: list[Rat]
    witness: list[Rat] | None = None
    value: Rat | None = None


def ldl_psd(A: list[list[Rat]]) -> LdlResult:
    """Decide whether the symmetric rational matrix ``A`` (n, n) is PD, PSD or neither.

    Symmetric Gaussian elimination without pivoting, ``A = L diag(D, S) L^T`` with ``L``
    unit lower triangular and ``S`` the Schur complement still to reduce. At step ``k``:

    - ``S_kk > 0``: a pivot, eliminate column k;
    - ``S_kk < 0``: not PSD, ``w = e_k`` gives ``w^T S w = S_kk < 0``;
    - ``S_kk = 0`` and some ``S_jk != 0``: not PSD, ``w = t e_k + e_j`` with
      ``t = -(S_jj + 1) / (2 S_jk)`` gives ``w^T S w = -1``;
    - ``S_kk = 0`` and the rest of column k zero: nothing to eliminate (PSD at best).

    A witness ``w`` of ``S`` maps back to ``v = L^{-T} w`` with ``v^T A v = w^T S w``,
    and ``v^T A v`` is recomputed from all of ``A`` before it is returned. The
    elimination reads the lower triangle; cost ~n^3/6 multiply-adds.
    """
    n = len(A)
    S = [list(A[i][: i + 1]) for i in range(n)]  # lower triangle, S[i][j] for j <= i
    L: list[dict[int, Rat]] = [{} for _ in range(n)]  # L[j][k], j > k, nonzero only
    pivots: list[Rat] = []
    for k in range(n):
        d = S[k][k]
        if d < 0:
            return _witness(A, L, pivots + [d], {k: 1})
        col = [S[j][k] for j in range(k + 1, n)]
        if d == 0:
            for off, s_jk in enumerate(col):
                if s_jk != 0:
                    j = k + 1 + off
                    t = -(S[j][j] + 1) / (2 * s_jk)
                    return _witness(A, L, pivots + [d], {k: t, j: 1})
            pivots.append(d)
            continue
        pivots.append(d)
        for off, s_jk in enumerate(col):
            if s_jk == 0:
                continue
            j = k + 1 + off
            l_jk = s_jk / d
            L[j][k] = l_jk
            row = S[j]
            for i in range(k + 1, j + 1):  # S_ji -= S_jk S_ik / S_kk
                s_ik = col[i - k - 1]
                if s_ik != 0:
                    row[i] = row[i] - l_jk * s_ik
    definiteness = Definiteness.PD if all(p > 0 for p in pivots) else Definiteness.PSD
    return LdlResult(definiteness, pivots)


def ldl_pd_flint(A: list[list[Rat]]) -> LdlResult | None:
    """The PD case of `ldl_psd` in C (python-flint), or None when it does not apply.

    ``A`` (n, n) of ``flint.fmpq``, symmetric. ``A = N / q`` with ``N`` an integer matrix
    (``fmpq_mat.numer_denom``); the fraction-free LU of ``N`` (``fmpz_mat.fflu``, Bareiss)
    without a row exchange has ``U_kk = det N[:k+1, :k+1]``, the leading principal minors.
    All of them > 0 proves ``N`` (and ``A``) PD (Sylvester's criterion), and the LDL^T
    pivots are ``d_k = U_kk / (q U_{k-1,k-1})``, the same numbers `ldl_psd` computes.
    Anything else (a row exchange, a minor <= 0): None, and `ldl_psd` decides PSD / not PSD
    with its witness.
    """
    import flint

    n = len(A)
    if n == 0:
        return None
    N, q = flint.fmpq_mat(n, n, [x for row in A for x in row]).numer_denom()
    P, _, _, U = N.fflu()
    if not P.is_one():
        return None
    minors = [U[k, k] for k in range(n)]
    if not all(m > 0 for m in minors):
        return None
    pivots = [flint.fmpq(minors[0], q)]
    pivots += [flint.fmpq(minors[k], q * minors[k - 1]) for k in range(1, n)]
    return LdlResult(Definiteness.PD, pivots)


def pd_by_congruence(A: list[list[Rat]], bits: int = 40) -> Fraction | None:
    """Prove the symmetric rational ``A`` (n, n) PD by an exact congruence, or None.

    ``A = N / q`` with ``N`` an integer matrix, ``q > 0``. ``W`` is the float inverse of
    the Cholesky factor of ``float(A)``, rounded to integers on a grid of 2^-``bits`` of
    its largest entry: lower triangular with a nonzero diagonal, hence invertible, whatever
    its rounding. ``M = W N W^T`` is computed exactly in integers (no growth of the numbers
    as in an elimination; ``fmpz_mat`` products in C for ``flint.fmpq`` entries, numpy
    object arrays of Python ints for Fractions); when every row is strictly diagonally
    dominant, ``M_ii - sum_{j != i} |M_ij| >= g > 0``, ``M`` is PD (Gershgorin) and so is
    ``A``, congruent to it. The proof is exact; the floats only choose ``W``. Returned: the
    rigorous lower bound ``lambda_min(A) >= g / (q ||W||_F^2)`` (from
    ``x^T N x = y^T M y >= g ||y||^2``, ``x = W^T y``). None when the float Cholesky
    fails or the dominance does not hold (ill conditioned): `ldl_psd` decides then.
    """
    n = len(A)
    if n == 0:
        return None
    Af = np.array([[float(x) for x in row] for row in A])
    try:
        C = np.linalg.cholesky(Af)
    except np.linalg.LinAlgError:
        return None
    W = np.tril(np.linalg.inv(C))
    scale = float(np.max(np.abs(W)))
    if not (np.isfinite(scale) and scale > 0):
        return None
    Wi = np.rint(W * (2.0**bits / scale))
    if np.any(np.diag(Wi) == 0):
        return None
    frob = sum(int(x) ** 2 for x in Wi.ravel())
    if isinstance(A[0][0], Fraction):
        slack, q = _congruence_slack_python(A, Wi)
    else:
        slack, q = _congruence_slack_flint(A, Wi)
    g = min(slack)
    if not g > 0:
        return None
    return Fraction(g, q * frob)


def _congruence_slack_flint(A: list[list[Rat]], Wi: FloatArray) -> tuple[list[int], int]:
    """Row slacks ``M_ii - sum_{j != i} |M_ij|`` of ``M = W N W^T`` and ``q`` (flint)."""
    import flint

    n = len(A)
    W_int = flint.fmpz_mat(n, n, [int(x) for x in Wi.ravel()])
    N, q = flint.fmpq_mat(n, n, [x for row in A for x in row]).numer_denom()
    M = W_int * N * W_int.transpose()
    rows = M.tolist()
    slack = [int(rows[i][i]) - sum(abs(int(x)) for j, x in enumerate(rows[i]) if j != i)
             for i in range(n)]
    return slack, int(q)


def _congruence_slack_python(A: list[list[Rat]], Wi: FloatArray) -> tuple[list[int], int]:
    """The same with Python integers (object arrays), for Fraction entries."""
    q = math.lcm(*(x.denominator for row in A for x in row))
    N = np.array([[x.numerator * (q // x.denominator) for x in row] for row in A],
                 dtype=object)
    Wo = np.array([[int(x) for x in row] for row in Wi.tolist()], dtype=object)
    M = Wo @ N @ Wo.T
    absM = np.abs(M)
    slack = [int(M[i, i]) - (int(absM[i].sum()) - int(absM[i, i])) for i in range(len(A))]
    return slack, int(q)


def _witness(A: list[list[Rat]], L: list[dict[int, Rat]], pivots: list[Rat],
             w: dict[int, Rat]) -> LdlResult:
    """``v = L^{-T} w`` by back substitution, and ``v^T A v`` recomputed from ``A``."""
    n = len(A)
    zero = A[0][0] * 0
    v = [zero + w.get(i, 0) for i in range(n)]
    for i in range(n - 1, -1, -1):  # (L^T v)_i = v_i + sum_{j > i} L_ji v_j = w_i
        acc = v[i]
        for j in range(i + 1, n):
            l_ji = L[j].get(i)
            if l_ji is not None and v[j] != 0:
                acc = acc - l_ji * v[j]
        v[i] = acc
    value = quadratic_form(A, v)
    if not value < 0:
        raise ArithmeticError("internal error: the LDL^T witness is not negative")
    return LdlResult(Definiteness.NOT_PSD, pivots, v, value)


def quadratic_form(A: list[list[Rat]], v: list[Rat]) -> Rat:
    """``v^T A v`` (exact in the rationals' field), reading the full matrix ``A``."""
    total = A[0][0] * 0 if A else 0
    for i, vi in enumerate(v):
        if vi == 0:
            continue
        row = A[i]
        acc = row[0] * 0
        for j, vj in enumerate(v):
            if vj != 0:
                acc = acc + row[j] * vj
        total = total + vi * acc
    return total
