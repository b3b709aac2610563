"""Certificates of the visual predictive controller (seed 001), recomputed from the recording.

The kinematics, the pinhole projection and the distance to an arc are re-derived here in
numpy from the recorded numbers (`VpcParams`: Delta_rp, f, camera height, landmark,
S*, obstacle points, horizons, delta_tc, delta_c, bounds per move; the logged states,
applied inputs and logged plans). Nothing here imports the model, the controller or a solver.

- `vpc_input_bounds`: applied inputs within the tight (actuator) bounds;
- `vpc_model_consistency`: every logged successor is the exact motion of the logged state
  under the applied input (what the other certificates stand on);
- `vpc_clearance`: distance from every obstacle point to the executed robot-centre path —
  arcs and segments between samples — is at least delta_c (10);
- `vpc_terminal_constraint`: recursive feasibility: at every solve the logged plan,
  re-predicted from the logged state, ends within delta_tc of S* (8); its first move is the
  applied input (INCONCLUSIVE when ``controller.terminal`` is 0 -- no terminal constraint --
  and, saying so, when the key is missing);
- `vpc_online_feasibility`: every logged plan within the bounds of its moves (tight on the
  first N_c - N_r, relaxed on the rest, (9), the recorded factor in [1, 10]: above 10 is
  VIOLATED, see `RELAX_MAX`) and clear of the obstacles along its arcs (10);
- `plan_recheck`: the per-solve re-check by which the VPC solver-status policy
  (``vpc_solver_status``, `_suites.VPC_STATUS`) accepts an inaccurate solve;
- `vpc_convergence`: final feature error <= the recorded bound, and the logged features are
  the projection of the logged states;
- `vpc_stuck`: the stuck-in-a-local-minimum detector: classifies the run as converged,
  stuck (the error stalled over the last window while still large) or still progressing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import (
    check_tol,
    fmt_lo,
    fmt_num,
    fmt_t,
    input_matrices,
    make,
    robots,
    state_matrix,
)
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive
from oatrace.core import FloatArray
from oatrace.trace import VpcParams

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

CONSISTENCY_TOL = 1e-6
"""Largest residual [m, rad] between a logged successor and the exact motion recomputed here
(round-off of the recorded float64 numbers is ~1e-15; a plan replayed with another model is
off by far more)."""

_EPS_W = 1e-12

RELAX_MIN = 1.0
RELAX_MAX = 10.0
"""Range of the recorded relaxation factor ``controller.relax`` of the last N_r moves (9).

The paper relaxes the bounds of those moves 10x; a factor above `RELAX_MAX` means the
controller's plans were allowed past the paper's bounds, so `vpc_online_feasibility` is
VIOLATED (the plans are still checked against the 10x bounds and the count is reported).
A factor below `RELAX_MIN` (or not finite) would tighten or flip the bounds: the paper's
10x is used instead and the reason says so. A missing key means the paper's 10x."""

STUCK_PROGRESS_MIN = 1e-3
"""Smallest stuck-detector progress threshold rho (``check.stuck_progress``) accepted from a
recording: 0.1 % of the error per window (the default is 1 %). A smaller, zero or negative
rho (or a non-finite one) would switch the detector off; it is clamped up and the reason
says so."""

STUCK_WINDOW_MAX_S = 30.0
"""Longest stuck-detector window (``check.stuck_window_s``) accepted from a recording (3x the
default 10 s): a longer window would make every run "shorter than the window" and switch
the detector off; it is clamped down (non-finite or <= 0: the default) and the reason
says so."""


# --------------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class _Vpc:
    robot: str
    dt: float
    delta_rp: float
    focal: float
    height: float
    landmark: np.ndarray
    desired: np.ndarray
    obstacles: np.ndarray
    N_p: int
    N_c: int
    N_r: int
    terminal: bool | None  # None: ``controller.terminal`` missing (or not finite)
    obstacle: bool
    delta_tc: float
    delta_c: float
    relax: float
    u_lower: np.ndarray
    u_upper: np.ndarray
    converge_tol: float
    stuck_window_s: float
    stuck_progress: float
    relax_recorded: float = 10.0
    notes: tuple[str, ...] = ()  # clamps applied to recorded knobs, for the reasons


