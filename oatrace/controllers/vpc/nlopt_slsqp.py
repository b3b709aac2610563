"""NLopt's SLSQP (``LD_SLSQP``, the SQP solver seed 001 used) on the VPC's NLP: the only
module of oatrace.controllers.vpc that imports nlopt.

The NLP comes from `casadi_nlp` as one numpy callable ``fg(x, p) -> (f, df/dx, g, dg/dx)``
(CasADi functions built once per problem structure); here it is solved as

    min_x f(x, p)   s.t.   lbx <= x <= ubx,   lbg <= g(x, p) <= ubg,

each finite side of ``lbg <= g <= ubg`` becoming one NLopt inequality ``c(x) <= 0``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import nlopt  # type: ignore[import-untyped]  # (nlopt ships no type information)
import numpy as np

from oatrace.core import FloatArray, SolverStats, SolveStatus

SOLVER_NAME = "nlopt-slsqp"

Fg = Callable[[FloatArray, FloatArray], tuple[float, FloatArray, FloatArray, FloatArray]]
"""(x (n,), p) -> (f, grad f (n,), g (m,), dg/dx (m, n))."""

FTOL_FACTOR = 1e-2
"""NLopt's f test (|f_k - f_k-1| <= ftol |f_k| between iterates) at ftol = FTOL_FACTOR x tol.
At ftol = tol it stops SLSQP on the flat VPC cost early (a 6-move plan: cost 2.5e-5 above
IPOPT's optimum, moves 0.47 off); at tol / 100 it reaches it (cost within 1e-7); without
an f test (x test only) most closed-loop steps run into the evaluation limit."""

_CONVERGED = {nlopt.SUCCESS, nlopt.STOPVAL_REACHED, nlopt.FTOL_REACHED, nlopt.XTOL_REACHED}
_LIMIT = {nlopt.MAXEVAL_REACHED, nlopt.MAXTIME_REACHED}


@dataclass(frozen=True)
class SlsqpResult:
    x: FloatArray  # (n,) the returned point (x0 when NLopt failed)
    stats: SolverStats
    code: int  # NLopt's result code (nlopt.SUCCESS ..., negative: failure)

    @property
    def code_name(self) -> str:
        """NLopt's name of the result code (``XTOL_REACHED``, ``ROUNDOFF_LIMITED``, ...)."""
        for name in ("SUCCESS", "STOPVAL_REACHED", "FTOL_REACHED", "XTOL_REACHED",
                     "MAXEVAL_REACHED", "MAXTIME_REACHED", "FAILURE", "INVALID_ARGS",
                     "OUT_OF_MEMORY", "ROUNDOFF_LIMITED", "FORCED_STOP"):
            if getattr(nlopt, name, None) == self.code:
                return name
        return f"code {self.code}"


def status_of(code: int, violation: float, tol: float) -> SolveStatus:
    """SolveStatus of an NLopt result code and the returned point's constraint violation.

    Converged (SUCCESS, STOPVAL, FTOL, XTOL reached) is ``optimal`` only when the point
    satisfies bounds and constraints within ``tol``; a converged point that violates them is
    ``inaccurate`` (its plan is re-validated by the controller and the checker). The
    evaluation or time limit is ``inaccurate`` (not converged); a failure (negative code:
    FAILURE, ROUNDOFF_LIMITED, FORCED_STOP, ...) is ``error``.
    """
    if code in _CONVERGED:
        return SolveStatus.OPTIMAL if violation <= tol else SolveStatus.INACCURATE
    if code in _LIMIT:
        return SolveStatus.INACCURATE
    return SolveStatus.ERROR


class SlsqpSolver:
    """LD_SLSQP on one problem structure (n decision variables, m constraints).

    max_eval: NLopt's evaluation limit (one evaluation = f, g and their gradients at one
    point); tol: NLopt's relative x tolerance (its f tolerance is FTOL_FACTOR x tol), and
    the constraint tolerance (in the units of g) both inside NLopt and in the optimality
    check of the returned point.
    """

    def __init__(self, fg: Fg, lbx: FloatArray, ubx: FloatArray, lbg: FloatArray,
                 ubg: FloatArray, *, max_eval: int, tol: float) -> None:
        self.fg, self.tol, self.max_eval = fg, tol, max_eval
        self.lbx, self.ubx = np.asarray(lbx, float), np.asarray(ubx, float)
        self.lbg, self.ubg = np.asarray(lbg, float), np.asarray(ubg, float)
        lo, hi = np.isfinite(self.lbg), np.isfinite(self.ubg)
        # c(x) = S g(x) + r <= 0: rows -g + lbg for finite lbg, g - ubg for finite ubg
        self._S = np.vstack([-np.eye(lo.size)[lo], np.eye(hi.size)[hi]])
        self._r = np.concatenate([self.lbg[lo], -self.ubg[hi]])

    def violation(self, x: FloatArray, g: FloatArray) -> float:
        """Largest violation of the bounds and of lbg <= g <= ubg (0 when all hold)."""
        return float(max(np.max(self.lbx - x, initial=0.0), np.max(x - self.ubx, initial=0.0),
                         np.max(self.lbg - g, initial=0.0), np.max(g - self.ubg, initial=0.0)))

    def solve(self, x0: FloatArray, p: FloatArray) -> SlsqpResult:
        """Solve from x0 (clipped into the bounds) with parameters p."""
        n = self.lbx.size
        x0 = np.clip(np.asarray(x0, float), self.lbx, self.ubx)
        cache: dict[str, tuple[FloatArray, tuple[float, FloatArray, FloatArray, FloatArray]]] = {}

        def at(x: FloatArray) -> tuple[float, FloatArray, FloatArray, FloatArray]:
            hit = cache.get("last")
            if hit is None or not np.array_equal(hit[0], x):
                hit = (x.copy(), self.fg(x, p))
                cache["last"] = hit
            return hit[1]

        def objective(x: FloatArray, grad: FloatArray) -> float:
            f, df, _, _ = at(x)
            if grad.size:
                grad[:] = df
            return f

        def constraints(result: FloatArray, x: FloatArray, grad: FloatArray) -> None:
            _, _, g, dg = at(x)
            result[:] = self._S @ g + self._r
            if grad.size:
                grad[:] = self._S @ dg

        opt = nlopt.opt(nlopt.LD_SLSQP, n)
        opt.set_lower_bounds(self.lbx)
        opt.set_upper_bounds(self.ubx)
        opt.set_min_objective(objective)
        if self._r.size:
            opt.add_inequality_mconstraint(constraints, np.full(self._r.size, self.tol))
        opt.set_xtol_rel(self.tol)
        opt.set_ftol_rel(FTOL_FACTOR * self.tol)
        opt.set_maxeval(self.max_eval)
        t0 = time.perf_counter()
        try:
            x = np.asarray(opt.optimize(x0), float)
        except (nlopt.exception, RuntimeError, ValueError, MemoryError, nlopt.RoundoffLimited,
                nlopt.ForcedStop):
            # a negative result code (FAILURE, INVALID_ARGS, ...): NLopt returns no point
            dt = time.perf_counter() - t0
            code = int(opt.last_optimize_result())
            return SlsqpResult(x=x0, code=code, stats=SolverStats(
                solver=SOLVER_NAME, status=SolveStatus.ERROR, iterations=opt.get_numevals(),
                solve_time_s=dt))
        dt = time.perf_counter() - t0
        code = int(opt.last_optimize_result())
        f, _, g, _ = self.fg(x, p)
        viol = self.violation(x, g)
        return SlsqpResult(x=x, code=code, stats=SolverStats(
            solver=SOLVER_NAME, status=status_of(code, viol, self.tol),
            iterations=opt.get_numevals(), solve_time_s=dt, objective=float(f),
            primal_residual=viol))
