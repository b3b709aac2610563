"""Certificates of the decentralized robust RHC of seed 002 (family ``defoort``), recomputed
from the recording: the recorded states, inputs, `DefoortParams`, the World's discs, each
step's decision (``q_ref``, ``plan_t0``, ``coll``, ``com``; the plan's control points
``ctrl``) and the announced plans (``/controller/<id>/prediction``). The B-splines are
evaluated here with scipy's `BSpline` from the recorded knots and control points; nothing
imports the controller, the simulation or a solver.

Between samples a robot moves at most s_bar dt with s_bar = v_max + perturb_v (the model's
speed bound, itself checked by `defoort_perturbation`), so over [t_k, t_k+1]

    d(t) >= (d_k + d_k+1) / 2 - (s_i + s_j) dt / 2,   d(t) <= (d_k + d_k+1) / 2 + (s_i + s_j) dt / 2

for two robots (one robot and a fixed disc: s_j = 0). These bounds are what
`defoort_separation`, `defoort_links`, `defoort_clearance` and `defoort_conflict_sets` judge.

- `defoort_perturbation`: the velocity actually applied over each step (recovered exactly from
  consecutive states: heading change and chord) differs from the commanded input by at most
  (perturb_v, perturb_w);
- `defoort_separation`: every pair d >= d_safe along the continuous path;
- `defoort_links`: every edge of the graph d <= d_com along the continuous path;
- `defoort_clearance`: every robot's distance to every disc >= r_m + r, continuous;
- `defoort_plans`: each plan in force after an update satisfies, at its samples, the
  constraints of its problem against the plans actually announced (the speed and turn
  bounds tightened by (eps_v, eps_w), obstacles, collision and link with the robots of its
  recorded conflict sets, compatibility with its own announced plan, continuity), and the
  announced Prediction is that plan;
- `defoort_conflict_sets`: no pair left out of a conflict set at t_k came closer than d_safe
  (collision set) or farther than d_com (link set) over [t_k, t_k + T_p];
- `defoort_tracking`: the recorded reference is the plan in force and, after settle_s, the
  tracking error ||p - p_ref|| <= rho (the tube the planner's margins assume);
- `defoort_ism`: the recorded ISM surface is the integral recomputed from the states and
  the nominal inputs, the ISM term is the saturated law of it, the input their clipped sum;
- `defoort_arrival`: every robot ends within goal_tol of its target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from scipy.interpolate import BSpline

from oatrace.analysis.certificates._common import (
    check_tol,
    fmt_num,
    fmt_t,
    frame,
    input_matrices,
    make,
    robots,
    state_matrix,
)
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive
from oatrace.core import FloatArray
from oatrace.trace._params import DefoortParams

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

CONTINUITY_TOL = 1e-6
"""[m] a new plan starts where the plan in force was (equality of the problem), and a
Prediction / recorded reference equals the spline recomputed here, to this distance."""


@dataclass(frozen=True)
class _Run:
    p: DefoortParams
    ids: tuple[str, ...]
    t_ns: np.ndarray
    t: FloatArray
    Z: dict[str, FloatArray]
    dt: float
    radius: float
    discs: FloatArray  # (M, 3) cx, cy, r_m

    @property
    def s_bar(self) -> float:
        return float(self.p.v_max + self.p.perturb_v)


def _params(rec: Recording) -> DefoortParams | None:
    for m in (getattr(rec, "models", {}) or {}).values():
        if isinstance(m.params, DefoortParams):
            return m.params
    return None


def _run(rec: Recording) -> _Run | str:
    p = _params(rec)
    if p is None:
        return "not a defoort recording (no DefoortParams)"
    ids = tuple(p.robots)
    have = set(robots(rec))
    if not ids or not set(ids) <= have:
        return f"robots {sorted(set(ids) - have)} of the parameters have no states"
    mats = {r: state_matrix(rec, r) for r in ids}
    if any(v is None for v in mats.values()):
        return "a robot has no states"
    t_common = None
    for v in mats.values():
        assert v is not None
        t_common = v[0] if t_common is None else np.intersect1d(t_common, v[0])
    assert t_common is not None
    Z = {}
    for r, v in mats.items():
        assert v is not None
        idx = np.searchsorted(v[0], t_common)
        Z[r] = v[2][idx]
    model = rec.models[ids[0]]
    world = getattr(rec, "world", None)
    discs = np.array([[d.center[0], d.center[1], d.radius] for d in world.discs], float
                     ).reshape(-1, 3) if world is not None else np.zeros((0, 3))
    radius = float(model.radius) if model.radius is not None else 0.0
    return _Run(p, ids, t_common, t_common / 1e9, Z, float(model.dt), radius, discs)


def _interval_bounds(d: FloatArray, spread: float) -> tuple[FloatArray, FloatArray]:
    """(lower, upper) bound of a distance over each interval between samples (module doc);
    never looser than the samples themselves (data that break the speed bound would)."""
    mid = 0.5 * (d[:-1] + d[1:])
    lo = np.minimum(mid - spread, np.minimum(d[:-1], d[1:]))
    hi = np.maximum(mid + spread, np.maximum(d[:-1], d[1:]))
    return lo, hi


def _pairs(run: _Run) -> list[tuple[int, int]]:
    n = len(run.ids)
    return [(a, b) for a in range(n) for b in range(a + 1, n)]


def _dist(run: _Run, a: int, b: int) -> FloatArray:
    Za, Zb = run.Z[run.ids[a]], run.Z[run.ids[b]]
    return np.asarray(np.hypot(Za[:, 0] - Zb[:, 0], Za[:, 1] - Zb[:, 1]), float)


# --------------------------------------------------------------------------- motion


def _applied(Z: FloatArray, dt: float) -> FloatArray:
    """(N - 1, 2) the (v, w) held over each step that moves Z[k] to Z[k+1] exactly."""
    dth = np.diff(Z[:, 2])
    mid = Z[:-1, 2] + 0.5 * dth
    d = np.diff(Z[:, :2], axis=0)
    chord = d[:, 0] * np.cos(mid) + d[:, 1] * np.sin(mid)
    half = 0.5 * dth
    safe = np.where(np.abs(half) < 1e-9, 1.0, half)
    scale = np.where(np.abs(half) < 1e-9, 1.0, safe / np.sin(safe))
    lateral = -d[:, 0] * np.sin(mid) + d[:, 1] * np.cos(mid)
    return np.column_stack([chord * scale / dt, dth / dt, lateral])


def defoort_perturbation(rec: Recording) -> Certificate:
    """|v_applied - v| <= perturb_v, |w_applied - w| <= perturb_w at every step, and the
    motion is an arc of the unicycle (no sideways displacement)."""
    name = "defoort_perturbation"
    run = _run(rec)
    if isinstance(run, str):
        return inconclusive(name, run)
    tol = max(check_tol(rec), 1e-9)
    rows = []
    for r in run.ids:
        im = input_matrices(rec, r)
        if im is None:
            return inconclusive(name, f"robot {r} has no inputs")
        t_in, _, U = im[0], im[1], im[2]
        idx = np.searchsorted(t_in, run.t_ns[:-1])
        if np.any(idx >= len(t_in)) or np.any(t_in[np.minimum(idx, len(t_in) - 1)]
                                               != run.t_ns[:-1]):
            return inconclusive(name, f"robot {r}: inputs do not cover the state samples")
        A = _applied(run.Z[r], run.dt)
        dU = A[:, :2] - U[idx]
        slack = np.minimum(run.p.perturb_v - np.abs(dU[:, 0]),
                           run.p.perturb_w - np.abs(dU[:, 1]))
        # a sideways move is no unicycle arc: its excess is the slack
        arc = np.abs(A[:, 2]) > CONTINUITY_TOL
        slack = np.where(arc, np.minimum(slack, CONTINUITY_TOL - np.abs(A[:, 2])), slack)
        rows.append(pd.DataFrame({"robot": r, "t": run.t[:-1], "slack": slack}))
    ev = pd.concat(rows, ignore_index=True)
    w = ev.iloc[int(np.argmin(ev["slack"].to_numpy()))]
    return make(name, float(w["slack"]), tol, f"{fmt_t(w['t'])} robot {w['robot']}",
                f"{len(ev)} steps: applied velocity within (perturb_v, perturb_w) = "
                f"({run.p.perturb_v:g}, {run.p.perturb_w:g}) of the input",
                f"the applied velocity leaves the perturbation bound by {fmt_num(-w['slack'])}"
                f" (or the motion is not a unicycle arc)", ev)


def defoort_separation(rec: Recording) -> Certificate:
    """Every pair of robots at least d_safe apart along the continuous path."""
    name = "defoort_separation"
    run = _run(rec)
    if isinstance(run, str):
        return inconclusive(name, run)
    if len(run.ids) < 2 or len(run.t) < 2:
        return inconclusive(name, "fewer than two robots or two samples")
    rows = []
    for a, b in _pairs(run):
        lo, _ = _interval_bounds(_dist(run, a, b), run.s_bar * run.dt)
        rows.append(pd.DataFrame({"pair": f"{run.ids[a]}-{run.ids[b]}", "t": run.t[:-1],
                                  "slack": lo - run.p.d_safe}))
    ev = pd.concat(rows, ignore_index=True)
    w = ev.iloc[int(np.argmin(ev["slack"].to_numpy()))]
    return make(name, float(w["slack"]), check_tol(rec), f"{fmt_t(w['t'])} {w['pair']}",
                f"{len(rows)} pairs: d >= d_safe = {run.p.d_safe:g} m between samples too "
                f"(closest {fmt_num(w['slack'] + run.p.d_safe)} m)",
                f"pair {w['pair']} may come within {fmt_num(w['slack'] + run.p.d_safe)} m < "
                f"d_safe", ev)


def defoort_links(rec: Recording) -> Certificate:
    """Every edge of the communication graph at most d_com long along the continuous path."""
    name = "defoort_links"
    run = _run(rec)
    if isinstance(run, str):
        return inconclusive(name, run)
    edges = np.asarray(run.p.edges, dtype=np.int64).reshape(-1, 2)
    if not len(edges):
        return inconclusive(name, "the recording has no communication graph")
    rows = []
    for a, b in edges:
        _, hi = _interval_bounds(_dist(run, int(a), int(b)), run.s_bar * run.dt)
        rows.append(pd.DataFrame({"edge": f"{run.ids[a]}-{run.ids[b]}", "t": run.t[:-1],
                                  "slack": run.p.d_com - hi}))
    ev = pd.concat(rows, ignore_index=True)
    w = ev.iloc[int(np.argmin(ev["slack"].to_numpy()))]
    return make(name, float(w["slack"]), check_tol(rec), f"{fmt_t(w['t'])} {w['edge']}",
                f"{len(edges)} links: d <= d_com = {run.p.d_com:g} m between samples too "
                f"(longest {fmt_num(run.p.d_com - w['slack'])} m)",
                f"link {w['edge']} may stretch to {fmt_num(run.p.d_com - w['slack'])} m > d_com",
                ev)


def defoort_clearance(rec: Recording) -> Certificate:
    """Every robot's centre at least r_m + r from every disc along the continuous path."""
    name = "defoort_clearance"
    run = _run(rec)
    if isinstance(run, str):
        return inconclusive(name, run)
    if not len(run.discs):
        return inconclusive(name, "the recording has no obstacles")
    rows = []
    for r in run.ids:
        Z = run.Z[r]
        for m, o in enumerate(run.discs):
            c = np.hypot(Z[:, 0] - o[0], Z[:, 1] - o[1]) - o[2] - run.radius
            lo, _ = _interval_bounds(c, 0.5 * run.s_bar * run.dt)
            rows.append(pd.DataFrame({"robot": r, "disc": m, "t": run.t[:-1], "slack": lo}))
    ev = pd.concat(rows, ignore_index=True)
    w = ev.iloc[int(np.argmin(ev["slack"].to_numpy()))]
    return make(name, float(w["slack"]), check_tol(rec),
                f"{fmt_t(w['t'])} robot {w['robot']} disc {int(w['disc'])}",
                f"{len(run.ids)} robots x {len(run.discs)} discs: clear between samples too "
                f"(worst {fmt_num(w['slack'])} m)",
                f"robot {w['robot']} may enter disc {int(w['disc'])}'s clearance by "
                f"{fmt_num(-w['slack'])} m", ev)


