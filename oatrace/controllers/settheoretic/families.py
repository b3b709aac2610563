"""Offline families of the switching scheme (seed 000 §4.3, Families Construction Procedure).

For the scenario graph G = (V, E) (Definitions 6-7: E lists the admissible switches i -> i')
and V_r = {i' : (i, i') in E} the scenarios that can be switched to:

1. T^i, one OCSP sequence per scenario (``scenario<i>``), as in `design.design`.
2. T^{Ob^i'_j}, one obstacle family per obstacle j of every i' in V_r (``obstacle<i'>_<j>``):
   an OCSP chain whose equilibria follow a closed loop around Ob^i'_j at offset
   ``ring_offset`` (the family "encircles" the obstacle; LR = its saturation indices). Its
   first equilibrium is chosen by (33)-(34) (reconstruction, see `obstacle_equilibrium`).
3. epsilon of (37) by (38)-(41) from the rings (`epsilon`), and d, its max_ij d_ij, which is
   also the Assumption-2 distance (the paper uses the same letter; reconstruction).
4. T^i again under ||B (z+ - z)|| <= eps (37); when every set of step 1 already satisfies
   (37) the step-1 sets ARE the step-4 optimum (the extra constraint is inactive) and are kept.
5. T^{SW^i'_j}, one switching family per (i', j) (``switch<i'>_<j>``) under (37): terminal
   pair at an equilibrium inside T^i' (T_0 contained in a set of T^i', with a containment
   certificate), grown until it covers the obstacle family's equilibrium (4.3.2; the text's
   roles of z(0)/z_f are read as "from the obstacle equilibrium to the target sequence",
   which is what the switch needs).

Families of one stage are independent: `build_families(..., executor=...)` hands them to an
`oatrace.core.Executor` (e.g. `oatrace.sim.parallel.ProcessExecutor`), which may design them
side by side; without one they are designed here, one after the other.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np
import numpy.typing as npt

from oatrace.controllers.settheoretic.config import SetTheoreticConfig
from oatrace.controllers.settheoretic.design import (
    Design,
    DesignedSet,
    DesignOptions,
    Scene,
    clearance_radius,
    design,
)
from oatrace.core import DesignError, Executor, FloatArray
from oatrace.models import LinearModel
from oatrace.sets import Polytope

Progress = Callable[[int, int, str], None]


class FamilyKind(Enum):
    """The three kinds of families of section 4.3 (recorded by value)."""

    SCENARIO = "scenario"
    OBSTACLE = "obstacle"
    SWITCH = "switch"


@dataclass(frozen=True)
class ScenarioObstacles:
    """The obstacles of one scenario, in order (j = 1, 2, ... is the position)."""

    scenario: int
    names: tuple[str, ...]
    polytopes: tuple[Polytope, ...]


@dataclass(frozen=True)
class Families:
    """Every family of the switching scheme with what the online algorithm and checker need.

    designs: family name -> Design (sets indexed 0..N). kind/scenario/obstacle: per family
    (obstacle j is 1-based, 0 for a scenario family). equilibria: family -> (n,) terminal
    equilibrium. eps [m]: displacement bound (37); d [m]: (39), the Assumption-2 distance;
    D [m]: (40). ring_d, ring_D: per obstacle family d_ij, D_ij. timings [s].
    """

    designs: dict[str, Design]
    kind: dict[str, FamilyKind]
    scenario: dict[str, int]
    obstacle: dict[str, int]
    equilibria: dict[str, FloatArray]
    graph: tuple[tuple[int, int], ...]
    eps: float
    d: float
    D: float
    ring_d: dict[str, float] = field(default_factory=dict)
    ring_D: dict[str, float] = field(default_factory=dict)
    eps_binding: bool = False
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.designs)

    def of(self, kind: FamilyKind, scenario: int) -> list[str]:
        return [f for f in self.designs if self.kind[f] is kind and self.scenario[f] == scenario]

    @property
    def n_sets(self) -> int:
        return sum(len(d.sets) for d in self.designs.values())

    @functools.cached_property
    def _stacked(self) -> dict[int, tuple[list[tuple[str, int]], FloatArray, FloatArray]]:
        """scenario -> ((family, index) per set, centres (N, n), inverses P^{-1} (N, n, n))."""
        out = {}
        for i in sorted(set(self.scenario.values())):
            keys, C, Pinv = [], [], []
            for f in sorted(self.designs):
                if self.scenario[f] != i:
                    continue
                for s in self.designs[f].sets:
                    keys.append((f, s.index))
                    C.append(s.center)
                    Pinv.append(np.linalg.inv(s.P))
            out[i] = (keys, np.asarray(C), np.asarray(Pinv))
        return out

    def cover(self, z: FloatArray, scenario: int) -> tuple[float, str, int]:
        """(level, family, k): the smallest level (z - c)^T P^{-1} (z - c) of z over every set
        of every family of ``scenario`` (T^i, Ob^i_j, SW^i_j), and the set attaining it.
        level <= 1: z is in the union of that scenario's families (the full-state
        admission test of a change to it, see `oatrace.controllers.settheoretic.switching`)."""
        if scenario not in self._stacked:
            return np.inf, "", -1
        keys, C, Pinv = self._stacked[scenario]
        d = np.asarray(z, float)[None, :] - C
        lv = np.einsum("ij,ijk,ik->i", d, Pinv, d)
        i = int(np.argmin(lv))
        return float(lv[i]), keys[i][0], int(keys[i][1])


def scenario_name(i: int) -> str:
    return f"scenario{i}"


def obstacle_name(i: int, j: int) -> str:
    return f"obstacle{i}_{j}"


def switch_name(i: int, j: int) -> str:
    return f"switch{i}_{j}"


# --------------------------------------------------------------------------- geometry


def _poly_distance(poly: Polytope, P: FloatArray) -> FloatArray:
    """Euclidean distance of points (N, 2) to a bounded convex polygon (0 inside)."""
    V = poly.vertices_2d()
    a, b = V, np.roll(V, -1, axis=0)
    D = b - a
    s = np.einsum("nkd,kd->nk", P[:, None, :] - a[None], D) / np.sum(D * D, axis=1)
    s = np.clip(s, 0.0, 1.0)
    X = a[None] + s[..., None] * D[None] - P[:, None, :]
    dist = np.sqrt(np.sum(X * X, axis=-1)).min(axis=1)
    inside = np.all(P @ poly.H.T <= poly.g[None, :], axis=1)
    return np.where(inside, 0.0, dist)


def _ellipse_points(c: FloatArray, Ppp: FloatArray, m: int = 96) -> FloatArray:
    L = np.linalg.cholesky(0.5 * (Ppp + Ppp.T))
    t = np.linspace(0.0, 2.0 * np.pi, m, endpoint=False)
    return c + (L @ np.vstack([np.cos(t), np.sin(t)])).T


def set_distance(s: DesignedSet, poly: Polytope, pi: Sequence[int]) -> float:
    """Distance between the position projection of a set and a polygon (0 if they meet)."""
    pi = list(pi)
    c, Ppp = s.center[pi], s.P[np.ix_(pi, pi)]
    if np.all(poly.H @ c <= poly.g):
        return 0.0
    V = poly.vertices_2d()
    d = V - c
    if np.any(np.einsum("ij,jk,ik->i", d, np.linalg.inv(Ppp), d) <= 1.0):
        return 0.0
    return float(_poly_distance(poly, _ellipse_points(c, Ppp, 180)).min())


def ring_loop(
    poly: Polytope, offset: float, through: FloatArray, toward: FloatArray | None = None
) -> FloatArray:
    """Closed polyline around ``poly`` inflated by ``offset`` [m], starting and ending at the
    loop point nearest to ``through``; counter-clockwise, or clockwise when that reaches the
    loop point nearest to ``toward`` sooner. Returns (N, 2), first == last."""
    loop = _ring_loop(poly, offset, through)
    if toward is None:
        return loop
    back = loop[::-1].copy()
    return loop if _arc_to(loop, toward) <= _arc_to(back, toward) else back


def _arc_to(loop: FloatArray, q: FloatArray) -> float:
    """Arc length along the polyline to its point nearest to q."""
    best, acc = (np.inf, 0.0), 0.0
    for a, b in zip(loop[:-1], loop[1:], strict=True):
        d = b - a
        L = float(np.linalg.norm(d))
        t = 0.0 if L == 0 else float(np.clip((q - a) @ d / L**2, 0.0, 1.0))
        dist = float(np.linalg.norm(a + t * d - q))
        if dist < best[0] - 1e-12:
            best = (dist, acc + t * L)
        acc += L
    return best[1]


def _ring_loop(poly: Polytope, offset: float, through: FloatArray) -> FloatArray:
    infl = Polytope(H=poly.H, g=poly.g + offset * np.linalg.norm(poly.H, axis=1))
    V = infl.vertices_2d()
    a, b = V, np.roll(V, -1, axis=0)
    D = b - a
    s = np.clip(np.einsum("kd,kd->k", through - a, D) / np.sum(D * D, axis=1), 0.0, 1.0)
    X = a + s[:, None] * D
    i = int(np.argmin(np.linalg.norm(X - through, axis=1)))
    p0 = X[i]
    order = [(i + 1 + t) % len(V) for t in range(len(V))]
    pts = [p0] + [V[k] for k in order] + [p0]
    out = [pts[0]]
    for p in pts[1:]:
        if np.linalg.norm(p - out[-1]) > 1e-9:
            out.append(p)
    return np.array(out)


def _check_loop(
    loop: FloatArray, others: Sequence[tuple[str, Polytope]], env_lo, env_hi, r: float,
    r_obs: float, what: str,
) -> None:
    """The ring loop keeps r [m] from the walls and r_obs (the clearance radius) from the
    other obstacles, or DesignError."""
    seg = np.diff(loop, axis=0)
    P = np.vstack(
        [loop[i] + t * seg[i] for i in range(len(seg)) for t in np.linspace(0, 1, 41)]
    )
    if np.any(P < env_lo + r) or np.any(P > env_hi - r):
        raise DesignError(f"{what}: the ring loop leaves the environment (reduce ring_offset)")
    for name, ob in others:
        dmin = float(_poly_distance(ob, P).min())
        if dmin <= r_obs:
            raise DesignError(
                f"{what}: the ring loop passes {dmin:.3g} m from obstacle {name} "
                f"(< clearance {r_obs:.3g} m: robot radius {r:g} m and the motion between "
                f"samples; reduce ring_offset)"
            )


def obstacle_equilibrium(
    seq: Design, poly: Polytope, offset: float, pi: Sequence[int]
) -> tuple[FloatArray, int, float]:
    """(33)-(34), reconstructed: T_max is the set of the old sequence {T^i_k} closest to the
    new obstacle among those farther than ``offset`` from it that the robot traverses BEFORE
    the sequence first comes within ``offset`` of it (indices above every such set; all sets
    when none comes that close; greatest index on ties); the equilibrium is the point of the
    ring loop (at ``offset`` from the obstacle, so dist(B z_eq, Ob) < dist(T_max, Ob)) nearest
    to T_max, moved 0.3 m along the loop if it falls on a corner.
    Returns (position (2,), index of T_max, dist(T_max, Ob))."""
    pi = list(pi)
    dist = {s.index: set_distance(s, poly, pi) for s in seq.sets}
    near = [k for k, dd in dist.items() if dd <= offset]
    cands = [(dd, k) for k, dd in dist.items() if dd > offset and (not near or k > max(near))]
    if not cands:  # the sequence starts near the obstacle: any set far enough
        cands = [(dd, k) for k, dd in dist.items() if dd > offset]
    if not cands:
        raise DesignError(
            f"no set of {seq.family} lies farther than {offset:g} m from the obstacle"
        )
    dmin = min(c[0] for c in cands)
    best = (dmin, max(k for dd, k in cands if dd <= dmin + 1e-9))
    s = seq.sets[best[1]]
    pts = _ellipse_points(s.center[pi], s.P[np.ix_(pi, pi)], 360)
    q = pts[int(np.argmin(_poly_distance(poly, pts)))]
    loop = ring_loop(poly, offset, q)
    p0 = loop[0]
    V = Polytope(H=poly.H, g=poly.g + offset * np.linalg.norm(poly.H, axis=1)).vertices_2d()
    if np.min(np.linalg.norm(V - p0, axis=1)) < 0.3:
        # at a corner of the loop both faces bind equally and the RPI solve is fragile:
        # move the equilibrium 0.3 m along the loop's longer adjacent edge
        a, b = loop[1], loop[-2]
        far = a if np.linalg.norm(a - p0) >= np.linalg.norm(b - p0) else b
        p0 = p0 + 0.3 * (far - p0) / np.linalg.norm(far - p0)
    return p0, best[1], best[0]


def approach_hint(seq: Design, kmax: int, pi: Sequence[int]) -> FloatArray:
    """Where the old sequence leads after T_max: the first equilibrium (set centre) below
    index kmax that is 0.5 m or more from T_max's -- the side of the ring the robot arrives on."""
    pi = list(pi)
    c0 = seq.sets[kmax].center[pi]
    for k in range(kmax - 1, -1, -1):
        c = seq.sets[k].center[pi]
        if np.linalg.norm(c - c0) >= 0.5:
            return c
    return seq.sets[0].center[pi]


