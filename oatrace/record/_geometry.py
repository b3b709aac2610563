"""Planar geometry for drawing recordings (rerun, Foxglove, report figures).

Shared by every sink and figure that draws obstacles and ellipsoids, so they all show
the same shapes. Certificates do not use it: they recompute their own geometry.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from oatrace.core import FloatArray

ELLIPSE_POINTS = 64
"""Points on a drawn ellipse boundary."""


def polygon_2d(
    H: FloatArray,
    g: FloatArray,
    lower: FloatArray | None = None,
    upper: FloatArray | None = None,
    tol: float = 1e-9,
) -> FloatArray | None:
    """Vertices (v, 2) of the planar polytope {p : H p <= g}, counter-clockwise.

    With ``lower``/``upper`` the polytope is first clipped to the box
    lower <= p <= upper (so half-plane walls are drawn within the environment).
    Intersects every pair of boundary lines h_i^T p = g_i, keeps the points feasible
    for all rows (within ``tol`` scaled by the row norm), removes duplicates and
    sorts by angle around the centroid. Returns None if fewer than 3 vertices
    remain (empty, degenerate or unbounded set).

    >>> polygon_2d(np.array([[1., 0], [0, 1], [-1, 0], [0, -1]]), np.ones(4)).tolist()
    [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
    """
    H = np.asarray(H, dtype=np.float64).reshape(-1, 2)
    g = np.asarray(g, dtype=np.float64).reshape(-1)
    if lower is not None and upper is not None:
        lo = np.asarray(lower, dtype=np.float64).reshape(-1)[:2]
        hi = np.asarray(upper, dtype=np.float64).reshape(-1)[:2]
        if lo.size == 2 and hi.size == 2 and np.all(np.isfinite(np.r_[lo, hi])):
            H = np.vstack([H, np.eye(2), -np.eye(2)])
            g = np.concatenate([g, hi, -lo])
    q = H.shape[0]
    if q < 3 or g.shape[0] != q:
        return None
    i, j = np.triu_indices(q, k=1)
    M = np.stack([H[i], H[j]], axis=1)  # (pairs, 2, 2)
    det = np.linalg.det(M)
    scale = np.linalg.norm(H[i], axis=1) * np.linalg.norm(H[j], axis=1)
    ok = np.abs(det) > 1e-12 * np.maximum(scale, 1e-300)
    if not ok.any():
        return None
    rhs = np.stack([g[i], g[j]], axis=1)[ok]
    pts = np.linalg.solve(M[ok], rhs[..., None])[..., 0]
    slack = pts @ H.T - g
    feasible = np.all(slack <= tol * np.maximum(np.linalg.norm(H, axis=1), 1.0), axis=1)
    pts = pts[feasible]
    if pts.shape[0] < 3:
        return None
    span = max(float(np.ptp(pts, axis=0).max()), 1e-12)
    _, keep = np.unique(np.round(pts / span, 9), axis=0, return_index=True)
    pts = pts[np.sort(keep)]
    if pts.shape[0] < 3:
        return None
    c = pts.mean(axis=0)
    return pts[np.argsort(np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))]


def ellipse_2d(
    center: FloatArray,
    P: FloatArray,
    idx: Sequence[int] = (0, 1),
    n: int = ELLIPSE_POINTS,
    closed: bool = True,
) -> FloatArray | None:
    """(n, 2) boundary of the projection of {z : (z-c)^T P^{-1} (z-c) <= 1} on ``idx``.

    The projection is the ellipse with shape matrix P_pp = P[idx, idx]; its boundary
    is c_p + chol(P_pp) [cos t, sin t], t in [0, 2 pi] (a semi-definite P_pp uses
    its symmetric square root). ``closed``: the last point repeats the first (a line
    strip); False for a line loop. Returns None if P_pp is zero or not finite, or idx
    is out of range.

    >>> np.round(ellipse_2d(np.zeros(2), 4 * np.eye(2), n=5), 6).tolist()[:2]
    [[2.0, 0.0], [0.0, 2.0]]
    """
    c = np.asarray(center, dtype=np.float64).reshape(-1)
    P = np.atleast_2d(np.asarray(P, dtype=np.float64))
    ii = list(idx[:2])
    if len(ii) < 2 or max(ii) >= min(c.size, P.shape[0], P.shape[1]):
        return None
    Ppp = P[np.ix_(ii, ii)]
    Ppp = 0.5 * (Ppp + Ppp.T)
    if not np.all(np.isfinite(Ppp)):
        return None
    try:
        L = np.linalg.cholesky(Ppp)
    except np.linalg.LinAlgError:  # semi-definite: a degenerate (flat) ellipse
        w, V = np.linalg.eigh(Ppp)
        if w.max(initial=0.0) <= 0.0:
            return None
        L = V * np.sqrt(np.clip(w, 0.0, None))
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=closed)
    return c[ii] + (L @ np.vstack([np.cos(t), np.sin(t)])).T


__all__ = ["ELLIPSE_POINTS", "ellipse_2d", "polygon_2d"]
