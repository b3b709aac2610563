"""Guide paths in the plane and where an ellipsoid meets them (numpy, scipy.sparse.csgraph).

A guide path is a polyline (N, 2) [m]. The set-theoretic designs place new equilibria on it:
:func:`guide_path` is the shortest obstacle-free polyline start -> goal; :func:`furthest_on_path`
and :func:`advance_on_path` find the point of a path (goal first) furthest along inside the
position slice {p : (p - c)^T P_pp^{-1} (p - c) <= rho^2} of a saturated set.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from oatrace.core import DesignError, FloatArray
from oatrace.sets.geometry import Polytope


def guide_path(
    start: FloatArray,
    goal: FloatArray,
    obstacles: Sequence[Polytope],
    env_lo: FloatArray,
    env_hi: FloatArray,
    clearance: float,
    margin: float,
) -> FloatArray:
    """Shortest polyline start -> goal avoiding the obstacles inflated by ``clearance`` [m].

    Visibility graph over the vertices of the obstacles inflated by clearance + margin that lie
    inside the environment box [env_lo, env_hi] (2,) shrunk by clearance; Dijkstra (scipy).
    start, goal: (2,). Returns (N, 2), start first; raises DesignError if no path exists.
    """
    start, goal = np.asarray(start, dtype=np.float64), np.asarray(goal, dtype=np.float64)
    nodes = [start, goal]
    lo = np.asarray(env_lo, dtype=np.float64) + clearance
    hi = np.asarray(env_hi, dtype=np.float64) - clearance
    for ob in obstacles:
        for v in ob.inflate(clearance + margin).vertices_2d():
            if np.all(v >= lo) and np.all(v <= hi):
                nodes.append(v)
    blockers = [ob.inflate(clearance) for ob in obstacles]
    N = len(nodes)
    Wm = np.zeros((N, N))
    for i in range(N):
        for j in range(i + 1, N):
            if not any(b.blocks_segment(nodes[i], nodes[j]) for b in blockers):
                Wm[i, j] = Wm[j, i] = max(float(np.linalg.norm(nodes[i] - nodes[j])), 1e-12)
    dist, pred = dijkstra(csr_matrix(Wm), indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        raise DesignError("no obstacle-free guide path from start to goal")
    path = [1]
    while path[-1] != 0:
        path.append(int(pred[path[-1]]))
    return np.array([nodes[i] for i in reversed(path)])


def path_length(path: FloatArray) -> float:
    """Arc length [m] of the polyline path (N, 2)."""
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))


def furthest_on_path(
    path_from_goal: FloatArray, center: FloatArray, Pinv_pos: FloatArray, rho: float
) -> tuple[FloatArray, float]:
    """Point of the polyline (N, 2), goal first, furthest along (arc length) with
    (p - center)^T Pinv_pos (p - center) <= rho^2; center: (2,), Pinv_pos: (2, 2).

    Returns (point (2,), arc length [m]); raises DesignError if no point of the path is inside.
    """
    best = None
    s_acc = 0.0
    for a, b in zip(path_from_goal[:-1], path_from_goal[1:], strict=True):
        d = b - a
        L = float(np.linalg.norm(d))
        e = a - center
        # level(t) = (e + t d)^T P (e + t d) = qa t^2 + 2 qb t + qc
        qa = d @ Pinv_pos @ d
        qb = e @ Pinv_pos @ d
        qc = e @ Pinv_pos @ e - rho**2
        disc = qb * qb - qa * qc
        if qa > 0 and disc >= 0:
            t_hi = (-qb + np.sqrt(disc)) / qa
            t_lo = (-qb - np.sqrt(disc)) / qa
            if t_hi >= 0 and t_lo <= 1:
                t = min(t_hi, 1.0)
                best = (a + t * d, s_acc + t * L)
        s_acc += L
    if best is None:
        raise DesignError("the guide path does not meet the saturated set: no new equilibrium")
    return best


def advance_on_path(
    path_from_goal: FloatArray,
    arc_from: float,
    center: FloatArray,
    Pinv_pos: FloatArray,
    rho: float,
    step: float = 0.02,
) -> tuple[FloatArray, float]:
    """Furthest point of the polyline (N, 2) reached CONTIGUOUSLY from arc length ``arc_from``
    [m] while (p - center)^T Pinv_pos (p - center) <= rho^2 (sampled every ``step`` metres).

    Returns (point (2,), arc length [m]); raises DesignError if the point at ``arc_from`` is
    outside.
    """
    seg = np.diff(path_from_goal, axis=0)
    L = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(L)])
    total = float(cum[-1])

    def at(s: float) -> FloatArray:
        i = min(int(np.searchsorted(cum, s, side="right") - 1), len(L) - 1)
        t = 0.0 if L[i] == 0 else (s - cum[i]) / L[i]
        p: FloatArray = path_from_goal[i] + min(max(t, 0.0), 1.0) * seg[i]
        return p

    def inside(p: FloatArray) -> bool:
        e = p - center
        return float(e @ Pinv_pos @ e) <= rho**2

    s = arc_from
    if not inside(at(s)):
        raise DesignError("the guide loop does not meet the saturated set: no new equilibrium")
    while s < total:
        s_next = min(s + step, total)
        if not inside(at(s_next)):
            break
        s = s_next
    return at(s), s


__all__ = ["advance_on_path", "furthest_on_path", "guide_path", "path_length"]