def _in_sets(
    pts: FloatArray, sets: Sequence[tuple[FloatArray, FloatArray]]
) -> npt.NDArray[np.bool_]:
    ok = np.ones(len(pts), dtype=bool)
    for c, Pinv in sets:
        d = pts - c
        ok &= np.einsum("ij,jk,ik->i", d, Pinv, d) <= 1.0
    return ok


def in_regions(dz: Design, pi: Sequence[int]) -> list[tuple[int, int]]:
    """(38): index pairs (LR(m), LR(m+1)), m = 1..dim-1, and (LR(1), LR(dim)) of a ring,
    with LR the saturation indices (the set before each new equilibrium, and the last set)."""
    ir = [k for k in dz.ir if k > 0]
    lr = [k - 1 for k in ir] + [len(dz.sets) - 1]
    pairs = [(lr[m], lr[m + 1]) for m in range(len(lr) - 1)]
    if len(lr) >= 2:
        pairs.append((lr[0], lr[-1]))
    return pairs


def ring_distances(
    dz: Design, poly: Polytope, pi: Sequence[int], grid: int = 48
) -> tuple[float, float]:
    """(d_ij, D_ij): min and max distance between the obstacle and the IN regions (38) of a
    ring, on the position projections of the sets (sampled: a grid plus both boundaries)."""
    pi = list(pi)
    dmin, dmax = np.inf, -np.inf
    for a, b in in_regions(dz, pi):
        sa, sb = dz.sets[a], dz.sets[b]
        ells: list[tuple[FloatArray, FloatArray, FloatArray]] = []
        for s in (sa, sb):
            Ppp = s.P[np.ix_(pi, pi)]
            ells.append((s.center[pi], np.asarray(np.linalg.inv(Ppp), dtype=np.float64), Ppp))
        lo = np.maximum.reduce([c - np.sqrt(np.diag(P)) for c, _, P in ells])
        hi = np.minimum.reduce([c + np.sqrt(np.diag(P)) for c, _, P in ells])
        if np.any(lo > hi):
            continue
        gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid))
        pts = np.vstack([np.column_stack([gx.ravel(), gy.ravel()])]
                        + [_ellipse_points(c, P * (1 - 1e-9), 256) for c, _, P in ells])
        pts = pts[_in_sets(pts, [(c, Pinv) for c, Pinv, _ in ells])]
        if not len(pts):
            continue
        dist = _poly_distance(poly, pts)
        dmin, dmax = min(dmin, float(dist.min())), max(dmax, float(dist.max()))
    if not np.isfinite(dmin):
        raise DesignError(f"{dz.family}: the ring has no non-empty IN region (38)")
    return dmin, dmax


