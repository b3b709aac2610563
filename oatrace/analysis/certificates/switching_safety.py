"""Full-state safety of the switching scheme (seed 000 §4.3, Assumption 2, Proposition 4).

Recomputed from recorded numbers only (states, the scenario schedule, the recorded sets, the
obstacles and the robot radius); nothing is read from a logged verdict or event:

- `switching_admissible`: the full-state admission test of every recorded scenario change
  i -> i' at t_c: z(t_c) lies in the union of the NEW scenario's families (its sequence
  T^i', its obstacle families Ob^i'_j, its switching families SW^i'_j). Margin:
  1 - min level (z - c)^T P^{-1} (z - c) over those sets (>= 0: inside one).
- `claimed_set_clearance`: every step's claimed set (the ControllerStep's family and k,
  i.e. the set the controller says z(t) is in) has its position projection, grown by the
  robot radius, clear of every obstacle in force at that step; at a change step the set
  the previous step promised (T_{k-1}, T_k for a local-gain step) must also be clear of
  the obstacles in force before the change. Margin: the smallest certified separation
  minus the radius [m].

Why these two (derivation, README "Switching"): Assumption 2 (58) of the paper is written
on the position only, and after a change that leaves z(t) in no set of the new scenario the
paper keeps the old sequence (Steps 1-2, curr := prec) and argues with d and eps ((37)-(41))
that the robot enters the new obstacle families before it can reach an obstacle. That
argument bounds positions only; for a second-order model a state can be in the IN region's
projection with a velocity no ring set contains (franze2015-lti, change at 77 s: 0.35 m from
Ob2_1, above d, moving at 0.33 m/s toward it; it drives into the box). In the full state,
the induction of Proposition 4 needs z(t_c) in the union of the new scenario's families: then
Step 1 gives curr = i' at once, every claimed set belongs to a family designed against the
obstacles of i', and each successor set of that family is again in the union, so the claim
holds until the next change. A step after a change that is NOT in the new union (the old
sequence kept) is covered by no argument these numbers can certify: the paper's d and eps
are recomputed and reported for it (evidence columns), but its claimed set must be clear of
the new obstacles by itself, or the certificate is violated -- never "holds by observation".

Geometry: the projection of E(c, P) on the position p is the ellipse E(c_p, P_pp). The signed
separation of two convex sets equals max over unit directions u of
min_{q in Ob} u.q - (u.c_p + sqrt(u^T P_pp u)) (distance when apart, minus the penetration
depth when they overlap); every u gives a valid LOWER bound, so a grid of directions refined
locally is a certificate, never an optimistic estimate. An upper bound (sampled ellipse
points' exact distance to the polygon) decides a violation; a gap between the two within
the tolerance is inconclusive.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import (
    Polygon,
    check_tol,
    ellipsoids_only,
    fmt_lo,
    fmt_t,
    frame,
    mat,
    obstacles,
    period_index,
    robot_radius,
    robots,
    scenario_schedule,
    set_name,
    state_matrix,
    switching_params,
    times,
    vec,
)
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording
    from oatrace.trace import EllipsoidSet

__all__ = [
    "claimed_set_clearance",
    "ellipse_polygon_separation",
    "separations",
    "switching_admissible",
]

_N_DIRECTIONS = 360


# --------------------------------------------------------------------------- geometry


def _sep(theta: np.ndarray, C: np.ndarray, P: np.ndarray, V: np.ndarray) -> np.ndarray:
    """(N, M) separations along directions theta (N, M) of ellipses (C (N, 2), P (N, 2, 2))
    from the polygon with vertices V (v, 2)."""
    U = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    quad = np.einsum("nmi,nij,nmj->nm", U, P, U)
    support = np.einsum("nmi,ni->nm", U, C) + np.sqrt(np.maximum(quad, 0.0))
    return np.asarray(np.min(U @ V.T, axis=-1) - support, dtype=np.float64)


def separations(C: np.ndarray, P: np.ndarray, poly: Polygon, upper_below: float = math.inf
                ) -> tuple[np.ndarray, np.ndarray]:
    """(lower (N,), upper (N,)) bounds [m] of the signed separation between each ellipse
    {p : (p - c)^T P_pp^{-1} (p - c) <= 1} (C (N, 2), P (N, 2, 2)) and a bounded convex
    polygon: the distance when they are apart, minus the penetration depth when they meet.

    lower: max over 360 unit directions u (then refined by golden section around the best)
    of min_v u.v - (u.c + sqrt(u^T P_pp u)) -- each u is a separating-line certificate, so
    this is a lower bound whatever the refinement finds. upper: the smallest exact distance
    of 720 sampled boundary points (and the centre) to the polygon, 0 when one lies in it
    (a bound on the distance of disjoint sets; for meeting sets the lower bound is < 0),
    computed only where lower < ``upper_below`` (+inf elsewhere: not needed to decide)."""
    V = poly.vertices
    N = len(C)
    if V is None:
        return np.full(N, -math.inf), np.full(N, math.inf)
    P = 0.5 * (P + P.transpose(0, 2, 1))
    step = 2 * np.pi / _N_DIRECTIONS
    th = np.broadcast_to(np.arange(_N_DIRECTIONS) * step, (N, _N_DIRECTIONS))
    s = _sep(th, C, P, V)
    i = np.argmax(s, axis=1)
    best = s[np.arange(N), i]
    lo, hi = th[np.arange(N), i] - step, th[np.arange(N), i] + step
    g = (math.sqrt(5) - 1) / 2
    for _ in range(40):
        a, b = hi - g * (hi - lo), lo + g * (hi - lo)
        f = _sep(np.column_stack([a, b]), C, P, V)
        best = np.maximum(best, f.max(axis=1))
        left = f[:, 0] >= f[:, 1]
        hi = np.where(left, b, hi)
        lo = np.where(left, lo, a)
    upper = np.full(N, math.inf)
    need = np.flatnonzero(best < upper_below)
    if len(need):
        L = np.linalg.cholesky(P[need])
        t = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
        circ = np.vstack([np.cos(t), np.sin(t)])
        pts = C[need, None, :] + np.einsum("nij,jm->nmi", L, circ)
        pts = np.concatenate([C[need, None, :], pts], axis=1)
        sd = poly.signed_distance(pts.reshape(-1, 2)).reshape(len(need), -1)
        upper[need] = np.where(np.any(sd <= 0, axis=1), 0.0, sd.min(axis=1))
    return best, upper


def ellipse_polygon_separation(c: np.ndarray, Ppp: np.ndarray, poly: Polygon
                               ) -> tuple[float, float]:
    """`separations` of one ellipse (c (2,), P_pp (2, 2)): (lower, upper) [m]."""
    lo, up = separations(np.asarray(c, float)[None], np.asarray(Ppp, float)[None], poly)
    return float(lo[0]), float(up[0])


class _SetGeometry:
    """Position ellipses of the recorded sets, and their separations from the obstacles."""

    def __init__(self, rec: Recording, pos: list[int], radius: float) -> None:
        self.pos, self.radius = pos, radius
        self.by: dict[tuple[str, int], EllipsoidSet] = {}
        for f, ss in (getattr(rec, "sets", {}) or {}).items():
            for s in ss:
                self.by[(str(f), int(s.index))] = s
        self._cache: dict[tuple[str, int, str, int], tuple[float, float]] = {}

    def prepare(self, keys: Iterable[tuple[str, int]], polys: Sequence[Polygon]) -> None:
        """Compute the separations of these sets from these obstacles, batched."""
        for poly in polys:
            todo = sorted({k for k in keys if k in self.by
                           and (*k, poly.name, poly.scenario) not in self._cache})
            if not todo:
                continue
            C = np.array([vec(self.by[k].center)[self.pos] for k in todo])
            P = np.array([mat(self.by[k].P)[np.ix_(self.pos, self.pos)] for k in todo])
            lo, up = separations(C, P, poly, upper_below=self.radius)
            for k, a, b in zip(todo, lo, up, strict=True):
                self._cache[(*k, poly.name, poly.scenario)] = (float(a), float(b))

    def separation(self, family: str, k: int, poly: Polygon) -> tuple[float, float] | None:
        if (family, k) not in self.by:
            return None
        key = (family, k, poly.name, poly.scenario)
        if key not in self._cache:
            self.prepare([(family, k)], [poly])
        return self._cache[key]


def _position(rec: Recording, robot: str) -> list[int]:
    m = (rec.models or {}).get(robot)
    return list(m.position_index) if m is not None and len(m.position_index) else [0, 1]


def _family_levels(rec: Recording, families: list[str], z: np.ndarray
                   ) -> tuple[float, str, int]:
    """(min level, family, index) of z over every set of the given families."""
    sets = getattr(rec, "sets", {}) or {}
    best = (math.inf, "", -1)
    for f in families:
        for s in sets.get(f, ()):
            c, P = vec(s.center), mat(s.P)
            if c.shape != z.shape or P.shape != (z.size, z.size):
                continue
            try:
                lvl = float((z - c) @ np.linalg.solve(0.5 * (P + P.T), z - c))
            except np.linalg.LinAlgError:
                continue
            if not np.all(np.linalg.eigvalsh(0.5 * (P + P.T)) > 0):
                continue
            if lvl < best[0] or (lvl == best[0] and (f, int(s.index)) < best[1:]):
                best = (lvl, f, int(s.index))
    return best


# --------------------------------------------------------------------------- admission


@ellipsoids_only
@per_sample("state")
def switching_admissible(rec: Recording) -> Certificate:
    """Every recorded scenario change i -> i' at t_c has z(t_c) in the union of the families
    of i' (full-state Assumption 2 of this reconstruction; see the module doc)."""
    name = "switching_admissible"
    tol = check_tol(rec)
    sw = switching_params(rec)
    if sw is None or not sw.families:
        return inconclusive(name, "no switching families recorded")
    of: dict[int, list[str]] = {}
    for f in sw.families:
        of.setdefault(int(f.scenario), []).append(f.name)
    starts, scen = scenario_schedule(rec)
    rows = []
    for robot in robots(rec):
        st = state_matrix(rec, robot)
        if st is None:
            continue
        z_ns, _t, Z, _ = st
        for j in range(1, len(starts)):
            t_ns, prev, new = int(starts[j]), int(scen[j - 1]), int(scen[j])
            if prev == new:
                continue  # the t = 0 record of the initial scenario
            i = int(np.searchsorted(z_ns, t_ns))
            if i >= len(z_ns) or z_ns[i] != t_ns:
                rows.append((t_ns / 1e9, robot, prev, new, math.inf, "", -1, -math.inf))
                continue
            lvl, fam, k = _family_levels(rec, of.get(new, []), Z[i])
            rows.append((t_ns / 1e9, robot, prev, new, lvl, fam, k, 1.0 - lvl))
    if not rows:
        return inconclusive(name, "no scenario change recorded")
    ev = pd.DataFrame(rows, columns=["t", "robot", "from", "to", "min_level", "family", "k",
                                     "slack"])
    sl = ev["slack"].to_numpy(dtype=float)
    w = ev.iloc[int(np.argmin(sl))]
    margin = float(w["slack"])
    near = set_name(str(w["family"]), int(w["k"])) if w["family"] else "no set recorded"
    where = f"{fmt_t(w['t'])} O{w['from']} -> O{w['to']} robot {w['robot']} (nearest {near})"
    n_bad = int(np.sum(sl < -tol))
    if n_bad == 0:
        return Certificate(name, Verdict.HOLDS, margin, where,
                           f"{len(ev)} changes, each with z(t) in a set of the new scenario's "
                           f"families (worst level {1 - margin:.4g} <= 1)", ev)
    return Certificate(name, Verdict.VIOLATED, margin, where,
                       f"{n_bad} of {len(ev)} changes with z(t) in no set of the new "
                       f"scenario's families (full-state Assumption 2; worst level "
                       f"{1 - margin:.4g} in {near})", ev)