# --------------------------------------------------------------------------- plans


@dataclass(frozen=True)
class _Update:
    t_ns: int
    t: float
    t0: float
    C: FloatArray
    coll: FloatArray
    com: FloatArray
    pred: FloatArray | None  # announced (n_s + 1, 3)


def _updates(rec: Recording, run: _Run, r: str) -> list[_Update] | str:
    st = frame(rec, "steps", r)
    if st is None or "update" not in st.columns:
        return f"robot {r}: no recorded updates"
    try:
        pl = rec.plans(r)
    except (KeyError, LookupError):
        return f"robot {r}: no recorded plans"
    cols = [c for c in pl.columns if str(c).startswith("ctrl[")]
    if len(cols) != 2:
        return f"robot {r}: the plans have no control points"
    preds = {int(m.t_ns): np.asarray(m.states, float)
             for m in (getattr(rec, "prediction_messages", {}) or {}).get(r, ())}
    N = len(run.ids)
    out = []
    upd = st[st["update"].notna()]
    for _, row in upd.iterrows():
        t_ns = int(row["t_ns"])
        C = pl.loc[pl["t_ns"] == t_ns, cols].to_numpy(float)
        C = C[~np.isnan(C).any(axis=1)]
        coll = np.array([row.get(f"coll[{q}]", np.nan) for q in range(N)], float)
        com = np.array([row.get(f"com[{q}]", np.nan) for q in range(N)], float)
        if not len(C) or np.isnan(coll).any() or np.isnan(com).any():
            return f"robot {r}: update at t={t_ns / 1e9:g} s lacks its plan or conflict sets"
        out.append(_Update(t_ns, t_ns / 1e9, float(row["plan_t0"]), C, coll, com,
                           preds.get(t_ns)))
    return out