def switch_equilibrium(
    seq: Design, q: FloatArray, pi: Sequence[int], rho: float
) -> tuple[FloatArray, int]:
    """An equilibrium of the target sequence for a switching family: for each T^i'_k the point
    of the segment c_k -> q inside rho * T^i'_k (zero velocity slice) closest to q; the best
    over k (nearest to q, then smallest k). Returns (position (2,), k)."""
    pi = list(pi)
    best = None
    for s in seq.sets:
        c = s.center[pi]
        Pinv_pp = np.linalg.inv(s.P)[np.ix_(pi, pi)]
        e = q - c
        lvl = float(e @ Pinv_pp @ e)
        t = 1.0 if lvl <= rho**2 else rho / np.sqrt(lvl)
        p = c + t * e
        key = (round(float(np.linalg.norm(q - p)), 6), s.index)
        if best is None or key < best[0]:
            best = (key, p, s.index)
    assert best is not None
    return best[1], best[2]


# --------------------------------------------------------------------------- jobs


@dataclass(frozen=True)
class _Job:
    """One family's design, ``design(model, scene, cfg, options)`` (sent to pool workers)."""

    model: LinearModel
    scene: Scene
    cfg: SetTheoreticConfig
    options: DesignOptions


def _job(j: _Job) -> Design:
    return design(j.model, j.scene, j.cfg, j.options)


