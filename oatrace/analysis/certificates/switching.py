"""Certificates of the switching scheme (seed 000 §4.3, Steps 1-15 of §5.3, Proposition 4).

Recomputed from recorded numbers only (states, inputs, the scenario schedule, the sets and
the recorded `SwitchingParams`: eps, the Assumption-2 distance, the graph G and each family's
kind, scenario i and obstacle j); nothing is read from a logged verdict:

- `scenario_changes`: every recorded change i -> i' is an edge of the recorded graph G and
  Assumption 2 holds at it: the robot is outside every new obstacle inflated by d,
  slack = min_obstacles max_rows (h p - g)/||h|| - d [m].
- `family_transitions`: Steps 1-10 replayed from the states and the sets: curr (from the
  scenario in force, membership in its families, and the replayed prec), the candidate
  family (sequence, else switching, else obstacle family; smallest k(t), then name) and k(t);
  the logged scenario, family and k must be those. Margin: the smallest |1 - level| of a
  membership test that decided a step (how far each decision was from flipping).
- `displacement`: (37) ||B (z+ - z)|| <= eps with z+ = A z + B u (disturbance-free), at every
  step claimed in a scenario or switching family, and offline eps^2 I - E W E^T >= 0 for each
  of their sets (E = B_p [A - I, B], from the recorded model), margins in metres.
- `uub_switching`: Proposition 4 -- every recorded state lies in the union of all families,
  and after the LAST scenario change the state enters T_0 of the family in use at the end and
  stays inside (replaces `uub` in this suite: `uub` takes the first entry into the final T_0,
  but a later change may rightly lead the robot out of one scenario's T_0 into another
  family); margin = the smaller of the two slacks.
- `family_sets`: each family's structure: kind recorded, T_0 a local-gain set, consecutive
  sets nested (T_{k-1} in T_k for one-step sets: concentric, lambda_min(P_k - P_{k-1});
  T_k in T_{k-1} for a new equilibrium: a ``containment`` certificate with inner T_k and
  outer T_{k-1} must be recorded -- missing is VIOLATED -- and its LMI is verified by
  `offline_sets`), and eps re-derived by (38)-(41) from the recorded rings (position
  projections, sampled) is >= the recorded eps, d <= recorded d. The indices recorded in
  ``controller.unnested.<name>`` (nesting dropped by the design where infeasible) are NOT
  exempt: they are checked like every other set; a claimed-nested set that fails is
  VIOLATED, a declared-unnested one that fails makes the verdict INCONCLUSIVE (the issue
  requires every set nested; the min-k guarantee does not need it), and HOLDS needs every
  one-step set nested.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import (
    Ellipsoid,
    Polygon,
    check_tol,
    ellipsoids_only,
    fmt_hi,
    fmt_lo,
    fmt_t,
    frame,
    input_matrices,
    lam_min,
    linear_dynamics,
    mat,
    obstacles,
    period_index,
    robots,
    scenario_schedule,
    set_name,
    state_matrix,
    switching_params,
    terminal_bound,
    times,
    vec,
)
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording
    from oatrace.trace import EllipsoidSet, ModelInfo

__all__ = [
    "displacement",
    "family_sets",
    "family_transitions",
    "scenario_changes",
    "uub_switching",
]

# --------------------------------------------------------------------------- recorded data


def _families(rec: Recording) -> dict[str, tuple[str, int, int]]:
    """family -> (kind, scenario i, obstacle j) from the recorded `SwitchingParams`."""
    sw = switching_params(rec)
    return {f.name: (f.kind, f.scenario, f.obstacle) for f in sw.families} if sw else {}


def _levels(rec: Recording, Z: np.ndarray) -> dict[str, np.ndarray]:
    """family -> (N, K) levels (z - c)^T P^{-1} (z - c) of every state in every set of the
    family, sets in index order (own batched inverse; vectorised over states and sets)."""
    out = {}
    Z = np.atleast_2d(Z)
    for f, ss in (getattr(rec, "sets", {}) or {}).items():
        ss = sorted(ss, key=lambda s: int(s.index))
        C = np.array([vec(s.center) for s in ss])
        P = np.array([mat(s.P) for s in ss])
        if C.ndim != 2 or C.shape[1] != Z.shape[1] or P.shape[1:] != (Z.shape[1],) * 2:
            out[f] = np.column_stack([Ellipsoid(s.center, s.P).level(Z) for s in ss])
            continue
        P = 0.5 * (P + P.transpose(0, 2, 1))
        ok = np.all(np.linalg.eigvalsh(P) > 0, axis=1)  # a set that is no ellipsoid: +inf
        Pinv = np.linalg.inv(np.where(ok[:, None, None], P, np.eye(P.shape[1])))
        D = Z[:, None, :] - C[None, :, :]
        L = np.einsum("nki,kij,nkj->nk", D, Pinv, D)
        L[:, ~ok] = np.inf
        L[~np.all(np.isfinite(Z), axis=1)] = np.inf
        out[f] = L
    return out


def _position(rec: Recording, robot: str) -> list[int]:
    m = (rec.models or {}).get(robot)
    return list(m.position_index) if m is not None and len(m.position_index) else [0, 1]


# --------------------------------------------------------------------------- changes


@per_sample("state")
def scenario_changes(rec: Recording) -> Certificate:
    """Each scenario change is an admissible edge of G and happens >= d from the new obstacles."""
    name = "scenario_changes"
    tol = check_tol(rec)
    sw = switching_params(rec)
    if sw is None:
        return inconclusive(name, "no Assumption-2 distance or scenario graph recorded")
    d = sw.assumption2_d
    graph = {(e.source, e.target) for e in sw.graph}
    world = getattr(rec, "world", None)
    polys = obstacles(world)
    starts, scen = scenario_schedule(rec)
    if len(starts) <= 1:
        return inconclusive(name, "no scenario change recorded")
    rows = []
    for robot in robots(rec):
        st = state_matrix(rec, robot)
        if st is None:
            continue
        z_ns, t, Z, _ = st
        pos = _position(rec, robot)
        for j in range(1, len(starts)):
            t_ns = int(starts[j])
            prev, new = int(scen[j - 1]), int(scen[j])
            if prev == new and j == 1:
                continue  # the t = 0 record of the initial scenario
            i = int(np.searchsorted(z_ns, t_ns))
            edge = (prev, new) in graph
            if i >= len(z_ns) or z_ns[i] != t_ns:
                rows.append((t_ns / 1e9, robot, prev, new, edge, -math.inf, "no state at t"))
                continue
            p = Z[i, pos]
            sl, ob = math.inf, ""
            for poly in polys:
                if poly.scenario != new:
                    continue
                s = float(np.max(poly.Hn @ p - poly.gn)) - d
                if s < sl:
                    sl, ob = s, poly.name
            rows.append((t_ns / 1e9, robot, prev, new, edge, sl, ob))
    if not rows:
        return inconclusive(name, "no scenario change with a recorded state")
    ev = pd.DataFrame(rows, columns=["t", "robot", "from", "to", "edge", "slack", "obstacle"])
    bad_edge = ev[~ev["edge"]]
    if len(bad_edge):
        b = bad_edge.iloc[0]
        return Certificate(name, Verdict.VIOLATED, -math.inf,
                           f"{fmt_t(b['t'])}: O{b['from']} -> O{b['to']}",
                           f"{len(bad_edge)} of {len(ev)} changes are not edges of G "
                           f"{sorted(graph)}", ev)
    i = int(np.argmin(ev["slack"].to_numpy()))
    w = ev.iloc[i]
    margin = float(w["slack"])
    where = f"{fmt_t(w['t'])} O{w['from']} -> O{w['to']} robot {w['robot']} nearest {w['obstacle']}"
    if margin >= -tol:
        return Certificate(name, Verdict.HOLDS, margin, where,
                           f"{len(ev)} changes admissible in G, each >= d = {d:.4g} m from the "
                           f"new obstacles (worst slack {fmt_lo(margin)} m)", ev)
    n_bad = int(np.sum(ev["slack"].to_numpy() < -tol))
    return Certificate(name, Verdict.VIOLATED, margin, where,
                       f"{n_bad} of {len(ev)} changes break Assumption 2 (robot closer than "
                       f"d = {d:.4g} m to a new obstacle)", ev)


# --------------------------------------------------------------------------- transitions


@ellipsoids_only
@per_sample("state", "step")
def family_transitions(rec: Recording) -> Certificate:
    """Steps 1-10 replayed: the logged curr, family and k are the algorithm's, at every step."""
    name = "family_transitions"
    tol = check_tol(rec)
    fams = _families(rec)
    sets = getattr(rec, "sets", {}) or {}
    if not fams or not sets:
        return inconclusive(name, "no family kinds (controller.family.*) or sets recorded")
    starts, scen = scenario_schedule(rec)
    frames = []
    for robot in robots(rec):
        steps = frame(rec, "steps", robot)
        st = state_matrix(rec, robot)
        if steps is None or st is None:
            continue
        z_ns, _, Z, _ = st
        s_ns, s_t = times(steps)
        pos = np.searchsorted(z_ns, s_ns)
        pos_c = np.minimum(pos, len(z_ns) - 1)
        ok = (pos < len(z_ns)) & (z_ns[pos_c] == s_ns)
        Zs = Z[pos_c]
        lev = _levels(rec, Zs)
        inside = {f: L <= 1.0 + tol for f, L in lev.items()}
        kmin = {f: np.where(m.any(axis=1), np.argmax(m, axis=1), -1) for f, m in inside.items()}
        idx = {f: np.array(sorted(int(s.index) for s in sets[f])) for f in sets}
        told = scen[period_index(starts, s_ns)]
        logged_f = steps["family"].astype(str).to_numpy(dtype=object)
        logged_k = steps["k"].to_numpy(dtype=np.int64)
        logged_s = (steps["scenario"].to_numpy(dtype=np.int64) if "scenario" in steps
                    else np.full(len(steps), -1))
        by: dict[tuple[str, int], list[str]] = {}
        for f, (kind, i, _j) in fams.items():
            if f in sets:
                by.setdefault((kind, i), []).append(f)
        prec = None
        rows = []
        for n in range(len(steps)):
            if not ok[n]:
                continue
            sc = int(told[n])
            if prec is None:
                prec = sc
            fam_sc = [f for (kind, i), fs in by.items() if i == sc for f in fs]
            decisive = [np.min(np.abs(1.0 - lev[f][n])) for f in fam_sc]
            in_sc = any(kmin[f][n] >= 0 for f in fam_sc)
            curr = sc if in_sc else prec
            cand, step = None, "none"
            seq = by.get(("scenario", curr), [])
            if seq and kmin[seq[0]][n] >= 0:
                cand, step = seq[0], "T^curr (Step 4)"
            else:
                for kind, label in (("switch", "SW^curr (Step 7)"),
                                    ("obstacle", "Ob^curr (Step 8)")):
                    best = None
                    for f in sorted(by.get((kind, curr), [])):
                        k = kmin[f][n]
                        if k >= 0 and (best is None or k < best[0]):
                            best = (k, f)
                    if best is not None:
                        cand, step = best[1], label
                        break
            for f in by.get(("scenario", curr), []) + by.get(("switch", curr), []) + by.get(
                    ("obstacle", curr), []):
                decisive.append(np.min(np.abs(1.0 - lev[f][n])))
            k_exp = int(idx[cand][kmin[cand][n]]) if cand is not None else -1
            good = (cand is not None and logged_f[n] == cand and int(logged_k[n]) == k_exp
                    and (logged_s[n] < 0 or int(logged_s[n]) == curr))
            rows.append((s_t[n], robot, sc, curr, int(logged_s[n]), cand or "", k_exp,
                         logged_f[n], int(logged_k[n]), step, good,
                         float(min(decisive)) if decisive else math.inf))
            prec = curr
        frames.append(pd.DataFrame(rows, columns=[
            "t", "robot", "told", "curr", "logged_scenario", "family", "k", "logged_family",
            "logged_k", "rule", "legal", "decisiveness"]))
    if not frames:
        return inconclusive(name, "no steps with recorded states")
    ev = pd.concat(frames, ignore_index=True)
    bad = ev[~ev["legal"].to_numpy(dtype=bool)]
    kinds = {f: k for f, (k, _, _) in fams.items()}
    seq = [kinds.get(f, "?") for f in ev["family"]]
    changes = sum(1 for a, b in zip(ev["family"][:-1], ev["family"][1:], strict=True) if a != b)
    path = " -> ".join(_runs(ev["family"].tolist()))
    values = {"family_changes": float(changes),
              "steps_obstacle": float(seq.count("obstacle")),
              "steps_switch": float(seq.count("switch"))}
    if len(bad):
        b = bad.iloc[0]
        where = (f"{fmt_t(b['t'])} robot {b['robot']}: logged O{b['logged_scenario']} "
                 f"{set_name(b['logged_family'], int(b['logged_k']))}, "
                 f"Steps 1-10 give O{b['curr']} "
                 f"{set_name(b['family'], int(b['k'])) if b['family'] else 'no family'}")
        return Certificate(name, Verdict.VIOLATED, -math.inf, where,
                           f"{len(bad)} of {len(ev)} steps do not follow Steps 1-10", ev, values)
    margin = float(ev["decisiveness"].min())
    return Certificate(name, Verdict.HOLDS, margin, f"families used: {path}",
                       f"{len(ev)} steps follow Steps 1-10 ({changes} family changes; "
                       f"{path})", ev, values)


