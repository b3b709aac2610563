"""Constraint satisfaction at every sample and between samples (SPEC §5, first bullet).

- `input_bounds`: lower <= u <= upper for the bounds recorded with each input AND the
  model's box u_lower <= u <= u_upper.
- `state_bounds`: state_H z <= state_g (e.g. the speed box) and the environment box
  lower <= p <= upper on the planar position p (the robot's centre).
- `obstacle_clearance`: signed distance from the position to every obstacle of the
  scenario in force, minus the robot radius, at the samples AND along the straight
  segment between consecutive samples.

Slacks are in the constraint's units (m/s^2, m/s, m); a check holds when the slack is
>= -tol. Non-finite recorded values count as violations.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import (
    check_tol,
    fmt_lo,
    fmt_num,
    fmt_t,
    in_force_mask,
    input_matrices,
    make,
    obstacles,
    period_index,
    robot_radius,
    robots,
    scenario_schedule,
    state_matrix,
    vec,
)
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import Certificate, inconclusive

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording
    from oatrace.trace import ModelInfo

__all__ = ["input_bounds", "obstacle_clearance", "state_bounds"]


def _rowwise_worst(S: np.ndarray, labels: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Per-row minimum slack (NaN -> -inf) and the label of the constraint attaining it."""
    S = np.where(np.isnan(S), -np.inf, S)
    j = np.argmin(S, axis=1)
    return S[np.arange(S.shape[0]), j], np.asarray(labels, dtype=object)[j]


def _worst_row(ev: pd.DataFrame, col: str = "slack") -> pd.Series:
    return ev.iloc[int(np.argmin(ev[col].to_numpy()))]


def _row_label(h: np.ndarray, b: float, names: tuple[str, ...]) -> str:
    terms = []
    for coef, nm in zip(h, names, strict=False):
        if coef == 0:
            continue
        if coef == 1:
            terms.append(f"+{nm}")
        elif coef == -1:
            terms.append(f"-{nm}")
        else:
            terms.append(f"{coef:+.3g}*{nm}")
    lhs = "".join(terms).lstrip("+") or "0"
    return f"{lhs} <= {b:.6g}"


def _slack_frame(t: np.ndarray, t_ns: np.ndarray, robot: str, cols: list[np.ndarray],
                 labels: list[str]) -> pd.DataFrame:
    """Per-sample worst slack over the stacked constraint columns, with its label."""
    slack, which = _rowwise_worst(np.hstack(cols), labels)
    return pd.DataFrame({"t": t, "t_ns": t_ns, "robot": robot, "slack": slack,
                         "constraint": which})


def _bounds_verdict(name: str, frames: list[pd.DataFrame], notes: list[str], tol: float,
                    what: str, holds: str) -> Certificate:
    """The verdict of a per-sample bound certificate from its slack frames."""
    if not frames:
        return inconclusive(name, f"no {what} with bounds to check" + _notes(notes))
    ev = pd.concat(frames, ignore_index=True)
    w = _worst_row(ev)
    where = f"{fmt_t(w['t'])} robot {w['robot']} {w['constraint']}"
    n_bad = int(np.sum(ev["slack"].to_numpy() < -tol))
    return make(
        name, float(w['slack']), tol, where,
        f"{len(ev)} {what} {holds} (worst slack {fmt_lo(w['slack'])})" + _notes(notes),
        f"{n_bad} of {len(ev)} {what} out of bounds; worst {w['constraint']} by "
        f"{fmt_num(-w['slack'])} at {fmt_t(w['t'])}",
        ev,
    )


