"""The same planning problem (`problem.Problem`) in CasADi, solved by IPOPT or CasADi's
``sqpmethod`` (qpOASES subproblems): the only module of oatrace.controllers.defoort that
imports casadi (used by the solver benchmark and by ``controller.solver = "casadi-..."``).

The NLP is built once per problem *structure* (number of planned robots, of neighbours of
each kind, of obstacles, the pairs, the basis) with every number as a parameter, and
cached; ``solve_time_s`` is the wall time of the call (the first call of a structure also
builds it).
"""

from __future__ import annotations

import functools
import time
from typing import Any

import casadi as ca
import numpy as np

from oatrace.controllers.defoort.problem import FEAS_TOL, Problem, Solution, violation
from oatrace.core import FloatArray, SolverStats, SolveStatus

Key = tuple[Any, ...]


def _key(prob: Problem) -> Key:
    b = prob.basis
    tasks = tuple((len(t.coll), len(t.com), t.old is not None) for t in prob.tasks)
    return (b.knots.tobytes(), b.tau.tobytes(), prob.h, tasks, prob.coll_pairs,
            prob.com_pairs, len(prob.limits.obstacles))


def _params(prob: Problem) -> FloatArray:
    """Every number of the problem, in the order `_build` reads them."""
    L = prob.limits
    out = [np.array([L.v_bar, L.w_bar, L.D_coll, L.D_com, L.delta, L.w_goal, L.w_input]),
           np.asarray(L.obstacles, float).ravel()]
    for t in prob.tasks:
        out += [t.p0, t.v0, t.a0, t.goal]
        out += [Q[1:].ravel() for Q in t.coll] + [Q[1:].ravel() for Q in t.com]
        if t.old is not None:
            out.append(t.old[1:].ravel())
    return np.concatenate([np.asarray(a, float).ravel() for a in out])


@functools.lru_cache(maxsize=64)
def _build(key: Key, method: str, max_iter: int, basis_mats: tuple[bytes, ...],
           shape: tuple[int, int]) -> tuple[Any, int, int]:
    _, _, h, tasks, coll_pairs, com_pairs, n_obs = key
    S1, nc = shape
    B0f, B1f, B2f = (np.frombuffer(m).reshape(S1, nc) for m in basis_mats)
    n_x = len(tasks) * nc * 2
    x = ca.SX.sym("x", n_x)
    n_p = 7 + 3 * n_obs + sum(8 + 2 * (S1 - 1) * (kc + km + int(o)) for kc, km, o in tasks)
    p = ca.SX.sym("p", n_p)
    pos = [0]

    def take(n: int) -> Any:
        v = p[pos[0]: pos[0] + n]
        pos[0] += n
        return v

    def rows(n: int) -> Any:
        return ca.reshape(take(2 * n), 2, n).T

    v_bar, w_bar, D_coll, D_com, delta, w_goal, w_input = (take(1) for _ in range(7))
    obs = ca.reshape(take(3 * n_obs), 3, n_obs).T if n_obs else ca.SX(0, 3)
    Cs = [ca.reshape(x[2 * nc * n: 2 * nc * (n + 1)], 2, nc).T for n in range(len(tasks))]
    B0, B1, B2 = (ca.DM(M[1:]) for M in (B0f, B1f, B2f))
    S = S1 - 1

    def sq(R: Any) -> Any:
        return R[:, 0] ** 2 + R[:, 1] ** 2

    eqs, ineqs, f = [], [], 0
    for C, (kc, km, has_old) in zip(Cs, tasks, strict=True):
        p0, v0, a0, goal = take(2), take(2), take(2), take(2)
        eqs += [ca.mtimes(ca.DM(B0f[0]).T, C).T - p0, ca.mtimes(ca.DM(B1f[0]).T, C).T - v0,
                ca.mtimes(ca.DM(B2f[0]).T, C).T - a0, ca.mtimes(ca.DM(B1f[-1]).T, C).T]
        E = ca.mtimes(ca.DM(B0f), C) - ca.repmat(goal.T, S1, 1)
        f += h * (w_goal * ca.sumsqr(E) + w_input * ca.sumsqr(ca.mtimes(ca.DM(B1f), C)))
        P, V, A = ca.mtimes(B0, C), ca.mtimes(B1, C), ca.mtimes(B2, C)
        vv = sq(V)
        cross = V[:, 0] * A[:, 1] - V[:, 1] * A[:, 0]
        ineqs += [v_bar ** 2 - vv, (w_bar * vv - cross)[:-1], (w_bar * vv + cross)[:-1]]
        for m in range(n_obs):
            ineqs.append(sq(P - ca.repmat(obs[m, :2], S, 1)) - obs[m, 2] ** 2)
        for _ in range(kc):
            ineqs.append(sq(P - rows(S)) - D_coll ** 2)
        for _ in range(km):
            ineqs.append(D_com ** 2 - sq(P - rows(S)))
        if has_old:
            ineqs.append(delta ** 2 - sq(P - rows(S)))
    for a, c in coll_pairs:
        ineqs.append(sq(ca.mtimes(B0, Cs[a] - Cs[c])) - D_coll ** 2)
    for a, c in com_pairs:
        ineqs.append(D_com ** 2 - sq(ca.mtimes(B0, Cs[a] - Cs[c])))
    g = ca.vertcat(*eqs, *ineqs)
    n_eq = int(ca.vertcat(*eqs).shape[0])
    opts: dict[str, Any]
    if method == "ipopt":
        opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                "ipopt.max_iter": max_iter, "ipopt.tol": 1e-8}
    elif method == "sqpmethod":
        opts = {"print_time": False, "print_header": False, "print_iteration": False,
                "print_status": False, "qpsol": "qpoases", "max_iter": max_iter,
                "qpsol_options": {"printLevel": "none", "error_on_fail": False},
                "error_on_fail": False}
    else:
        raise ValueError(f"casadi method {method!r} unknown (ipopt, sqpmethod)")
    solver = ca.nlpsol("defoort", method, {"x": x, "p": p, "f": f, "g": g}, opts)
    return solver, n_eq, int(g.shape[0])


def solve_casadi(prob: Problem, method: str, *, max_iter: int = 100) -> Solution:
    """``method``: ``ipopt`` or ``sqpmethod`` (qpOASES QP, exact Hessian)."""
    t0 = time.perf_counter()
    b = prob.basis
    solver, n_eq, n_g = _build(_key(prob), method, max_iter,
                               (b.B0.tobytes(), b.B1.tobytes(), b.B2.tobytes()), b.B0.shape)
    lbg = np.zeros(n_g)
    ubg = np.full(n_g, np.inf)
    ubg[:n_eq] = 0.0
    sol = solver(x0=prob.x0(), p=_params(prob), lbg=lbg, ubg=ubg)
    dt = time.perf_counter() - t0
    st = solver.stats()
    x = np.asarray(sol["x"], float).ravel()
    viol = violation(prob, x)
    ok = bool(st.get("success", False))
    status = (SolveStatus.OPTIMAL if ok and viol <= FEAS_TOL else
              SolveStatus.INACCURATE if viol <= FEAS_TOL else SolveStatus.ERROR)
    stats = SolverStats(solver=f"casadi-{method}", status=status,
                        iterations=int(st.get("iter_count", 0)), solve_time_s=dt,
                        objective=float(sol["f"]), primal_residual=viol)
    return Solution(tuple(prob.split(x)), stats, viol)