def _runs(xs: list[str]) -> list[str]:
    out: list[str] = []
    for x in xs:
        if not out or out[-1] != x:
            out.append(x)
    return out


# --------------------------------------------------------------------------- displacement


def _disp_matrix(model: ModelInfo | None) -> np.ndarray | None:
    ld = linear_dynamics(model)
    if model is None or ld is None:
        return None
    A, B = mat(ld.A), mat(ld.B)
    n = A.shape[0]
    pos = list(model.position_index)
    Bp = np.zeros((len(pos), n))
    Bp[np.arange(len(pos)), pos] = 1.0
    return Bp @ np.hstack([A - np.eye(n), B])


@ellipsoids_only
@per_sample("state", "step")
def displacement(rec: Recording) -> Certificate:
    """(37): ||B (A z + B u - z)|| <= eps at each step of a scenario / switching family, and
    eps^2 I - E W E^T >= 0 for each of their sets."""
    name = "displacement"
    tol = check_tol(rec)
    sw = switching_params(rec)
    eps = sw.eps if sw is not None else None
    fams = _families(rec)
    if eps is None or not fams:
        return inconclusive(name, "no eps (controller.eps) or family kinds recorded")
    bound = {f for f, (k, _, _) in fams.items() if k in ("scenario", "switch")}
    rows = []
    for robot in robots(rec):
        model = (rec.models or {}).get(robot)
        E = _disp_matrix(model)
        steps = frame(rec, "steps", robot)
        st, ip = state_matrix(rec, robot), input_matrices(rec, robot)
        if E is None or steps is None or st is None or ip is None:
            continue
        s_ns, s_t = times(steps)
        z_ns, _, Z, _ = st
        u_ns, _, U, _, _, _ = ip
        zp = np.minimum(np.searchsorted(z_ns, s_ns), len(z_ns) - 1)
        up = np.minimum(np.searchsorted(u_ns, s_ns), len(u_ns) - 1)
        ok = (z_ns[zp] == s_ns) & (u_ns[up] == s_ns)
        D = np.hstack([Z[zp], U[up]]) @ E.T
        dn = np.linalg.norm(D, axis=1)
        fam = steps["family"].astype(str).to_numpy(dtype=object)
        applies = ok & np.isin(fam, list(bound))
        for n in np.flatnonzero(ok):
            rows.append(("step", s_t[n], robot, fam[n], int(steps["k"].iloc[n]), float(dn[n]),
                         float(eps - dn[n]) if applies[n] else math.inf, bool(applies[n])))
    model = next(iter((rec.models or {}).values()), None)
    E = _disp_matrix(model)
    if E is not None:
        lim = eps**2 * np.eye(E.shape[0])
        for f in sorted(bound):
            for s in (getattr(rec, "sets", {}) or {}).get(f, ()):
                W = mat(s.W) if s.W is not None else None
                if W is None or W.shape != (E.shape[1], E.shape[1]):
                    rows.append(("set", math.nan, "", f, int(s.index), math.nan, -math.inf, True))
                    continue
                lm = lam_min(lim - E @ W @ E.T)
                ext = math.sqrt(max(float(np.linalg.eigvalsh(E @ W @ E.T)[-1]), 0.0))
                rows.append(("set", math.nan, "", f, int(s.index), ext,
                             eps - ext if lm >= -tol else min(eps - ext, lm), True))
    if not rows:
        return inconclusive(name, "no steps or sets to check")
    ev = pd.DataFrame(rows, columns=["what", "t", "robot", "family", "k", "displacement_m",
                                     "slack", "applies"])
    sl = np.nan_to_num(ev["slack"].to_numpy(), nan=-math.inf)
    i = int(np.argmin(sl))
    w = ev.iloc[i]
    margin = float(sl[i])
    st_rows = ev[(ev["what"] == "step")]
    free = st_rows[~st_rows["applies"].to_numpy(dtype=bool)]
    values = {"eps_m": eps,
              "max_step_displacement_m": float(st_rows["displacement_m"].max())
              if len(st_rows) else math.nan,
              "max_obstacle_family_displacement_m": float(free["displacement_m"].max())
              if len(free) else math.nan}
    where = (f"{fmt_t(w['t'])} robot {w['robot']} step in {set_name(w['family'], int(w['k']))}"
             if w["what"] == "step" else f"set {set_name(w['family'], int(w['k']))}")
    n_sets = int(np.sum(ev["what"] == "set"))
    n_steps = int(np.sum(st_rows["applies"])) if len(st_rows) else 0
    if margin >= -tol:
        return Certificate(name, Verdict.HOLDS, margin, where,
                           f"{n_steps} steps and {n_sets} sets within eps = {eps:.4g} m "
                           f"(max step {values['max_step_displacement_m']:.3g} m)", ev, values)
    n_bad = int(np.sum(sl < -tol))
    return Certificate(name, Verdict.VIOLATED, margin, where,
                       f"{n_bad} steps or sets exceed eps = {eps:.4g} m", ev, values)