def _params(rec: Recording) -> _Vpc | None:
    for robot in robots(rec):
        m = (getattr(rec, "models", {}) or {}).get(robot)
        p = m.params if m is not None else None
        if m is None or not isinstance(p, VpcParams):
            continue
        c, chk = p.controller, p.check
        notes: list[str] = []
        relax_rec = float(c.relax)
        relax = relax_rec
        if not (math.isfinite(relax_rec) and RELAX_MIN <= relax_rec <= RELAX_MAX):
            relax = RELAX_MAX
            if not relax_rec > RELAX_MAX:  # above: vpc_online_feasibility is VIOLATED
                notes.append(f"recorded controller.relax = {relax_rec:g} outside "
                             f"[{RELAX_MIN:g}, {RELAX_MAX:g}]: the paper's {RELAX_MAX:g}x used")
        rho = float(chk.stuck_progress)
        if not (math.isfinite(rho) and rho >= STUCK_PROGRESS_MIN):
            notes.append(f"recorded check.stuck_progress = {rho:g} clamped to the minimum "
                         f"{STUCK_PROGRESS_MIN:g}")
            rho = STUCK_PROGRESS_MIN
        win = float(chk.stuck_window_s)
        if not (math.isfinite(win) and win > 0):
            notes.append(f"recorded check.stuck_window_s = {win:g} invalid: 10 s used")
            win = 10.0
        elif win > STUCK_WINDOW_MAX_S:
            notes.append(f"recorded check.stuck_window_s = {win:g} clamped to the maximum "
                         f"{STUCK_WINDOW_MAX_S:g} s")
            win = STUCK_WINDOW_MAX_S
        return _Vpc(
            robot=robot,
            dt=float(m.dt),
            delta_rp=float(p.camera.delta_rp),
            focal=float(p.camera.focal),
            height=float(p.camera.height),
            landmark=np.asarray(p.landmark, float).reshape(-1, 3),
            desired=np.asarray(p.goal_features, float).ravel(),
            obstacles=np.asarray(p.obstacle_points, float).reshape(-1, 2),
            N_p=int(c.N_p),
            N_c=int(c.N_c),
            N_r=int(c.N_r),
            terminal=c.terminal,
            obstacle=bool(c.obstacle),
            delta_tc=float(c.delta_tc),
            delta_c=float(c.delta_c),
            relax=relax,
            u_lower=np.asarray(m.u_lower, float),
            u_upper=np.asarray(m.u_upper, float),
            converge_tol=min(float(chk.converge_tol), 0.05),
            stuck_window_s=win,
            stuck_progress=rho,
            relax_recorded=relax_rec,
            notes=tuple(notes),
        )
    return None


def _not_vpc(name: str) -> Certificate:
    return inconclusive(name, "not a visual-servo recording (no landmark in the model)")


# --------------------------------------------------------------------------- kinematics


def _move(z: np.ndarray, u: np.ndarray, T: float) -> np.ndarray:
    """Exact successor of (x, y, theta_r, theta_p) under (v, omega_r, omega_p) held over T.

    Arc about the instantaneous centre of rotation when omega_r != 0, else a segment.
    """
    x, y, th, tp = z
    v, w, wp = u
    if abs(w) < _EPS_W:
        return np.array([x + v * T * math.cos(th), y + v * T * math.sin(th), th, tp + wp * T])
    r = v / w
    th1 = th + w * T
    return np.array([x + r * (math.sin(th1) - math.sin(th)),
                     y - r * (math.cos(th1) - math.cos(th)), th1, tp + wp * T])


