"""cvxpy / Clarabel problems of the set-theoretic controller: with :mod:`oatrace.sets.lmi`
(which builds the set conditions as cvxpy constraints), the only modules importing them.

Offline (seed 000 §4, LTI form, shifted coordinates x = z - c, v = u - u_eq), the problems
assembled from the `oatrace.sets.lmi` builders:

* :func:`solve_rpi` -- robust positively invariant pair (K, E(0, Q)) by the S-procedure LMI
  ``[[lam Q, 0, (AQ+BY)^T], [0, (1-lam) I, G^T], [AQ+BY, G, Q]] >= 0``, Y = K Q, input rows
  ``[[u_max_i^2, Y_i], [Y_i^T, Q]] >= 0``, state rows ``h^T Q h <= r^2``, maximise log det Q.
* :class:`OneStepProblem` -- one-step controllable set in W-form over (x, v): maximise
  log det W_xx s.t. ``[[lam W, 0, W M^T], [0, (1-lam) I, G^T], [M W, G, Q_prev]] >= 0``,
  ``W_uu,ii <= u_max_i^2``, ``h W_xx h^T <= r^2``, optionally ``W_xx >= Q_prev``. Built once
  (DPP, parameters Q_prev, S_i = h_i h_i^T, r_i^2), re-solved for every k.

Both are solved with CLARABEL; the design asks for a fallback solver (SCS, `design_solvers`)
only after every CLARABEL attempt at a set failed, and re-checks its result exactly as
Clarabel's. A failure is a `SolverFailure` naming the problem and the status, never the
solver's own message; the design turns it into a refusal in the scene's terms.

Online (seed 000 (55)-(57)), the same program in two references:

* :class:`LmiOnline` -- cvxpy DPP problem: minimise alpha*gamma_z + beta*gamma_u s.t.
  ``[[gamma_z, (F d)^T], [F d, I]] >= 0`` (F^T F = W_k^{-1}, d = [z - c; u - u_eq]),
  ``[[gamma_u, u^T], [u, R_u^{-1}]] >= 0``, gamma_z <= 1, u_lower <= u <= u_upper.
* :func:`solve_online_clarabel` -- the equivalent SOCP-constrained QP given to Clarabel
  directly with tight tolerances.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import cast

import numpy as np

from oatrace.core import DesignError, FloatArray, SolverStats, SolveStatus

_DESIGN_OPTS = {"tol_feas": 1e-9, "tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9}
BACKOFF = 1e-6
"""Relative back-off of every input and state row of the design: a row h^T x <= r is solved
as h^T Q h <= r^2 (1 - BACKOFF), an input bound as u_max^2 (1 - BACKOFF). With the LMIs
imposed >= margin * I, every constraint keeps a slack far above the checker's tolerance, so a
last-bit difference of another CPU or BLAS cannot turn a designed set infeasible or make a
valid certificate fail its re-check. Recorded with each certificate (``backoff``)."""


def _cp():
    import cvxpy as cp

    return cp


class SolverFailure(DesignError):
    """No usable solution from one solver for one design problem; the message names the
    problem and the status, never the solver's own text (that is the ``__cause__``). The
    design turns it into a refusal in the scene's terms."""

    def __init__(self, message: str, *, numerical: bool) -> None:
        super().__init__(message)
        self.numerical = numerical
        """True: the solver raised (no status); False: it returned a status (infeasible, ...)."""


_SCS_OPTS = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 20_000}  # ~1 s per problem
FALLBACK_SOLVERS = ("SCS",)
"""Solvers tried, in order, when every CLARABEL attempt of a design problem failed; their
results pass the same re-checks as Clarabel's."""


def design_solvers() -> tuple[str, ...]:
    """CLARABEL and the installed FALLBACK_SOLVERS, in the order the design tries them."""
    installed = set(_cp().installed_solvers())
    return ("CLARABEL", *(s for s in FALLBACK_SOLVERS if s in installed))


def _solve(prob, solver: str, what: str, retry: bool = True) -> None:
    """Solve the cvxpy Problem ``prob`` with ``solver`` (CLARABEL: tight tolerances, and with
    ``retry`` its defaults after a numerical failure); raise SolverFailure unless the status
    is optimal or inaccurate."""
    if solver != "CLARABEL":
        attempts: tuple[dict[str, float], ...] = (_SCS_OPTS,)
    else:
        attempts = (_DESIGN_OPTS, {}) if retry else (_DESIGN_OPTS,)
    err: Exception | None = None
    for opts in attempts:
        try:
            with warnings.catch_warnings():  # status is kept; certificates are re-verified
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=solver, **opts)
            err = None
            if _status(prob.status) is SolveStatus.OPTIMAL:
                break
        except Exception as exc:
            err = exc
    if err is not None:
        raise SolverFailure(f"{what}: {solver} failed numerically", numerical=True) from err
    if _status(prob.status) not in (SolveStatus.OPTIMAL, SolveStatus.INACCURATE):
        raise SolverFailure(f"{what}: {solver} status {prob.status}", numerical=False)