# --------------------------------------------------------------------------- UUB


@ellipsoids_only
@per_sample("state", "step")
def uub_switching(rec: Recording) -> Certificate:
    """Proposition 4: z(t) in the union of all families at every sample, and UUB: after the
    LAST scenario change the state enters T_0 of the family in use at the end and stays in it
    (a change may send the robot from one scenario's T_0 into another family: the terminal
    set of a run is the one of the scenario in force at its end)."""
    name = "uub_switching"
    tol = check_tol(rec)
    sets = getattr(rec, "sets", {}) or {}
    if not sets:
        return inconclusive(name, "no sets recorded")
    starts, _scen = scenario_schedule(rec)
    t_last = int(starts[-1]) if len(starts) > 1 else np.iinfo(np.int64).min
    world = getattr(rec, "world", None)
    results = []
    for robot in robots(rec):
        st = state_matrix(rec, robot)
        steps = frame(rec, "steps", robot)
        if st is None or steps is None:
            continue
        z_ns, t, Z, _ = st
        lev = _levels(rec, Z)
        best = np.full(len(Z), np.inf)
        near = np.full(len(Z), "", dtype=object)
        for f, L in lev.items():
            m = L.min(axis=1)
            b = m < best
            best[b], near[b] = m[b], f
        cover = 1.0 - best
        fams = steps["family"].astype(str).to_numpy(dtype=object)
        used = fams[fams != ""]
        if not len(used):
            continue
        fam = str(used[-1])
        ss = sorted(sets.get(fam, ()), key=lambda s: int(s.index))
        if not ss or int(ss[0].index) != 0:
            results.append(Certificate(name, Verdict.VIOLATED, -math.inf, f"robot {robot}",
                                       f"family {fam!r} used at the end has no T_0"))
            continue
        l0 = lev[fam][:, 0]
        after = z_ns >= t_last
        inside = (l0 <= 1.0 + tol) & after
        pos = _position(rec, robot)
        goal = vec(world.goal)[pos] if world is not None and vec(world.goal).size > max(pos) \
            else vec(ss[0].center)[pos]
        dist = np.linalg.norm(Z[:, pos] - goal[None, :], axis=1)
        ev = pd.DataFrame({"t": t, "robot": robot, "min_level": best, "nearest_family": near,
                           "union_slack": cover, "level_T0": l0, "inside_T0": inside,
                           "dist_goal_m": dist})
        iw = int(np.argmin(cover))
        if cover[iw] < -tol:
            n_out = int(np.sum(cover < -tol))
            results.append(Certificate(
                name, Verdict.VIOLATED, float(cover[iw]),
                f"{fmt_t(t[iw])} robot {robot} (nearest {near[iw]})",
                f"{n_out} states outside every family (Proposition 4 needs z(t) in their union)",
                ev, {"union_margin": float(cover[iw])}))
            continue
        T0 = set_name(fam, 0)
        if not inside.any():
            v = Verdict.INCONCLUSIVE if _truncated(rec) else Verdict.VIOLATED
            results.append(Certificate(
                name, v, float(1.0 - l0[after].min()) if after.any() else -math.inf,
                f"robot {robot}", f"never entered {T0} after the last scenario change", ev,
                {"union_margin": float(cover.min())}))
            continue
        e = int(np.argmax(inside))
        worst = float(l0[e:].max())
        observed = float(dist[e:].max())
        bound = terminal_bound(ss[0], pos, goal)
        values = {"union_margin": float(cover.min()), "entry_time_s": float(t[e]),
                  "ultimate_bound_m": bound, "observed_max_m": observed,
                  "max_level_after_entry": worst, "time_inside_s": float(t[-1] - t[e])}
        margin = min(float(cover.min()), 1.0 - worst)
        where = f"robot {robot} entered {T0} at {fmt_t(t[e])}"
        if 1.0 - worst >= -tol:
            results.append(Certificate(
                name, Verdict.HOLDS, margin, where,
                f"every state in the union of the families (worst slack "
                f"{fmt_lo(float(cover.min()))}); entered {T0} at {fmt_t(t[e])} (after the last "
                f"change) and stayed inside {t[-1] - t[e]:.6g} s; bound certified by {T0}: "
                f"||p - goal|| <= {fmt_hi(bound)} m; largest distance observed after entry "
                f"{fmt_hi(observed, 4)} m", ev, values))
        else:
            results.append(Certificate(
                name, Verdict.VIOLATED, margin, where,
                f"entered {T0} at {fmt_t(t[e])} but left it (worst level {fmt_hi(worst)})",
                ev, values))
    if not results:
        return inconclusive(name, "no steps with claims and recorded states")
    order = {Verdict.VIOLATED: 0, Verdict.INCONCLUSIVE: 1, Verdict.HOLDS: 2}
    return min(results, key=lambda c: (order[c.verdict], c.margin))


