"""The ellipsoidal set conditions as cvxpy constraints: the solver adapter of ``oatrace.sets``.

The only module of ``oatrace.sets`` that imports cvxpy (import-linter keeps the others
solver-free); import it where a design is solved, never on the check path. The numeric
matrices of the same conditions, for re-checks, are in :mod:`oatrace.sets.conditions`.

Shifted coordinates x = z - c, v = u - u_eq around an equilibrium. Decision variables: an
RPI pair (Q (n, n), Y = K Q (m, n)) for E(0, Q) under v = K x, or an extended ellipsoid
W (n+m, n+m) over (x, v) for a one-step controllable set (P = W_xx). Arguments typed
``Expr`` are cvxpy expressions (variables, parameters) or constant arrays; ``lam`` and
``one_minus_lam`` may be cvxpy parameters so a problem stays DPP and compiles once.
"""

from __future__ import annotations

from typing import TypeAlias

import cvxpy as cp
import numpy as np

from oatrace.core import FloatArray

Expr: TypeAlias = cp.Expression | FloatArray
"""A cvxpy expression or a constant array."""
Scalar: TypeAlias = cp.Expression | float
"""A cvxpy scalar expression (e.g. a parameter) or a constant."""


def psd(X: cp.Expression, margin: float = 0.0) -> cp.Constraint:
    """(X + X^T) / 2 >= margin I for a square expression X (k, k)."""
    constraint: cp.Constraint = 0.5 * (X + X.T) >> margin * np.eye(X.shape[0])
    return constraint


def rpi(
    Q: cp.Expression,
    Y: cp.Expression,
    A: FloatArray,
    B: FloatArray,
    G: FloatArray,
    lam: Scalar,
    one_minus_lam: Scalar,
    margin: float = 0.0,
) -> cp.Constraint:
    """E(0, Q) is robustly positively invariant under x+ = (A + B K) x + G w, ||w|| <= 1:
    [[lam Q, 0, (A Q + B Y)^T], [0, (1-lam) I, G^T], [A Q + B Y, G, Q]] >= margin I."""
    n, q = G.shape
    AQBY = A @ Q + B @ Y
    lmi = cp.bmat(
        [
            [lam * Q, np.zeros((n, q)), AQBY.T],
            [np.zeros((q, n)), one_minus_lam * np.eye(q), G.T],
            [AQBY, G, Q],
        ]
    )
    return psd(lmi, margin)


def one_step(
    W: cp.Expression,
    M: FloatArray,
    G: FloatArray,
    Q_prev: Expr,
    lam: Scalar,
    one_minus_lam: Scalar,
    margin: float = 0.0,
) -> cp.Constraint:
    """Every (x, v) in E(0, W) and ||w|| <= 1 give x+ = M [x; v] + G w in E(0, Q_prev),
    M = [A B] (n, n+m): [[lam W, 0, W M^T], [0, (1-lam) I, G^T], [M W, G, Q_prev]] >= margin I.
    """
    nm = W.shape[0]
    q = G.shape[1]
    MW = M @ W
    lmi = cp.bmat(
        [
            [lam * W, np.zeros((nm, q)), MW.T],
            [np.zeros((q, nm)), one_minus_lam * np.eye(q), G.T],
            [MW, G, Q_prev],
        ]
    )
    return psd(lmi, margin)


def gain_input_bounds(
    Q: cp.Expression, Y: cp.Expression, u_max_sq: FloatArray, margin: float = 0.0
) -> list[cp.Constraint]:
    """|v_i| = |K_i x| <= u_max_i on E(0, Q): [[u_max_i^2, Y_i], [Y_i^T, Q]] >= margin I for
    each input i; u_max_sq: (m,) squared bounds."""
    cons = []
    for i in range(Y.shape[0]):
        blk = cp.bmat([[np.array([[u_max_sq[i]]]), Y[i : i + 1, :]], [Y[i : i + 1, :].T, Q]])
        cons.append(psd(blk, margin))
    return cons


def extended_input_bounds(W: cp.Expression, n: int, u_max_sq: FloatArray) -> list[cp.Constraint]:
    """|v_i| <= u_max_i on E(0, W) over (x, v) (x: n states): W_{n+i, n+i} <= u_max_i^2."""
    return [W[n + i, n + i] <= u_max_sq[i] for i in range(len(u_max_sq))]


def in_halfspaces(Q: cp.Expression, h_rows: FloatArray, r_sq: FloatArray) -> list[cp.Constraint]:
    """E(0, Q) inside {x : h_i^T x <= r_i} for each row: h_i^T Q h_i <= r_i^2; h_rows: (p, n),
    r_sq: (p,) squared right-hand sides."""
    return [h @ Q @ h <= ri2 for h, ri2 in zip(h_rows, r_sq, strict=True)]


def in_halfspaces_dpp(
    Q: cp.Expression, S: list[cp.Parameter], r_sq: list[cp.Parameter]
) -> list[cp.Constraint]:
    """:func:`in_halfspaces` with parameters S_i = h_i h_i^T (n, n) and r_i^2 (DPP):
    <S_i, Q> <= r_i^2."""
    return [cp.sum(cp.multiply(Si, Q)) <= ri2 for Si, ri2 in zip(S, r_sq, strict=True)]


def shape_inside(Q: cp.Expression, Q_outer: Expr) -> cp.Constraint:
    """E(0, Q) inside E(0, Q_outer) (same center): Q_outer - Q >= 0."""
    return psd(Q_outer - Q)


def nested(Q_inner: Expr, Q: cp.Expression, margin: float = 0.0) -> cp.Constraint:
    """E(0, Q_inner) inside E(0, Q) (same center): Q - Q_inner >= margin I."""
    return psd(Q - Q_inner, margin)


def gain_displacement(
    Q: cp.Expression, Y: cp.Expression, E: FloatArray, eps: float, margin: float = 0.0
) -> cp.Constraint:
    """Displacement bound (seed 000 (37)) ||E [x; K x]|| <= eps on E(0, Q), E = [E_x E_u]
    (p, n+m): [[eps^2 I, E_x Q + E_u Y], [., Q]] >= margin I."""
    n = Q.shape[0]
    EQ = E[:, :n] @ Q + E[:, n:] @ Y
    p = E.shape[0]
    return psd(cp.bmat([[eps**2 * np.eye(p), EQ], [EQ.T, Q]]), margin)


def extended_displacement(
    W: cp.Expression, E: FloatArray, eps: float, margin: float = 0.0
) -> cp.Constraint:
    """Displacement bound (37) ||E d|| <= eps on E(0, W) over d = (x, v): eps^2 I - E W E^T
    >= margin I; E: (p, n+m)."""
    return psd(eps**2 * np.eye(E.shape[0]) - E @ W @ E.T, margin)


__all__ = [
    "extended_displacement",
    "extended_input_bounds",
    "gain_displacement",
    "gain_input_bounds",
    "in_halfspaces",
    "in_halfspaces_dpp",
    "nested",
    "one_step",
    "psd",
    "rpi",
    "shape_inside",
]