def _status(status: str) -> SolveStatus:
    s = status.lower()
    if s == "optimal" or s == "solved":
        return SolveStatus.OPTIMAL
    if "inaccurate" in s or "almost" in s:
        return SolveStatus.INACCURATE
    if "infeasible" in s:
        return SolveStatus.INFEASIBLE
    return SolveStatus.ERROR


# --------------------------------------------------------------------------- offline
def solve_rpi(
    A: FloatArray,
    B: FloatArray,
    G: FloatArray,
    lam: float,
    u_max: FloatArray,
    h_rows: FloatArray,
    r: FloatArray,
    Q_outer: FloatArray | None = None,
    margin: float = 0.0,
    disp: tuple[FloatArray, float] | None = None,
    solver: str = "CLARABEL",
    radius: tuple[list[int], float] | None = None,
) -> tuple[FloatArray, FloatArray, float]:
    """RPI pair in shifted coordinates: returns (Q (n,n), K (m,n), solve time [s]); raises
    SolverFailure when ``solver`` (one of :func:`design_solvers`) gives no usable solution.

    h_rows: (p, n) rows h, r: (p,) right-hand sides r = b - h^T c > 0 of h^T x <= r.
    Q_outer: if given, also impose Q <= Q_outer (containment in a scaled outer set).
    margin: the LMIs are imposed as ``>= margin * I`` so the re-check has slack.
    disp: (E, eps) with E = [E_x E_u] (2, n+m): impose the displacement bound (37)
    ||E [x; K x]|| <= eps on E(0, Q) as ``[[eps^2 I, E_x Q + E_u Y], [., Q]] >= 0``.
    radius: (index, rho): every point of E(0, Q) has ||x[index]|| <= rho [m] (the ultimate
    bound a terminal set certifies), imposed as ``Q[index, index] <= rho^2 (1 - BACKOFF) I``.
    """
    cp = _cp()
    from oatrace.sets import lmi

    n, m = B.shape
    Q = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((m, n))
    cons = [
        lmi.rpi(Q, Y, A, B, G, lam, 1 - lam, margin),
        *lmi.gain_input_bounds(Q, Y, u_max**2 * (1 - BACKOFF), margin),
        *lmi.in_halfspaces(Q, h_rows, r**2 * (1 - BACKOFF)),
    ]
    if Q_outer is not None:
        cons.append(lmi.shape_inside(Q, Q_outer))
    if disp is not None:
        cons.append(lmi.gain_displacement(Q, Y, *disp, margin))
    if radius is not None:
        idx, rho = radius
        Qpp = Q[idx, :][:, idx]
        cons.append(lmi.psd(rho**2 * (1 - BACKOFF) * np.eye(len(idx)) - Qpp))
    prob = cp.Problem(cp.Maximize(cp.log_det(Q)), cons)
    t0 = time.perf_counter()
    _solve(prob, solver, "RPI problem")
    dt = time.perf_counter() - t0
    if Q.value is None or Y.value is None:
        raise SolverFailure(f"RPI problem: {solver} returned no point", numerical=False)
    Qv = 0.5 * (Q.value + Q.value.T)
    K = np.linalg.solve(Qv, Y.value.T).T
    return Qv, K, dt