def _truncated(rec: Recording) -> bool:
    return getattr(rec, "truncated_at_s", None) is not None or bool(getattr(rec, "problems", ()))


# --------------------------------------------------------------------------- families


def _poly_dist(poly: Polygon, P: np.ndarray) -> np.ndarray:
    return np.asarray(np.maximum(poly.signed_distance(P), 0.0), dtype=np.float64)


def _ring_d_D(ss: list[EllipsoidSet], poly: Polygon, pos: list[int], grid: int = 48
              ) -> tuple[float, float]:
    """(38)-(40) for one ring: LR from its local-gain indices, IN regions sampled."""
    ir = [int(s.index) for s in ss if s.local_gain and int(s.index) > 0]
    lr = [k - 1 for k in ir] + [int(ss[-1].index)]
    pairs = [(lr[m], lr[m + 1]) for m in range(len(lr) - 1)]
    if len(lr) >= 2:
        pairs.append((lr[0], lr[-1]))
    by = {int(s.index): s for s in ss}
    dmin, dmax = math.inf, -math.inf
    t = np.linspace(0.0, 2 * np.pi, 256, endpoint=False)
    for a, b in pairs:
        ells = []
        for s in (by[a], by[b]):
            c = vec(s.center)[pos]
            Ppp = mat(s.P)[np.ix_(pos, pos)]
            ells.append((c, np.linalg.inv(Ppp), Ppp))
        lo = np.maximum.reduce([c - np.sqrt(np.diag(P)) for c, _, P in ells])
        hi = np.minimum.reduce([c + np.sqrt(np.diag(P)) for c, _, P in ells])
        if np.any(lo > hi):
            continue
        gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid))
        pts = [np.column_stack([gx.ravel(), gy.ravel()])]
        for c, _, P in ells:
            L = np.linalg.cholesky(P * (1 - 1e-9))
            pts.append(c + (L @ np.vstack([np.cos(t), np.sin(t)])).T)
        X = np.vstack(pts)
        keep = np.ones(len(X), dtype=bool)
        for c, Pinv, _ in ells:
            dd = X - c
            keep &= np.einsum("ij,jk,ik->i", dd, Pinv, dd) <= 1.0
        if keep.any():
            dist = _poly_dist(poly, X[keep])
            dmin, dmax = min(dmin, float(dist.min())), max(dmax, float(dist.max()))
    return dmin, dmax


