"""Certificates of a closed-loop SOS run (family ``sos``, experiment ``franze2015``; issue 11).

The run records the plant's states in the recast z = (x, y, theta, x', y', theta', z7, z8)
(8,) of seed 000 section 2.3, the torques tau (2,) [N m], one ControllerStep per sample
(its family F and k(t), decisions) and each chain as ``PolynomialSet`` messages on
``/sets/F`` with their ``sos_terminal`` / ``sos_one_step`` data (``oatrace.trace._sos``;
re-checked as chains by `oatrace.analysis.certificates.sos_chain`). The families are those
of the metadata ``sos.families`` (comma-separated; the multi-family switching run), or the
one ``sos.family`` of a legacy recording (`family_names`); a step's claim (F, k) is read in F
alone. Everything below is recomputed from those numbers, with this module's own maps:

- the v-form of a recorded state: xi = (x, y, z7, z8, v, theta'), v = z4 z8 + z5 z7 (the
  forward speed; exact on the manifold, where the recast and v-form agree);
- T_0 = {(xi - c)^T Q_0 (xi - c) <= 1} (the terminal data), and for k >= 1
  E_k = {d^T P_k d <= 1}, d = (xi - c_k, tau - tau_c,k) (tau_c absent: 0), whose projection
  T_k on xi has the shape of the Schur complement P_xx - P_xu P_uu^{-1} P_ux (computed from
  P_k alone, not from the recorded K or Q);
- the design-model successor F(xi, tau) by the set's recorded map ``step_map`` ("euler" or
  "trim_rotation", the maps of `oatrace.analysis.certificates.sos_chain`) from its recorded
  T, m, r, I, R.

Certificates:

- `sos_membership`: every claimed sample's xi in T^F_{k(t)} of its own family F (level
  <= 1 + tol). A claim whose set is not recorded (or has no usable data, or whose family is
  not one of the recorded families) is inconclusive, never holds.
- `sos_step_admissible`: every online step (k >= 1): (xi(t), tau(t)) in E_k, the set whose
  SOS identity certifies F(xi, tau) in T_{k-1}. The model/plant gap is REPORTED here (values
  and reason: how many plant successors left T_{k-1}, the worst level, and the worst level
  of the design-model successor F). Why a figure and not a certificate: nothing recorded
  claims the plant successor. The SOS identities prove each set's design map F (Euler, the
  paper's design model, or the guide chains' trim rotation); the exact flow of (18) differs
  from it by O(T^2), and the step's promise holds for F only. What the robot's run is
  certified by is the per-sample evidence on the plant's own states (membership,
  admissibility, bounds, clearance, UUB), each a certificate.
  A plant successor outside T_{k-1} but inside another set is a weaker guarantee than the
  paper's (k(t) need not decrease), which the figure makes visible; one outside every set
  fails `sos_membership` at the next sample.
- `sos_speed`: sqrt(x'^2 + y'^2) <= v_max at every sample (v_max: the sets' recorded
  bound). Between samples the plant's forward speed is affine in t and its lateral speed
  constant (DynamicUnicycle's exact flow), so the samples bound the whole run.
- `sos_recast`: z7^2 + z8^2 - 1 (62), the nonholonomic z4 z7 - z5 z8 (17) and
  z7 - sin z3, z8 - cos z3 within the recorded ``sos.residual_tol`` (clamped to MAX_TOL).
- `sos_uub`: entry into the union of the families' T_0s and staying in that union after
  (each chain ends in its own T_0 at the goal, and the rest law keeps each); the bound
  certified is the largest over the T_0s of ||c_p - goal|| + sqrt(lambda_max((Q_0^{-1})_pp))
  [m].
- `sos_reference`: on the steps that record ``tau_reference`` (the reference LMI (55)-(57)
  solved beside the fast exact solver), |tau - tau_reference| <= ``sos.reference_tol``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import (
    check_tol,
    fmt_t,
    frame,
    is_truncated,
    make,
    robots,
    state_matrix,
    times,
)
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import MAX_TOL, Certificate, Verdict, inconclusive
from oatrace.analysis.certificates.sos_chain import recorded_name
from oatrace.trace import ONE_STEP_KIND, SOS_FAMILY, TERMINAL_KIND, PolynomialSet

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

__all__ = [
    "SOS_LOOP_CERTIFICATES",
    "family_names",
    "recorded_family_sets",
    "recorded_sets",
    "sos_membership",
    "sos_recast",
    "sos_reference",
    "sos_speed",
    "sos_step_admissible",
    "sos_uub",
    "vform",
]

N_STATE = 6


@dataclass(frozen=True)
class _Set:
    """One recorded set: centre (6,), Q (6, 6) of T_k; for k >= 1 also P (8, 8), tau_c (2,)
    and the physics dict (dt, mass, wheel_radius, inertia, arm, v_max, tau_max)."""

    k: int
    centre: np.ndarray
    Q: np.ndarray
    P: np.ndarray | None = None
    tau_c: np.ndarray | None = None
    physics: dict[str, float] | None = None
    step_map: str = "euler"


_PHYSICS = ("dt", "mass", "wheel_radius", "inertia", "arm", "v_max", "tau_max")


def _arr(d: dict[str, Any], key: str, shape: tuple[int, ...]) -> np.ndarray | None:
    a = d.get(key)
    if a is None:
        return None
    a = np.asarray(a, dtype=np.float64)
    return a if a.shape == shape and np.all(np.isfinite(a)) else None


def family_names(rec: Recording) -> list[str]:
    """The recorded families in design order: meta ``sos.families`` (comma-separated), else
    the legacy single family ``sos.family`` (default ``sos_chain``)."""
    meta = getattr(rec, "meta", None) or {}
    names = [n.strip() for n in str(meta.get("sos.families", "")).split(",") if n.strip()]
    return names or [str(meta.get("sos.family") or SOS_FAMILY)]


def _family_sets(msgs: Any) -> dict[int, _Set]:
    """index -> usable set of one family's messages; a set whose data are missing or
    malformed is left out (its claims are then inconclusive)."""
    out: dict[int, _Set] = {}
    for msg in msgs:
        if not isinstance(msg, PolynomialSet):
            continue
        kind = TERMINAL_KIND if msg.index == 0 else ONE_STEP_KIND
        cd = next((c for c in msg.certificates if c.kind == kind), None)
        if cd is None:
            continue
        d = dict(cd.data)
        c = _arr(d, "centre", (N_STATE,))
        if c is None:
            continue
        if msg.index == 0:
            Q = _arr(d, "Q", (N_STATE, N_STATE))
            if Q is not None:
                out[0] = _Set(0, c, 0.5 * (Q + Q.T))
            continue
        P = _arr(d, "P", (8, 8))
        tc = _arr(d, "tau_c", (2,)) if "tau_c" in d else np.zeros(2)
        phys = {k: _arr(d, k, (1,)) for k in _PHYSICS}
        if P is None or tc is None or any(v is None for v in phys.values()):
            continue
        P = 0.5 * (P + P.T)
        try:
            S = P[:6, :6] - P[:6, 6:] @ np.linalg.solve(P[6:, 6:], P[6:, :6])
        except np.linalg.LinAlgError:
            continue
        out[msg.index] = _Set(msg.index, c, 0.5 * (S + S.T), P, tc,
                              {k: float(v[0]) for k, v in phys.items() if v is not None},
                              recorded_name(d.get("step_map"), "euler"))
    return out


def _sets(rec: Recording) -> dict[str, dict[int, _Set]]:
    """family -> (index -> usable set), for every family of `family_names` (a family with no
    recorded set maps to {}); a step's claim is read in its own family only."""
    recorded = getattr(rec, "sets", None) or {}
    return {f: _family_sets(recorded.get(f, ())) for f in family_names(rec)}