def _spline(p: DefoortParams, C: FloatArray, tau: FloatArray
            ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """p, p', p'' of control points C at tau (held at rest after T_p, before 0 clipped)."""
    knots = np.asarray(p.knots, float)
    spl = BSpline(knots, C, 3, extrapolate=False)
    tc = np.clip(tau, 0.0, p.horizon_s)
    P = np.asarray(spl(tc), float)
    V = np.asarray(spl.derivative(1)(tc), float)
    A = np.asarray(spl.derivative(2)(tc), float)
    V[tau > p.horizon_s] = 0.0
    A[tau > p.horizon_s] = 0.0
    return P, V, A


def _announced(pred: FloatArray | None, shift: int, n_s: int) -> FloatArray | None:
    """The previous announced samples moved to the new update's samples (held at the end)."""
    if pred is None:
        return None
    idx = np.minimum(np.arange(n_s + 1) + shift, pred.shape[0] - 1)
    return pred[idx, :2]


def _plan_rows(rec: Recording, run: _Run) -> pd.DataFrame | str:
    p = run.p
    n_s, h = int(p.n_samples), p.horizon_s / p.n_samples
    shift = int(round(p.update_s / h))
    tau: FloatArray = np.arange(n_s + 1, dtype=np.float64) * h
    v_bar, w_bar = p.v_max - p.eps_v, p.w_max - p.eps_w
    gap = v_bar * h
    dec = p.scheme == "decentralized"
    dl = p.delta if dec else 0.0
    D_coll = p.d_safe + 2 * p.rho + dl + gap
    D_com = p.d_com - 2 * p.rho - dl - gap
    ups: dict[str, dict[int, _Update]] = {}
    for r in run.ids:
        got = _updates(rec, run, r)
        if isinstance(got, str):
            return got
        ups[r] = {x.t_ns: x for x in got}
    times = sorted(set().union(*[set(v) for v in ups.values()]))
    start = {r: run.Z[r][0, :2] for r in run.ids}
    rows = []
    for k, t_ns in enumerate(times):
        prev_t = times[k - 1] if k else None
        for n, r in enumerate(run.ids):
            found = ups[r].get(t_ns)
            if found is None:
                return f"robot {r} has no update at t={t_ns / 1e9:g} s"
            u = found
            P, V, A = _spline(p, u.C, u.t - u.t0 + tau)
            checks: dict[str, float] = {}
            vv = np.sum(V[1:] ** 2, axis=1)
            checks["speed"] = float(np.min(v_bar ** 2 - vv))
            cross = V[1:-1, 0] * A[1:-1, 1] - V[1:-1, 1] * A[1:-1, 0]
            checks["turn"] = float(np.min(w_bar * vv[:-1] - np.abs(cross))) if cross.size else 0.0
            for o in run.discs:
                R = run.radius + o[2] + p.rho + gap / 2
                checks["obstacle"] = min(checks.get("obstacle", np.inf), float(np.min(
                    np.hypot(P[1:, 0] - o[0], P[1:, 1] - o[1]) - R)))

            def announced(q: str, t_ns: int = t_ns, prev_t: int | None = prev_t
                          ) -> FloatArray | None:
                """What robot q announced for this update's samples: its plan of the
                previous update (the rest at its start before the first), or, centralized,
                its plan of this update."""
                if not dec:
                    w_ = ups[q][t_ns]
                    return _spline(p, w_.C, w_.t - w_.t0 + tau)[0]
                if prev_t is None:
                    return np.tile(start[q], (n_s + 1, 1))
                return _announced(ups[q][prev_t].pred, shift, n_s)

            for q_i, q in enumerate(run.ids):
                if q_i == n:
                    continue
                for kind, member, D, sign in (("collision", u.coll, D_coll, 1.0),
                                              ("link", u.com, D_com, -1.0)):
                    if member[q_i] < 0.5:
                        continue
                    Q = announced(q)
                    if Q is None:
                        checks["announced plan missing"] = math.nan
                        continue
                    d = np.hypot(*(P[1:] - Q[1:]).T)
                    checks[kind] = min(checks.get(kind, np.inf),
                                       float(np.min(sign * (d - D))))
            own = announced(r) if dec else None
            if dec:
                if own is None:
                    checks["announced plan missing"] = math.nan
                else:
                    checks["compatibility"] = float(np.min(
                        p.delta - np.hypot(*(P[1:] - own[1:]).T)))
                    checks["continuity"] = CONTINUITY_TOL - float(np.hypot(*(P[0] - own[0])))
            if u.pred is None:
                checks["prediction missing"] = math.nan
            else:
                checks["prediction"] = CONTINUITY_TOL - float(np.max(np.hypot(
                    *(u.pred[:, :2] - P).T)))
            missing = [c for c, v in checks.items() if math.isnan(v)]
            which = missing[0] if missing else min(checks, key=lambda c: checks[c])
            rows.append({"robot": r, "t_ns": t_ns, "t": u.t, "slack": checks[which],
                         "worst": which, "fallback": u.t0 < u.t - 1e-9})
    return pd.DataFrame(rows)


def plans_recheck(rec: Recording) -> pd.DataFrame | None:
    """Per update and robot: the slack of its plan's constraints (`defoort_plans`), for the
    solver-status policy (an inaccurate solve is accepted when its plan re-checks)."""
    run = _run(rec)
    if isinstance(run, str):
        return None
    rows = _plan_rows(rec, run)
    return None if isinstance(rows, str) else rows


def defoort_plans(rec: Recording) -> Certificate:
    """Each plan in force after an update satisfies its problem's constraints against the
    plans actually announced (module docstring)."""
    name = "defoort_plans"
    run = _run(rec)
    if isinstance(run, str):
        return inconclusive(name, run)
    ev = _plan_rows(rec, run)
    if isinstance(ev, str):
        return inconclusive(name, ev)
    if not len(ev):
        return inconclusive(name, "no updates recorded")
    gaps = ev[ev["slack"].isna()]
    known = ev[ev["slack"].notna()]
    if len(gaps) and (not len(known) or float(known["slack"].min()) >= -check_tol(rec)):
        g = gaps.iloc[0]
        return inconclusive(name, f"{len(gaps)} plans cannot be re-checked: {g['worst']} "
                                  f"(first at {fmt_t(g['t'])} robot {g['robot']}); the "
                                  f"{len(known)} others satisfy their constraints")
    ev = known
    w = ev.iloc[int(np.argmin(ev["slack"].to_numpy()))]
    n_fb = int(ev["fallback"].sum())
    fb = f"; {n_fb} kept a previous plan" if n_fb else ""
    return make(name, float(w["slack"]), check_tol(rec),
                f"{fmt_t(w['t'])} robot {w['robot']} ({w['worst']})",
                f"{len(ev)} plans ({run.p.scheme}) satisfy their constraints against the "
                f"announced plans{fb}",
                f"the plan of robot {w['robot']} violates its {w['worst']} constraint by "
                f"{fmt_num(-w['slack'])}{fb}", ev, {"fallbacks": float(n_fb)})


def defoort_conflict_sets(rec: Recording) -> Certificate:
    """No pair outside a conflict set at t_k broke the constraint it was dropped from over
    [t_k, t_k + T_p] (continuous-path bounds)."""
    name = "defoort_conflict_sets"
    run = _run(rec)
    if isinstance(run, str):
        return inconclusive(name, run)
    p = run.p
    edges = {tuple(sorted((int(a), int(b)))) for a, b in np.asarray(p.edges).reshape(-1, 2)}
    spread = run.s_bar * run.dt
    rows = []
    for n, r in enumerate(run.ids):
        ups = _updates(rec, run, r)
        if isinstance(ups, str):
            return inconclusive(name, ups)
        for u in ups:
            i0 = int(np.searchsorted(run.t_ns, u.t_ns))
            i1 = int(np.searchsorted(run.t_ns, u.t_ns + int(round(p.horizon_s * 1e9)),
                                     side="right"))
            if i1 - i0 < 2:
                continue
            for q in range(len(run.ids)):
                if q == n:
                    continue
                d = _dist(run, n, q)[i0:i1]
                lo, hi = _interval_bounds(d, spread)
                if u.coll[q] < 0.5:
                    rows.append({"robot": r, "other": run.ids[q], "t": u.t, "set": "collision",
                                 "slack": float(np.min(lo)) - p.d_safe})
                if tuple(sorted((n, q))) in edges and u.com[q] < 0.5:
                    rows.append({"robot": r, "other": run.ids[q], "t": u.t, "set": "link",
                                 "slack": p.d_com - float(np.max(hi))})
    if not rows:
        return Certificate(name, Verdict.HOLDS, math.inf, None,
                           "every robot kept every other robot in its conflict sets at every "
                           "update: nothing was dropped, nothing to break",
                           pd.DataFrame(columns=["robot", "other", "t", "set", "slack"]),
                           {"dropped": 0.0}, tol=check_tol(rec))
    ev = pd.DataFrame(rows)
    w = ev.iloc[int(np.argmin(ev["slack"].to_numpy()))]
    return make(name, float(w["slack"]), check_tol(rec),
                f"{fmt_t(w['t'])} robot {w['robot']} without {w['other']} ({w['set']})",
                f"{len(ev)} dropped (robot, other, update) memberships: none mattered within "
                f"the horizon",
                f"robot {w['robot']} dropped {w['other']} from its {w['set']} set but they "
                f"broke the bound by {fmt_num(-w['slack'])} m within the horizon", ev,
                {"dropped": float(len(ev))})


def defoort_tracking(rec: Recording) -> Certificate:
    """The recorded reference is the plan in force at every step, and after settle_s the
    tracking error ||p - p_ref|| <= rho (ultimately bounded)."""
    name = "defoort_tracking"
    run = _run(rec)
    if isinstance(run, str):
        return inconclusive(name, run)
    p = run.p
    rows = []
    worst_all = 0.0
    for r in run.ids:
        st = frame(rec, "steps", r)
        ups = _updates(rec, run, r)
        if st is None or isinstance(ups, str) or "q_ref[0]" not in st.columns:
            return inconclusive(name, f"robot {r}: no reference recorded")
        t_ns = st["t_ns"].to_numpy(np.int64)
        q = st[["q_ref[0]", "q_ref[1]"]].to_numpy(float)
        u_t = np.array([u.t_ns for u in ups])
        which = np.searchsorted(u_t, t_ns, side="right") - 1
        if np.any(which < 0):
            return inconclusive(name, f"robot {r}: steps before the first update")
        ref = np.empty_like(q)
        for j, u in enumerate(ups):
            sel = which == j
            if sel.any():
                ref[sel] = _spline(p, u.C, t_ns[sel] / 1e9 - u.t0)[0]
        Zi = np.searchsorted(run.t_ns, t_ns)
        ok = (Zi < len(run.t_ns))
        Zi = np.minimum(Zi, len(run.t_ns) - 1)
        pos = run.Z[r][Zi, :2]
        err = np.hypot(*(pos - q).T)
        worst_all = max(worst_all, float(np.max(err)))
        off = np.hypot(*(q - ref).T)
        after = (t_ns / 1e9 >= p.settle_s) & ok
        slack = np.where(after, p.rho - err, np.inf)
        # a reference that is not the plan in force: its distance from it is the slack
        slack = np.where(off > CONTINUITY_TOL, np.minimum(slack, CONTINUITY_TOL - off), slack)
        rows.append(pd.DataFrame({"robot": r, "t": t_ns / 1e9, "error": err, "slack": slack}))
    ev = pd.concat(rows, ignore_index=True)
    w = ev.iloc[int(np.argmin(ev["slack"].to_numpy()))]
    after = ev[ev["t"] >= p.settle_s]
    worst_after = float(after["error"].max()) if len(after) else 0.0
    return make(name, float(w["slack"]), check_tol(rec), f"{fmt_t(w['t'])} robot {w['robot']}",
                f"after {p.settle_s:g} s every tracking error <= rho = {p.rho:g} m (worst "
                f"{fmt_num(worst_after)} m; {fmt_num(worst_all)} m over the whole run)",
                f"robot {w['robot']}: tracking error beyond rho = {p.rho:g} m (or the recorded "
                f"reference is not the plan in force) by {fmt_num(-w['slack'])}", ev,
                {"ultimate_bound_m": worst_after, "max_error_m": worst_all})


def defoort_ism(rec: Recording) -> Certificate:
    """The integral sliding-mode term as specified (22): the recorded surface is
    s_k = sum_{j<k} (a_j - u_nom,j) dt with a_j the velocity applied over step j (recovered
    from the states), the ISM input is u_ism,k = -clip(s_k / dt, -K, K), K = (eps_v, eps_w),
    and the applied input is the clipped sum u_nom + u_ism."""
    name = "defoort_ism"
    run = _run(rec)
    if isinstance(run, str):
        return inconclusive(name, run)
    p, dt = run.p, run.dt
    K = np.array([p.eps_v, p.eps_w])
    lo, hi = np.array([-p.v_max, -p.w_max]), np.array([p.v_max, p.w_max])
    rows = []
    for r in run.ids:
        st = frame(rec, "steps", r)
        im = input_matrices(rec, r)
        cols = ["s[0]", "s[1]", "u_nom[0]", "u_nom[1]", "u_ism[0]", "u_ism[1]"]
        if st is None or im is None or not all(c in st.columns for c in cols):
            return inconclusive(name, f"robot {r}: no ISM surface recorded")
        n = min(len(st), len(run.t_ns) - 1, len(im[2]))
        if n < 2 or np.any(st["t_ns"].to_numpy(np.int64)[:n] != run.t_ns[:n]):
            return inconclusive(name, f"robot {r}: steps and states are not aligned")
        S = st[["s[0]", "s[1]"]].to_numpy(float)[:n]
        Un = st[["u_nom[0]", "u_nom[1]"]].to_numpy(float)[:n]
        Us = st[["u_ism[0]", "u_ism[1]"]].to_numpy(float)[:n]
        A = _applied(run.Z[r], dt)[:n, :2]
        S_re = np.vstack([np.zeros(2), np.cumsum((A - Un) * dt, axis=0)[:-1]])
        surface = np.max(np.abs(S - S_re), axis=1)
        law = np.max(np.abs(Us + np.clip(S / dt, -K, K)), axis=1)
        applied = np.max(np.abs(im[2][:n] - np.clip(Un + Us, lo, hi)), axis=1)
        off = np.maximum.reduce([surface, law, applied])
        rows.append(pd.DataFrame({"robot": r, "t": run.t[:n], "residual": off,
                                  "slack": CONTINUITY_TOL - off}))
    ev = pd.concat(rows, ignore_index=True)
    w = ev.iloc[int(np.argmin(ev["slack"].to_numpy()))]
    return make(name, float(w["slack"]), check_tol(rec), f"{fmt_t(w['t'])} robot {w['robot']}",
                f"{len(ev)} steps: surface, ISM term and applied input as specified (worst "
                f"residual {fmt_num(w['residual'])})",
                f"robot {w['robot']}: the ISM surface, term or applied input is off by "
                f"{fmt_num(w['residual'])}", ev)


def defoort_arrival(rec: Recording) -> Certificate:
    """Every robot's last state within goal_tol of its target."""
    name = "defoort_arrival"
    run = _run(rec)
    if isinstance(run, str):
        return inconclusive(name, run)
    goals = np.asarray(run.p.goals, float).reshape(-1, 2)
    if goals.shape[0] != len(run.ids):
        return inconclusive(name, "the recorded targets do not match the robots")
    d = np.array([math.hypot(*(run.Z[r][-1, :2] - goals[n])) for n, r in enumerate(run.ids)])
    ev = pd.DataFrame({"robot": run.ids, "distance": d, "slack": run.p.goal_tol - d})
    j = int(np.argmax(d))
    return make(name, float(run.p.goal_tol - d[j]), check_tol(rec), f"robot {run.ids[j]}",
                f"every robot within goal_tol = {run.p.goal_tol:g} m of its target at "
                f"t={run.t[-1]:g} s (farthest {fmt_num(d[j])} m)",
                f"robot {run.ids[j]} ends {fmt_num(d[j])} m from its target", ev)


__all__ = [
    "defoort_arrival",
    "defoort_clearance",
    "defoort_conflict_sets",
    "defoort_ism",
    "defoort_links",
    "defoort_perturbation",
    "defoort_plans",
    "defoort_separation",
    "defoort_tracking",
    "plans_recheck",
]