def _project(z: np.ndarray, p: _Vpc) -> tuple[np.ndarray, np.ndarray]:
    """(S, depths): pinhole image of the landmark from the camera of state z."""
    tc = z[2] + z[3]
    ox, oy = z[0] + p.delta_rp * math.cos(z[2]), z[1] + p.delta_rp * math.sin(z[2])
    d = p.landmark[:, :2] - np.array([ox, oy])
    fwd = d[:, 0] * math.cos(tc) + d[:, 1] * math.sin(tc)
    right = d[:, 0] * math.sin(tc) - d[:, 1] * math.cos(tc)
    up = p.landmark[:, 2] - p.height
    S = np.empty(2 * len(fwd))
    S[0::2] = p.focal * up / fwd
    S[1::2] = p.focal * right / fwd
    return S, fwd


def _path_distance(c: np.ndarray, z: np.ndarray, u: np.ndarray, T: float) -> float:
    """Shortest distance from point c to the robot-centre path from z under u over [0, T]."""
    a = np.array(z[:2], float)
    b = _move(z, u, T)[:2]
    v, w = float(u[0]), float(u[1])
    ends = min(math.hypot(*(c - a)), math.hypot(*(c - b)))
    if abs(v) * T < 1e-15:
        return ends
    if abs(w) < _EPS_W or abs(v / w) > 1e9:
        ab = b - a
        s = float(np.clip(np.dot(c - a, ab) / max(float(np.dot(ab, ab)), 1e-300), 0.0, 1.0))
        return math.hypot(*(c - (a + s * ab)))
    r = v / w
    th = z[2]
    icr = a + r * np.array([-math.sin(th), math.cos(th)])
    # angle of the robot about the ICR at time t: alpha0 + w t
    alpha0 = math.atan2(a[1] - icr[1], a[0] - icr[0])
    gamma = math.atan2(c[1] - icr[1], c[0] - icr[0])
    span = abs(w * T)
    delta = (gamma - alpha0) * math.copysign(1.0, w)
    delta = delta - 2.0 * math.pi * math.floor(delta / (2.0 * math.pi))
    if delta <= span or span >= 2.0 * math.pi:
        return abs(math.hypot(*(c - icr)) - abs(r))
    return ends


# --------------------------------------------------------------------------- data


def _plans(rec: Recording, p: _Vpc) -> tuple[pd.DataFrame, np.ndarray] | None:
    """(frame with one ``t_ns`` per logged plan, plans (n_plans, N_c, 3)) from ``rec.plans``
    (the logged decision ``U``: one row per move, one column per input)."""
    try:
        df = rec.plans(p.robot)
    except (KeyError, LookupError, AttributeError):
        return None
    model = (getattr(rec, "models", {}) or {}).get(p.robot)
    cols = list(model.input_names) if model is not None else []
    if len(cols) != 3 or not all(c in df.columns for c in cols):
        cols = [f"U[{j}]" for j in range(3)]
    if len(df) == 0 or not all(c in df.columns for c in cols) or df["move"].max() < p.N_c - 1:
        return None
    df = df[df["move"] < p.N_c].sort_values(["t_ns", "move"], kind="stable")
    steps = pd.DataFrame({"t_ns": df["t_ns"].unique()})
    U = np.full((len(steps), p.N_c, 3), np.nan)
    i = np.searchsorted(steps["t_ns"].to_numpy(), df["t_ns"].to_numpy())
    U[i, df["move"].to_numpy()] = df[cols].to_numpy(float)
    return steps, U


def _horizon(U: np.ndarray, N_p: int) -> np.ndarray:
    if len(U) >= N_p:
        return U[:N_p]
    return np.vstack([U, np.repeat(U[-1:], N_p - len(U), axis=0)])


def _state_at(states: tuple[np.ndarray, np.ndarray], t_ns: int) -> np.ndarray | None:
    t, Z = states
    i = int(np.searchsorted(t, t_ns))
    return Z[i] if i < len(t) and t[i] == t_ns else None


def _states(rec: Recording, p: _Vpc) -> tuple[np.ndarray, np.ndarray] | None:
    sm = state_matrix(rec, p.robot)
    if sm is None:
        return None
    return sm[0], sm[2]


