"""Guide paths in the plane and where an ellipsoid meets them (numpy, scipy.sparse.csgraph).

A guide path is a polyline (N, 2) [m]. The set-theoretic designs place new equilibria on it:
:func:`guide_path` is the shortest obstacle-free polyline start -> goal (a corner graph first;
when that does not connect, :func:`corridor_path` on the obstacles inflated exactly by the
robot radius, so every corridor the robot fits through is found; :func:`blocking_obstacles`
names those that close them all). :func:`furthest_on_path` and :func:`advance_on_path` find
the point of a path (goal first) furthest along inside the position slice
{p : (p - c)^T P_pp^{-1} (p - c) <= rho^2} of a saturated set.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from oatrace.core import DesignError, FloatArray
from oatrace.sets.geometry import Polytope, distance_to_polygon, polygon_2d


def guide_path(
    start: FloatArray,
    goal: FloatArray,
    obstacles: Sequence[Polytope],
    env_lo: FloatArray,
    env_hi: FloatArray,
    clearance: float,
    margin: float,
    names: Sequence[str] | None = None,
) -> FloatArray:
    """Shortest polyline start -> goal keeping ``clearance`` [m] (the robot radius) from the
    obstacles and inside the environment box [env_lo, env_hi] (2,) shrunk by it.

    The widest route is preferred: first the corner graph, a visibility graph over the
    vertices of the obstacles inflated (face by face) by clearance + margin, whose path is
    taken when every edge keeps clearance + margin from every obstacle (`path_clearance`).
    Otherwise (an edge hugs another obstacle, or the graph does not connect start and goal:
    a narrow corridor) the corridor graph: a visibility graph of the obstacles inflated
    exactly (Minkowski sum with a disc) by clearance + m, for the largest m of margin,
    margin/2, margin/4, margin/10, 0 that connects (see :func:`corridor_path`), unless the
    corner path keeps at least as much clearance. start, goal: (2,);
    names: the obstacles' names in the refusal ("0", "1", ... if None). Returns (N, 2), start
    first; raises DesignError naming the obstacles that close every corridor, or the obstacle
    or wall nearer to start or goal than ``clearance``.
    """
    start, goal = np.asarray(start, dtype=np.float64), np.asarray(goal, dtype=np.float64)
    corner = _corner_path(start, goal, obstacles, env_lo, env_hi, clearance, margin)
    wide = margin * (1 - 1e-9)
    if corner is not None and path_clearance(corner, obstacles, env_lo, env_hi) >= clearance + wide:
        return corner
    names = list(names) if names is not None else [str(i) for i in range(len(obstacles))]
    for what, p in (("start", start), ("goal", goal)):
        near, dist = nearest_obstacle(p, obstacles, names, env_lo, env_hi)
        if dist < clearance:
            if dist > 0:
                where = f"is {dist:.2f} m from {near}, closer than the clearance {clearance:.3g} m"
            elif near == WALL:
                where = "lies outside the environment box"
            else:
                where = f"lies inside {near}"
            raise DesignError(f"the {what} {_pt(p)} {where}")
    for m in dict.fromkeys((margin, margin / 2, margin / 4, margin / 10, 0.0)):
        path = corridor_path(start, goal, obstacles, env_lo, env_hi, clearance, m)
        if path is None:
            continue
        if corner is not None and (path_clearance(corner, obstacles, env_lo, env_hi)
                                   >= path_clearance(path, obstacles, env_lo, env_hi)):
            return corner  # the corner path is as wide: keep the shorter-to-compute one
        return path
    if corner is not None:
        return corner
    blockers = blocking_obstacles(start, goal, obstacles, env_lo, env_hi, clearance)
    what = ", ".join(names[i] for i in blockers) if blockers else "the obstacles together"
    raise DesignError(
        f"no free corridor of width {2 * clearance:.3g} m from start {_pt(start)} to "
        f"goal {_pt(goal)}: blocked by {what}"
    )


WALL = "the environment wall"
"""The name :func:`nearest_obstacle` gives the environment box."""


def _pt(p: FloatArray) -> str:
    return f"({p[0]:.2f}, {p[1]:.2f})"


def _corner_path(
    start: FloatArray,
    goal: FloatArray,
    obstacles: Sequence[Polytope],
    env_lo: FloatArray,
    env_hi: FloatArray,
    clearance: float,
    margin: float,
) -> FloatArray | None:
    """The corner graph of :func:`guide_path` (vertices of the obstacles inflated by
    clearance + margin inside the box shrunk by clearance; edges avoid the obstacles inflated
    by clearance); Dijkstra. None if start and goal are not connected."""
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
        return None
    return _walk(pred, nodes)


def _walk(pred: np.ndarray, nodes: Sequence[FloatArray]) -> FloatArray:
    """The polyline node 0 -> node 1 from Dijkstra's predecessors (run from node 0)."""
    path = [1]
    while path[-1] != 0:
        path.append(int(pred[path[-1]]))
    return np.array([nodes[i] for i in reversed(path)])