def recorded_family_sets(rec: Recording) -> dict[str, dict[int, tuple[np.ndarray, np.ndarray]]]:
    """family -> index -> (centre (6,), Q (6, 6)) of every usable recorded T_k (the
    projection of E_k for k >= 1, module docstring), for the report."""
    return {f: {k: (S.centre, S.Q) for k, S in sets.items()} for f, sets in _sets(rec).items()}


def recorded_sets(rec: Recording) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """index -> (centre (6,), Q (6, 6)) of the first family's usable T_k (the only family of
    a legacy recording; `recorded_family_sets` gives every family)."""
    return recorded_family_sets(rec)[family_names(rec)[0]]


def vform(Z: np.ndarray) -> np.ndarray:
    """Recast states Z (N, 8) -> v-form (N, 6): (x, y, z7, z8, z4 z8 + z5 z7, z6)."""
    return np.stack([Z[:, 0], Z[:, 1], Z[:, 6], Z[:, 7],
                     Z[:, 3] * Z[:, 7] + Z[:, 4] * Z[:, 6], Z[:, 5]], axis=1)


def _design_step(xi: np.ndarray, tau: np.ndarray, S: _Set) -> np.ndarray:
    """The successor (6,) by set S's recorded design map (``step_map``: "euler", or
    "trim_rotation": the heading turned by phi = T theta'_c at S's trim, as
    ``sos_chain.identity_target`` rebuilds it); NaN for an unknown map (the figure is
    reported, not certified)."""
    ph = S.physics or {}
    T = ph["dt"]
    kv, kw = 1.0 / (ph["mass"] * ph["wheel_radius"]), ph["arm"] / (ph["inertia"]
                                                                    * ph["wheel_radius"])
    x, y, s, c, v, w = xi
    phi = T * float(S.centre[5]) if S.step_map == "trim_rotation" else 0.0
    if S.step_map not in ("euler", "trim_rotation"):
        return np.full(6, math.nan)
    cp, sp, ch, sh = math.cos(phi), math.sin(phi), math.cos(phi / 2), math.sin(phi / 2)
    dw = w - float(S.centre[5]) if phi else w
    return np.array([x + T * v * (c * ch - s * sh), y + T * v * (s * ch + c * sh),
                     s * cp + c * sp + T * dw * (c * cp - s * sp),
                     c * cp - s * sp - T * dw * (s * cp + c * sp),
                     v + T * kv * (tau[0] + tau[1]), w + T * kw * (tau[0] - tau[1])])