def _run_stage(jobs: dict[str, _Job], executor: Executor | None,
               progress: Progress | None, done: list[int], total: int) -> dict[str, Design]:
    """Design every job (family name -> `_Job`), in ``executor`` if given and there are
    several jobs, else here; progress after each family, in the order of ``jobs``."""
    out: dict[str, Design] = {}
    results: Iterator[Design]
    if executor is None or executor.workers <= 1 or len(jobs) <= 1:
        results = (_job(j) for j in jobs.values())
    else:
        results = executor.map(_job, list(jobs.values()))
    for name, dz in zip(jobs, results, strict=True):
        out[name] = dz
        done[0] += 1
        if progress is not None:
            progress(done[0], total, f"{name}: {len(dz.sets)} sets")
    return out


def _satisfies_eps(dz: Design, model: LinearModel, eps: float, tol: float) -> bool:
    n = model.n
    pi = list(model.position_index)
    Bp = np.zeros((len(pi), n))
    Bp[np.arange(len(pi)), pi] = 1.0
    E = Bp @ np.hstack([model.A - np.eye(n), model.B])
    lim = eps**2 * np.eye(len(pi))
    return all(np.linalg.eigvalsh(lim - E @ s.W @ E.T)[0] >= 0 for s in dz.sets)


def build_families(
    model: LinearModel,
    *,
    goal: FloatArray,
    start: FloatArray,
    scenarios: Sequence[ScenarioObstacles],
    graph: Sequence[tuple[int, int]],
    env_lo: FloatArray,
    env_hi: FloatArray,
    robot_radius: float,
    cfg: dict[FamilyKind, SetTheoreticConfig],
    ring_offset: float,
    executor: Executor | None = None,
    progress: Progress | None = None,
    guides: dict[int, FloatArray] | None = None,
) -> Families:
    """Families Construction Procedure (seed 000 §4.3.3), steps 1-5 (see the module doc).

    cfg: the controller configuration of each family kind; ring_offset [m]: distance of the
    obstacle families' loop from the obstacle (it must exceed robot_radius); executor: runs
    the independent families of each stage (None: one after the other, here); guides:
    optional guide polyline (N, 2), start -> goal, of a scenario's sequence (else the
    shortest path).
    Raises DesignError when a family cannot be built or eps <= 0.
    """
    t0 = time.perf_counter()
    goal, start = np.asarray(goal, float), np.asarray(start, float)
    pi = list(model.position_index)
    by_id = {s.scenario: s for s in scenarios}
    graph = tuple((int(a), int(b)) for a, b in graph)
    targets = sorted({b for _, b in graph})
    pred = {b: next(a for a, bb in graph if bb == b) for b in targets}
    r_obs = clearance_radius(model, robot_radius)
    if ring_offset <= r_obs:
        raise DesignError(f"ring_offset {ring_offset:g} must exceed the clearance {r_obs:.3g} m "
                          f"(robot radius {robot_radius:g} m and the motion between samples)")
    total = 2 * len(scenarios) + 2 * sum(len(by_id[i].names) for i in targets)
    done = [0]

    def scene(i: int, z_goal: FloatArray, z_start: FloatArray) -> Scene:
        sc = by_id[i]
        return Scene(goal=z_goal, start=z_start, obstacles=list(sc.polytopes), env_lo=env_lo,
                     env_hi=env_hi, robot_radius=robot_radius, obstacle_names=list(sc.names),
                     scenario=i)

    def scen_job(i: int, eps: float | None) -> _Job:
        path = None if not guides or i not in guides else np.asarray(guides[i], float)
        return _Job(model, scene(i, goal, start), cfg[FamilyKind.SCENARIO],
                    DesignOptions(family=scenario_name(i), eps=eps, path=path))

    # 1. the scenario sequences
    t = time.perf_counter()
    seq = _run_stage({scenario_name(s.scenario): scen_job(s.scenario, None) for s in scenarios},
                     executor, progress, done, total)
    t1 = time.perf_counter() - t
    # 2. obstacle families around every obstacle of every target scenario
    t = time.perf_counter()
    jobs: dict[str, _Job] = {}
    eq: dict[str, FloatArray] = {}
    tmax: dict[str, tuple[int, float]] = {}
    for i2 in targets:
        sc = by_id[i2]
        for j, (nm, poly) in enumerate(zip(sc.names, sc.polytopes, strict=True), start=1):
            fam = obstacle_name(i2, j)
            old = seq[scenario_name(pred[i2])]
            p, kmax, dmax = obstacle_equilibrium(old, poly, ring_offset, pi)
            # chain direction: the ring starts on the side the old sequence runs on, so a
            # robot arriving along it meets the ring's low indices (short way to T_0)
            loop = ring_loop(poly, ring_offset, p, approach_hint(old, kmax, pi))
            others = [(n2, p2) for n2, p2 in zip(sc.names, sc.polytopes, strict=True) if n2 != nm]
            _check_loop(loop, others, np.asarray(env_lo), np.asarray(env_hi), robot_radius,
                        r_obs, fam)
            z = np.zeros(model.n)
            z[pi] = p
            eq[fam], tmax[fam] = z, (kmax, dmax)
            jobs[fam] = _Job(model, scene(i2, z, z), cfg[FamilyKind.OBSTACLE],
                             DesignOptions(family=fam, path=loop, loop=True))
    rings = _run_stage(jobs, executor, progress, done, total)
    t2 = time.perf_counter() - t
    # 3. epsilon by (38)-(41)
    ring_d, ring_D = {}, {}
    for i2 in targets:
        sc = by_id[i2]
        for j, poly in enumerate(sc.polytopes, start=1):
            fam = obstacle_name(i2, j)
            ring_d[fam], ring_D[fam] = ring_distances(rings[fam], poly, pi)
    d = max(ring_d.values())
    D = min(ring_D.values())
    eps = D - d
    if not eps > 0:
        raise DesignError(f"epsilon = D - d = {D:.3g} - {d:.3g} <= 0 (39)-(41): rings too thin")
    # 4. the scenario sequences under (37) (kept when (37) is already inactive)
    t = time.perf_counter()
    tol = cfg[FamilyKind.SCENARIO].design_tol
    redo = {f: dz for f, dz in seq.items() if not _satisfies_eps(dz, model, eps, tol)}
    binding = bool(redo)
    if redo:
        seq.update(_run_stage({f: scen_job(int(f[len("scenario"):]), eps) for f in redo},
                              executor, progress, done, total))
    else:
        done[0] += len(seq)
        if progress is not None:
            progress(done[0], total, f"(37) inactive on every set (eps = {eps:.3g} m)")
    t4 = time.perf_counter() - t
    # 5. switching families under (37)
    t = time.perf_counter()
    jobs = {}
    for i2 in targets:
        sc = by_id[i2]
        target = seq[scenario_name(i2)]
        for j in range(1, len(sc.names) + 1):
            fam = switch_name(i2, j)
            z_ob = eq[obstacle_name(i2, j)]
            p, k = switch_equilibrium(target, z_ob[pi], pi, cfg[FamilyKind.SWITCH].shrink)
            z = np.zeros(model.n)
            z[pi] = p
            eq[fam] = z
            jobs[fam] = _Job(model, scene(i2, z, z_ob), cfg[FamilyKind.SWITCH],
                             DesignOptions(family=fam, eps=eps, terminal_outer=target.sets[k]))
    sws = _run_stage(jobs, executor, progress, done, total)
    t5 = time.perf_counter() - t
    designs: dict[str, Design] = {}
    kind: dict[str, FamilyKind] = {}
    scen: dict[str, int] = {}
    obst: dict[str, int] = {}
    for s in scenarios:
        f = scenario_name(s.scenario)
        designs[f], kind[f], scen[f], obst[f] = seq[f], FamilyKind.SCENARIO, s.scenario, 0
        eq[f] = goal.copy()
    for src, k_ in ((rings, FamilyKind.OBSTACLE), (sws, FamilyKind.SWITCH)):
        for f, dz in src.items():
            i2, j = (int(x) for x in f[len(k_.value):].split("_"))
            designs[f], kind[f], scen[f], obst[f] = dz, k_, i2, j
    return Families(
        designs=designs, kind=kind, scenario=scen, obstacle=obst, equilibria=eq, graph=graph,
        eps=float(eps), d=float(d), D=float(D), ring_d=ring_d, ring_D=ring_D,
        eps_binding=binding,
        timings={"scenario_s": t1, "obstacle_s": t2, "rescenario_s": t4, "switch_s": t5,
                 "total_s": time.perf_counter() - t0,
                 "workers": float(1 if executor is None else executor.workers)},
    )


def replace_cfg(base: SetTheoreticConfig, overrides: dict[str, Any]) -> SetTheoreticConfig:
    """``base`` with some fields replaced (validated again)."""
    return dataclasses.replace(base, **overrides)