# --------------------------------------------------------------------------- claimed sets


@ellipsoids_only
@per_sample("state", "step")
def claimed_set_clearance(rec: Recording) -> Certificate:
    """Each step's claimed set (position projection + robot radius) is clear of every
    obstacle in force; a change step also needs the previous step's promised set clear of
    the obstacles in force before the change. Steps after a change at which the old
    sequence was kept get the paper's d and eps recomputed, but are not exempt."""
    name = "claimed_set_clearance"
    tol = check_tol(rec)
    sets = getattr(rec, "sets", {}) or {}
    world = getattr(rec, "world", None)
    polys = obstacles(world)
    if not sets or not polys:
        return inconclusive(name, "no sets or no obstacles recorded")
    sw = switching_params(rec)
    d = float(sw.assumption2_d) if sw is not None else math.nan
    eps = float(sw.eps) if sw is not None else math.nan
    starts, scen = scenario_schedule(rec)
    rows: list[tuple[Any, ...]] = []
    n_steps = 0
    for robot in robots(rec):
        steps = frame(rec, "steps", robot)
        st = state_matrix(rec, robot)
        if steps is None or st is None:
            continue
        r = robot_radius(rec, robot)
        pos = _position(rec, robot)
        geo = _SetGeometry(rec, pos, r)
        z_ns, _, Z, _ = st
        s_ns, s_t = times(steps)
        per = period_index(starts, s_ns)
        fam = steps["family"].astype(str).to_numpy(dtype=object)
        ks = steps["k"].to_numpy(dtype=np.int64)
        logged = (steps["scenario"].to_numpy(dtype=np.int64) if "scenario" in steps
                  else np.full(len(steps), -1))
        modes = (steps["mode"].astype(str).to_numpy(dtype=object) if "mode" in steps
                 else np.full(len(steps), "", dtype=object))
        in_force = {int(x) for x in scen[np.unique(per)]}
        geo.prepare({(str(f), int(k)) for f, k in zip(fam, ks, strict=True)},
                    [p for p in polys if p.scenario in in_force])
        change_at = -1  # index of the step of the last change (for the paper's numbers)
        for n in range(len(steps)):
            n_steps += 1
            sc = int(scen[per[n]])
            changed = n > 0 and per[n] != per[n - 1]
            if changed:
                change_at = n
            kept_old = logged[n] >= 0 and int(logged[n]) != sc
            checks = [(str(fam[n]), int(ks[n]), sc, "claimed")]
            if changed and fam[n - 1]:
                kp = int(ks[n - 1]) if "local" in str(modes[n - 1]) else int(ks[n - 1]) - 1
                checks.append((str(fam[n - 1]), max(kp, 0), int(scen[per[n - 1]]),
                               "promised at t - dt"))
            paper = ""
            if kept_old and change_at >= 0:
                paper = _paper_numbers(z_ns, Z, pos, s_ns, change_at, n, polys, sc, d, eps)
            for f, k, scenario, what in checks:
                if not f:
                    rows.append((s_t[n], robot, f, k, what, "", -math.inf, -math.inf,
                                 kept_old, paper))
                    continue
                for poly in polys:
                    if poly.scenario != scenario:
                        continue
                    sep = geo.separation(f, k, poly)
                    if sep is None:  # the claimed set is not in the recording
                        rows.append((s_t[n], robot, f, k, what, poly.name, math.nan,
                                     math.nan, kept_old, paper))
                        continue
                    rows.append((s_t[n], robot, f, k, what, poly.name, sep[0] - r,
                                 sep[1] - r, kept_old, paper))
    if not rows:
        return inconclusive(name, "no steps with recorded states")
    ev = pd.DataFrame(rows, columns=["t", "robot", "family", "k", "set", "obstacle",
                                     "slack_lower", "slack_upper", "old_sequence_kept",
                                     "paper_argument"])
    missing = ev[np.isnan(ev["slack_lower"].to_numpy(dtype=float))]
    ev = ev[~np.isnan(ev["slack_lower"].to_numpy(dtype=float))].reset_index(drop=True)
    if not len(ev):
        return inconclusive(name, "no claimed set is in the recording")
    lo = ev["slack_lower"].to_numpy(dtype=float)
    up = ev["slack_upper"].to_numpy(dtype=float)
    i = int(np.argmin(lo))
    w = ev.iloc[i]
    margin = float(lo[i])
    where = (f"{fmt_t(w['t'])} robot {w['robot']}: {w['set']} "
             f"{set_name(str(w['family']), int(w['k'])) if w['family'] else '(no claim)'} vs "
             f"{w['obstacle'] or '-'}")
    kept = ev[ev["old_sequence_kept"].to_numpy(dtype=bool)]
    n_kept = int(kept[["t", "robot"]].drop_duplicates().shape[0]) if len(kept) else 0
    values = {"steps_old_sequence_kept": float(n_kept)}
    bad = ev[(lo < -tol) & (up < -tol)]
    if len(bad):
        n_bad = int(bad[["t", "robot"]].drop_duplicates().shape[0])
        n_bad_kept = int(bad[bad["old_sequence_kept"].to_numpy(dtype=bool)][["t", "robot"]]
                         .drop_duplicates().shape[0])
        extra = (f"; {n_bad_kept} of them after a change with z(t) in no set of the new "
                 f"scenario (old sequence kept; the paper's position-only argument "
                 f"{bad[bad['old_sequence_kept'].to_numpy(dtype=bool)]['paper_argument'].iloc[0]}"
                 f" does not certify the full state)" if n_bad_kept else "")
        return Certificate(name, Verdict.VIOLATED, margin, where,
                           f"{n_bad} of {n_steps} steps claim a set that overlaps an obstacle "
                           f"in force (grown by the robot radius; worst by "
                           f"{fmt_lo(-margin)} m){extra}", ev, values)
    if len(missing):
        m = missing.iloc[0]
        return Certificate(name, Verdict.INCONCLUSIVE, margin,
                           f"{fmt_t(m['t'])} robot {m['robot']}: "
                           f"{set_name(str(m['family']), int(m['k']))}",
                           f"{missing[['t', 'robot']].drop_duplicates().shape[0]} steps claim "
                           f"a set that is not recorded (no evidence of its clearance); the "
                           f"others are clear by >= {fmt_lo(margin)} m", ev, values)
    if margin < -tol:
        return Certificate(name, Verdict.INCONCLUSIVE, margin, where,
                           "separation bounds too loose to decide (lower bound "
                           f"{fmt_lo(margin)} m, upper bound >= 0)", ev, values)
    return Certificate(name, Verdict.HOLDS, margin, where,
                       f"{n_steps} steps: every claimed set (+ robot radius) clear of the "
                       f"obstacles in force by >= {fmt_lo(margin)} m ({n_kept} steps kept "
                       f"the old sequence after a change)", ev, values)


def _paper_numbers(z_ns: np.ndarray, Z: np.ndarray, pos: list[int], s_ns: np.ndarray,
                   change_at: int, n: int, polys: list[Polygon], sc: int, d: float,
                   eps: float) -> str:
    """The paper's numbers for the interval after a change, recomputed: distance of the
    position at the change to the new obstacles vs d (58), largest step since vs eps (37)."""
    i0 = int(np.searchsorted(z_ns, s_ns[change_at]))
    i1 = int(np.searchsorted(z_ns, s_ns[n]))
    if i0 >= len(Z) or i1 >= len(Z):
        return "(no state)"
    p0 = Z[i0, pos][None, :]
    dist = min((float(p.signed_distance(p0)[0]) for p in polys if p.scenario == sc),
               default=math.inf)
    P = Z[i0:i1 + 1][:, pos]
    step = float(np.max(np.linalg.norm(np.diff(P, axis=0), axis=1))) if len(P) > 1 else 0.0
    return (f"(position {dist:.3g} m from the new obstacles at the change vs d = {d:.4g}; "
            f"largest step {step:.3g} m vs eps = {eps:.4g})")
