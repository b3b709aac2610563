"""The online VPC step: measure, solve the NLP, validate, improve, apply the first move."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from oatrace.controllers.vpc.config import VpcConfig
from oatrace.controllers.vpc.plan import (
    Margins,
    evaluate,
    improve,
    paused_shift,
    restart_guesses,
    slot_bounds,
)
from oatrace.core import FloatArray, Mode, SolverStats, SolveStatus, StepResult
from oatrace.models import PanCameraRobot

RELAXED_TERMINAL = 10.0
"""Factor on delta_tc of the relaxed problem whose plan restarts a failed step (a homotopy:
the relaxed terminal constraint (8) is met from guesses the exact one is not)."""


class VpcController:
    """Visual predictive control of seed 001 (the `Controller` protocol).

    obstacles: (N_o, 2) obstacle points C_m in the world [m]; desired: S* (2 N_v,).
    At each step the controller measures the features S(k) and depths from the camera
    (a perfect pinhole here), the platform angle theta_p and the obstacle points relative to
    the robot, solves the NLP (`casadi_nlp`) warm-started from the shifted previous plan
    (zero at the first step), re-checks the returned plan with the exact numpy model, and,
    if configured, improves it (section IV). The logged plan (decision ``U``) is the one whose
    first move is applied. A failed or infeasible solve falls back to the shifted previous
    plan (a stop at the first step), flagged ``fallback``, unless ``cfg.restarts`` and a cold
    restart (`_restarts`: through a relaxed terminal constraint, from the unshifted previous
    plan, from the fixed `restart_guesses`) gives a usable plan first; the applied move is always
    clipped to the tight bounds. After each step, ``last_cause`` names why the first solve
    gave no usable plan ("" when it did) and ``last_recovery`` which restart was applied
    ("" when none), ``last_restarts`` how many restarts were solved.

    decision values: U (N_c, 3) logged plan; U_solver (N_c, 3) the solver's plan; lower /
    upper (N_c, 3) bounds per move; terminal_margin = delta_tc - ||S^(k+N_p) - S*||;
    clearance_margin = min arc distance - delta_c over the predicted path; N_m (merged moves
    of the first move, 1 = none); merges; cost (J of U); cost_solver; feature_error
    ||S(k) - S*||. ``improve_time_s`` (attribute): wall time of the last improvement.
    """

    def __init__(self, model: PanCameraRobot, cfg: VpcConfig, obstacles: FloatArray,
                 desired: FloatArray, *, fail_at_steps: frozenset[int] = frozenset()) -> None:
        from oatrace.controllers.vpc.casadi_nlp import CasadiVpc

        self.model, self.cfg = model, cfg
        self.obstacles = np.atleast_2d(np.asarray(obstacles, float)).reshape(-1, 2)
        self.desired = np.asarray(desired, float)
        self.nlp = CasadiVpc(model, cfg, len(self.obstacles))
        self.lower, self.upper = slot_bounds(model, cfg)
        self.fail_at_steps = fail_at_steps
        self.reset(np.zeros(4))

    def reset(self, z0: FloatArray, *, seed: int | None = None) -> None:
        self._prev: FloatArray | None = None
        self._lam: tuple[FloatArray, FloatArray] | None = None
        self._k = 0
        self.last_cause = self.last_recovery = ""
        self.last_restarts = 0

    def _shifted(self) -> FloatArray:
        if self._prev is None:
            return np.zeros((self.cfg.N_c, 3))
        return np.vstack([self._prev[1:], np.zeros((1, 3))])

    def step(self, t: float, z: FloatArray, scenario: int) -> StepResult:
        cfg, model = self.cfg, self.model
        z = np.asarray(z, float)
        S, depth = model.features(z)
        c, s = np.cos(z[2]), np.sin(z[2])
        rel = self.obstacles - z[:2]
        obs_local = np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]])
        guess = self._shifted()
        res = self.nlp.solve(S, depth, float(z[3]), obs_local, self.desired, guess,
                             *(self._lam if self._lam is not None else (None, None)))
        stats = res.stats
        U_sol = res.U.copy()
        # bounds hold to round-off in the solver; make them exact
        U_sol = np.clip(U_sol, self.lower, self.upper)
        forced = self._k in self.fail_at_steps
        if forced:
            stats = SolverStats(solver=stats.solver, status=SolveStatus.ERROR,
                                iterations=stats.iterations, solve_time_s=stats.solve_time_s,
                                objective=float("nan"))
        m_sol = evaluate(model, cfg, z, U_sol, self.obstacles, self.desired)
        usable = (not forced and stats.status in (SolveStatus.OPTIMAL, SolveStatus.INACCURATE)
                  and m_sol.feasible(cfg))
        self.last_cause = self.last_recovery = ""
        self.last_restarts = 0
        if not usable:
            self.last_cause = self._cause(forced, stats, res.raw_status, m_sol, guess, z)
        if not usable and not forced and cfg.restarts:
            iters, secs = stats.iterations, stats.solve_time_s
            paused = self._paused() if self._prev is not None else None
            for name, U0, scale in self._restarts(guess, paused):
                r2 = self.nlp.solve(S, depth, float(z[3]), obs_local, self.desired, U0,
                                    terminal_scale=scale, near=U0 is paused)
                self.last_restarts += 1
                iters, secs = iters + r2.stats.iterations, secs + r2.stats.solve_time_s
                if scale != 1.0:  # the relaxed plan is the initial guess of the exact problem
                    if r2.stats.status not in (SolveStatus.OPTIMAL, SolveStatus.INACCURATE):
                        continue
                    r2 = self.nlp.solve(S, depth, float(z[3]), obs_local, self.desired, r2.U)
                    iters, secs = iters + r2.stats.iterations, secs + r2.stats.solve_time_s
                U2 = np.clip(r2.U, self.lower, self.upper)
                m2 = evaluate(model, cfg, z, U2, self.obstacles, self.desired)
                if r2.stats.status in (SolveStatus.OPTIMAL, SolveStatus.INACCURATE) and \
                        m2.feasible(cfg):
                    res, U_sol, m_sol, usable = r2, U2, m2, True
                    self.last_recovery = f"restart {name}"
                    stats = r2.stats
                    break
            # the step's statistics count every call; its status is the applied solve's
            # (the first solve's when none was usable)
            stats = replace(stats, iterations=iters, solve_time_s=secs)
        fallback = False
        U, n_m, merges = U_sol, 1, 0
        self.improve_time_s = 0.0
        if usable:
            self._lam = (res.lam_x, res.lam_g)
            if cfg.improve:
                t0 = time.perf_counter()
                U, n_m, merges = improve(model, cfg, z, U_sol, self.obstacles, self.desired)
                self.improve_time_s = time.perf_counter() - t0
        else:
            # keep following the previous plan (its camera path and terminal pose are
            # unchanged), with the stop before its relaxed moves so that each move keeps its
            # kind of slot (`paused_shift`); or stop when there is none
            fallback = True
            self._lam = None
            U = self._paused() if self._prev is not None else guess
        m: Margins = m_sol if U is U_sol else evaluate(model, cfg, z, U, self.obstacles,
                                                       self.desired)
        self._prev = U
        self._k += 1
        u = np.clip(U[0], model.u_lower, model.u_upper)
        decision = {
            "U": U,
            "U_solver": U_sol,
            "lower": self.lower,
            "upper": self.upper,
            "terminal_margin": np.array([m.terminal]),
            "clearance_margin": np.array([m.clearance if np.isfinite(m.clearance) else 1e9]),
            "N_m": np.array([float(n_m)]),
            "merges": np.array([float(merges)]),
            "cost": np.array([m.cost]),
            "cost_solver": np.array([m_sol.cost]),
            "feature_error": np.array([float(np.linalg.norm(S - self.desired))]),
        }
        return StepResult(u=u, mode=Mode.FALLBACK if fallback else Mode.NMPC, stats=stats,
                          decision=decision, fallback=fallback)

    def _paused(self) -> FloatArray:
        assert self._prev is not None
        return paused_shift(self._prev, self.cfg.n_tight)

    def _restarts(self, guess: FloatArray, paused: FloatArray | None
                  ) -> list[tuple[str, FloatArray, float]]:
        """(name, initial guess (N_c, 3), terminal_scale) of the restarts of a failed step, in
        order: with N_r > 0 the previous plan with a stop before its relaxed moves
        (`paused_shift`: feasible when the previous plan was, from the state it predicted), the
        shifted plan on the problem with delta_tc x RELAXED_TERMINAL (then the exact problem
        from its plan; IPOPT/sqpmethod with the terminal constraint only), the previous plan
        unshifted, then the fixed `restart_guesses`."""
        out: list[tuple[str, FloatArray, float]] = []
        if paused is not None and self.cfg.N_r > 0:
            out.append(("from the previous plan with a stop before its relaxed moves",
                        paused, 1.0))
        if self.cfg.terminal and self.nlp.slsqp is None:
            out.append((f"from the shifted plan through the relaxed terminal constraint "
                        f"({RELAXED_TERMINAL:g} delta_tc)", guess, RELAXED_TERMINAL))
        if self._prev is not None:
            out.append(("from the previous plan unshifted", self._prev, 1.0))
        out += [(f"from the {name} guess", U, 1.0)
                for name, U in restart_guesses(self.lower, self.upper)]
        return out

    def _cause(self, forced: bool, stats: SolverStats, raw: str, m: Margins, guess: FloatArray,
               z: FloatArray) -> str:
        """Why the first solve of this step gave no usable plan, in one phrase."""
        from oatrace.controllers.vpc.casadi_nlp import failure_cause

        if forced:
            return "failure forced by fail_at_steps"
        if stats.status in (SolveStatus.OPTIMAL, SolveStatus.INACCURATE):
            what = [n for n, bad in (("the terminal constraint (8)", m.terminal < 0),
                                     ("the clearance (10)", m.clearance < 0),
                                     ("the input bounds", m.bounds < -1e-9)) if bad]
            return f"the returned plan fails the exact re-check of {', '.join(what)}"
        cause = failure_cause(stats.solver, raw, self.cfg.max_iter)
        g = evaluate(self.model, self.cfg, z, guess, self.obstacles, self.desired)
        start = "a feasible" if g.feasible(self.cfg) else "an infeasible"
        return f"{cause}, from {start} initial guess"

    def predicted_features(self, z: FloatArray, U: FloatArray) -> FloatArray:
        """(N_p, 2 N_v) features along plan U from z (for the recording)."""
        return evaluate(self.model, self.cfg, z, U, self.obstacles, self.desired).features