def _level(S: _Set, xi: np.ndarray) -> float:
    e = xi - S.centre
    return float(e @ S.Q @ e)


def _set_label(sets: dict[str, dict[int, _Set]], family: str, k: int, letter: str = "T"
               ) -> str:
    """``T_k`` in a single-family recording, ``T^F_k`` when several families are recorded."""
    return f"{letter}_{k}" if len(sets) == 1 else f"{letter}^{family}_{k}"


@dataclass(frozen=True)
class _Run:
    """One robot's aligned samples: per step its t, t_ns, k, family, xi (6,), tau (2,),
    the successor's xi (None after the last state) and the steps frame."""

    robot: str
    t: np.ndarray
    t_ns: np.ndarray
    k: np.ndarray
    family: np.ndarray
    xi: np.ndarray
    tau: np.ndarray
    nxt: np.ndarray
    has_next: np.ndarray
    steps: pd.DataFrame


def _runs(rec: Recording) -> list[_Run]:
    out: list[_Run] = []
    for robot in robots(rec):
        st, steps, inp = state_matrix(rec, robot), frame(rec, "steps", robot), frame(
            rec, "inputs", robot)
        if st is None or steps is None or inp is None:
            continue
        z_ns, _zt, Z, _ = st
        if Z.shape[1] != 8:
            continue
        model = (rec.models or {}).get(robot)
        names = list(model.input_names) if model is not None else ["tau1", "tau2"]
        if not all(n in inp.columns for n in names) or len(names) != 2:
            continue
        s_ns, t = times(steps)
        zi = pd.Series(np.arange(len(z_ns)), index=z_ns)
        zi = zi[~zi.index.duplicated()]
        ui = pd.Series(np.arange(len(inp)), index=inp["t_ns"].to_numpy(np.int64))
        ui = ui[~ui.index.duplicated()]
        XI = vform(Z)
        rows = zi.reindex(s_ns).to_numpy(dtype=np.float64)
        urows = ui.reindex(s_ns).to_numpy(dtype=np.float64)
        ok = np.isfinite(rows) & np.isfinite(urows)
        r = rows[ok].astype(int)
        U = inp[names].to_numpy(np.float64)[urows[ok].astype(int)]
        nxt_rows = r + 1
        has_next = nxt_rows < len(Z)
        nxt = np.full((len(r), 6), np.nan)
        nxt[has_next] = XI[nxt_rows[has_next]]
        out.append(_Run(robot, t[ok], s_ns[ok], steps["k"].to_numpy(np.int64)[ok],
                        steps["family"].astype(str).to_numpy(dtype=object)[ok], XI[r], U,
                        nxt, has_next, steps[ok].reset_index(drop=True)))
    return out