ARC_STEP = np.pi / 12
"""Largest turn [rad] between two nodes on the rounded corner of an exactly inflated obstacle:
the nodes' polygon lies at most clearance (1 / cos(ARC_STEP / 2) - 1) < 0.9 % outside the
disc arc it circumscribes."""


def _polygons(
    obstacles: Sequence[Polytope], env_lo: FloatArray, env_hi: FloatArray, pad: float
) -> list[tuple[int, FloatArray]]:
    """(obstacle index, counter-clockwise vertices (v, 2)) of each non-empty obstacle clipped
    to the environment box grown by ``pad`` [m] (so an unbounded obstacle is a polygon)."""
    out = []
    lo, hi = np.asarray(env_lo, float) - pad, np.asarray(env_hi, float) + pad
    for i, ob in enumerate(obstacles):
        V = polygon_2d(ob.H, ob.g, lo, hi)
        if V is not None:
            out.append((i, V))
    return out


def nearest_obstacle(
    p: FloatArray,
    obstacles: Sequence[Polytope],
    names: Sequence[str],
    env_lo: FloatArray,
    env_hi: FloatArray,
) -> tuple[str, float]:
    """The obstacle (by name) or "the environment wall" nearest to the point p (2,), and its
    distance [m] (0 inside an obstacle, negative outside the environment box)."""
    p = np.asarray(p, dtype=np.float64)[:2]
    lo, hi = np.asarray(env_lo, float), np.asarray(env_hi, float)
    best = (WALL, float(min(np.min(p - lo), np.min(hi - p))))
    for i, V in _polygons(obstacles, env_lo, env_hi, 1.0):
        dist = distance_to_polygon(V, p)[0]
        if dist < best[1]:
            best = (names[i], dist)
    return best