class OneStepProblem:
    """One parameterised cvxpy problem for the one-step recursion (W-form), reused for every k.

    Parameters: Q_prev (n,n), S_i = h_i h_i^T (n,n) and rhs_i = r_i^2 for p half-spaces.
    """

    def __init__(
        self,
        A: FloatArray,
        B: FloatArray,
        G: FloatArray,
        lam: float,
        u_max: FloatArray,
        n_halfspaces: int,
        nested: bool,
        margin: float = 0.0,
        position_index: tuple[int, ...] | None = None,
        position_weight: float = 0.0,
        disp: tuple[FloatArray, float] | None = None,
        nest_margin: float = 0.0,
    ) -> None:
        """disp: (E, eps), E (2, n+m): also impose E W E^T <= eps^2 I (seed 000 (37)).
        nest_margin: with ``nested``, W_xx - Q_prev >= nest_margin I (default 0)."""
        cp = _cp()
        from oatrace.sets import lmi

        n, m = B.shape
        self.n, self.m = n, m
        M = np.hstack([A, B])
        W = cp.Variable((n + m, n + m), symmetric=True)
        Qp = cp.Parameter((n, n), symmetric=True, name="Q_prev")
        self.S = [cp.Parameter((n, n), symmetric=True, name=f"S{i}") for i in range(n_halfspaces)]
        self.rhs = [cp.Parameter(nonneg=True, name=f"r2_{i}") for i in range(n_halfspaces)]
        self.lam = cp.Parameter(nonneg=True, name="lam", value=lam)
        self.one_minus_lam = cp.Parameter(nonneg=True, name="one_minus_lam", value=1 - lam)
        Wxx = W[:n, :n]
        cons = [
            lmi.one_step(W, M, G, Qp, self.lam, self.one_minus_lam, margin),
            *lmi.extended_input_bounds(W, n, u_max**2 * (1 - BACKOFF)),
            *lmi.in_halfspaces_dpp(Wxx, self.S, self.rhs),
        ]
        if nested:
            cons.append(lmi.nested(Qp, Wxx, nest_margin))
        if disp is not None:
            cons.append(lmi.extended_displacement(W, *disp, margin))
        self.W, self.Q_prev = W, Qp
        objective = cp.log_det(Wxx)
        if position_weight > 0 and position_index is not None:
            pi = list(position_index)
            objective = objective + position_weight * cp.log_det(W[pi, :][:, pi])
        self.problem = cp.Problem(cp.Maximize(objective), cons)
        assert self.problem.is_dcp(dpp=True)

    def solve(
        self,
        Q_prev: FloatArray,
        h_rows: FloatArray,
        r: FloatArray,
        lam: float,
        solver: str = "CLARABEL",
    ) -> tuple[FloatArray, float]:
        """Returns (W (n+m, n+m), solve time [s]); raises SolverFailure when ``solver`` gives
        no usable solution."""
        self.lam.value = lam
        self.one_minus_lam.value = 1.0 - lam
        self.Q_prev.value = 0.5 * (Q_prev + Q_prev.T)
        for S, r2, h, ri in zip(self.S, self.rhs, h_rows, r, strict=True):
            S.value = np.outer(h, h)
            r2.value = float(ri) ** 2 * (1 - BACKOFF)
        t0 = time.perf_counter()
        _solve(self.problem, solver, "one-step problem", retry=False)
        dt = time.perf_counter() - t0
        if self.W.value is None:
            raise SolverFailure(f"one-step problem: {solver} returned no point", numerical=False)
        W = self.W.value
        return 0.5 * (W + W.T), dt


# --------------------------------------------------------------------------- online
@dataclass(frozen=True)
class OnlineData:
    """Per-set data of the online program, shifted: d = [x; u - u_eq], x = z - c.

    Winv: (n+m, n+m) = W_k^{-1}; F: (n+m, n+m) with F^T F = Winv.
    """

    center: FloatArray
    u_eq: FloatArray
    Winv: FloatArray
    F: FloatArray


def online_data(center: FloatArray, u_eq: FloatArray, W: FloatArray) -> OnlineData:
    """The per-set data of the online program from T_k = (center (n,), u_eq (m,), W)."""
    Winv = np.linalg.inv(W)
    Winv = 0.5 * (Winv + Winv.T)
    L = np.linalg.cholesky(Winv)  # Winv = L L^T -> F = L^T
    return OnlineData(center=center, u_eq=u_eq, Winv=Winv, F=cast(FloatArray, L.T.copy()))