def _meta_tol(rec: Recording, key: str) -> float:
    raw = (getattr(rec, "meta", None) or {}).get(key)
    try:
        t = float(raw) if raw is not None else math.nan
    except (TypeError, ValueError):
        t = math.nan
    return min(t, MAX_TOL) if math.isfinite(t) and t > 0 else check_tol(rec)


@per_sample("state", "step")
def sos_membership(rec: Recording) -> Certificate:
    """Every claimed sample's v-form state in its claimed set T_{k(t)}."""
    name = "sos_membership"
    tol = check_tol(rec)
    sets = _sets(rec)
    runs = _runs(rec)
    if not runs:
        return inconclusive(name, "no recast states (8,) with steps and inputs recorded")
    rows: list[dict[str, Any]] = []
    missing: list[tuple[float, str, int]] = []
    unclaimed = 0
    for run in runs:
        for i in range(len(run.t)):
            k = int(run.k[i])
            if k < 0:
                unclaimed += 1
                continue
            # a claim on a family that is not recorded names a set that is not: missing
            fam = str(run.family[i])
            S = sets.get(fam, {}).get(k)
            if S is None:
                missing.append((float(run.t[i]), fam, k))
                continue
            lv = _level(S, run.xi[i])
            rows.append({"t": run.t[i], "robot": run.robot, "family": fam, "k": k, "level": lv,
                         "slack": 1.0 - lv if math.isfinite(lv) else -math.inf})
    note = f"; {unclaimed} steps claim no set (k < 0)" if unclaimed else ""
    if missing:
        t0, f0, k0 = missing[0]
        return Certificate(name, Verdict.INCONCLUSIVE, math.nan, f"{fmt_t(t0)} {f0} set {k0}",
                           f"{len(missing)} claims name a set that is not recorded or has no "
                           f"usable data (first T^{f0}_{k0} at {fmt_t(t0)}){note}", None,
                           {"missing_sets": float(len(missing))}, tol)
    if not rows:
        return inconclusive(name, f"no step claims a set of /sets/{','.join(sets)}{note}")
    ev = pd.DataFrame(rows)
    j = int(np.argmin(ev["slack"].to_numpy()))
    w = ev.iloc[j]
    n_bad = int(np.sum(ev["slack"].to_numpy() < -tol))
    wset = _set_label(sets, str(w["family"]), int(w["k"]))
    return make(name, float(w["slack"]), tol,
                f"{fmt_t(w['t'])} robot {w['robot']} {wset}",
                f"{len(ev)} claimed samples inside their T_k (worst level "
                f"{w['level']:.6g}){note}",
                f"{n_bad} of {len(ev)} samples outside the claimed T_k; worst level "
                f"{w['level']:.6g} in {wset} at {fmt_t(w['t'])}{note}",
                ev, {"worst_level": float(w["level"])})


