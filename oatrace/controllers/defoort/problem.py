"""The receding-horizon planning problems of seed 002 in the flat outputs, as numpy
callables with exact Jacobians (one structure for the local and the centralized problem).

Decision: the control points C_n (n_ctrl, 2) of every planned robot n, x = concat(C_n.ravel()).
At the samples tau_j = j h (j = 1..n_s) with P = B0 C, V = B1 C, A = B2 C:

- speed    (v_max - eps_v)^2 - ||V_j||^2 >= 0;
- turn     (w_max - eps_w) ||V_j||^2 -+ (Vx Ay - Vy Ax)_j >= 0  (|w| <= w_max - eps_w, (16)),
  j < n_s (at tau = T_p the plan is at rest);
- obstacle ||P_j - o_m||^2 - R_m^2 >= 0;
- collision ||P_j - Q_j||^2 - D_coll^2 >= 0 against a neighbour's announced samples Q, or
  against another planned robot (centralized);
- link     D_com^2 - ||P_j - Q_j||^2 >= 0 likewise;
- compatibility delta^2 - ||P_j - P_j^old||^2 >= 0 (decentralized: the previous plan);
- equalities p(0) = p0, p'(0) = v0, p''(0) = a0, p'(T_p) = 0 (the plan ends at rest).

Cost: sum_n h sum_j (w_goal ||P_j - p_fin||^2 + w_input ||V_j||^2).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from oatrace.controllers.defoort.spline import Basis
from oatrace.core import FloatArray, SolverStats, SolveStatus


@dataclass(frozen=True)
class RobotTask:
    """One planned robot: start p0, velocity v0, acceleration a0 (2,) each (the plan in
    force at t_k: the reference stays C^2, so w stays within its bound), target p_fin (2,), the
    previous plan's samples old (n_s+1, 2) for the compatibility bound (None: none),
    fixed neighbours' announced samples for collision (K, n_s+1, 2) and link (L, n_s+1, 2),
    and the initial guess of its control points (n_ctrl, 2)."""

    p0: FloatArray
    v0: FloatArray
    goal: FloatArray
    guess: FloatArray
    old: FloatArray | None = None
    a0: FloatArray = field(default_factory=lambda: np.zeros(2))
    coll: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    com: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 2)))


@dataclass(frozen=True)
class Limits:
    """Constants of the constraints: tightened bounds v_bar, w_bar; obstacles (M, 3) rows
    (cx, cy, R) with R the full clearance; D_coll, D_com [m]; delta [m]; cost weights."""

    v_bar: float
    w_bar: float
    obstacles: FloatArray
    D_coll: float
    D_com: float
    delta: float
    w_goal: float
    w_input: float


@dataclass(frozen=True)
class Problem:
    """Robots planned together (one: a local problem; all: the centralized one) and the
    pairs (a, b) of planned robots constrained to each other (collision, link)."""

    basis: Basis
    h: float
    tasks: tuple[RobotTask, ...]
    limits: Limits
    coll_pairs: tuple[tuple[int, int], ...] = ()
    com_pairs: tuple[tuple[int, int], ...] = ()

    @property
    def n_x(self) -> int:
        return len(self.tasks) * self.basis.n_ctrl * 2

    def split(self, x: FloatArray) -> list[FloatArray]:
        nc = self.basis.n_ctrl
        return [x[2 * nc * n: 2 * nc * (n + 1)].reshape(nc, 2) for n in range(len(self.tasks))]

    def x0(self) -> FloatArray:
        return np.concatenate([t.guess.ravel() for t in self.tasks])

    # ------------------------------------------------------------------ cost

    def cost(self, x: FloatArray) -> tuple[float, FloatArray]:
        b, L = self.basis, self.limits
        f = 0.0
        g = np.zeros_like(x)
        nc = b.n_ctrl
        for n, (C, t) in enumerate(zip(self.split(x), self.tasks, strict=True)):
            E = b.B0 @ C - t.goal
            V = b.B1 @ C
            f += self.h * (L.w_goal * float(np.sum(E * E)) + L.w_input * float(np.sum(V * V)))
            G = 2 * self.h * (L.w_goal * b.B0.T @ E + L.w_input * b.B1.T @ V)
            g[2 * nc * n: 2 * nc * (n + 1)] = G.ravel()
        return f, g

    # ------------------------------------------------------------------ constraints

    def eq(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Equalities (8 per robot) and their Jacobian."""
        b = self.basis
        nc = b.n_ctrl
        vals, rows = [], []
        for n, (C, t) in enumerate(zip(self.split(x), self.tasks, strict=True)):
            for Bj, target in ((b.B0[0], t.p0), (b.B1[0], t.v0), (b.B2[0], t.a0),
                               (b.B1[-1], np.zeros(2))):
                vals.append(Bj @ C - target)
                for d in range(2):
                    r = np.zeros(self.n_x)
                    r[2 * nc * n + d: 2 * nc * (n + 1): 2] = Bj
                    rows.append(r)
        return np.concatenate(vals), np.array(rows)

    def ineq(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Inequalities g(x) >= 0 (module docstring) and their Jacobian (m, n_x)."""
        b, L = self.basis, self.limits
        B0, B1, B2 = b.B0[1:], b.B1[1:], b.B2[1:]
        S, nc = B0.shape[0], b.n_ctrl
        vals: list[FloatArray] = []
        jacs: list[FloatArray] = []
        Cs = self.split(x)

        def place(n: int, J: FloatArray) -> FloatArray:
            out = np.zeros((J.shape[0], self.n_x))
            out[:, 2 * nc * n: 2 * nc * (n + 1)] = J
            return out

        def grad_sq(R: FloatArray, B: FloatArray) -> FloatArray:
            """Jacobian of ||R_j||^2 with R = B C - const: (S, 2 nc)."""
            return (2 * R[:, None, :] * B[:, :, None]).reshape(R.shape[0], 2 * nc)

        for n, (C, t) in enumerate(zip(Cs, self.tasks, strict=True)):
            P, V, A = B0 @ C, B1 @ C, B2 @ C
            vv = np.sum(V * V, axis=1)
            vals.append(L.v_bar ** 2 - vv)
            jacs.append(place(n, -grad_sq(V, B1)))
            cross = V[:, 0] * A[:, 1] - V[:, 1] * A[:, 0]
            dcross = np.empty((S, nc, 2))
            dcross[:, :, 0] = B1 * A[:, 1:2] - B2 * V[:, 1:2]
            dcross[:, :, 1] = B2 * V[:, 0:1] - B1 * A[:, 0:1]
            dcross_f = dcross.reshape(S, 2 * nc)
            dvv = grad_sq(V, B1)
            # not at tau = T_p: the plan ends at rest there (w undefined, g = 0 degenerate)
            vals += [(L.w_bar * vv - cross)[:-1], (L.w_bar * vv + cross)[:-1]]
            jacs += [place(n, L.w_bar * dvv - dcross_f)[:-1],
                     place(n, L.w_bar * dvv + dcross_f)[:-1]]
            for o in L.obstacles:
                R = P - o[:2]
                vals.append(np.sum(R * R, axis=1) - o[2] ** 2)
                jacs.append(place(n, grad_sq(R, B0)))
            for Q in t.coll:
                R = P - Q[1:]
                vals.append(np.sum(R * R, axis=1) - L.D_coll ** 2)
                jacs.append(place(n, grad_sq(R, B0)))
            for Q in t.com:
                R = P - Q[1:]
                vals.append(L.D_com ** 2 - np.sum(R * R, axis=1))
                jacs.append(place(n, -grad_sq(R, B0)))
            if t.old is not None:
                R = P - t.old[1:]
                vals.append(L.delta ** 2 - np.sum(R * R, axis=1))
                jacs.append(place(n, -grad_sq(R, B0)))
        for pairs, D, sign in ((self.coll_pairs, L.D_coll, 1.0), (self.com_pairs, L.D_com, -1.0)):
            for a, c in pairs:
                R = B0 @ Cs[a] - B0 @ Cs[c]
                vals.append(sign * (np.sum(R * R, axis=1) - D ** 2))
                G = grad_sq(R, B0)
                jacs.append(sign * (place(a, G) - place(c, G)))
        return np.concatenate(vals), np.vstack(jacs)


@dataclass(frozen=True)
class Solution:
    """Control points of each planned robot, the solver's stats, the worst constraint
    violation of the returned point [m^2 or (m/s)^2] and whether it is usable."""

    C: tuple[FloatArray, ...]
    stats: SolverStats
    violation: float

    @property
    def ok(self) -> bool:
        return self.stats.status is SolveStatus.OPTIMAL


def violation(prob: Problem, x: FloatArray) -> float:
    """Worst violation max(0, -g, |h|) of the point x."""
    g, _ = prob.ineq(x)
    e, _ = prob.eq(x)
    return float(max(0.0, -float(np.min(g)) if g.size else 0.0, float(np.max(np.abs(e)))))


SLSQP_FTOL = 1e-7
"""SLSQP's stopping test on the scaled cost (f(x0) scaled to ~1)."""
FEAS_TOL = 1e-7
"""A returned point is ``optimal`` only when it violates nothing by more than this."""


def solve_slsqp(prob: Problem, *, max_iter: int = 100) -> Solution:
    """scipy's SLSQP (an SQP with a least-squares QP subproblem) on the problem."""
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    x0 = prob.x0()
    scale = 1.0 / (1.0 + abs(prob.cost(x0)[0]))  # SLSQP's line search wants f ~ 1

    def f(x: FloatArray) -> tuple[float, FloatArray]:
        v, g = prob.cost(x)
        return v * scale, g * scale

    last: dict[str, tuple[bytes, tuple[FloatArray, FloatArray]]] = {}

    def cached(kind: str, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """SLSQP asks for values and Jacobians separately at the same x: compute once."""
        key = x.tobytes()
        hit = last.get(kind)
        if hit is None or hit[0] != key:
            hit = (key, prob.eq(x) if kind == "eq" else prob.ineq(x))
            last[kind] = hit
        return hit[1]

    res = minimize(
        f, x0, jac=True, method="SLSQP",
        constraints=[
            {"type": "eq", "fun": lambda x: cached("eq", x)[0],
             "jac": lambda x: cached("eq", x)[1]},
            {"type": "ineq", "fun": lambda x: cached("ineq", x)[0],
             "jac": lambda x: cached("ineq", x)[1]},
        ],
        options={"maxiter": max_iter, "ftol": SLSQP_FTOL},
    )  # fmt: skip
    dt = time.perf_counter() - t0
    x = np.asarray(res.x, float)
    viol = violation(prob, x)
    if res.success and viol <= FEAS_TOL:
        status = SolveStatus.OPTIMAL
    elif viol <= FEAS_TOL:
        status = SolveStatus.INACCURATE
    else:
        status = SolveStatus.INFEASIBLE if res.status in (4, 8) else SolveStatus.ERROR
    stats = SolverStats(solver="scipy-slsqp", status=status, iterations=int(res.nit),
                        solve_time_s=dt, objective=float(res.fun) / scale,
                        primal_residual=viol)
    return Solution(tuple(prob.split(x)), stats, viol)


def solve(prob: Problem, solver: str, *, max_iter: int = 100) -> Solution:
    """Solve with ``scipy-slsqp``, ``casadi-ipopt`` or ``casadi-sqpmethod``."""
    if solver == "scipy-slsqp":
        return solve_slsqp(prob, max_iter=max_iter)
    from oatrace.controllers.defoort.casadi_nlp import solve_casadi

    return solve_casadi(prob, solver.removeprefix("casadi-"), max_iter=max_iter)
