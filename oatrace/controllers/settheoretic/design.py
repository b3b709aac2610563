"""Offline design of the set-theoretic MPC, LTI version (Franzè & Lucia 2015, seed 000 §4).

Sets are ellipsoids T = E(c, P) = {z : (z - c)^T P^{-1} (z - c) <= 1}. Each set is designed in
shifted coordinates x = z - c, v = u - u_eq around an equilibrium (A c + B u_eq = c).

* T_0: robust positively invariant (RPI) set of u = u_eq + K_0 (z - c) at the goal.
* T_k, k >= 1: one-step controllable sets (W-form, SPEC 4.1 numerical notes): a W over (x, v)
  such that every (x, v) in E(0, W) and every ||w|| <= w_bound give a successor in T_{k-1};
  P_k = W_xx, the selector u = u_eq + W_ux W_xx^{-1} x.
* OCSP with saturation (§4.2): when log det P_k stops growing, a new equilibrium c' is chosen
  in shrink * T_{N_m} and a new RPI pair there, contained in T_{N_m}, restarts the recursion.

Reconstruction (documented): the paper picks c' = argmin ||c' - z(0)|| (5b); with an obstacle
between goal and start that drives c' into the obstacle face, so c' is the point of a guide
path (shortest obstacle-free polyline start -> goal over a visibility graph of the inflated
obstacle vertices) furthest along from the goal that lies in shrink * T_{N_m} (velocity 0).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from oatrace.controllers.settheoretic.config import SetTheoreticConfig
from oatrace.core import ConfigError, DesignError, FloatArray
from oatrace.models import LinearModel
from oatrace.sets import Polytope

Progress = Callable[[int, int, str], None]


@dataclass(frozen=True)
class SetCertificate:
    """A claim about a designed set, re-checkable from ``data`` alone.

    kind "rpi": data Q, K, lam, A, B, G; LMI [[lam Q, 0, (AQ+BKQ)^T], [0, (1-lam) I, G^T],
    [AQ+BKQ, G, Q]] >= 0. kind "one_step": data W, lam, M, G, Q_prev, center_prev, u_eq;
    LMI [[lam W, 0, W M^T], [0, (1-lam) I, G^T], [M W, G, Q_prev]] >= 0 and A c + B u_eq = c.
    kind "containment": data c_inner, Q_inner, c_outer, Q_outer, tau; E(c_inner, Q_inner) is
    inside E(c_outer, Q_outer) iff [[Q_o, c_i - c_o, L_i], [., 1 - tau, 0], [., 0, tau I]] >= 0,
    L_i = chol(Q_inner). Each claim holds if lambda_min >= -tolerance.
    """

    kind: str
    data: dict[str, FloatArray]
    tolerance: float


@dataclass(frozen=True)
class DesignedSet:
    """One ellipsoid T^family_index = E(center, P) with its certificates.

    W: (n+m, n+m) extended ellipsoid over (z - c, u - u_eq); for a local-gain (IR) set
    W = [[Q, Q K^T], [K Q, K Q K^T]]. halfspaces: (q, n+1) rows [h, b] meaning h^T z <= b,
    imposed on this set (speed box, environment shrunk by the robot radius, convexified
    obstacles), labelled by halfspace_labels.
    """

    family: str
    index: int
    scenario: int
    center: FloatArray
    P: FloatArray
    u_eq: FloatArray
    local_gain: bool
    K: FloatArray | None
    W: FloatArray
    certificates: tuple[SetCertificate, ...]
    halfspaces: FloatArray
    halfspace_labels: tuple[str, ...]


@dataclass(frozen=True)
class Design:
    """A designed family: sets ordered by index, IR indices, the guide path (N, 2), start -> goal.

    n_unnested: sets whose nesting constraint W_xx >= Q_prev had to be dropped (see design).
    timings: wall-clock seconds, keys "total_s", "solve_s", "verify_s", "guide_s".
    """

    sets: tuple[DesignedSet, ...]
    family: str
    ir: tuple[int, ...]
    guide_path: FloatArray
    n_segments: int
    n_unnested: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    unnested: tuple[int, ...] = ()
    """Indices k of the one-step sets designed WITHOUT T_{k-1} in T_k (nesting infeasible)."""


# --------------------------------------------------------------------------- LMIs (numpy)
def rpi_lmi(Q, K, lam, A, B, G) -> FloatArray:
    """[[lam Q, 0, (A Q + B K Q)^T], [0, (1-lam) I, G^T], [A Q + B K Q, G, Q]]."""
    n, q = G.shape
    AQ = (A + B @ K) @ Q
    Z = np.zeros((n, q))
    return np.block([[lam * Q, Z, AQ.T], [Z.T, (1 - lam) * np.eye(q), G.T], [AQ, G, Q]])


def one_step_lmi(W, lam, M, G, Q_prev) -> FloatArray:
    """[[lam W, 0, W M^T], [0, (1-lam) I, G^T], [M W, G, Q_prev]]."""
    nm = W.shape[0]
    q = G.shape[1]
    MW = M @ W
    Z = np.zeros((nm, q))
    return np.block([[lam * W, Z, MW.T], [Z.T, (1 - lam) * np.eye(q), G.T], [MW, G, Q_prev]])


def containment_lmi(c_inner, Q_inner, c_outer, Q_outer, tau) -> FloatArray:
    """[[Q_o, d, L_i], [d^T, 1 - tau, 0], [L_i^T, 0, tau I]], d = c_i - c_o, L_i = chol(Q_i)."""
    n = c_inner.size
    L = np.linalg.cholesky(0.5 * (Q_inner + Q_inner.T))
    d = (c_inner - c_outer).reshape(n, 1)
    return np.block(
        [
            [Q_outer, d, L],
            [d.T, np.array([[1.0 - tau]]), np.zeros((1, n))],
            [L.T, np.zeros((n, 1)), tau * np.eye(n)],
        ]
    )


def lambda_min(X: FloatArray) -> float:
    return float(np.linalg.eigvalsh(0.5 * (X + X.T))[0])


def best_containment_tau(c_inner, Q_inner, c_outer, Q_outer) -> tuple[float, float]:
    """tau in [0, 1] maximising lambda_min of the containment LMI; returns (tau, lambda_min)."""
    res = minimize_scalar(
        lambda t: -lambda_min(containment_lmi(c_inner, Q_inner, c_outer, Q_outer, t)),
        bounds=(0.0, 1.0),
        method="bounded",
        options={"xatol": 1e-12},
    )
    tau = float(res.x)
    return tau, lambda_min(containment_lmi(c_inner, Q_inner, c_outer, Q_outer, tau))


# --------------------------------------------------------------------------- geometry
def _inflate(poly: Polytope, d: float) -> Polytope:
    return Polytope(H=poly.H, g=poly.g + d * np.linalg.norm(poly.H, axis=1))


def _segment_blocked(p0: FloatArray, p1: FloatArray, poly: Polytope, eps: float = 1e-9) -> bool:
    """True if the open segment p0-p1 crosses the interior of poly (Cyrus-Beck clipping)."""
    a = poly.H @ p0 - poly.g  # < 0 inside
    b = poly.H @ (p1 - p0)
    t0, t1 = 0.0, 1.0
    for ai, bi in zip(a, b, strict=True):
        # need ai + t bi < -eps
        if abs(bi) < 1e-15:
            if ai >= -eps:
                return False
            continue
        t = (-eps - ai) / bi
        if bi > 0:
            t1 = min(t1, t)
        else:
            t0 = max(t0, t)
        if t0 >= t1 - 1e-12:
            return False
    return t1 - t0 > 1e-12


def guide_path(
    start: FloatArray,
    goal: FloatArray,
    obstacles: Sequence[Polytope],
    env_lo: FloatArray,
    env_hi: FloatArray,
    clearance: float,
    margin: float,
) -> FloatArray:
    """Shortest polyline start -> goal avoiding the obstacles inflated by ``clearance``.

    Visibility graph over the vertices of the obstacles inflated by clearance + margin that lie
    inside the environment shrunk by clearance; Dijkstra (scipy). Returns (N, 2), start first.
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    nodes = [start, goal]
    lo = np.asarray(env_lo, float) + clearance
    hi = np.asarray(env_hi, float) - clearance
    for ob in obstacles:
        for v in _inflate(ob, clearance + margin).vertices_2d():
            if np.all(v >= lo) and np.all(v <= hi):
                nodes.append(v)
    blockers = [_inflate(ob, clearance) for ob in obstacles]
    N = len(nodes)
    Wm = np.zeros((N, N))
    for i in range(N):
        for j in range(i + 1, N):
            if not any(_segment_blocked(nodes[i], nodes[j], b) for b in blockers):
                Wm[i, j] = Wm[j, i] = max(np.linalg.norm(nodes[i] - nodes[j]), 1e-12)
    dist, pred = dijkstra(csr_matrix(Wm), indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        raise DesignError("no obstacle-free guide path from start to goal")
    path = [1]
    while path[-1] != 0:
        path.append(int(pred[path[-1]]))
    return np.array([nodes[i] for i in reversed(path)])


def _furthest_on_path(
    path_from_goal: FloatArray, center, Pinv_pos, rho
) -> tuple[FloatArray, float]:
    """Point of the polyline (goal first) furthest along (arc length) with
    (p - center)^T Pinv_pos (p - center) <= rho^2; returns (point, arc length) or raises."""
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


# --------------------------------------------------------------------------- design
def _halfspaces(
    model: LinearModel, c: FloatArray, obstacles, names, env_lo, env_hi, r: float
) -> tuple[FloatArray, tuple[str, ...]]:
    n = model.n
    pi = list(model.position_index)
    rows, labels = [], []
    for h, b in zip(model.state_H, model.state_g, strict=True):
        rows.append(np.append(h, b))
        labels.append("speed")
    for j in range(len(pi)):
        e = np.zeros(n)
        e[pi[j]] = 1.0
        rows.append(np.append(e, env_hi[j] - r))
        rows.append(np.append(-e, -(env_lo[j] + r)))
        labels += ["env", "env"]
    p = c[pi]
    for ob, name in zip(obstacles, names, strict=True):
        nrm = np.linalg.norm(ob.H, axis=1)
        marg = (ob.H @ p - ob.g - r * nrm) / nrm
        i = int(np.argmax(marg))
        if marg[i] <= 0:
            raise DesignError(f"equilibrium {p.tolist()} is within robot_radius of obstacle {name}")
        h = np.zeros(n)
        h[pi] = -ob.H[i]
        rows.append(np.append(h, -(ob.g[i] + r * nrm[i])))
        labels.append(f"obstacle:{name}")
    return np.array(rows), tuple(labels)


def _check_rows(P: FloatArray, c: FloatArray, hs: FloatArray, tol: float, what: str) -> None:
    h, b = hs[:, :-1], hs[:, -1]
    rhs = b - h @ c
    ext = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", h, P, h), 0.0))
    bad = ext - rhs
    if np.any(rhs < 0) or np.max(bad) > tol * max(1.0, float(np.max(np.abs(rhs)))):
        raise DesignError(f"{what}: a state half-space is violated by {float(np.max(bad)):.3g}")


def design(
    model: LinearModel,
    *,
    goal: FloatArray,
    start: FloatArray,
    obstacles: list[Polytope],
    env_lo: FloatArray,
    env_hi: FloatArray,
    robot_radius: float,
    cfg: SetTheoreticConfig,
    progress: Progress | None = None,
    obstacle_names: Sequence[str] | None = None,
    family: str = "scenario0",
    scenario: int = 0,
    guide_margin: float = 1.0,
    path: FloatArray | None = None,
    eps: float | None = None,
    terminal_outer: DesignedSet | None = None,
    loop: bool = False,
) -> Design:
    """Offline OCSP design (seed 000 §4.2) of one scenario's family T_0, T_1, ... (see module).

    goal, start: (n,) states (the goal must be an equilibrium); obstacles: polytopes in the
    plane of model.position_index; env_lo, env_hi: (2,) environment box [m]; robot_radius [m];
    guide_margin: extra clearance [m] of the guide path's vertices beyond the robot radius.
    Raises DesignError if a solve fails, a certificate does not re-check, max_sets is reached
    without covering start, or a segment makes no progress.

    Options used by the switching families (`families`; defaults give the single-scenario
    design): path -- the guide polyline (N, 2) start -> goal instead of the visibility-graph
    one; eps -- impose the displacement bound (37) ||B (z+ - z)|| <= eps, z+ = A z + B u, on
    every set (``E W E^T <= eps^2 I``, E = B_p [A - I, B]); terminal_outer -- T_0 is designed
    inside this set (an element of another family) and carries a containment certificate;
    loop -- the path is a closed loop from the goal around an obstacle back to it: new
    equilibria advance contiguously along it and the family is complete when a saturated set
    reaches the loop's end (the obstacle families of section 4.3.1).
    """
    from oatrace.controllers.settheoretic import cvx

    t_start = time.perf_counter()
    n = model.n
    A, B = model.A, model.B
    G = model.w_bound * model.G_w
    goal = np.asarray(goal, float)
    start = np.asarray(start, float)
    env_lo, env_hi = np.asarray(env_lo, float), np.asarray(env_hi, float)
    if goal.shape != (n,) or start.shape != (n,):
        raise ConfigError(f"goal and start must be states of shape ({n},)")
    names = (
        list(obstacle_names)
        if obstacle_names is not None
        else [str(i) for i in range(len(obstacles))]
    )
    pi = list(model.position_index)
    tol = cfg.design_tol
    M = np.hstack([A, B])
    margin = 100.0 * tol  # LMIs are imposed >= margin * I so the re-check has slack
    # Recorded with every certificate: the LMI margin and the row back-off it was solved with.
    margins = {"lmi_margin": np.array([margin]), "backoff": np.array([cvx.BACKOFF])}
    t_solve = 0.0
    t_verify = 0.0

    tg = time.perf_counter()
    if path is None:
        path = guide_path(
            start[pi], goal[pi], obstacles, env_lo, env_hi, robot_radius, guide_margin
        )
    path = np.asarray(path, float)
    path_from_goal = path[::-1]
    path_len = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    t_guide = time.perf_counter() - tg
    disp = None
    if eps is not None:
        Bp = np.zeros((len(pi), n))
        Bp[np.arange(len(pi)), pi] = 1.0
        disp = (Bp @ np.hstack([A - np.eye(n), B]), float(eps))

    def u_max_at(u_eq: FloatArray) -> FloatArray:
        um = np.minimum(model.u_upper - u_eq, u_eq - model.u_lower)
        if np.any(um <= 0):
            raise DesignError("the equilibrium input lies on the input bounds")
        return um

    def report(text: str) -> None:
        if progress is not None:
            progress(len(sets), cfg.max_sets, text)

    def rpi_set(index: int, c: FloatArray, Q_outer: FloatArray | None) -> DesignedSet:
        nonlocal t_solve, t_verify
        u_eq = model.equilibrium_input(c)
        hs, labels = _halfspaces(model, c, obstacles, names, env_lo, env_hi, robot_radius)
        um = u_max_at(u_eq)
        err: DesignError | None = None
        for lam_t in dict.fromkeys((cfg.terminal_lam, 0.9, 0.8, 0.97)):
            # cfg.terminal_lam first; other multipliers when the solve fails numerically
            try:
                Q, K, dt = cvx.solve_rpi(
                    A, B, G, lam_t, um, hs[:, :-1], hs[:, -1] - hs[:, :-1] @ c, Q_outer,
                    margin=margin, disp=disp,
                )  # fmt: skip
            except DesignError as e:
                err = e
                continue
            if lambda_min(rpi_lmi(Q, K, lam_t, A, B, G)) >= -tol:
                err = None
                break
            err = DesignError(f"RPI certificate of set {index} fails re-check")
        if err is not None:
            raise err
        t_solve += dt
        tv = time.perf_counter()
        lmin = lambda_min(rpi_lmi(Q, K, lam_t, A, B, G))
        if lmin < -tol:
            raise DesignError(
                f"RPI certificate of set {index} fails re-check (lambda_min {lmin:.3g})"
            )
        KQK = K @ Q @ K.T
        if np.any(np.sqrt(np.diag(KQK)) > um * (1 + tol)):
            raise DesignError(f"RPI set {index} violates the input bounds")
        _check_rows(Q, c, hs, tol, f"RPI set {index}")
        W = np.block([[Q, Q @ K.T], [K @ Q, KQK]])
        _check_disp(W, disp, tol, f"RPI set {index}")
        t_verify += time.perf_counter() - tv
        data = {"Q": Q, "K": K, "lam": np.array([lam_t]), "A": A, "B": B, "G": G,
                **margins}
        return DesignedSet(
            family, index, scenario, c.copy(), Q, u_eq, True, K, W,
            (SetCertificate("rpi", data, tol),), hs, labels,
        )  # fmt: skip

    if terminal_outer is None:
        sets: list[DesignedSet] = [rpi_set(0, goal, None)]
    else:
        sets = [_inside(rpi_set, 0, goal, terminal_outer, tol)]
    ir = [0]
    report("terminal RPI set T_0")
    n_hs = sets[0].halfspaces.shape[0]
    one_step = cvx.OneStepProblem(
        A, B, G, cfg.lam, u_max_at(sets[0].u_eq), n_hs, cfg.nested, margin=margin,
        position_index=model.position_index, position_weight=cfg.position_weight, disp=disp,
    )  # fmt: skip
    free_step = None
    n_unnested = 0
    unnested: list[int] = []
    lam_grid = [cfg.lam] + [v for v in (0.95, 0.9, 0.8, 0.7, 0.5) if v < cfg.lam]
    last_err: DesignError = DesignError("no one-step solve attempted")
    arc_prev = 0.0
    n_segments = 1
    covered = (not loop) and bool(_level(sets[0], start) <= 1.0)
    while not covered:
        base = sets[-1]
        c, u_eq, hs, labels = base.center, base.u_eq, base.halfspaces, base.halfspace_labels
        if np.any(u_max_at(u_eq) != u_max_at(sets[0].u_eq)):
            one_step = cvx.OneStepProblem(
                A, B, G, cfg.lam, u_max_at(u_eq), n_hs, cfg.nested, margin=margin,
                position_index=model.position_index, position_weight=cfg.position_weight,
                disp=disp,
            )  # fmt: skip
        h_rows, r = hs[:, :-1], hs[:, -1] - hs[:, :-1] @ c
        if free_step is None and cfg.nested:
            free_step = cvx.OneStepProblem(
                A, B, G, cfg.lam, u_max_at(u_eq), n_hs, False, margin=margin,
                position_index=model.position_index, position_weight=cfg.position_weight,
                disp=disp,
            )  # fmt: skip
        logdet_prev = np.linalg.slogdet(base.P)[1]
        grown = 0
        while True:
            if len(sets) >= cfg.max_sets:
                raise DesignError(
                    f"max_sets={cfg.max_sets} reached without covering the start state"
                )
            Q_prev = sets[-1].P
            W = None
            for lam_k in lam_grid:  # cfg.lam first; smaller multipliers when infeasible
                for prob in (one_step, free_step):
                    # nesting (e.g. on a local-gain predecessor) can be infeasible; it is not
                    # needed for the guarantee (the successor is certified into T_{k-1})
                    if prob is None:
                        continue
                    try:
                        W, dt = prob.solve(Q_prev, h_rows, r, lam_k)
                    except DesignError as exc:
                        last_err = exc
                        continue
                    bad = _recheck_one_step(W, lam_k, M, G, Q_prev, u_max_at(u_eq), c, hs,
                                            disp, tol, n, len(sets))
                    if bad is not None:  # an inaccurate solve: try the next multiplier
                        last_err, W = bad, None
                        continue
                    if cfg.nested and (prob is free_step or lambda_min(
                            W[:n, :n] - Q_prev) < -tol * max(1.0, float(np.max(np.abs(Q_prev))))):
                        # nesting dropped, or not met to the tolerance: declared, not claimed
                        n_unnested += 1
                        unnested.append(len(sets))
                    break
                if W is not None:
                    break
            if W is None:
                raise last_err
            t_solve += dt
            tv = time.perf_counter()
            k = len(sets)
            lmin = lambda_min(one_step_lmi(W, lam_k, M, G, Q_prev))
            if lmin < -tol:
                raise DesignError(f"one-step certificate of set {k} fails re-check ({lmin:.3g})")
            if np.any(np.diag(W)[n:] > u_max_at(u_eq) ** 2 * (1 + tol)):
                raise DesignError(f"one-step set {k} violates the input bounds")
            P = 0.5 * (W[:n, :n] + W[:n, :n].T)
            _check_rows(P, c, hs, tol, f"one-step set {k}")
            _check_disp(W, disp, tol, f"one-step set {k}")
            t_verify += time.perf_counter() - tv
            data = {
                "W": W, "lam": np.array([lam_k]), "M": M, "G": G, "Q_prev": Q_prev,
                "center_prev": sets[-1].center.copy(), "u_eq": u_eq.copy(), **margins,
            }  # fmt: skip
            sets.append(
                DesignedSet(
                    family,
                    k,
                    scenario,
                    c.copy(),
                    P,
                    u_eq.copy(),
                    False,
                    None,
                    W,
                    (SetCertificate("one_step", data, tol),),
                    hs,
                    labels,
                )  # fmt: skip
            )
            grown += 1
            logdet = np.linalg.slogdet(P)[1]
            growth = logdet - logdet_prev
            logdet_prev = logdet
            report(f"segment {n_segments}: T_{k} (growth {growth:.2e})")
            if not loop and _level(sets[-1], start) <= 1.0:
                covered = True
                break
            if growth < cfg.saturation_tol and grown >= cfg.min_segment_sets:
                break
        if covered:
            break
        # saturation at N_m: new equilibrium on the guide path inside shrink * T_{N_m}
        sat = sets[-1]
        Pinv_pos = np.linalg.inv(sat.P)[np.ix_(pi, pi)]
        # position-only slice at zero velocity offset: level of (p, v=c_v) uses Pinv restricted
        new = None
        closed = False
        err: DesignError | None = None
        for rho in (cfg.shrink, 0.8 * cfg.shrink, 0.6 * cfg.shrink):
            # a failed RPI solve at the new equilibrium: retry deeper inside T_{N_m}
            if loop:
                p_new, arc = _advance_on_path(
                    path_from_goal, arc_prev, sat.center[pi], Pinv_pos, rho
                )
                if arc >= path_len - 1e-6:
                    closed = True  # the saturated set reaches the loop's end: ring closed
                    break
            else:
                p_new, arc = _furthest_on_path(path_from_goal, sat.center[pi], Pinv_pos, rho)
            if arc <= arc_prev + 1e-6 or grown == 0:
                raise DesignError(
                    f"segment {n_segments} made no progress along the guide path "
                    f"(arc {arc:.3f} m)"
                )
            c_new = np.zeros(n)
            c_new[pi] = p_new
            lvl = float((c_new - sat.center) @ np.linalg.solve(sat.P, c_new - sat.center))
            s = (1.0 - np.sqrt(lvl)) * (1.0 - 1e-4)
            k = len(sets)
            try:
                new = rpi_set(k, c_new, s**2 * sat.P)
            except DesignError as e:
                err = e
                continue
            tau, lmin = best_containment_tau(new.center, new.P, sat.center, sat.P)
            if lmin < -tol:
                err = DesignError(f"containment of set {k} in set {k - 1} fails ({lmin:.3g})")
                new = None
                continue
            break
        if closed:
            break
        if new is None:
            raise err if err is not None else DesignError("no new equilibrium")
        cont = SetCertificate(
            "containment",
            {"c_inner": new.center.copy(), "Q_inner": new.P.copy(), "c_outer": sat.center.copy(),
             "Q_outer": sat.P.copy(), "tau": np.array([tau])},
            tol,
        )  # fmt: skip
        new = DesignedSet(
            new.family, new.index, new.scenario, new.center, new.P, new.u_eq, True, new.K,
            new.W, (*new.certificates, cont), new.halfspaces, new.halfspace_labels,
        )  # fmt: skip
        sets.append(new)
        ir.append(k)
        arc_prev = arc
        n_segments += 1
        report(f"new equilibrium {np.round(p_new, 3).tolist()} (T_{k})")
    total = time.perf_counter() - t_start
    return Design(
        sets=tuple(sets),
        family=family,
        ir=tuple(ir),
        guide_path=path,
        n_segments=n_segments,
        n_unnested=n_unnested,
        timings={"total_s": total, "solve_s": t_solve, "verify_s": t_verify, "guide_s": t_guide},
        unnested=tuple(unnested),
    )


def _recheck_one_step(W, lam_k, M, G, Q_prev, um, c, hs, disp, tol, n, k) -> DesignError | None:  # noqa: ANN001
    """The re-checks of a one-step set (LMI, inputs, half-spaces, (37)); None if all hold."""
    lm = lambda_min(one_step_lmi(W, lam_k, M, G, Q_prev))
    if lm < -tol:
        return DesignError(f"one-step certificate of set {k} fails re-check ({lm:.3g})")
    if np.any(np.diag(W)[n:] > um**2 * (1 + tol)):
        return DesignError(f"one-step set {k} violates the input bounds")
    h, b = hs[:, :-1], hs[:, -1]
    ext = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", h, W[:n, :n], h), 0.0))
    if np.max(ext - (b - h @ c)) > tol:  # as strict as the checker (absolute, metres)
        return DesignError(f"one-step set {k}: a state half-space is violated")
    try:
        _check_disp(W, disp, tol, f"one-step set {k}")
    except DesignError as e:
        return e
    return None


def _check_disp(W: FloatArray, disp, tol: float, what: str) -> None:  # noqa: ANN001
    """Re-check of the displacement bound (37): eps^2 I - E W E^T >= -tol."""
    if disp is None:
        return
    E, eps = disp
    lmin = lambda_min(eps**2 * np.eye(E.shape[0]) - E @ W @ E.T)
    if lmin < -tol:
        raise DesignError(f"{what} violates the displacement bound eps={eps:g} ({lmin:.3g})")


def _inside(rpi_set, index: int, c: FloatArray, outer: DesignedSet, tol: float) -> DesignedSet:  # noqa: ANN001
    """An RPI set centred at c inside ``outer`` (scaled copy bound), with its containment
    certificate (as for a new OCSP equilibrium, but the outer set may be in another family)."""
    lvl = _level(outer, c)
    if lvl >= 1.0:
        raise DesignError(f"equilibrium {c.tolist()} is not inside T^{outer.family}_{outer.index}")
    s = (1.0 - np.sqrt(lvl)) * (1.0 - 1e-4)
    new = rpi_set(index, c, s**2 * outer.P)
    tau, lmin = best_containment_tau(new.center, new.P, outer.center, outer.P)
    if lmin < -tol:
        raise DesignError(f"containment of T_{index} in T^{outer.family}_{outer.index} fails")
    cont = SetCertificate(
        "containment",
        {"c_inner": new.center.copy(), "Q_inner": new.P.copy(), "c_outer": outer.center.copy(),
         "Q_outer": outer.P.copy(), "tau": np.array([tau])},
        tol,
    )  # fmt: skip
    return DesignedSet(
        new.family, new.index, new.scenario, new.center, new.P, new.u_eq, True, new.K,
        new.W, (*new.certificates, cont), new.halfspaces, new.halfspace_labels,
    )  # fmt: skip


def _advance_on_path(
    path_from_goal: FloatArray, arc_from: float, center, Pinv_pos, rho, step: float = 0.02
) -> tuple[FloatArray, float]:
    """Furthest point of the polyline reached CONTIGUOUSLY from arc length ``arc_from`` while
    (p - center)^T Pinv_pos (p - center) <= rho^2 (sampled every ``step`` metres)."""
    seg = np.diff(path_from_goal, axis=0)
    L = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(L)])
    total = float(cum[-1])

    def at(s: float) -> FloatArray:
        i = min(int(np.searchsorted(cum, s, side="right") - 1), len(L) - 1)
        t = 0.0 if L[i] == 0 else (s - cum[i]) / L[i]
        return path_from_goal[i] + min(max(t, 0.0), 1.0) * seg[i]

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


def _level(s: DesignedSet, z: FloatArray) -> float:
    d = z - s.center
    return float(d @ np.linalg.solve(s.P, d))