def _move_bounds(p: _Vpc) -> tuple[FloatArray, FloatArray]:
    """(lower, upper), each (N_c, 3): the bounds of each move of a plan (9), tight on the
    first N_c - N_r moves and relaxed by the recorded factor on the last N_r."""
    lo = np.tile(p.u_lower, (p.N_c, 1))
    hi = np.tile(p.u_upper, (p.N_c, 1))
    lo[p.N_c - p.N_r :] *= p.relax
    hi[p.N_c - p.N_r :] *= p.relax
    return lo, hi


def _clearance_slack(z: FloatArray, U: FloatArray, p: _Vpc) -> float:
    """min over the plan's predicted arcs from z of the distance to the obstacle points,
    minus delta_c [m] (10); +inf when the obstacle constraint is off or there are none."""
    c_slack = math.inf
    if p.obstacle and len(p.obstacles):
        for q in _horizon(U, p.N_p):
            c_slack = min(c_slack, min(_path_distance(c, z, q, p.dt) for c in p.obstacles)
                          - p.delta_c)
            z = _move(z, q, p.dt)
    return c_slack


def _terminal_error(z: FloatArray, U: FloatArray, p: _Vpc) -> float:
    """||S^(k+N_p) - S*||: the feature error at the end of the plan re-predicted from z."""
    for q in _horizon(U, p.N_p):
        z = _move(z, q, p.dt)
    return float(np.linalg.norm(_project(z, p)[0] - p.desired))


def plan_recheck(rec: Recording) -> pd.DataFrame | None:
    """Per-solve re-check of the logged plans from the recorded numbers: one row per plan at
    a logged state with ``robot``, ``t_ns`` and ``slack`` = the worst of its move bounds (9),
    its arc clearance (10) and, when imposed, its terminal constraint (8); None when there
    is no plan to re-check. The VPC solver-status policy accepts an inaccurate solve by it."""
    p = _params(rec)
    if p is None:
        return None
    plans, states = _plans(rec, p), _states(rec, p)
    if plans is None or states is None:
        return None
    steps, U_all = plans
    lo, hi = _move_bounds(p)
    rows = []
    for k, t_ns in enumerate(steps["t_ns"].to_numpy(np.int64)):
        z = _state_at(states, int(t_ns))
        if z is None:
            continue
        U = U_all[k]
        slack = min(float(np.min(np.minimum(U - lo, hi - U))), _clearance_slack(z, U, p))
        if p.terminal is None:
            slack = -math.inf  # whether (8) was imposed is unknown: not re-checked
        elif p.terminal:
            slack = min(slack, p.delta_tc - _terminal_error(z, U, p))
        rows.append((p.robot, int(t_ns), slack))
    return pd.DataFrame(rows, columns=["robot", "t_ns", "slack"]) if rows else None


# --------------------------------------------------------------------------- certificates


@per_sample("input")
def vpc_input_bounds(rec: Recording) -> Certificate:
    """Every applied input within the tight bounds: the recorded bounds in force and the
    model's actuator box (the tighter of the two)."""
    name = "vpc_input_bounds"
    p = _params(rec)
    if p is None:
        return _not_vpc(name)
    im = input_matrices(rec, p.robot)
    if im is None:
        return inconclusive(name, "no inputs recorded")
    t_ns, t, U, lo, hi, names = im
    L = np.broadcast_to(p.u_lower, U.shape) if lo is None else np.maximum(lo, p.u_lower)
    H = np.broadcast_to(p.u_upper, U.shape) if hi is None else np.minimum(hi, p.u_upper)
    slack = np.minimum(U - L, H - U)
    i, j = np.unravel_index(int(np.argmin(slack)), slack.shape)
    margin = float(slack[i, j])
    return make(name, margin, check_tol(rec), f"{fmt_t(t[i])}, {names[j]}",
                f"{len(U)} inputs within the tight bounds (worst slack {fmt_lo(margin)})",
                f"{names[j]} = {U[i, j]:.6g} outside the tight bounds [{L[i, j]:.6g}, "
                f"{H[i, j]:.6g}] at {fmt_t(t[i])}",
                evidence=pd.DataFrame({"t": t, "slack": slack.min(axis=1)}))