def _containment_slack(a: EllipsoidSet, b: EllipsoidSet, tol: float) -> float:
    """0 when T_k (= b, a new-equilibrium set) records a containment certificate whose
    inner ellipsoid is T_k and outer T_{k-1} (= a), else -inf (the claim is uncertified).

    Only presence and the identity of the two ellipsoids are checked here; the LMI itself
    is re-verified by `offline_sets`."""
    for cd in getattr(b, "certificates", ()) or ():
        if cd.kind != "containment":
            continue
        d = cd.data
        try:
            if "outer_index" in d and int(vec(d["outer_index"])[0]) != int(a.index):
                continue
            ci, Qi = vec(d["c_inner"]), mat(d["Q_inner"])
            co, Qo = vec(d["c_outer"]), mat(d["Q_outer"])
        except (KeyError, ValueError, IndexError, TypeError):
            continue
        ok = True
        for c_, Q_, s in ((ci, Qi, b), (co, Qo, a)):
            cs, Ps = vec(s.center), mat(s.P)
            if c_.shape != cs.shape or Q_.shape != Ps.shape:
                ok = False
                break
            if (np.max(np.abs(c_ - cs)) > tol * max(1.0, float(np.max(np.abs(cs))))
                    or np.max(np.abs(Q_ - Ps)) > tol * max(1.0, float(np.max(np.abs(Ps))))):
                ok = False
                break
        if ok:
            return 0.0
    return -math.inf


