"""Ellipsoids, polytopes and planar drawing geometry (numpy only).

Used by the controllers' designs and config validation, and by every sink and figure that
draws obstacles and ellipsoids (so they all show the same shapes). The analysis layer's
certificates do not use it: they recompute their own geometry from the recorded numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from oatrace.core import FloatArray

ELLIPSE_POINTS = 64
"""Points on a drawn ellipse boundary."""


@dataclass(frozen=True)
class Ellipsoid:
    """E(c, P) = {z : (z - c)^T P^{-1} (z - c) <= 1}; c: (n,), P: (n, n) symmetric > 0."""

    center: FloatArray
    P: FloatArray

    def level(self, z: FloatArray) -> float:
        """(z - c)^T P^{-1} (z - c) for one point z: (n,)."""
        d = np.asarray(z, dtype=np.float64) - self.center
        return float(d @ np.linalg.solve(self.P, d))

    def levels(self, Z: FloatArray) -> FloatArray:
        """(N,) levels (z_i - c)^T P^{-1} (z_i - c) of the rows of Z: (N, n)."""
        d = np.atleast_2d(np.asarray(Z, dtype=np.float64)) - self.center
        sol = np.linalg.solve(self.P, d.T).T
        out: FloatArray = np.einsum("ij,ij->i", d, sol)
        return out

    def contains(self, z: FloatArray, tol: float = 0.0) -> bool:
        """True if level(z) <= 1 + tol."""
        return self.level(z) <= 1.0 + tol

    def halfspace_slack(self, halfspaces: FloatArray) -> FloatArray:
        """(q,) slack (b - h^T c) - sqrt(h^T P h) of each row [h, b] of halfspaces (q, n+1).

        The ellipsoid lies in {z : h^T z <= b} iff the slack is >= 0 (support function).
        """
        h, b = halfspaces[:, :-1], halfspaces[:, -1]
        ext = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", h, self.P, h), 0.0))
        slack: FloatArray = (b - h @ self.center) - ext
        return slack


@dataclass(frozen=True)
class Polytope:
    """{p : H p <= g}; H: (q, d), g: (q,)."""

    H: FloatArray
    g: FloatArray

    @staticmethod
    def box(lo: FloatArray | Sequence[float], hi: FloatArray | Sequence[float]) -> Polytope:
        """The box lo <= p <= hi; lo, hi: (d,)."""
        lo_a, hi_a = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        d = lo_a.size
        H = np.vstack([np.eye(d), -np.eye(d)])
        return Polytope(H=H, g=np.concatenate([hi_a, -lo_a]))

    def inflate(self, d: float) -> Polytope:
        """The polytope with every face moved outwards by d [m]: {p : H p <= g + d ||H_i||}."""
        return Polytope(H=self.H, g=self.g + d * np.linalg.norm(self.H, axis=1))

    def contains(self, p: FloatArray | Sequence[float], margin: float = 0.0) -> bool:
        """True if p lies inside the polytope inflated by ``margin`` (rows normalised)."""
        nrm = np.linalg.norm(self.H, axis=1)
        return bool(np.all(self.H @ np.asarray(p, dtype=np.float64) <= self.g + margin * nrm))

    def face_margins(self, p: FloatArray, r: float) -> FloatArray:
        """(q,) signed distance [m] of p beyond each face of the polytope inflated by r.

        (H_i p - g_i - r ||H_i||) / ||H_i||: p is at least r outside the polytope iff some
        entry is > 0 (the face that entry belongs to separates p from it).
        """
        nrm = np.linalg.norm(self.H, axis=1)
        out: FloatArray = (self.H @ p - self.g - r * nrm) / nrm
        return out

    def vertices_2d(self) -> FloatArray:
        """(v, 2) vertices of a bounded planar polytope, counter-clockwise."""
        q = self.H.shape[0]
        pts = []
        for i in range(q):
            for j in range(i + 1, q):
                M = self.H[[i, j]]
                if abs(np.linalg.det(M)) < 1e-12:
                    continue
                p = np.linalg.solve(M, self.g[[i, j]])
                if np.all(self.H @ p <= self.g + 1e-9):
                    pts.append(p)
        P = np.unique(np.round(np.array(pts, dtype=np.float64), 12), axis=0)
        c = P.mean(axis=0)
        ang = np.arctan2(P[:, 1] - c[1], P[:, 0] - c[0])
        return np.asarray(P[np.argsort(ang)], dtype=np.float64)

    def blocks_segment(self, p0: FloatArray, p1: FloatArray, eps: float = 1e-9) -> bool:
        """True if the open segment p0-p1 crosses the interior of the polytope (Cyrus-Beck).

        The interior is taken as {p : H p - g < -eps}; p0, p1: (d,).
        """
        a = self.H @ p0 - self.g  # < 0 inside
        b = self.H @ (p1 - p0)
        t0, t1 = 0.0, 1.0
        for ai, bi in zip(a, b, strict=True):
            # need ai + t bi < -eps
            if abs(bi) < 1e-15:
                if ai >= -eps:
                    return False
                continue
            t = (-eps - ai) / bi
            if bi > 0:
                t1 = min(t1, t)
            else:
                t0 = max(t0, t)
            if t0 >= t1 - 1e-12:
                return False
        return bool(t1 - t0 > 1e-12)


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
    boundary: FloatArray = c[ii] + (L @ np.vstack([np.cos(t), np.sin(t)])).T
    return boundary


def distance_to_polygon(vertices: FloatArray, p: FloatArray) -> tuple[float, FloatArray]:
    """Distance [m] from the point p (2,) to the convex polygon with vertices (v, 2) in
    counter-clockwise order, and the polygon's point (2,) nearest to p (p itself, distance 0,
    when p is inside).

    >>> distance_to_polygon(np.array([[0., 0], [1, 0], [1, 1], [0, 1]]), np.array([2., 2]))[0]
    1.4142135623730951
    """
    V = np.asarray(vertices, dtype=np.float64).reshape(-1, 2)
    q = np.asarray(p, dtype=np.float64).reshape(2)
    a, b = V, np.roll(V, -1, axis=0)
    e = b - a
    cross = e[:, 0] * (q[1] - a[:, 1]) - e[:, 1] * (q[0] - a[:, 0])
    if V.shape[0] >= 3 and np.all(cross >= 0):
        return 0.0, q.copy()
    t = np.clip(
        np.einsum("ij,ij->i", q - a, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-300), 0.0, 1.0
    )
    near = a + t[:, None] * e
    dist = np.linalg.norm(near - q, axis=1)
    i = int(np.argmin(dist))
    return float(dist[i]), near[i]


SEPARATION_DIRECTIONS = 1440
"""Unit directions tried by `ellipse_separation` (every 0.25 deg)."""


def ellipse_separation(C: FloatArray, W: FloatArray, vertices: FloatArray) -> FloatArray:
    """(N,) lower bounds [m] on the distance between the planar ellipses
    {p : (p - c)^T W^{-1} (p - c) <= 1} (C: (N, 2), W: (N, 2, 2) symmetric > 0) and the
    convex polygon of ``vertices`` (v, 2); negative where they may meet.

    Each unit direction u gives a separating line: min_v u.v - (u.c + sqrt(u^T W u)) <= the
    distance, so the maximum over `SEPARATION_DIRECTIONS` directions is a lower bound (the
    true distance of disjoint sets is the maximum over all u; the grid loses at most
    ~ (0.25 deg)^2 / 2 of the ellipse's extent)."""
    th = np.arange(SEPARATION_DIRECTIONS) * (2.0 * np.pi / SEPARATION_DIRECTIONS)
    U = np.stack([np.cos(th), np.sin(th)], axis=1)  # (M, 2)
    C_a, W_a = np.asarray(C, dtype=np.float64), np.asarray(W, dtype=np.float64)
    reach = np.sqrt(np.maximum(np.einsum("mi,nij,mj->nm", U, W_a, U), 0.0))
    sep = np.min(U @ np.asarray(vertices, dtype=np.float64).T, axis=1) - (C_a @ U.T + reach)
    return np.asarray(np.max(sep, axis=1), dtype=np.float64)


__all__ = [
    "ELLIPSE_POINTS",
    "Ellipsoid",
    "Polytope",
    "distance_to_polygon",
    "ellipse_2d",
    "ellipse_separation",
    "polygon_2d",
]