@per_sample("input")
def input_bounds(rec: Recording) -> Certificate:
    """Every recorded input within the bounds recorded with it and within the model's box."""
    name = "input_bounds"
    tol = check_tol(rec)
    frames: list[pd.DataFrame] = []
    notes: list[str] = []
    for robot in robots(rec):
        d = input_matrices(rec, robot)
        if d is None:
            continue
        t_ns, t, U, lo, hi, names = d
        model = (rec.models or {}).get(robot)
        cols: list[np.ndarray] = []
        labels: list[str] = []
        if lo is not None and hi is not None:
            cols += [U - lo, hi - U]
            labels += [f"{n} >= recorded lower" for n in names]
            labels += [f"{n} <= recorded upper" for n in names]
        else:
            notes.append(f"{robot}: no bounds recorded with the inputs")
        if model is not None and vec(model.u_lower).size == U.shape[1]:
            ul, uu = vec(model.u_lower), vec(model.u_upper)
            cols += [U - ul[None, :], uu[None, :] - U]
            labels += [f"{n} >= {v:.6g} (model)" for n, v in zip(names, ul, strict=True)]
            labels += [f"{n} <= {v:.6g} (model)" for n, v in zip(names, uu, strict=True)]
        else:
            notes.append(f"{robot}: no model input box")
        if cols:
            frames.append(_slack_frame(t, t_ns, robot, cols, labels))
    return _bounds_verdict(name, frames, notes, tol, "inputs", "within their bounds")


@per_sample("state")
def state_bounds(rec: Recording) -> Certificate:
    """state_H z <= state_g and the environment box shrunk by the robot radius, per sample."""
    name = "state_bounds"
    tol = check_tol(rec)
    world = getattr(rec, "world", None)
    frames: list[pd.DataFrame] = []
    notes: list[str] = []
    for robot in robots(rec):
        d = state_matrix(rec, robot)
        if d is None:
            continue
        t_ns, t, Z, names = d
        model = (rec.models or {}).get(robot)
        cols: list[np.ndarray] = []
        labels: list[str] = []
        if model is not None and model.state_H is not None and np.size(model.state_H):
            H = np.atleast_2d(np.asarray(model.state_H, dtype=np.float64))
            g = vec(model.state_g)
            cols.append(g[None, :] - Z @ H.T)
            labels += [_row_label(H[i], g[i], names) for i in range(H.shape[0])]
        else:
            notes.append(f"{robot}: no state constraints recorded")
        pos = _position_index(model, names)
        if world is not None and pos is not None:
            # The walls are obstacles too: the robot centre keeps robot_radius from them.
            r = robot_radius(rec, robot)
            lo, hi = vec(world.lower) + r, vec(world.upper) - r
            Pm = Z[:, list(pos)]
            if lo.size == len(pos):
                cols += [Pm - lo[None, :], hi[None, :] - Pm]
                labels += [f"{names[i]} >= {v:.6g} (env - radius)"
                           for i, v in zip(pos, lo, strict=True)]
                labels += [f"{names[i]} <= {v:.6g} (env - radius)"
                           for i, v in zip(pos, hi, strict=True)]
        else:
            notes.append(f"{robot}: no environment box")
        if cols:
            frames.append(_slack_frame(t, t_ns, robot, cols, labels))
    return _bounds_verdict(
        name, frames, notes, tol, "states", "within the state and environment bounds"
    )


