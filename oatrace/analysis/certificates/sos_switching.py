"""Certificates of the multi-family SOS switching run (seed 000 section 6 on the unicycle;
issue 11): the routes the claimed sets promise are clear of the obstacles in force, and every
scenario change was admissible.

Recomputed from recorded numbers only (the v-form states, the steps' claims, the families'
``PolynomialSet`` data read by `oatrace.analysis.certificates.sos_loop`, the World's
obstacles per scenario, the robot radius and the ``ScenarioChange`` schedule); nothing is
read from a logged verdict, and no code of the run is shared:

- the ROUTE of a claim (F, k), k >= 0, is the sets F_0 .. F_k: from T_k the chain's steps
  lead through T_{k-1}, ... to T_0 and the rest law keeps T_0, so every set of the route is a
  place the robot may be while the claim's promise is kept. Each F_j's (x, y) projection is
  the ellipse {p : (p - c_p)^T W_j^{-1} (p - c_p) <= 1}, W_j = ((Q_j)^{-1})_pp, Q_j the
  shape of T_j (for j >= 1 the Schur complement of P_j); the route is CLEAR of a scenario
  when every such ellipse, grown by the robot radius r, misses every obstacle of that
  scenario. Route margin: min over j <= k and the obstacles of the separation LOWER bound of
  `switching_safety.separations` minus r [m] (a proof when >= 0); a route is BLOCKED when
  some separation's UPPER bound is below r (a proof of overlap), undecided otherwise.
- `sos_route_clearance`: every claiming step's route is clear of the scenario in force at
  that step (the recorded schedule, right-continuous), and the step's logged ``scenario``
  equals that scenario (a controller told another scenario than the one in force is
  violated). A single-scenario recording is checked the same way.
- `sos_switching_admissible`: every recorded change i -> i' at t_c has the recorded state
  z(t_c) (v-form) in a set F_k (level <= 1 + tol) whose route is clear of i', and the step
  at t_c claims such a set (its claim's route is clear of i' and contains z(t_c)). An event
  ``scenario_inadmissible`` (a change forced on the controller) is a violation. One scenario
  in the world: nothing to admit (holds); several and no change recorded: inconclusive.

Missing evidence (a claimed family or a route set not recorded, a state or step missing at
a change, disc obstacles, bounds too loose to decide) makes a verdict inconclusive, never
holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import (
    Polygon,
    check_tol,
    fmt_lo,
    fmt_t,
    frame,
    obstacles,
    period_index,
    robot_radius,
    robots,
    scenario_schedule,
    state_matrix,
    times,
)
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive
from oatrace.analysis.certificates.sos_loop import _Set, _sets, vform
from oatrace.analysis.certificates.switching_safety import separations

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

__all__ = ["sos_route_clearance", "sos_switching_admissible"]


@dataclass(frozen=True)
class _Routes:
    """Route bounds of one family under one scenario, per claim index k (arrays (n + 1,),
    n the family's largest recorded index): ``lower[k]`` = min over j <= k and the
    obstacles of (separation lower bound - r) [m] (NaN: a set j <= k is missing or not
    positive definite), ``upper[k]`` the same with the upper bounds, ``worst_j[k]`` and
    ``worst_obstacle[k]`` where the lower minimum is attained."""

    lower: np.ndarray
    upper: np.ndarray
    worst_j: np.ndarray
    worst_obstacle: np.ndarray

    def get(self, k: int) -> tuple[float, float, int, str]:
        """(lower, upper, j, obstacle) of claim k; (NaN, NaN, -1, "") beyond the family."""
        if not 0 <= k < len(self.lower):
            return math.nan, math.nan, -1, ""
        return (float(self.lower[k]), float(self.upper[k]), int(self.worst_j[k]),
                str(self.worst_obstacle[k]))


def _projection(S: _Set) -> tuple[np.ndarray, np.ndarray] | None:
    """(c_p (2,), W (2, 2)) of T_k's (x, y) projection; None when Q is not positive
    definite (the set is not bounded: no clearance can be proven)."""
    Q = 0.5 * (S.Q + S.Q.T)
    if not np.all(np.isfinite(Q)) or np.linalg.eigvalsh(Q)[0] <= 0:
        return None
    W = np.linalg.inv(Q)[:2, :2]
    return S.centre[:2].copy(), 0.5 * (W + W.T)


class _Geometry:
    """Route bounds per (family, scenario), computed once: one batched `separations` call
    per family and obstacle, then the prefix minimum over j."""

    def __init__(self, rec: Recording, radius: float) -> None:
        self.sets = _sets(rec)
        self.radius = radius
        self.polys: dict[int, list[Polygon]] = {}
        for p in obstacles(getattr(rec, "world", None)):
            self.polys.setdefault(p.scenario, []).append(p)
        self._routes: dict[tuple[str, int], _Routes] = {}

    def routes(self, family: str, scenario: int) -> _Routes | None:
        """The route bounds of a recorded family under a scenario (None: family not
        recorded, or no set of it)."""
        key = (family, scenario)
        if key in self._routes:
            return self._routes[key]
        chain = self.sets.get(family) or {}
        if not chain:
            return None
        n = max(chain) + 1
        proj = {k: pw for k, S in chain.items() if (pw := _projection(S)) is not None}
        ok = sorted(proj)
        lo = np.full(n, math.inf)
        up = np.full(n, math.inf)
        which = np.full(n, "", dtype=object)
        if ok:
            C = np.array([proj[k][0] for k in ok])
            W = np.array([proj[k][1] for k in ok])
            for poly in self.polys.get(scenario, []):
                a, b = separations(C, W, poly, upper_below=self.radius)
                a, b = a - self.radius, b - self.radius
                idx = np.asarray(ok)
                better = a < lo[idx]
                which[idx[better]] = poly.name
                lo[idx] = np.minimum(lo[idx], a)
                up[idx] = np.minimum(up[idx], b)
        bad = np.ones(n, dtype=bool)
        bad[ok] = False
        lo[bad], up[bad] = math.nan, math.nan
        # prefix over j <= k; np.minimum propagates NaN: a missing set poisons longer routes
        plo, pup = np.minimum.accumulate(lo), np.minimum.accumulate(up)
        pj = np.zeros(n, dtype=np.int64)
        best = 0
        for k in range(n):
            if lo[k] < lo[best]:
                best = k
            pj[k] = best
        pob = which[pj]
        r = _Routes(plo, pup, pj, pob)
        self._routes[key] = r
        return r

    def status(self, family: str, k: int, scenario: int, tol: float
               ) -> tuple[str, float, float, int, str]:
        """("clear" | "blocked" | "undecided" | "missing", lower, upper, j, obstacle) of
        the route of claim (family, k) under a scenario."""
        rt = self.routes(family, scenario)
        if rt is None:
            return "missing", math.nan, math.nan, -1, ""
        lo, up, j, ob = rt.get(k)
        if math.isnan(lo):
            return "missing", lo, up, j, ob
        if lo >= -tol:
            return "clear", lo, up, j, ob
        if up < -tol:
            return "blocked", lo, up, j, ob
        return "undecided", lo, up, j, ob


def _world_problem(rec: Recording) -> str:
    world = getattr(rec, "world", None)
    if world is None:
        return "no world recorded"
    if getattr(world, "discs", ()):
        return f"{len(world.discs)} disc obstacles (this certificate checks polygons only)"
    if not world.obstacles:
        return "no obstacles recorded"
    return ""


def _steps(rec: Recording, robot: str
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """(t_ns, t, family, k, logged scenario (-1: not logged)) of one robot's steps."""
    steps = frame(rec, "steps", robot)
    if steps is None:
        return None
    s_ns, t = times(steps)
    fam = steps["family"].astype(str).to_numpy(dtype=object)
    ks = steps["k"].to_numpy(dtype=np.int64)
    logged = (steps["scenario"].to_numpy(dtype=np.int64) if "scenario" in steps
              else np.full(len(steps), -1, dtype=np.int64))
    return s_ns, t, fam, ks, logged


def _label(family: str, k: int) -> str:
    return f"T^{family}_{k}"


@per_sample("step")
def sos_route_clearance(rec: Recording) -> Certificate:
    """Every claiming step's route F_0..F_k (+ robot radius) clear of the obstacles of the
    scenario in force at that step, and the step's logged scenario that scenario. Margin:
    the smallest route margin [m] (-inf at a step that logs another scenario)."""
    name = "sos_route_clearance"
    tol = check_tol(rec)
    problem = _world_problem(rec)
    if problem:
        return inconclusive(name, problem)
    starts, scen = scenario_schedule(rec)
    known = {int(x) for x in rec.world.scenarios} if rec.world is not None else set()
    rows: list[tuple[Any, ...]] = []
    unclaimed = 0
    for robot in robots(rec):
        st = _steps(rec, robot)
        if st is None:
            continue
        s_ns, t, fam, ks, logged = st
        geo = _Geometry(rec, robot_radius(rec, robot))
        sc = scen[period_index(starts, s_ns)]
        for n in range(len(s_ns)):
            k = int(ks[n])
            if k < 0:
                unclaimed += 1
                continue
            status, lo, up, j, ob = geo.status(str(fam[n]), k, int(sc[n]), tol)
            if int(sc[n]) not in known:  # its obstacles are not in the world: no evidence
                status, lo, up, j, ob = "unknown scenario", math.nan, math.nan, -1, ""
            if int(logged[n]) != int(sc[n]):
                status, lo = "wrong scenario", -math.inf
            rows.append((t[n], robot, str(fam[n]), k, int(sc[n]), int(logged[n]), status,
                         lo, up, j, ob))
    note = f"; {unclaimed} steps claim no set (k < 0)" if unclaimed else ""
    if not rows:
        return inconclusive(name, f"no step claims a set{note}")
    ev = pd.DataFrame(rows, columns=["t", "robot", "family", "k", "scenario",
                                     "logged_scenario", "route", "slack", "slack_upper",
                                     "worst_j", "obstacle"])
    sl = ev["slack"].to_numpy(dtype=float)
    decided = ~np.isnan(sl)
    margin = float(np.min(sl[decided])) if decided.any() else math.nan
    values = {"claims": float(len(ev)), "scenarios": float(ev["scenario"].nunique()),
              "route_margin_m": float(np.min(sl[decided & np.isfinite(sl)]))
              if (decided & np.isfinite(sl)).any() else math.nan}

    def where_of(r: Any) -> str:
        if r["route"] == "wrong scenario":
            return (f"{fmt_t(r['t'])} robot {r['robot']}: logged scenario "
                    f"{r['logged_scenario']}, in force {r['scenario']}")
        return (f"{fmt_t(r['t'])} robot {r['robot']}: route of {_label(r['family'], r['k'])}, "
                f"{_label(r['family'], r['worst_j'])} vs {r['obstacle'] or '-'} "
                f"(scenario {r['scenario']})")

    w = ev[decided].iloc[int(np.argmin(sl[decided]))] if decided.any() else ev.iloc[0]
    wrong = ev[ev["route"] == "wrong scenario"]
    blocked = ev[ev["route"] == "blocked"]
    if len(wrong) or len(blocked):
        parts = []
        if len(blocked):
            b = blocked.iloc[int(np.argmin(blocked["slack"].to_numpy(dtype=float)))]
            parts.append(f"{len(blocked)} of {len(ev)} claims have a route set that overlaps "
                         f"an obstacle in force (+ robot radius): worst "
                         f"{_label(b['family'], b['worst_j'])} on the route of "
                         f"{_label(b['family'], b['k'])} at {fmt_t(b['t'])} vs {b['obstacle']} "
                         f"of scenario {b['scenario']} (separation - r <= "
                         f"{b['slack_upper']:.4g} m)")
        if len(wrong):
            x = wrong.iloc[0]
            parts.append(f"{len(wrong)} steps log another scenario than the one in force "
                         f"(first {fmt_t(x['t'])}: logged {x['logged_scenario']}, in force "
                         f"{x['scenario']})")
        return Certificate(name, Verdict.VIOLATED, margin, where_of(w),
                           "; ".join(parts) + note, ev, values, tol)
    missing = ev[ev["route"] == "missing"]
    if len(missing):
        m = missing.iloc[0]
        return Certificate(name, Verdict.INCONCLUSIVE, margin,
                           f"{fmt_t(m['t'])} robot {m['robot']}: {_label(m['family'], m['k'])}",
                           f"{len(missing)} claims have a route with a set that is not "
                           f"recorded or not usable (first {_label(m['family'], m['k'])} at "
                           f"{fmt_t(m['t'])}: no evidence of its clearance){note}", ev, values,
                           tol)
    unknown = ev[ev["route"] == "unknown scenario"]
    if len(unknown):
        u = unknown.iloc[0]
        return Certificate(name, Verdict.INCONCLUSIVE, margin,
                           f"{fmt_t(u['t'])} robot {u['robot']}: scenario {u['scenario']}",
                           f"{len(unknown)} claims under a scenario the world does not list "
                           f"(first {u['scenario']} at {fmt_t(u['t'])}: its obstacles are "
                           f"unknown){note}", ev, values, tol)
    undecided = ev[ev["route"] == "undecided"]
    if len(undecided):
        return Certificate(name, Verdict.INCONCLUSIVE, margin, where_of(w),
                           f"{len(undecided)} routes: separation bounds too loose to decide "
                           f"(lower bound {fmt_lo(margin)} m, upper bound >= 0){note}", ev,
                           values, tol)
    fams = sorted(set(ev["family"]))
    n_sc = int(values["scenarios"])
    return Certificate(name, Verdict.HOLDS, margin, where_of(w),
                       f"{len(ev)} claims in {len(fams)} famil{'y' if len(fams) == 1 else 'ies'} "
                       f"({', '.join(fams)}) under {n_sc} scenario{'' if n_sc == 1 else 's'}: "
                       f"every route set F_0..F_k "
                       f"(+ robot radius) clear of the obstacles in force by >= "
                       f"{fmt_lo(margin)} m, every logged scenario the one in force{note}",
                       ev, values, tol)


def _admissible_sets(geo: _Geometry, scenario: int, xi: np.ndarray, tol: float
                     ) -> tuple[float, str, int]:
    """(min level, family, k) of xi over the sets whose route is clear of the scenario
    (inf, "", -1 when there is none)."""
    best = (math.inf, "", -1)
    for fam, chain in geo.sets.items():
        for k in sorted(chain):
            if geo.status(fam, k, scenario, tol)[0] != "clear":
                continue
            e = xi - chain[k].centre
            lv = float(e @ chain[k].Q @ e)
            if lv < best[0]:
                best = (lv, fam, k)
    return best


_CLAIM_PROBLEM = {
    "blocked": "claims a set whose route is not clear of the new scenario",
    "outside": "claims a set that does not contain z(t_c)",
    "no claim": "claims no set (k < 0)",
}


@per_sample("state", "step")
def sos_switching_admissible(rec: Recording) -> Certificate:
    """Every recorded scenario change i -> i' at t_c: z(t_c) in a set whose route is clear
    of i', and the step at t_c claims such a set; a forced change (event
    ``scenario_inadmissible``) is violated. Per change the slack is
    min(1 - level of z(t_c) in the claimed set, the claim's route margin under i' [m])."""
    name = "sos_switching_admissible"
    tol = check_tol(rec)
    world = getattr(rec, "world", None)
    evs = rec.events() if hasattr(rec, "events") else None
    if evs is not None and len(evs):
        forced = evs[evs["kind"].astype(str) == "scenario_inadmissible"]
        if len(forced):
            f0 = forced.iloc[0]
            t0 = float(f0["t_ns"]) / 1e9
            return Certificate(name, Verdict.VIOLATED, -math.inf, fmt_t(t0),
                               f"{len(forced)} scenario changes forced although not admissible "
                               f"(event scenario_inadmissible; first at {fmt_t(t0)}: "
                               f"{f0['text']})", None, {"forced_changes": float(len(forced))},
                               tol)
    starts, scen = scenario_schedule(rec)
    changes = [(int(starts[j]), int(scen[j - 1]), int(scen[j])) for j in range(1, len(starts))
               if scen[j] != scen[j - 1]]
    known = {int(s) for s in world.scenarios} if world is not None else set()
    if not changes:
        if len(known) <= 1:
            return Certificate(name, Verdict.HOLDS, math.inf, None,
                               "one scenario: no change to admit", None, {"changes": 0.0}, tol)
        return inconclusive(name, f"{len(known)} scenarios in the world and no scenario "
                            "change recorded")
    problem = _world_problem(rec)
    if problem:
        return inconclusive(name, problem)
    rows: list[dict[str, Any]] = []
    for robot in robots(rec):
        st, steps = state_matrix(rec, robot), _steps(rec, robot)
        if st is None or steps is None or st[2].shape[1] != 8:
            continue
        z_ns, _t, Z, _ = st
        s_ns, _st, fam, ks, _logged = steps
        geo = _Geometry(rec, robot_radius(rec, robot))
        for t_ns, prev, new in changes:
            i = int(np.searchsorted(z_ns, t_ns))
            n = int(np.searchsorted(s_ns, t_ns))
            f, k = (str(fam[n]), int(ks[n])) if n < len(s_ns) and s_ns[n] == t_ns else ("", -2)
            row: dict[str, Any] = {"t": t_ns / 1e9, "robot": robot, "from": prev, "to": new,
                                   "family": f, "k": k, "claim_level": math.nan,
                                   "route_margin_m": math.nan, "admissible_family": "",
                                   "admissible_k": -1, "admissible_level": math.inf,
                                   "claim": "", "slack": math.nan}
            rows.append(row)
            if new not in known:
                row["claim"] = f"scenario {new} is not in the world (its obstacles unknown)"
                continue
            if i >= len(z_ns) or z_ns[i] != t_ns or k == -2:
                row["claim"] = "no state or no step recorded at the change"
                continue
            xi = vform(Z[i:i + 1])[0]
            lv, bf, bk = _admissible_sets(geo, new, xi, tol)
            row.update(admissible_family=bf, admissible_k=bk, admissible_level=lv)
            if k < 0:
                row.update(claim="no claim", slack=-math.inf)
                continue
            status, lo, _up, _j, _ob = geo.status(f, k, new, tol)
            S = geo.sets.get(f, {}).get(k)
            if S is None or status == "missing":
                row["claim"] = f"{_label(f, k)} or a set of its route is not recorded"
                continue
            e = xi - S.centre
            clv = float(e @ S.Q @ e)
            slack = min(1.0 - clv, lo)
            row.update(claim_level=clv, route_margin_m=lo, slack=slack)
            if 1.0 - clv < -tol:
                row["claim"] = "outside"
            elif status == "blocked":
                row["claim"] = "blocked"
            elif status == "undecided":
                row.update(claim="the claim's route bounds are too loose to decide",
                           slack=math.nan)
            else:
                row["claim"] = "admitted"
    if not rows:
        return inconclusive(name, "no recast states (8,) with steps recorded")
    ev = pd.DataFrame(rows)
    sl = ev["slack"].to_numpy(dtype=float)
    values = {"changes": float(len(ev))}
    decided = ~np.isnan(sl)
    margin = float(np.min(sl[decided])) if decided.any() else math.nan

    def where_of(r: Any) -> str:
        claim = _label(r["family"], r["k"]) if r["k"] >= 0 else "no claim"
        return f"{fmt_t(r['t'])} O{r['from']} -> O{r['to']} robot {r['robot']} ({claim})"

    bad = ev[ev["claim"].isin(list(_CLAIM_PROBLEM))]
    if len(bad):
        b = bad.iloc[int(np.argmin(bad["slack"].to_numpy(dtype=float)))]
        near = (f"z(t_c) is in {_label(b['admissible_family'], b['admissible_k'])}, admissible"
                if b["admissible_level"] <= 1.0 + tol else
                "z(t_c) is in no admissible set (the change should have been deferred)")
        if b["admissible_k"] >= 0:
            near += (f" (nearest admissible {_label(b['admissible_family'], b['admissible_k'])}"
                     f", level {b['admissible_level']:.4g})")
        else:
            near += " (no set of any family has a route clear of the new scenario)"
        return Certificate(name, Verdict.VIOLATED, margin, where_of(b),
                           f"{len(bad)} of {len(ev)} changes not admissible: at "
                           f"{fmt_t(b['t'])} the step {_CLAIM_PROBLEM[str(b['claim'])]}; "
                           f"{near}", ev, values, tol)
    if not decided.all():
        u = ev[~decided].iloc[0]
        return Certificate(name, Verdict.INCONCLUSIVE, margin, where_of(u),
                           f"{int((~decided).sum())} of {len(ev)} changes cannot be decided "
                           f"(first at {fmt_t(u['t'])}: {u['claim']})", ev, values, tol)
    w = ev.iloc[int(np.argmin(sl))]
    return Certificate(name, Verdict.HOLDS, margin, where_of(w),
                       f"{len(ev)} changes, each with z(t_c) in the claimed set (worst level "
                       f"{ev['claim_level'].max():.4g} <= 1) whose route is clear of the new "
                       f"scenario's obstacles (worst by {fmt_lo(ev['route_margin_m'].min())} m)",
                       ev, values, tol)
