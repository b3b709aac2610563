"""The ellipsoidal set conditions as numeric matrices (numpy), for re-checking a solved design.

Each condition holds iff its symmetric matrix is positive semidefinite (:func:`lambda_min`
>= -tolerance). The same conditions on cvxpy expressions, for the solver, are in
:mod:`oatrace.sets.lmi`. Shifted coordinates: x = z - c, v = u - u_eq around an equilibrium
A c + B u_eq = c; G = w_bound G_w (n, q) the disturbance image.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from oatrace.core import FloatArray


def rpi_lmi(
    Q: FloatArray, K: FloatArray, lam: float, A: FloatArray, B: FloatArray, G: FloatArray
) -> FloatArray:
    """RPI (S-procedure) of E(0, Q) under v = K x: (2n+q, 2n+q) matrix
    [[lam Q, 0, (A Q + B K Q)^T], [0, (1-lam) I, G^T], [A Q + B K Q, G, Q]]."""
    n, q = G.shape
    AQ = (A + B @ K) @ Q
    Z = np.zeros((n, q))
    return np.block([[lam * Q, Z, AQ.T], [Z.T, (1 - lam) * np.eye(q), G.T], [AQ, G, Q]])


def one_step_lmi(
    W: FloatArray, lam: float, M: FloatArray, G: FloatArray, Q_prev: FloatArray
) -> FloatArray:
    """One-step controllability of E(0, W) over (x, v) into E(0, Q_prev), M = [A B] (n, n+m):
    [[lam W, 0, W M^T], [0, (1-lam) I, G^T], [M W, G, Q_prev]]."""
    nm = W.shape[0]
    q = G.shape[1]
    MW = M @ W
    Z = np.zeros((nm, q))
    return np.block([[lam * W, Z, MW.T], [Z.T, (1 - lam) * np.eye(q), G.T], [MW, G, Q_prev]])


def containment_lmi(
    c_inner: FloatArray,
    Q_inner: FloatArray,
    c_outer: FloatArray,
    Q_outer: FloatArray,
    tau: float,
) -> FloatArray:
    """E(c_i, Q_i) inside E(c_o, Q_o) (S-procedure, tau in [0, 1]): (2n+1, 2n+1) matrix
    [[Q_o, d, L_i], [d^T, 1 - tau, 0], [L_i^T, 0, tau I]], d = c_i - c_o, L_i = chol(Q_i)."""
    n = c_inner.size
    L = np.linalg.cholesky(0.5 * (Q_inner + Q_inner.T))
    d = (c_inner - c_outer).reshape(n, 1)
    return np.block(
        [
            [Q_outer, d, L],
            [d.T, np.array([[1.0 - tau]]), np.zeros((1, n))],
            [L.T, np.zeros((n, 1)), tau * np.eye(n)],
        ]
    )


def displacement_lmi(W: FloatArray, E: FloatArray, eps: float) -> FloatArray:
    """Displacement bound (seed 000 (37)) ||E d|| <= eps on E(0, W): eps^2 I - E W E^T;
    E: (p, n+m), W: (n+m, n+m)."""
    out: FloatArray = eps**2 * np.eye(E.shape[0]) - E @ W @ E.T
    return out


def lambda_min(X: FloatArray) -> float:
    """Smallest eigenvalue of the symmetric part of X (square)."""
    return float(np.linalg.eigvalsh(0.5 * (X + X.T))[0])


def best_containment_tau(
    c_inner: FloatArray, Q_inner: FloatArray, c_outer: FloatArray, Q_outer: FloatArray
) -> tuple[float, float]:
    """tau in [0, 1] maximising lambda_min of :func:`containment_lmi`; returns
    (tau, lambda_min)."""
    res = minimize_scalar(
        lambda t: -lambda_min(containment_lmi(c_inner, Q_inner, c_outer, Q_outer, t)),
        bounds=(0.0, 1.0),
        method="bounded",
        options={"xatol": 1e-12},
    )
    tau = float(res.x)
    return tau, lambda_min(containment_lmi(c_inner, Q_inner, c_outer, Q_outer, tau))


__all__ = [
    "best_containment_tau",
    "containment_lmi",
    "displacement_lmi",
    "lambda_min",
    "one_step_lmi",
    "rpi_lmi",
]