@per_sample("state")
def obstacle_clearance(rec: Recording) -> Certificate:
    """Signed distance to every obstacle of the scenario in force minus the robot radius.

    At sample i the scenarios in force at t_{i-1} and t_i apply (so the sample at which
    the scenario changes is checked against both); along the straight segment
    p_i -> p_{i+1} every scenario in force at some time of [t_i, t_{i+1}) applies. The
    segment distance is exact (segment-convex-polygon) and negative when the segment enters
    the obstacle: that catches a path that cuts a corner between two clear samples. (The
    straight segment is the path between samples that this certificate certifies.)

    The scenario signal is right-continuous: a change recorded at t_c puts the new
    obstacles in force from t_c on. A change strictly inside (t_i, t_{i+1}) applies to the
    whole segment (where the robot is on it at t_c is not recorded); a change at the sample
    t_{i+1} itself applies to that segment's end point only, p_{i+1}, which the sample
    check tests against both scenarios; an obstacle that is not there before t_c cannot be
    hit before t_c.
    """
    name = "obstacle_clearance"
    tol = check_tol(rec)
    world = getattr(rec, "world", None)
    if world is None:
        return inconclusive(name, "no world (obstacles) recorded")
    polys = obstacles(world)
    if not polys:
        return inconclusive(name, "the world has no obstacles")
    starts, scen = scenario_schedule(rec)
    frames: list[pd.DataFrame] = []
    for robot in robots(rec):
        d = state_matrix(rec, robot)
        if d is None:
            continue
        t_ns, t, Z, names = d
        pos = _position_index((rec.models or {}).get(robot), names)
        if pos is None or len(pos) != 2:
            continue
        r = robot_radius(rec, robot)
        P = Z[:, list(pos)]
        N = len(P)
        idx = period_index(starts, t_ns)
        lo_s = np.concatenate([idx[:1], idx[:-1]])
        seg_hi = period_index(starts, t_ns[1:] - 1)  # the period in force just before t_{i+1}
        s_clr = np.full(N, np.inf)
        s_obs = np.full(N, "", dtype=object)
        g_clr = np.full(N, np.nan)
        g_obs = np.full(N, "", dtype=object)
        g_clr[: N - 1] = np.inf
        for poly in polys:
            m = in_force_mask(scen, lo_s, idx, poly.scenario)
            if m.any():
                dist = poly.signed_distance(P[m]) - r
                dist = np.where(np.isnan(dist), -np.inf, dist)
                sub = s_clr[m]
                better = dist < sub
                sub[better] = dist[better]
                s_clr[m] = sub
                o = s_obs[m]
                o[better] = poly.name
                s_obs[m] = o
            if N > 1:
                mg = in_force_mask(scen, idx[:-1], seg_hi, poly.scenario)
                if mg.any():
                    rows = np.flatnonzero(mg)
                    dist = poly.segment_signed_distance(P[rows], P[rows + 1]) - r
                    dist = np.where(np.isnan(dist), -np.inf, dist)
                    better = dist < g_clr[rows]
                    g_clr[rows[better]] = dist[better]
                    g_obs[rows[better]] = poly.name
        frames.append(pd.DataFrame({
            "t": t, "t_ns": t_ns, "robot": robot,
            "clearance": s_clr, "obstacle": s_obs,
            "segment_clearance": g_clr, "segment_obstacle": g_obs,
        }))
    if not frames:
        return inconclusive(name, "no planar positions recorded")
    ev = pd.concat(frames, ignore_index=True)
    cs = ev["clearance"].to_numpy()
    cg = np.nan_to_num(ev["segment_clearance"].to_numpy(), nan=np.inf, posinf=np.inf)
    i_s, i_g = int(np.argmin(cs)), int(np.argmin(cg))
    worst_s, worst_g = float(cs[i_s]), float(cg[i_g])
    if worst_g < worst_s:
        row = ev.iloc[i_g]
        nxt = ev.iloc[i_g + 1]['t'] if i_g + 1 < len(ev) else row['t']
        where = (f"{fmt_t(row['t'])}..{nxt:.6g} s robot {row['robot']} obstacle "
                 f"{row['segment_obstacle']!s} (segment)")
        margin = worst_g
    else:
        row = ev.iloc[i_s]
        where = f"{fmt_t(row['t'])} robot {row['robot']} obstacle {row['obstacle']!s}"
        margin = worst_s
    if not np.isfinite(margin) and margin > 0:
        return inconclusive(name, "no obstacle belongs to a scenario in force during the run")
    n_s = int(np.sum(cs < -tol))
    n_g = int(np.sum(cg < -tol))
    r = robot_radius(rec, str(row["robot"]))  # the worst robot's
    seg_only = n_g > 0 and n_s == 0
    return make(
        name, margin, tol, where,
        f"{len(ev)} samples and segments clear of the obstacles in force by >= "
        f"{fmt_lo(margin)} m (radius {r:g} m included)",
        f"{n_s} samples and {n_g} segments closer than the robot radius {r:g} m; worst "
        f"{fmt_lo(margin)} m" + (" (between samples only)" if seg_only else ""),
        ev,
        {"min_sample_clearance_m": worst_s, "min_segment_clearance_m": worst_g},
    )


def _position_index(model: ModelInfo | None, names: tuple[str, ...]) -> tuple[int, ...] | None:
    if model is not None and len(model.position_index):
        return tuple(int(i) for i in model.position_index)
    if "x" in names and "y" in names:
        return (names.index("x"), names.index("y"))
    return None


def _notes(notes: list[str]) -> str:
    return f" [{'; '.join(notes)}]" if notes else ""