def _segment_polygon_distance(A: FloatArray, B: FloatArray, V: FloatArray) -> FloatArray:
    """(S,) distances [m] between the segments A_s B_s (A, B: (S, 2)) and the convex polygon
    with counter-clockwise vertices V (v, 2); 0 where a segment meets the polygon."""

    def pt_seg(P: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
        e = b - a
        t = np.einsum("...i,...i->...", P - a, e) / np.maximum(
            np.einsum("...i,...i->...", e, e), 1e-300
        )
        out: FloatArray = np.linalg.norm(a + np.clip(t, 0.0, 1.0)[..., None] * e - P, axis=-1)
        return out

    Va, Vb = V, np.roll(V, -1, axis=0)
    d_a = pt_seg(A[:, None, :], Va[None], Vb[None]).min(axis=1)  # endpoints to the edges
    d_b = pt_seg(B[:, None, :], Va[None], Vb[None]).min(axis=1)
    d_v = pt_seg(V[None], A[:, None, :], B[:, None, :]).min(axis=1)  # vertices to the segment
    # Cyrus-Beck: the segment meets {p : n_i^T (p - Va_i) <= 0} for every edge i
    e = Vb - Va
    nrm = np.stack([e[:, 1], -e[:, 0]], axis=1)  # outward normals
    a = np.einsum("sj,ij->si", A, nrm) - np.einsum("ij,ij->i", Va, nrm)
    b = np.einsum("sj,ij->si", B - A, nrm)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -a / b
    t0 = np.max(np.where(b < 0, t, 0.0), axis=1)
    t1 = np.min(np.where(b > 0, t, 1.0), axis=1)
    parallel_out = np.any((b == 0) & (a > 0), axis=1)
    meets = (t0 <= t1) & ~parallel_out
    out: FloatArray = np.where(meets, 0.0, np.minimum(np.minimum(d_a, d_b), d_v))
    return out


def corridor_path(
    start: FloatArray,
    goal: FloatArray,
    obstacles: Sequence[Polytope],
    env_lo: FloatArray,
    env_hi: FloatArray,
    clearance: float,
    margin: float,
) -> FloatArray | None:
    """Shortest polyline start -> goal (2,) in the corridor graph: nodes on the rounded corners
    of every obstacle inflated exactly by d = clearance + margin [m] (the disc arc of each
    vertex circumscribed by chords of at most ARC_STEP), inside the environment box [env_lo,
    env_hi] shrunk by clearance and at least d from every obstacle; an edge keeps distance d
    from every obstacle (a segment from start or goal: the smaller of d and that end's own
    distance, so an end inside the margin still leaves). Dijkstra. Returns (N, 2), start
    first, or None if start and goal are not connected.
    """
    d = clearance + margin
    lo = np.asarray(env_lo, dtype=np.float64) + clearance
    hi = np.asarray(env_hi, dtype=np.float64) - clearance
    polys = _polygons(obstacles, env_lo, env_hi, 2 * d + 1.0)
    nodes = [start, goal]
    for _, V in polys:
        nrm_in, nrm_out = _vertex_normals(V)
        for v, na, nb in zip(V, nrm_in, nrm_out, strict=True):
            ta = np.arctan2(na[1], na[0])
            phi = (np.arctan2(nb[1], nb[0]) - ta) % (2 * np.pi)
            k = max(1, int(np.ceil(phi / ARC_STEP - 1e-9)))
            delta = phi / k
            rho = d / np.cos(delta / 2) * (1 + 1e-9)
            for j in range(k):
                th = ta + (j + 0.5) * delta
                nodes.append(v + rho * np.array([np.cos(th), np.sin(th)]))
    P = np.array(nodes)
    keep = np.all(P >= lo - 1e-12, axis=1) & np.all(P <= hi + 1e-12, axis=1)
    end_clear = np.full((2, len(polys)), d)
    for j, (_, V) in enumerate(polys):
        dist = np.array([distance_to_polygon(V, p)[0] for p in P])
        keep[2:] &= dist[2:] >= d * (1 - 1e-9)
        end_clear[:, j] = np.minimum(d, dist[:2])
    keep[:2] = True
    idx = np.flatnonzero(keep)
    P = P[idx]
    N = P.shape[0]
    I, J = np.triu_indices(N, k=1)
    free = np.ones(I.size, dtype=bool)
    for j, (_, V) in enumerate(polys):
        need = np.full(I.size, d)
        for end in (0, 1):  # a segment from start or goal keeps that end's own clearance
            need = np.where((I == end) | (J == end), np.minimum(need, end_clear[end, j]), need)
        free &= _segment_polygon_distance(P[I], P[J], V) >= need * (1 - 1e-9)
    L = np.maximum(np.linalg.norm(P[I] - P[J], axis=1), 1e-12)
    Wm = csr_matrix((np.r_[L[free], L[free]], (np.r_[I[free], J[free]], np.r_[J[free], I[free]])),
                    shape=(N, N))  # fmt: skip
    dist, pred = dijkstra(Wm, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return None
    return _walk(pred, list(P))


def blocking_obstacles(
    start: FloatArray,
    goal: FloatArray,
    obstacles: Sequence[Polytope],
    env_lo: FloatArray,
    env_hi: FloatArray,
    clearance: float,
) -> tuple[int, ...]:
    """Indices of the obstacles that close every corridor start -> goal (2,) of a robot of
    radius ``clearance`` [m]: obstacles closer than 2 clearance to each other form a chain
    the robot cannot pass; a chain blocks if the corridor graph with that chain alone (and the
    environment box) does not connect start and goal. Some single chain always blocks when
    the whole scene does (the box is simply connected). () if none does."""
    polys = _polygons(obstacles, env_lo, env_hi, 2 * clearance + 1.0)
    k = len(polys)
    touch = np.eye(k, dtype=bool)
    for a in range(k):
        Va = polys[a][1]
        for b in range(a + 1, k):
            gap = _segment_polygon_distance(Va, np.roll(Va, -1, axis=0), polys[b][1]).min()
            touch[a, b] = touch[b, a] = gap < 2 * clearance
    _, label = connected_components(csr_matrix(touch), directed=False)
    out: list[int] = []
    for c in np.unique(label):
        chain = [obstacles[polys[a][0]] for a in np.flatnonzero(label == c)]
        if corridor_path(start, goal, chain, env_lo, env_hi, clearance, 0.0) is None:
            out += [polys[a][0] for a in np.flatnonzero(label == c)]
    return tuple(sorted(out))


def _vertex_normals(V: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Outward unit normals (v, 2) of the edge arriving at and the edge leaving each vertex of
    the counter-clockwise polygon V (v, 2)."""
    e = np.roll(V, -1, axis=0) - V  # edge i: V_i -> V_{i+1}
    n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
    return np.roll(n, 1, axis=0), n


def path_clearance(
    path: FloatArray, obstacles: Sequence[Polytope], env_lo: FloatArray, env_hi: FloatArray
) -> float:
    """Least distance [m] between the polyline path (N, 2) and any obstacle (inf if none)."""
    A, B = path[:-1], path[1:]
    d = [_segment_polygon_distance(A, B, V).min() for _, V in _polygons(obstacles, env_lo,
                                                                       env_hi, 1.0)]
    return float(min(d, default=np.inf))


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


__all__ = [
    "ARC_STEP",
    "advance_on_path",
    "blocking_obstacles",
    "corridor_path",
    "furthest_on_path",
    "guide_path",
    "nearest_obstacle",
    "path_clearance",
    "path_length",
]