@per_sample("state", "input")
def vpc_model_consistency(rec: Recording) -> Certificate:
    """Each logged successor equals the exact motion of the logged state under the applied
    input (residual <= 1e-6): the executed path between samples is then the recomputed arc."""
    name = "vpc_model_consistency"
    p = _params(rec)
    if p is None:
        return _not_vpc(name)
    st, im = _states(rec, p), input_matrices(rec, p.robot)
    if st is None or im is None or len(st[0]) < 2:
        return inconclusive(name, "fewer than two states or no inputs")
    t_ns, Z = st
    ti, _, U, *_ = im
    res = []
    for k in range(len(t_ns) - 1):
        j = int(np.searchsorted(ti, t_ns[k]))
        if j >= len(ti) or ti[j] != t_ns[k]:
            res.append(math.inf)
            continue
        res.append(float(np.max(np.abs(_move(Z[k], U[j], p.dt) - Z[k + 1]))))
    res_a = np.asarray(res)
    k = int(np.argmax(res_a))
    margin = CONSISTENCY_TOL - float(res_a[k])
    return make(name, margin, 0.0, fmt_t(t_ns[k] / 1e9),
                f"{len(res_a)} successors match the exact arc motion (worst slack "
                f"{fmt_lo(margin)} = tolerance {CONSISTENCY_TOL:g} - worst residual "
                f"{fmt_num(res_a[k])})",
                f"the state logged after {fmt_t(t_ns[k] / 1e9)} is {fmt_num(res_a[k])} away from "
                "the motion of the logged state under the applied input",
                evidence=pd.DataFrame({"t": t_ns[:-1] / 1e9, "residual": res_a}))


@per_sample("state", "input")
def vpc_clearance(rec: Recording) -> Certificate:
    """distance(C_m, executed arc or segment) >= delta_c for every obstacle point and every
    sample interval, recomputed from the logged states and applied inputs (10)."""
    name = "vpc_clearance"
    p = _params(rec)
    if p is None:
        return _not_vpc(name)
    if len(p.obstacles) == 0:
        return inconclusive(name, "no obstacle points recorded")
    st, im = _states(rec, p), input_matrices(rec, p.robot)
    if st is None or im is None:
        return inconclusive(name, "no states or inputs")
    t_ns, Z = st
    ti, _, U, *_ = im
    rows = []
    for k in range(len(t_ns) - 1):
        j = int(np.searchsorted(ti, t_ns[k]))
        if j >= len(ti) or ti[j] != t_ns[k]:
            continue
        d = min(_path_distance(c, Z[k], U[j], p.dt) for c in p.obstacles)
        rows.append((t_ns[k] / 1e9, d - p.delta_c))
    if not rows:
        return inconclusive(name, "no sample interval with an input")
    ev = pd.DataFrame(rows, columns=["t", "slack"])
    k = int(ev["slack"].idxmin())
    margin = float(ev["slack"][k])
    return make(name, margin, check_tol(rec), fmt_t(ev["t"][k]),
                f"the executed path (arcs between {len(ev)} samples) keeps >= delta_c = "
                f"{p.delta_c:g} m from every obstacle point (worst slack {fmt_lo(margin)} m)",
                f"the executed path comes within {p.delta_c + margin:.4g} m < delta_c = "
                f"{p.delta_c:g} m of an obstacle point after {fmt_t(ev['t'][k])}",
                evidence=ev)