@per_sample("state", "input", "step")
def sos_step_admissible(rec: Recording) -> Certificate:
    """Every online step's (xi, tau) in E_k; the model/plant gap reported (module)."""
    name = "sos_step_admissible"
    tol = check_tol(rec)
    sets = _sets(rec)
    runs = _runs(rec)
    if not runs:
        return inconclusive(name, "no recast states (8,) with steps and inputs recorded")
    rows: list[dict[str, Any]] = []
    missing = 0
    for run in runs:
        for i in range(len(run.t)):
            k = int(run.k[i])
            if k < 1:
                continue
            fam = str(run.family[i])
            chain = sets.get(fam, {})
            S, prev = chain.get(k), chain.get(k - 1)
            if S is None or prev is None or S.P is None or S.tau_c is None or S.physics is None:
                missing += 1
                continue
            d = np.concatenate([run.xi[i] - S.centre, run.tau[i] - S.tau_c])
            g = float(d @ S.P @ d)
            model_lv = _level(prev, _design_step(run.xi[i], run.tau[i], S))
            plant_lv = _level(prev, run.nxt[i]) if run.has_next[i] else math.nan
            rows.append({"t": run.t[i], "robot": run.robot, "family": fam, "k": k, "gamma": g,
                         "slack": 1.0 - g if math.isfinite(g) else -math.inf,
                         "design_successor_level": model_lv, "plant_successor_level": plant_lv})
    if missing:
        return Certificate(name, Verdict.INCONCLUSIVE, math.nan, None,
                           f"{missing} online steps claim a set E_k (or T_k-1) that is not "
                           "recorded or has no usable data", None,
                           {"missing_sets": float(missing)}, tol)
    if not rows:
        return inconclusive(name, f"no online step (k >= 1) of /sets/{','.join(sets)}")
    ev = pd.DataFrame(rows)
    j = int(np.argmin(ev["slack"].to_numpy()))
    w = ev.iloc[j]
    pl = ev["plant_successor_level"].to_numpy()
    checked = np.isfinite(pl)
    left = int(np.sum(pl[checked] > 1.0 + tol))
    worst_plant = float(np.max(pl[checked])) if checked.any() else math.nan
    worst_model = float(ev["design_successor_level"].max())
    gap = (f"; model/plant gap (reported, not certified): {left} of {int(checked.sum())} "
           f"plant successors left the predicted T_k-1 (worst level {worst_plant:.4g}; "
           f"design-model successor worst level {worst_model:.4g})")
    n_bad = int(np.sum(ev["slack"].to_numpy() < -tol))
    wset = _set_label(sets, str(w["family"]), int(w["k"]), "E")
    return make(name, float(w["slack"]), tol,
                f"{fmt_t(w['t'])} robot {w['robot']} {wset}",
                f"{len(ev)} online steps with (xi, tau) in E_k (worst d^T P d "
                f"{w['gamma']:.6g}){gap}",
                f"{n_bad} of {len(ev)} online steps outside E_k; worst d^T P d "
                f"{w['gamma']:.6g} at {fmt_t(w['t'])}{gap}",
                ev, {"worst_gamma": float(w["gamma"]), "plant_left_predicted": float(left),
                     "plant_steps": float(checked.sum()),
                     "worst_plant_successor_level": worst_plant,
                     "worst_design_successor_level": worst_model})


@per_sample("state")
def sos_speed(rec: Recording) -> Certificate:
    """sqrt(x'^2 + y'^2) <= v_max at every sample (v_max: the sets' recorded bound)."""
    name = "sos_speed"
    tol = check_tol(rec)
    vmax = {S.physics["v_max"] for chain in _sets(rec).values() for S in chain.values()
            if S.physics is not None}
    if not vmax:
        return inconclusive(name, "no recorded set states the speed bound v_max")
    vm = min(vmax)
    frames = []
    for robot in robots(rec):
        st = state_matrix(rec, robot)
        if st is None or st[2].shape[1] != 8:
            continue
        _ns, t, Z, _ = st
        speed = np.hypot(Z[:, 3], Z[:, 4])
        frames.append(pd.DataFrame({"t": t, "robot": robot, "speed": speed,
                                    "slack": np.nan_to_num(vm - speed, nan=-np.inf)}))
    if not frames:
        return inconclusive(name, "no recast states (8,) recorded")
    ev = pd.concat(frames, ignore_index=True)
    j = int(np.argmin(ev["slack"].to_numpy()))
    w = ev.iloc[j]
    n_bad = int(np.sum(ev["slack"].to_numpy() < -tol))
    return make(name, float(w["slack"]), tol, f"{fmt_t(w['t'])} robot {w['robot']}",
                f"{len(ev)} samples with speed <= {vm:g} m/s (max {ev['speed'].max():.6g})",
                f"{n_bad} of {len(ev)} samples faster than {vm:g} m/s; max "
                f"{w['speed']:.6g} at {fmt_t(w['t'])}", ev,
                {"max_speed": float(ev["speed"].max())})