class LmiOnline:
    """The paper's LMI form (55)-(57) as ONE cvxpy DPP problem, re-solved each step.

    Parameters: f0 = F_x x - F_u u_eq (n+m,) and F_u (n+m, m) -- precomputed products, so the
    problem is DPP and compiles once.
    """

    def __init__(
        self,
        n: int,
        m: int,
        alpha: float,
        beta: float,
        R_u: FloatArray,
        u_lower: FloatArray,
        u_upper: FloatArray,
        tol: float = 1e-8,
    ) -> None:
        cp = _cp()
        self.n, self.m = n, m
        self.u = cp.Variable(m, name="u")
        self.gz = cp.Variable(name="gamma_z")
        self.gu = cp.Variable(name="gamma_u")
        self.f0 = cp.Parameter(n + m, name="f0")
        self.Fu = cp.Parameter((n + m, m), name="F_u")
        e = self.f0 + self.Fu @ self.u
        ncol = cp.reshape(e, (n + m, 1), order="F")
        lmi_z = cp.bmat([[cp.reshape(self.gz, (1, 1), order="F"), ncol.T], [ncol, np.eye(n + m)]])
        ucol = cp.reshape(self.u, (m, 1), order="F")
        Rinv = np.linalg.inv(R_u)
        Rinv = 0.5 * (Rinv + Rinv.T)
        lmi_u = cp.bmat([[cp.reshape(self.gu, (1, 1), order="F"), ucol.T], [ucol, Rinv]])
        cons = [lmi_z >> 0, lmi_u >> 0, self.gz <= 1, self.u >= u_lower, self.u <= u_upper]
        self.problem = cp.Problem(cp.Minimize(alpha * self.gz + beta * self.gu), cons)
        assert self.problem.is_dcp(dpp=True)
        self.opts = dict(
            tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, tol_ktratio=1e-8, max_iter=200
        )

    def solve(
        self, data: OnlineData, z: FloatArray
    ) -> tuple[FloatArray, float, float, SolverStats]:
        """Returns (u, gamma_z, gamma_u, stats)."""
        n = self.n
        x = z - data.center
        F = data.F
        self.f0.value = F[:, :n] @ x - F[:, n:] @ data.u_eq
        self.Fu.value = F[:, n:]
        t0 = time.perf_counter()
        try:
            self.problem.solve(solver="CLARABEL", **self.opts)
        except Exception:  # a failed solve is reported, never raised
            dt = time.perf_counter() - t0
            nan = np.full(self.m, np.nan)
            return nan, np.nan, np.nan, SolverStats("cvxpy-clarabel", SolveStatus.ERROR, 0, dt)
        dt = time.perf_counter() - t0
        st = _status(self.problem.status)
        iters = int(self.problem.solver_stats.num_iters or 0)
        obj = float(self.problem.value) if self.problem.value is not None else float("nan")
        stats = SolverStats("cvxpy-clarabel", st, iters, dt, obj)
        if self.u.value is None:
            return np.full(self.m, np.nan), np.nan, np.nan, stats
        return (
            np.array(self.u.value, dtype=float),
            float(self.gz.value),
            float(self.gu.value),
            stats,
        )


def solve_online_clarabel(
    data: OnlineData,
    z: FloatArray,
    alpha: float,
    beta: float,
    R_u: FloatArray,
    u_lower: FloatArray,
    u_upper: FloatArray,
    tol: float = 1e-12,
) -> tuple[FloatArray, float, SolverStats]:
    """The online program as a QP with one SOC, given to Clarabel directly.

    minimise alpha q(u) + beta u^T R u, q(u) = d^T W^{-1} d; with Huu = L L^T:
    q(u) = ||L^T u + L^{-1} h||^2 + q_min, so q <= 1 is the SOC
    ||L^T u + L^{-1} h|| <= sqrt(1 - q_min). Returns (u, objective, stats).
    """
    import clarabel
    import scipy.sparse as sp

    n = data.center.size
    m = data.u_eq.size
    x = z - data.center
    H = data.Winv
    Hxx, Hux, Huu = H[:n, :n], H[n:, :n], H[n:, n:]
    h = Hux @ x - Huu @ data.u_eq
    q0 = x @ Hxx @ x - 2 * data.u_eq @ Hux @ x + data.u_eq @ Huu @ data.u_eq
    L = np.linalg.cholesky(Huu)
    Linv_h = np.linalg.solve(L, h)
    qmin = q0 - Linv_h @ Linv_h
    Pq = 2 * (alpha * Huu + beta * R_u)
    qv = 2 * alpha * h
    A = np.vstack([np.eye(m), -np.eye(m), np.zeros((1, m)), -L.T])
    b = np.concatenate([u_upper, -u_lower, [np.sqrt(max(1.0 - qmin, 0.0))], Linv_h])
    cones = [clarabel.NonnegativeConeT(2 * m), clarabel.SecondOrderConeT(m + 1)]
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.tol_gap_abs = tol
    s.tol_gap_rel = tol
    s.tol_feas = tol
    s.tol_ktratio = 1e-10
    s.max_iter = 200
    t0 = time.perf_counter()
    try:
        solver = clarabel.DefaultSolver(
            sp.csc_matrix(np.triu(Pq)), qv, sp.csc_matrix(A), b, cones, s
        )
        sol = solver.solve()
    except Exception:
        dt = time.perf_counter() - t0
        return np.full(m, np.nan), np.nan, SolverStats("clarabel", SolveStatus.ERROR, 0, dt)
    dt = time.perf_counter() - t0
    st = _status(str(sol.status))
    u = np.array(sol.x, dtype=float)
    obj = float(alpha * (u @ Huu @ u + 2 * h @ u + q0) + beta * u @ R_u @ u)
    return u, obj, SolverStats("clarabel", st, int(sol.iterations), dt, obj)
