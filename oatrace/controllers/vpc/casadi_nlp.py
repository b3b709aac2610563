"""The VPC's nonlinear program in CasADi: the only module of oatrace.controllers.vpc that
imports casadi. Solved by IPOPT or CasADi's sqpmethod through ``nlpsol``, or by NLopt's SLSQP
(`nlopt_slsqp`, imported only for ``solver = "slsqp"``) from CasADi functions of the cost,
the constraints and their exact gradients, built once here.

Decision: U = [Q(k), ..., Q(k + N_c - 1)] (single shooting on the exact prediction (2)).
Parameters: measured features S(k), known depths z_j, platform angle theta_p, obstacle
points in the current robot frame, desired features S*. The prediction runs in the robot
frame at time k (O_r at the origin, heading 0): the landmark's points are rebuilt from the
measured features and depths (6b), then seen from each predicted pose.

    min_U  sum_{p=1..N_p} ||S^(k+p) - S*||^2                                        (5)
    s.t.   tight bounds on Q(k .. k+N_c-N_r-1), relax x on the last N_r moves          (9)
           ||S^(k+N_p) - S*||^2 / delta_tc^2 <= (1 - backoff_tc)^2   (if terminal)    (8)
           ||p_n(s_i) - C_m||^2 >= (delta_c + backoff_c + v_n T / (2 M))^2            (10)
             at s_i = i/M, i = 0..M of every predicted piece n (any point of the arc or
             segment lies within v_n T / (2 M) of a sample, so (10) holds exactly).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from types import SimpleNamespace
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from oatrace.controllers.vpc.config import VpcConfig
from oatrace.controllers.vpc.plan import slot_bounds
from oatrace.core import FloatArray, SolverStats, SolveStatus
from oatrace.models import PanCameraRobot, arc_step, points_from_features, project_local

if TYPE_CHECKING:
    from oatrace.controllers.vpc.nlopt_slsqp import SlsqpSolver

CASADI_OPS = SimpleNamespace(sin=ca.sin, cos=ca.cos, fabs=ca.fabs, where=ca.if_else,
                             sqrt=ca.sqrt)

_IPOPT_STATUS = {
    "Solve_Succeeded": SolveStatus.OPTIMAL,
    "Solved_To_Acceptable_Level": SolveStatus.INACCURATE,
    "Infeasible_Problem_Detected": SolveStatus.INFEASIBLE,
}


_IPOPT_CAUSE = {
    "Infeasible_Problem_Detected": "local infeasibility (IPOPT found no feasible plan from its "
                                   "initial guess)",
    "Maximum_Iterations_Exceeded": "iteration limit",
    "Maximum_CpuTime_Exceeded": "time limit",
    "Maximum_WallTime_Exceeded": "time limit",
    "Solved_To_Acceptable_Level": "stopped at the acceptable (not the optimal) tolerance",
}
"""Cause of a non-optimal IPOPT return status; every other status is a numerical failure."""


def failure_cause(solver: str, raw_status: str, max_iter: int) -> str:
    """One phrase for why ``solver`` did not return an optimal plan, from its return status
    (IPOPT's ``return_status`` or NLopt's result code name): local infeasibility, iteration
    limit (naming ``max_iter``), or numerical failure (naming the status)."""
    cause = _IPOPT_CAUSE.get(raw_status)
    if raw_status in ("MAXEVAL_REACHED", "MAXTIME_REACHED"):
        cause = "evaluation limit" if raw_status == "MAXEVAL_REACHED" else "time limit"
    if cause is None:
        return f"numerical failure ({solver} {raw_status or 'raised'})"
    if cause in ("iteration limit", "evaluation limit"):
        return f"{cause} ({max_iter})"
    return cause


@dataclass(frozen=True)
class NlpResult:
    U: FloatArray  # (N_c, 3)
    stats: SolverStats
    lam_x: FloatArray
    lam_g: FloatArray
    raw_status: str = ""
    """The solver's own return status (IPOPT's ``return_status``, NLopt's result code name);
    `failure_cause` turns it into a cause."""


class CasadiVpc:
    """Builds the NLP once per (model, config, number of obstacle points); `solve` per step."""

    def __init__(self, model: PanCameraRobot, cfg: VpcConfig, n_obstacles: int) -> None:
        self.model, self.cfg, self.n_obs = model, cfg, n_obstacles
        nv = model.n_points
        N_c, N_p, M, T = cfg.N_c, cfg.N_p, cfg.arc_samples, model.dt
        U = ca.SX.sym("U", 3 * N_c)
        S = ca.SX.sym("S", 2 * nv)
        depth = ca.SX.sym("depth", nv)
        theta_p = ca.SX.sym("theta_p")
        obs = ca.SX.sym("obs", 2 * n_obstacles)
        S_star = ca.SX.sym("S_star", 2 * nv)
        p = ca.vertcat(S, depth, theta_p, obs, S_star)
        ops = CASADI_OPS
        pts = points_from_features(S, depth, theta_p, model.delta_rp, model.focal, ops)
        z: list[float | ca.SX] = [0.0, 0.0, 0.0, theta_p]
        J: float | ca.SX = 0
        g: list[ca.SX] = []
        lbg: list[float] = []
        ubg: list[float] = []
        e: ca.SX | None = None
        r_c = cfg.delta_c + cfg.backoff_c
        for n in range(N_p):
            j = min(n, N_c - 1)
            u = [U[3 * j], U[3 * j + 1], U[3 * j + 2]]
            if cfg.obstacle and n_obstacles:
                for i in range(M + 1):
                    zi = arc_step(z, u, T * i / M, ops) if i else z
                    r = r_c + u[0] * T / (2 * M)
                    for m in range(n_obstacles):
                        d2 = (zi[0] - obs[2 * m]) ** 2 + (zi[1] - obs[2 * m + 1]) ** 2
                        g.append(d2 - r**2)
                        lbg.append(0.0)
                        ubg.append(np.inf)
            z = arc_step(z, u, T, ops)
            Sn, _ = project_local(z, pts, model.delta_rp, model.focal, ops)
            e = ca.vertcat(*Sn) - S_star
            J = J + ca.sumsqr(e)
        if cfg.terminal:
            assert e is not None, "N_p >= 1 (VpcConfig)"
            g.append(ca.sumsqr(e) / cfg.delta_tc**2)
            lbg.append(-np.inf)
            ubg.append((1.0 - cfg.backoff_tc) ** 2)
        self.n_g = len(g)
        nlp: dict[str, ca.SX | float] = {
            "x": U, "p": p, "f": J, "g": ca.vertcat(*g) if g else ca.SX(0, 1)
        }
        self.warm = None
        lo, hi = slot_bounds(model, cfg)
        self.lbx, self.ubx = lo.ravel(), hi.ravel()
        self.lbg, self.ubg = np.asarray(lbg, float), np.asarray(ubg, float)
        self.slsqp: SlsqpSolver | None = None
        if cfg.solver == "slsqp":
            from oatrace.controllers.vpc.nlopt_slsqp import SlsqpSolver

            G = nlp["g"]
            fg = ca.Function("vpc_fg", [U, p], [J, ca.gradient(J, U), G, ca.jacobian(G, U)])

            def fg_np(x: FloatArray, par: FloatArray
                      ) -> tuple[float, FloatArray, FloatArray, FloatArray]:
                f, df, g_, dg = fg(x, par)
                return (float(f), np.asarray(df, float).ravel(), np.asarray(g_, float).ravel(),
                        np.asarray(dg, float).reshape(self.n_g, U.numel()))

            self.slsqp = SlsqpSolver(fg_np, self.lbx, self.ubx, self.lbg, self.ubg,
                                     max_eval=cfg.max_iter, tol=cfg.tol)
        elif cfg.solver == "ipopt":
            opts: dict[str, bool | int | float | str] = {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.sb": "yes",
                "ipopt.max_iter": cfg.max_iter,
                "ipopt.tol": cfg.tol,
                "ipopt.acceptable_tol": 1e-6,
                "ipopt.constr_viol_tol": 1e-9,
                "error_on_fail": False,
            }
            self.cold = ca.nlpsol("vpc", "ipopt", nlp, opts)
            # from a feasible initial guess (a restart): IPOPT's default push of the start
            # 1e-2 into the box bounds moves a plan that stops (v = 0 on its bound) or runs at
            # full speed off the small terminal ball (8); push it only 1e-8
            self.near = ca.nlpsol("vpc_near", "ipopt", nlp, {
                **opts,
                "ipopt.bound_push": 1e-8,
                "ipopt.bound_frac": 1e-8,
                "ipopt.slack_bound_push": 1e-8,
                "ipopt.slack_bound_frac": 1e-8,
                "ipopt.mu_init": 1e-6,
            })
            if cfg.dual_warm_start:
                # primal-dual warm start from the previous solve (used once multipliers exist)
                self.warm = ca.nlpsol("vpc_warm", "ipopt", nlp, {
                    **opts,
                    "ipopt.warm_start_init_point": "yes",
                    "ipopt.warm_start_bound_push": 1e-6,
                    "ipopt.warm_start_mult_bound_push": 1e-6,
                    "ipopt.mu_init": 1e-4,
                })
        else:  # "sqp"
            # CasADi's sqpmethod; qrqp with a limited-memory (BFGS) Hessian was the only
            # variant that solved the first step here: with the exact Hessian qrqp aborts,
            # qpOASES reports infeasible QPs (and prints its banner to stdout).
            self.cold = ca.nlpsol("vpc", "sqpmethod", nlp, {
                "qpsol": "qrqp",
                "qpsol_options": {"print_iter": False, "print_header": False,
                                  "print_info": False, "error_on_fail": False},
                "hessian_approximation": "limited-memory",
                "print_header": False,
                "print_iteration": False,
                "print_status": False,
                "print_time": False,
                "max_iter": cfg.max_iter,
                "tol_pr": 1e-9,
                "tol_du": 1e-8,
                "error_on_fail": False,
            })

    def solve(self, S: FloatArray, depth: FloatArray, theta_p: float, obs_local: FloatArray,
              desired: FloatArray, U0: FloatArray, lam_x0: FloatArray | None = None,
              lam_g0: FloatArray | None = None, terminal_scale: float = 1.0,
              near: bool = False) -> NlpResult:
        """Solve from the initial guess U0 (N_c, 3); multipliers warm-started when given.

        terminal_scale: solve with the terminal threshold (8) delta_tc multiplied by this
        (> 1: a relaxed problem whose plan is an initial guess for the exact one); near: U0 is
        feasible, start IPOPT on it (bounds push 1e-8, mu_init 1e-6) instead of 1e-2 inside
        the bounds (other solvers: ignored)."""
        p = np.concatenate([S, depth, [theta_p], np.asarray(obs_local, float).ravel(), desired])
        x0 = np.clip(np.asarray(U0, float).ravel(), self.lbx, self.ubx)
        ubg = self.ubg
        if terminal_scale != 1.0:
            if not self.cfg.terminal or self.slsqp is not None:
                raise ValueError("terminal_scale needs the terminal constraint and nlpsol")
            ubg = ubg.copy()
            ubg[-1] *= terminal_scale**2
        if self.slsqp is not None:
            r = self.slsqp.solve(x0, p)
            return NlpResult(U=r.x.reshape(self.cfg.N_c, 3), stats=r.stats,
                             lam_x=np.zeros(self.lbx.size), lam_g=np.zeros(self.lbg.size),
                             raw_status=r.code_name)
        args = {"x0": x0, "p": p, "lbx": self.lbx, "ubx": self.ubx, "lbg": self.lbg,
                "ubg": ubg}
        if near and self.cfg.solver == "ipopt":
            return self._nlpsol(self.near, args, x0)
        if lam_x0 is None or lam_g0 is None or self.warm is None:
            return self._nlpsol(self.cold, args, x0)
        res = self._nlpsol(self.warm, {**args, "lam_x0": lam_x0, "lam_g0": lam_g0}, x0)
        if not self.cfg.retry_cold or res.stats.status is SolveStatus.OPTIMAL:
            return res
        cold = self._nlpsol(self.cold, args, x0)
        stats = replace(cold.stats, iterations=res.stats.iterations + cold.stats.iterations,
                        solve_time_s=res.stats.solve_time_s + cold.stats.solve_time_s)
        return replace(cold, stats=stats)

    def _nlpsol(self, solver: ca.Function, args: dict[str, FloatArray], x0: FloatArray
                ) -> NlpResult:
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
            st = solver.stats()
        except RuntimeError as e:  # a solver that throws (seen with sqpmethod): a failed step
            dt = time.perf_counter() - t0
            stats = SolverStats(solver=f"casadi-{self.cfg.solver}", status=SolveStatus.ERROR,
                                solve_time_s=dt)
            nx, ng = self.lbx.size, self.lbg.size
            return NlpResult(U=x0.reshape(self.cfg.N_c, 3), stats=stats, lam_x=np.zeros(nx),
                             lam_g=np.zeros(ng), raw_status=type(e).__name__)
        dt = time.perf_counter() - t0
        ret = str(st.get("return_status", ""))
        if self.cfg.solver == "ipopt":
            status = _IPOPT_STATUS.get(ret, SolveStatus.ERROR)
        else:
            status = SolveStatus.OPTIMAL if st.get("success", False) else SolveStatus.ERROR
        g = np.asarray(sol["g"], float).ravel()
        ubg = np.asarray(args["ubg"], float)
        viol = float(max(np.max(self.lbg - g, initial=0.0), np.max(g - ubg, initial=0.0)))
        stats = SolverStats(
            solver=f"casadi-{self.cfg.solver}",
            status=status,
            iterations=int(st.get("iter_count", 0)),
            solve_time_s=dt,
            objective=float(sol["f"]),
            primal_residual=viol,
        )
        return NlpResult(
            U=np.asarray(sol["x"], float).reshape(self.cfg.N_c, 3),
            stats=stats,
            lam_x=np.asarray(sol["lam_x"], float).ravel(),
            lam_g=np.asarray(sol["lam_g"], float).ravel(),
            raw_status=ret or ("success" if st.get("success", False) else "failed"),
        )