@per_sample("state")
def sos_recast(rec: Recording) -> Certificate:
    """The recast equalities (62), (17) and z7, z8 = sin, cos z3 along the run."""
    name = "sos_recast"
    tol = _meta_tol(rec, "sos.residual_tol")
    frames = []
    for robot in robots(rec):
        st = state_matrix(rec, robot)
        if st is None or st[2].shape[1] != 8:
            continue
        _ns, t, Z, _ = st
        res = {"circle": Z[:, 6] ** 2 + Z[:, 7] ** 2 - 1.0,
               "nonholonomic": Z[:, 3] * Z[:, 6] - Z[:, 4] * Z[:, 7],
               "z7 - sin z3": Z[:, 6] - np.sin(Z[:, 2]),
               "z8 - cos z3": Z[:, 7] - np.cos(Z[:, 2])}
        A = np.abs(np.column_stack(list(res.values())))
        A = np.where(np.isfinite(A), A, np.inf)
        j = np.argmax(A, axis=1)
        frames.append(pd.DataFrame({"t": t, "robot": robot, "residual": A.max(axis=1),
                                    "which": np.asarray(list(res), dtype=object)[j],
                                    "slack": tol - A.max(axis=1)}))
    if not frames:
        return inconclusive(name, "no recast states (8,) recorded")
    ev = pd.concat(frames, ignore_index=True)
    j = int(np.argmax(ev["residual"].to_numpy()))
    w = ev.iloc[j]
    n_bad = int(np.sum(ev["residual"].to_numpy() > tol))
    return make(name, tol - float(w["residual"]), 0.0,
                f"{fmt_t(w['t'])} robot {w['robot']} {w['which']}",
                f"{len(ev)} samples on the recast manifold within {tol:g} (worst "
                f"|{w['which']}| = {w['residual']:.3g})",
                f"{n_bad} of {len(ev)} samples off the manifold by more than {tol:g}; worst "
                f"|{w['which']}| = {w['residual']:.3g} at {fmt_t(w['t'])}", ev,
                {"worst_residual": float(w["residual"]), "residual_tol": tol})


def _t0_bound(T0: _Set, goal: np.ndarray) -> float:
    """||c_p - goal|| + sqrt(lambda_max((Q_0^{-1})_pp)) [m]: every position of T_0's (x, y)
    projection lies this close to the goal."""
    W = np.linalg.inv(T0.Q)[:2, :2]
    return float(np.linalg.norm(T0.centre[:2] - goal)) + math.sqrt(
        max(float(np.linalg.eigvalsh(0.5 * (W + W.T)).max()), 0.0))