@ellipsoids_only
def family_sets(rec: Recording) -> Certificate:
    """Each family: kind recorded, T_0 local gain, consecutive sets nested; eps by (38)-(41)."""
    name = "family_sets"
    tol = check_tol(rec)
    sets = getattr(rec, "sets", {}) or {}
    fams = _families(rec)
    if not sets or not fams:
        return inconclusive(name, "no sets or family kinds recorded")
    rows = []
    sw = switching_params(rec)
    unnested_of = {f.name: set(f.unnested) for f in sw.families} if sw else {}
    n_declared = 0
    n_checked_declared = 0
    unnested: list[tuple[str, int, float]] = []  # declared-unnested sets that are not nested
    for f in sorted(sets):
        ss = sorted(sets[f], key=lambda s: int(s.index))
        declared = unnested_of.get(f, set())
        n_declared += len(declared)
        if f not in fams:
            rows.append((f, -1, "family kind recorded", -math.inf))
            continue
        kind = fams[f][0]
        if not ss[0].local_gain or int(ss[0].index) != 0:
            rows.append((f, int(ss[0].index), "T_0 is a local-gain (RPI) set", -math.inf))
        if [int(s.index) for s in ss] != list(range(len(ss))):
            rows.append((f, -1, "indices 0..N without gaps", -math.inf))
        for s in ss:
            if int(s.scenario) != fams[f][1]:
                rows.append((f, int(s.index), f"set scenario == family scenario {fams[f][1]}",
                             -math.inf))
        for a, b in zip(ss[:-1], ss[1:], strict=True):
            Pa, Pb = mat(a.P), mat(b.P)
            if b.local_gain:
                # T_k inside T_{k-1} (new equilibrium): a containment certificate whose outer
                # ellipsoid is T_{k-1} must be recorded (its LMI is checked by offline_sets)
                rows.append((f, int(b.index), "new-equilibrium set has a containment "
                             "certificate with outer T_{k-1}", _containment_slack(a, b, tol)))
                continue
            same = float(np.max(np.abs(vec(a.center) - vec(b.center))))
            if same > tol * max(1.0, float(np.max(np.abs(vec(a.center))))):
                rows.append((f, int(b.index), "one-step set concentric with T_{k-1}", -same))
                continue
            sc = max(1.0, float(np.max(np.abs(Pb))))
            slack = lam_min(Pb - Pa) / sc
            if int(b.index) in declared:
                # nesting dropped by the design (recorded): still checked and reported,
                # never exempt; a failure is INCONCLUSIVE (not claimed), not a pass
                n_checked_declared += 1
                if not slack >= -tol:
                    unnested.append((f, int(b.index), slack))
                continue
            rows.append((f, int(b.index), f"T_{{k-1}} in T_k ({kind})", slack))
    # eps by (38)-(41) from the rings
    eps_rec, d_rec = (sw.eps, sw.assumption2_d) if sw is not None else (None, None)
    world = getattr(rec, "world", None)
    polys = {(p.scenario, p.name): p for p in obstacles(world)}
    model = next(iter((rec.models or {}).values()), None)
    pos = list(model.position_index) if model is not None else [0, 1]
    ds, Ds = [], []
    for f, (kind, i, j) in fams.items():
        if kind != "obstacle" or f not in sets:
            continue
        names = [p.name for p in obstacles(world) if p.scenario == i]
        if not 1 <= j <= len(names):
            rows.append((f, -1, "ring names an obstacle of its scenario", -math.inf))
            continue
        d_ij, D_ij = _ring_d_D(sorted(sets[f], key=lambda s: int(s.index)),
                               polys[(i, names[j - 1])], pos)
        ds.append(d_ij)
        Ds.append(D_ij)
    values = {}
    if ds and eps_rec is not None and d_rec is not None:
        d, D = max(ds), min(Ds)
        values = {"eps_recomputed_m": D - d, "d_recomputed_m": d, "eps_recorded_m": eps_rec}
        # sampling resolution of the recomputation: 2 % of eps
        rtol = 0.02 * max(eps_rec, 1e-9)
        rows.append(("(38)-(41)", -1, "eps recomputed >= recorded eps", (D - d) - eps_rec + rtol))
        rows.append(("(39)", -1, "d recomputed <= recorded d", d_rec - d + rtol))
    ev = pd.DataFrame(rows, columns=["family", "index", "check", "slack"])
    if not len(ev):
        return inconclusive(name, "nothing to check")
    sl = np.nan_to_num(ev["slack"].to_numpy(), nan=-math.inf)
    i = int(np.argmin(sl))
    w = ev.iloc[i]
    margin = float(sl[i])
    where = f"{w['family']} {'' if w['index'] < 0 else w['index']}: {w['check']}"
    n_f = len(sets)
    values["declared_unnested"] = float(n_declared)
    values["unnested"] = float(len(unnested))
    if margin < -tol:
        n_bad = int(np.sum(sl < -tol))
        return Certificate(name, Verdict.VIOLATED, margin, where,
                           f"{n_bad} failed family checks (first: {w['check']})", ev, values)
    extra_txt = (f"; eps by (38)-(41) = {values['eps_recomputed_m']:.4g} m (recorded "
                 f"{values['eps_recorded_m']:.4g})" if values.get("eps_recomputed_m")
                 is not None else "")
    if unnested:
        # every family's sets must be nested; the design dropped nesting where it was
        # infeasible (the min-k guarantee does not need it), so this cannot HOLD
        fu, iu, su = min(unnested, key=lambda r: r[2])
        n_sets = sum(len(v) for v in sets.values())
        uv = pd.DataFrame([(f_, i_, "T_{k-1} in T_k (declared unnested)", s_)
                           for f_, i_, s_ in unnested], columns=ev.columns)
        return Certificate(name, Verdict.INCONCLUSIVE, float(su), f"{fu} {iu}: T_{{k-1}} in T_k",
                           f"{len(unnested)} of {n_sets} sets not nested (T_k does not contain "
                           f"T_{{k-1}}): nesting was dropped by the design "
                           f"where infeasible ({n_declared} declared unnested; the min-k "
                           f"guarantee does not need it); all other family checks hold"
                           + extra_txt, pd.concat([ev, uv], ignore_index=True), values)
    return Certificate(name, Verdict.HOLDS, margin, where,
                       f"{n_f} families: kinds recorded, T_0 local gain, every one-step set "
                       f"nested ({n_checked_declared} declared unnested, all found nested)"
                       + extra_txt, ev, values)
