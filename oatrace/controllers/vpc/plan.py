"""Plans of the VPC in numpy: rollout, constraint margins, and the trajectory improvement.

A plan is the (N_c, 3) input sequence U = [Q(k), ..., Q(k + N_c - 1)]; moves beyond N_c
repeat the last one. Everything here uses the exact model of `oatrace.models` (no solver).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oatrace.controllers.vpc.config import VpcConfig
from oatrace.core import FloatArray
from oatrace.models import PanCameraRobot, arc_distance, equivalent_control

BOUND_TOL = 1e-9
"""Slack allowed on the input bounds when validating a plan (floating-point round-off)."""


def slot_bounds(model: PanCameraRobot, cfg: VpcConfig) -> tuple[FloatArray, FloatArray]:
    """(lower, upper), each (N_c, 3): tight on the first N_c - N_r moves, relax x the rest (9)."""
    lo = np.tile(np.asarray(model.u_lower, float), (cfg.N_c, 1))
    hi = np.tile(np.asarray(model.u_upper, float), (cfg.N_c, 1))
    lo[cfg.n_tight :] *= cfg.relax
    hi[cfg.n_tight :] *= cfg.relax
    return lo, hi


def restart_guesses(lower: FloatArray, upper: FloatArray) -> list[tuple[str, FloatArray]]:
    """Fixed cold-start plans (N_c, 3), in the robot frame of the step, for the restarts of a
    failed solve (`VpcConfig.restarts`): straight ahead at half the speed bound of each move
    with the pan fixed, then detours: the first third of the moves turning left (right) at
    half the turn bound, the rest turning back at a quarter of it. lower, upper: the slot
    bounds (N_c, 3) of `slot_bounds`; every guess lies inside them."""
    N = upper.shape[0]
    third = max(1, N // 3)
    straight = np.zeros_like(upper)
    straight[:, 0] = 0.5 * upper[:, 0]
    out = [("straight", straight)]
    for name, sign in (("left", 1.0), ("right", -1.0)):
        U = straight.copy()
        U[:third, 1] = sign * 0.5 * upper[:third, 1]
        U[third:, 1] = -sign * 0.25 * upper[third:, 1]
        out.append((f"{name} detour", np.clip(U, lower, upper)))
    return out


def paused_shift(prev: FloatArray, n_tight: int) -> FloatArray:
    """The previous plan (N_c, 3) advanced by one step with a stop inserted before its relaxed
    moves: [Q_1, ..., Q_{n_tight - 1}, 0, Q_{n_tight}, ..., Q_{N_c - 1}].

    The plain shift moves the first relaxed move into the last tight slot, where it can break
    the tight bound (9); here every move keeps its kind of slot, and the stop leaves the camera
    path and the pose at k + N_p unchanged, so when the previous plan met (8), (9) and (10)
    this one does too from the state it predicted (exact model, no disturbance; with N_r = 0
    and N_c < N_p the repeated last move becomes the stop, so the end pose may move)."""
    prev = np.asarray(prev, float)
    return np.vstack([prev[1:n_tight], np.zeros((1, prev.shape[1])), prev[n_tight:]])


def horizon_inputs(U: FloatArray, N_p: int) -> FloatArray:
    """(N_p, 3): the N_c moves, then the last one repeated."""
    U = np.atleast_2d(np.asarray(U, float))
    if U.shape[0] >= N_p:
        return U[:N_p]
    return np.vstack([U, np.repeat(U[-1:], N_p - U.shape[0], axis=0)])


def rollout(model: PanCameraRobot, z0: FloatArray, U: FloatArray, N_p: int) -> FloatArray:
    """(N_p + 1, 4) robot states of the plan from z0 (exact arcs)."""
    Z = [np.asarray(z0, float)]
    for u in horizon_inputs(U, N_p):
        Z.append(model.step(Z[-1], u))
    return np.vstack(Z)


@dataclass(frozen=True)
class Margins:
    """Constraint margins of one plan (>= 0 holds); cost J of (5); predicted features."""

    bounds: float
    clearance: float
    terminal: float
    terminal_error: float
    cost: float
    states: FloatArray
    features: FloatArray  # (N_p, 2 N_v)

    def feasible(self, cfg: VpcConfig) -> bool:
        ok = self.bounds >= -BOUND_TOL
        if cfg.obstacle:
            ok = ok and self.clearance >= 0.0
        if cfg.terminal:
            ok = ok and self.terminal >= 0.0
        return bool(ok)


def path_clearance(states: FloatArray, inputs: FloatArray, obstacles: FloatArray, T: float,
                   delta_c: float) -> float:
    """min over pieces and obstacle points of (exact arc/segment distance - delta_c)."""
    best = np.inf
    for z, u in zip(states[:-1], inputs, strict=False):
        for c in obstacles:
            best = min(best, arc_distance(c, z, u, T) - delta_c)
    return float(best)


def evaluate(model: PanCameraRobot, cfg: VpcConfig, z0: FloatArray, U: FloatArray,
             obstacles: FloatArray, desired: FloatArray) -> Margins:
    """Re-predict the plan from z0 with the exact model and measure every constraint."""
    U = np.atleast_2d(np.asarray(U, float))
    lo, hi = slot_bounds(model, cfg)
    bounds = float(min((U - lo).min(), (hi - U).min()))
    Q = horizon_inputs(U, cfg.N_p)
    Z = rollout(model, z0, U, cfg.N_p)
    F = np.vstack([model.features(z)[0] for z in Z[1:]])
    err = F - np.asarray(desired, float)
    e_T = float(np.linalg.norm(err[-1]))
    clear = path_clearance(Z, Q, obstacles, model.dt, cfg.delta_c) if len(obstacles) else np.inf
    return Margins(
        bounds=bounds,
        clearance=clear,
        terminal=cfg.delta_tc - e_T,
        terminal_error=e_T,
        cost=float(np.sum(err**2)),
        states=Z,
        features=F,
    )


def _within(q: FloatArray, lo: FloatArray, hi: FloatArray) -> bool:
    return bool(np.all(q >= lo - BOUND_TOL) and np.all(q <= hi + BOUND_TOL))


def _tight_fraction(q: FloatArray, lo: FloatArray, hi: FloatArray) -> float:
    """lambda of (12)-(13): the largest lambda in (0, 1] with lambda q within [lo, hi].

    The seed prints lambda = max(tau / |q|) garbled; the longest piece of the move lying
    within the tight bounds is the smallest ratio tau_i / |q_i| (= 1 / max |q_i| / tau_i).
    Returns 0 when no positive lambda fits (e.g. v < 0 with lower bound 0).
    """
    lam = 1.0
    for qi, l, h in zip(q, lo, hi, strict=True):
        if qi > h:
            lam = min(lam, h / qi if h > 0 else 0.0)
        elif qi < l:
            lam = min(lam, l / qi if l < 0 else 0.0)
    return max(lam, 0.0)


def _clear(model: PanCameraRobot, cfg: VpcConfig, z: FloatArray, q: FloatArray,
           obstacles: FloatArray) -> bool:
    if not cfg.obstacle:
        return True
    return all(arc_distance(c, z, q, model.dt) >= cfg.delta_c for c in obstacles)


NULL_MOVE = 1e-12
"""A move of norm below this is null (it links a camera pose to itself)."""


def _merged(model: PanCameraRobot, cfg: VpcConfig, U: FloatArray, Z: FloatArray, b: int,
            n_m: int, obstacles: FloatArray) -> FloatArray | None:
    """The plan with moves b .. b + n_m - 1 merged into one equivalent control (section IV-A)
    and the rest of the camera path re-timed (IV-B); None when a move breaks a bound or (10).

    The moves from slot b on are rebuilt as equivalent controls (3) to the camera poses of the
    original plan, in order, starting with pose b + n_m: the merged move (n_m >= 2) must fit
    the tight bounds whole. Null moves (a pose equal to the current one) are merged away
    without using a slot. A move that exceeds the tight bounds of its slot is cut to its
    longest piece within them, lambda q of (12)-(13), and the remainder (the equivalent
    control to the same pose) goes to the next slot (extraction); relaxed slots take whole
    moves. Slots left when the path is exhausted are null (the robot waits at the terminal
    pose). The camera path, hence the terminal pose, is conserved even though the robot
    heading after a merged move differs from the original one.
    """
    T, nT = model.dt, cfg.n_tight
    lo_s, hi_s = slot_bounds(model, cfg)
    cams = [model.camera(z) for z in Z]
    out = [U[i].copy() for i in range(b)]
    z = Z[b]
    targets = list(range(b + n_m, cfg.N_c + 1))
    for s in range(b, cfg.N_c):
        q = None
        while targets:
            q = equivalent_control(z, cams[targets[0]], T, model.delta_rp)
            if np.linalg.norm(q) >= NULL_MOVE:
                break
            targets.pop(0)
            q = None
        if q is None:
            out.append(np.zeros(3))
            continue
        if _within(q, lo_s[s], hi_s[s]):
            targets.pop(0)
        elif s == b and n_m >= 2:
            return None  # the merged move must fit the tight bounds whole
        elif s < nT:
            lam = _tight_fraction(q, lo_s[s], hi_s[s])
            if lam <= 1e-6:
                return None
            q = lam * q
        else:
            return None
        if not _clear(model, cfg, z, q, obstacles):
            return None
        out.append(q)
        z = model.step(z, q)
    if targets:
        return None
    return np.vstack(out)


def improve(model: PanCameraRobot, cfg: VpcConfig, z0: FloatArray, U: FloatArray,
            obstacles: FloatArray, desired: FloatArray) -> tuple[FloatArray, int, int]:
    """Trajectory improvement of section IV, repeated along the sequence.

    For b = 0 .. N_c - N_r - 1: try N_m from the largest (N_c - N_r - b) down to 1: merge the
    moves b .. b + N_m - 1 into the equivalent control from predicted pose b to pose
    b + N_m and re-time the rest (`_merged`); accept the first candidate that is feasible
    (bounds of every slot, (10) along every arc, terminal constraint (8)) and lowers the cost
    (5). Returns (U', N_m accepted at b = 0 (1 when the first move was kept), number of
    accepted modifications).
    """
    U = np.atleast_2d(np.asarray(U, float)).copy()
    nT = cfg.n_tight
    n_m0, merges = 1, 0
    cost = evaluate(model, cfg, z0, U, obstacles, desired).cost
    for b in range(nT):
        Z = rollout(model, z0, U, cfg.N_c)
        for n_m in range(nT - b, 0, -1):
            cand = _merged(model, cfg, U, Z, b, n_m, obstacles)
            if cand is None:
                continue
            m = evaluate(model, cfg, z0, cand, obstacles, desired)
            if not m.feasible(cfg) or not m.cost < cost - 1e-12:
                continue
            U, cost = cand, m.cost
            merges += 1
            if b == 0:
                n_m0 = n_m
            break
    return U, n_m0, merges