@per_sample("state", "step")
def sos_uub(rec: Recording) -> Certificate:
    """Entry into the union of the families' T_0s, staying in that union afterwards, and the
    bound the union certifies (the largest of the T_0s' bounds)."""
    name = "sos_uub"
    tol = check_tol(rec)
    terminal = {f: chain[0] for f, chain in _sets(rec).items() if 0 in chain}
    if not terminal:
        return inconclusive(name, "no terminal set T_0 recorded")
    world = getattr(rec, "world", None)
    first = next(iter(terminal.values()))
    goal = np.asarray(world.goal, np.float64)[:2] if world is not None else first.centre[:2]
    bounds = {f: _t0_bound(T0, goal) for f, T0 in terminal.items()}
    bound = max(bounds.values())
    several = len(terminal) > 1
    what = f"the union of {len(terminal)} T_0s ({', '.join(terminal)})" if several else "T_0"
    results = []
    for robot in robots(rec):
        st = state_matrix(rec, robot)
        if st is None or st[2].shape[1] != 8:
            continue
        _ns, t, Z, _ = st
        XI = vform(Z)
        levels = np.column_stack([np.einsum("ni,ij,nj->n", XI - T0.centre, T0.Q,
                                            XI - T0.centre) for T0 in terminal.values()])
        levels = np.where(np.isfinite(levels), levels, np.inf)
        level = levels.min(axis=1)
        nearest = np.asarray(list(terminal), dtype=object)[np.argmin(levels, axis=1)]
        inside = level <= 1.0 + tol
        dist = np.hypot(Z[:, 0] - goal[0], Z[:, 1] - goal[1])
        ev = pd.DataFrame({"t": t, "robot": robot, "level": level, "terminal": nearest,
                           "dist_goal_m": dist, "slack": 1.0 - level})
        if not inside.any():
            verdict = Verdict.INCONCLUSIVE if is_truncated(rec) else Verdict.VIOLATED
            results.append(Certificate(name, verdict, float(1.0 - level.min()),
                                       f"robot {robot}", f"never entered {what} (min level "
                                       f"{level.min():.4g})", ev, {"ultimate_bound_m": bound}))
            continue
        e0 = int(np.argmax(inside))
        after = level[e0:]
        vals = {"entry_time_s": float(t[e0]), "ultimate_bound_m": bound,
                "observed_max_m": float(dist[e0:].max()),
                "max_level_after_entry": float(after.max())}
        n_out = int(np.sum(after > 1.0 + tol))
        entered = f"{what} (in {nearest[e0]}'s)" if several else what
        per = ("; per T_0: " + ", ".join(f"{f} {b:.4g} m" for f, b in bounds.items())
               if several else "")
        results.append(make(name, float(1.0 - after.max()), tol,
                            f"robot {robot} entered {what} at {fmt_t(t[e0])}",
                            f"entered {entered} at {fmt_t(t[e0])} and stayed inside for "
                            f"{t[-1] - t[e0]:.6g} s; ||p - goal|| <= {bound:.4g} m certified by "
                            f"{what} (observed {dist[e0:].max():.4g} m){per}",
                            f"entered {entered} at {fmt_t(t[e0])} but left it at {n_out} later "
                            f"samples (worst level {after.max():.4g})", ev, vals))
    if not results:
        return inconclusive(name, "no recast states (8,) recorded")
    order = {Verdict.VIOLATED: 0, Verdict.INCONCLUSIVE: 1, Verdict.HOLDS: 2}
    return min(results, key=lambda c: (order[c.verdict], c.margin))


def sos_reference(rec: Recording) -> Certificate:
    """|tau - tau_reference| <= sos.reference_tol on the cross-checked steps."""
    name = "sos_reference"
    tol = _meta_tol(rec, "sos.reference_tol")
    frames = []
    for run in _runs(rec):
        cols = ["tau_reference[0]", "tau_reference[1]"]
        if not all(c in run.steps.columns for c in cols):
            continue
        R = run.steps[cols].to_numpy(np.float64)
        m = np.isfinite(R).all(axis=1)
        if not m.any():
            continue
        gap = np.abs(run.tau[m] - R[m]).max(axis=1)
        frames.append(pd.DataFrame({"t": run.t[m], "robot": run.robot, "gap": gap,
                                    "slack": tol - gap}))
    if not frames:
        return inconclusive(name, "no step records a reference solve (tau_reference)")
    ev = pd.concat(frames, ignore_index=True)
    j = int(np.argmax(ev["gap"].to_numpy()))
    w = ev.iloc[j]
    n_bad = int(np.sum(ev["gap"].to_numpy() > tol))
    return make(name, tol - float(w["gap"]), 0.0, f"{fmt_t(w['t'])} robot {w['robot']}",
                f"{len(ev)} steps: fast and reference (55)-(57) agree within {tol:g} N m "
                f"(worst {w['gap']:.3g})",
                f"{n_bad} of {len(ev)} steps: fast and reference torques differ by more than "
                f"{tol:g} N m (worst {w['gap']:.3g} at {fmt_t(w['t'])})", ev,
                {"worst_gap": float(w["gap"]), "reference_steps": float(len(ev))})


SOS_LOOP_CERTIFICATES = (sos_membership, sos_step_admissible, sos_speed, sos_recast, sos_uub,
                         sos_reference)
"""The closed-loop SOS certificates, in display order."""