_Replan = tuple[tuple[pd.DataFrame, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""((one row per logged plan, plans (n_plans, N_c, 3)), (state times [ns], states (N, 4)))."""


def _replan(rec: Recording, p: _Vpc, name: str) -> _Replan | Certificate:
    """The logged plans and states, or the INCONCLUSIVE certificate when either is missing."""
    plans, st = _plans(rec, p), _states(rec, p)
    if plans is None or st is None:
        return inconclusive(name, "no logged plans (decision U) or no states")
    return plans, st


@per_sample("state", "step")
def vpc_terminal_constraint(rec: Recording) -> Certificate:
    """Recursive feasibility: at every solve ||S^(k+N_p) - S*|| <= delta_tc, re-predicted from
    the logged state and the logged plan (never read from the solver); the plan's first move
    is the applied input."""
    name = "vpc_terminal_constraint"
    p = _params(rec)
    if p is None:
        return _not_vpc(name)
    if p.terminal is None:
        return inconclusive(name, "the recording has no (finite) controller.terminal key: "
                            "whether the terminal constraint (8) was imposed is unknown, so "
                            "recursive feasibility cannot be checked")
    if not p.terminal:
        return inconclusive(name, "this configuration has no terminal constraint (8) "
                            "(controller.terminal = 0)")
    data = _replan(rec, p, name)
    if isinstance(data, Certificate):
        return data
    (steps, plans), states = data
    im = input_matrices(rec, p.robot)
    rows = []
    for k, t_ns in enumerate(steps["t_ns"].to_numpy(np.int64)):
        z = _state_at(states, int(t_ns))
        if z is None:
            continue
        e = _terminal_error(z, plans[k], p)
        first = math.nan
        if im is not None:
            j = int(np.searchsorted(im[0], t_ns))
            if j < len(im[0]) and im[0][j] == t_ns:
                first = float(np.max(np.abs(im[2][j] - plans[k][0])))
        rows.append((t_ns / 1e9, p.delta_tc - e, e, first))
    ev = pd.DataFrame(rows, columns=["t", "slack", "terminal_error", "first_move_diff"])
    if not len(ev):
        return inconclusive(name, "no plan at a logged state")
    mismatch = ev["first_move_diff"] > 1e-9
    if mismatch.any():
        k = int(np.argmax(mismatch.to_numpy()))
        return Certificate(name, Verdict.VIOLATED, -float(ev["first_move_diff"][k]),
                           fmt_t(ev["t"][k]),
                           f"the applied input differs from the logged plan's first move by "
                           f"{ev['first_move_diff'][k]:.3g} at {fmt_t(ev['t'][k])}", ev)
    k = int(ev["slack"].idxmin())
    margin = float(ev["slack"][k])
    return make(name, margin, check_tol(rec), fmt_t(ev["t"][k]),
                f"all {len(ev)} logged plans end within delta_tc = {p.delta_tc:g} of S* "
                f"(worst slack {fmt_lo(margin)})",
                f"the plan logged at {fmt_t(ev['t'][k])} ends {ev['terminal_error'][k]:.4g} "
                f"from S* > delta_tc = {p.delta_tc:g}: recursive feasibility is lost",
                evidence=ev, values={"violations": float((ev["slack"] < 0).sum())})


@per_sample("state", "step")
def vpc_online_feasibility(rec: Recording) -> Certificate:
    """Every logged plan within the bounds of its moves ((9): tight on the first N_c - N_r,
    relax x on the last N_r; recomputed from the model box) and, when the obstacle constraint
    is on, at least delta_c from every obstacle point along its predicted arcs (10)."""
    name = "vpc_online_feasibility"
    p = _params(rec)
    if p is None:
        return _not_vpc(name)
    data = _replan(rec, p, name)
    if isinstance(data, Certificate):
        return data
    (steps, plans), states = data
    lo, hi = _move_bounds(p)
    rows = []
    for k, t_ns in enumerate(steps["t_ns"].to_numpy(np.int64)):
        U = plans[k]
        b_slack = float(np.min(np.minimum(U - lo, hi - U)))
        z = _state_at(states, int(t_ns))
        c_slack = _clearance_slack(z, U, p) if z is not None else math.inf
        rows.append((t_ns / 1e9, b_slack, c_slack))
    ev = pd.DataFrame(rows, columns=["t", "bound_slack", "clearance_slack"])
    ev["slack"] = ev[["bound_slack", "clearance_slack"]].min(axis=1)
    k = int(ev["slack"].idxmin())
    margin = float(ev["slack"][k])
    which = "a move bound (9)" if ev["bound_slack"][k] <= ev["clearance_slack"][k] else \
        "the arc clearance (10)"
    n_viol = int((ev["slack"] < -check_tol(rec)).sum())
    note = "".join(f"; {x}" for x in p.notes if "controller.relax" in x)
    if p.relax_recorded > RELAX_MAX:
        return Certificate(name, Verdict.VIOLATED, RELAX_MAX - p.relax_recorded, None,
                           f"the recorded controller.relax = {p.relax_recorded:g} exceeds the "
                           f"paper's {RELAX_MAX:g}x (9): the controller's plans were allowed "
                           f"past the paper's bounds ({n_viol} of {len(ev)} plans outside the "
                           f"{RELAX_MAX:g}x bounds or the arc clearance)", ev,
                           {"violations": float(n_viol), "relax_recorded": p.relax_recorded})
    return make(name, margin, check_tol(rec), fmt_t(ev["t"][k]),
                f"all {len(ev)} logged plans respect their per-move bounds and the arc "
                f"clearance (worst slack {fmt_lo(margin)})" + note,
                f"the plan logged at {fmt_t(ev['t'][k])} violates {which} by "
                f"{fmt_num(-margin)} ({n_viol} plans)" + note,
                evidence=ev,
                values={"violations": float(n_viol)})


def _errors(rec: Recording, p: _Vpc) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    st = _states(rec, p)
    if st is None:
        return None
    t_ns, Z = st
    E = np.array([np.linalg.norm(_project(z, p)[0] - p.desired) for z in Z])
    return t_ns / 1e9, Z, E


@per_sample("features")
def vpc_convergence(rec: Recording) -> Certificate:
    """Final feature error ||S - S*|| (recomputed from the last logged state) <= the recorded
    bound; the logged features must be the projection of the logged states."""
    name = "vpc_convergence"
    p = _params(rec)
    if p is None:
        return _not_vpc(name)
    er = _errors(rec, p)
    if er is None:
        return inconclusive(name, "no states")
    t, Z, E = er
    try:
        feat = rec.features(p.robot)
    except (KeyError, LookupError, AttributeError):
        feat = None
    if feat is not None and len(feat):
        cols = [f"{a}{j + 1}" for j in range(len(p.landmark)) for a in ("X", "Y")]
        st_t = np.round(t * 1e9).astype(np.int64)
        worst = 0.0
        for _, row in feat.iterrows():
            i = int(np.searchsorted(st_t, int(row["t_ns"])))
            if i < len(st_t) and st_t[i] == int(row["t_ns"]):
                S = _project(Z[i], p)[0]
                worst = max(worst, float(np.max(np.abs(row[cols].to_numpy(float) - S))))
        if worst > 1e-9:
            return Certificate(name, Verdict.VIOLATED, -worst, None,
                               f"the logged features differ from the projection of the logged "
                               f"states by {worst:.3g}")
    margin = p.converge_tol - float(E[-1])
    first = np.flatnonzero(E <= p.converge_tol)
    vals = {"final_error": float(E[-1]), "min_error": float(E.min()),
            "converged_at_s": float(t[first[0]]) if len(first) else math.nan}
    return make(name, margin, 0.0, fmt_t(t[-1]),
                f"final feature error {E[-1]:.3g} <= {p.converge_tol:g} (first reached at "
                f"{fmt_t(vals['converged_at_s'])})",
                f"final feature error {E[-1]:.3g} > {p.converge_tol:g} (the features did not "
                "converge to S*)", evidence=pd.DataFrame({"t": t, "error": E}), values=vals)


STUCK_CLASSES = {"converged": 0.0, "stuck": 1.0, "progressing": 2.0}
"""Classification codes of `vpc_stuck` (values["class"])."""


@per_sample("state", "features")
def vpc_stuck(rec: Recording) -> Certificate:
    """Stuck-in-a-local-minimum detector, on the feature error recomputed from the states.

    Over a window W (recorded ``check.stuck_window_s``, at most `STUCK_WINDOW_MAX_S`) the run
    is *stalled* at sample j when e(j - W) - e(j) < rho e(j - W) (rho =
    ``check.stuck_progress``, at least `STUCK_PROGRESS_MIN`). Classes: converged
    (final e <= the convergence bound) -> HOLDS; stuck (stalled over the last window with e
    above the bound) -> VIOLATED, with the time the stall began (the stall then lasts until
    the end) and the robot's clearance to the obstacle there; progressing (neither: the run
    ended while the error still fell) -> INCONCLUSIVE.
    """
    name = "vpc_stuck"
    p = _params(rec)
    if p is None:
        return _not_vpc(name)
    er = _errors(rec, p)
    if er is None:
        return inconclusive(name, "no states")
    t, Z, E = er
    sn = "".join(f"; {x}" for x in p.notes if "check.stuck" in x)
    n_w = max(1, int(round(p.stuck_window_s / p.dt)))
    if E[-1] <= p.converge_tol:
        return Certificate(name, Verdict.HOLDS, p.converge_tol - float(E[-1]), fmt_t(t[-1]),
                           f"converged (final error {E[-1]:.3g} <= {p.converge_tol:g})" + sn,
                           values={"class": STUCK_CLASSES["converged"]})
    if len(E) <= n_w:
        return inconclusive(name, f"run shorter than the detector window ({p.stuck_window_s:g} s)"
                            + sn,
                            **{"class": STUCK_CLASSES["progressing"]})
    drop = (E[:-n_w] - E[n_w:]) / np.maximum(E[:-n_w], 1e-300)  # at samples n_w..end
    stalled = drop < p.stuck_progress
    if not stalled[-1]:
        return Certificate(name, Verdict.INCONCLUSIVE, math.nan, fmt_t(t[-1]),
                           f"not converged (final error {E[-1]:.3g}) but still progressing "
                           f"({100 * drop[-1]:.1f} % over the last {p.stuck_window_s:g} s)" + sn,
                           values={"class": STUCK_CLASSES["progressing"]})
    # the stall began where the final run of stalled windows starts
    k = len(stalled) - 1
    while k > 0 and stalled[k - 1]:
        k -= 1
    j0 = k  # the window ending at sample k + n_w starts at sample k
    clear = math.nan
    if len(p.obstacles):
        clear = float(min(math.hypot(*(Z[j0, :2] - c)) for c in p.obstacles) - p.delta_c)
    vals = {"class": STUCK_CLASSES["stuck"], "stall_start_s": float(t[j0]),
            "error_at_stall": float(E[j0]), "clearance_at_stall_m": clear,
            "final_error": float(E[-1])}
    where = f"{fmt_t(t[j0])}, x={Z[j0, 0]:.3g} y={Z[j0, 1]:.3g}"
    return Certificate(name, Verdict.VIOLATED, p.converge_tol - float(E[-1]), where,
                       f"stuck in a local minimum from {fmt_t(t[j0])}: the feature error stays "
                       f"at {E[j0]:.3g} (> {p.converge_tol:g}) with < "
                       f"{100 * p.stuck_progress:g} % progress per {p.stuck_window_s:g} s, "
                       f"{clear:.3g} m outside the safety circle" + sn,
                       evidence=pd.DataFrame({"t": t, "error": E}), values=vals)


__all__ = [
    "CONSISTENCY_TOL",
    "RELAX_MAX",
    "RELAX_MIN",
    "STUCK_PROGRESS_MIN",
    "STUCK_WINDOW_MAX_S",
    "STUCK_CLASSES",
    "plan_recheck",
    "vpc_clearance",
    "vpc_convergence",
    "vpc_input_bounds",
    "vpc_model_consistency",
    "vpc_online_feasibility",
    "vpc_stuck",
    "vpc_terminal_constraint",
]
