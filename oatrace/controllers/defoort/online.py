"""The online scheme of seed 002: updates of the plans every T_u (decentralized local
problems or one centralized problem) and robust tracking of the plan in force between them.

Timeline (synchronous updates t_k = k T_u): every robot announced at t_{k-1} a plan over
[t_{k-1}, t_{k-1} + T_p] (held at rest after it). At t_k robot n plans from its own plan's
state at t_k (the tracking law keeps the real robot within rho of it), against the plans
its conflict-set neighbours announced at t_{k-1}, within delta of its own announced plan
(compatibility: a neighbour's real new plan is within delta of what n planned against);
all robots switch to their new plans at t_k and announce them. The local problems of one
update are independent: they run through the `Executor` given (serial, process pool).
A failed solve keeps the robot's previous plan (a fallback, recorded).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from oatrace.controllers.defoort.config import DefoortConfig
from oatrace.controllers.defoort.problem import (
    FEAS_TOL,
    Limits,
    Problem,
    RobotTask,
    Solution,
    solve,
)
from oatrace.controllers.defoort.spline import Basis, basis, evaluate, flat_to_unicycle
from oatrace.controllers.defoort.tracking import IsmTracker, nominal_law, robot_frame_error
from oatrace.core import Executor, FloatArray, Mode, SolverStats, SolveStatus, StepResult
from oatrace.models import Unicycle


@dataclass(frozen=True)
class Scene:
    """Robots (ids), starts (N, 3) (x, y, theta), targets (N, 2), disc obstacles (M, 3)
    (cx, cy, r_m), robot radius r [m], communication edges (index pairs i < j)."""

    robots: tuple[str, ...]
    starts: FloatArray
    goals: FloatArray
    obstacles: FloatArray
    radius: float
    edges: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class Plan:
    """A planned flat trajectory p(t) = spline(knots, C)(t - t0) on [t0, t0 + T_p], at rest
    after it."""

    t0: float
    C: FloatArray

    def at(self, knots: FloatArray, horizon_s: float, t: FloatArray
           ) -> tuple[FloatArray, FloatArray, FloatArray]:
        return evaluate(knots, self.C, np.asarray(t, float) - self.t0, horizon_s)


def margins(cfg: DefoortConfig, model: Unicycle, scene: Scene) -> Limits:
    """The constants of the planning constraints at the samples, with every margin:
    obstacle R_m = r + r_m + rho + v_bar h / 2 (+ solver margin); D_coll = d_safe + 2 rho
    (+ delta, decentralized) + v_bar h; D_com = d_com - 2 rho (- delta) - v_bar h. The
    sample-spacing terms bound the motion between samples (speed <= v_bar)."""
    v_bar = model.v_max - cfg.eps_v
    w_bar = model.w_max - cfg.eps_w
    gap = v_bar * cfg.h
    dl = cfg.delta if cfg.scheme == "decentralized" else 0.0
    obs = np.asarray(scene.obstacles, float).reshape(-1, 3).copy()
    obs[:, 2] = scene.radius + obs[:, 2] + cfg.rho + gap / 2 + cfg.solver_margin
    return Limits(
        v_bar=v_bar - cfg.solver_margin, w_bar=w_bar - cfg.solver_margin, obstacles=obs,
        D_coll=cfg.d_safe + 2 * cfg.rho + dl + gap + cfg.solver_margin,
        D_com=cfg.d_com - 2 * cfg.rho - dl - gap - cfg.solver_margin,
        delta=cfg.delta - cfg.solver_margin, w_goal=cfg.w_goal, w_input=cfg.w_input,
    )  # fmt: skip


def conflict_sets(cfg: DefoortConfig, lim: Limits, pos: FloatArray,
                  edges: Sequence[tuple[int, int]]) -> tuple[FloatArray, FloatArray]:
    """(coll, com) (N, N) 0/1: q in C_coll(n) when ||p_n - p_q|| - 2 v_bar T_p <= D_coll
    (they could come closer than allowed within the horizon), q in C_com(n) when (n, q) is
    an edge and ||p_n - p_q|| + 2 v_bar T_p >= D_com (the link could break)."""
    N = pos.shape[0]
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    reach = 2 * lim.v_bar * cfg.horizon_s
    coll = (d - reach <= lim.D_coll).astype(float)
    np.fill_diagonal(coll, 0.0)
    com = np.zeros((N, N))
    for a, b in edges:
        if d[a, b] + reach >= lim.D_com:
            com[a, b] = com[b, a] = 1.0
    return coll, com


def _usable(s: Solution) -> bool:
    """A solution whose plan satisfies every constraint (optimal, or feasible but stopped)."""
    return s.violation <= FEAS_TOL and s.stats.status in (SolveStatus.OPTIMAL,
                                                         SolveStatus.INACCURATE)


def solve_job(job: tuple[Problem, str, int]) -> Solution:
    """One planning problem (top-level: a process pool can run it)."""
    prob, solver, max_iter = job
    return solve(prob, solver, max_iter=max_iter)


@dataclass
class Update:
    """What update k decided: each robot's plan in force, stats, conflict-set rows."""

    k: int
    t: float
    plans: dict[str, Plan]
    stats: dict[str, SolverStats]
    fallback: dict[str, bool]
    coll: FloatArray
    com: FloatArray
    wall_s: float


@dataclass
class Coordinator:
    """The plans of every robot and the updates (shared by the robots' controllers: it
    stands for the exchange of announced plans, each update solved once)."""

    cfg: DefoortConfig
    model: Unicycle
    scene: Scene
    executor: Executor | None = None
    fail_at_steps: frozenset[int] = frozenset()
    basis: Basis = field(init=False)
    limits: Limits = field(init=False)
    starts: FloatArray = field(init=False)
    current: Update | None = field(init=False, default=None)
    history: list[Update] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        self.basis = basis(self.cfg.n_ctrl, self.cfg.horizon_s, self.cfg.n_samples)
        self.limits = margins(self.cfg, self.model, self.scene)
        self.starts = np.array(self.scene.starts, float)

    def reset(self, robot: str, z0: FloatArray) -> None:
        self.starts[self.scene.robots.index(robot)] = np.asarray(z0, float)
        self.current = None
        self.history = []

    # ------------------------------------------------------------------ plans

    def samples(self, plan: Plan, t: float) -> FloatArray:
        """(n_s + 1, 2) positions of a plan at t + tau_j."""
        return plan.at(self.basis.knots, self.cfg.horizon_s, t + self.basis.tau)[0]

    def _rest(self, n: int, t: float) -> Plan:
        """The plan 'at rest at the start' every robot announces before the first update."""
        C = np.tile(self.starts[n, :2], (self.cfg.n_ctrl, 1))
        return Plan(t, C)

    def _guess(self, old: FloatArray, goal: FloatArray) -> FloatArray:
        """Control points fitted (least squares) to the previous plan moved by delta / 2
        towards the target, progressively over the horizon (the initial guess (17))."""
        d = goal - old[-1]
        nd = float(np.linalg.norm(d))
        u = d / nd if nd > 1e-9 else np.zeros(2)
        s = self.basis.tau / self.cfg.horizon_s
        step = 0.5 * self.cfg.delta * (3 * s ** 2 - 2 * s ** 3)
        target = old + step[:, None] * u * min(1.0, nd / self.cfg.delta)
        C, *_ = np.linalg.lstsq(self.basis.B0, target, rcond=None)
        return np.asarray(C, float)

    def _fit(self, samples: FloatArray) -> FloatArray:
        """Control points (least squares) through the samples (n_s + 1, 2)."""
        C, *_ = np.linalg.lstsq(self.basis.B0, samples, rcond=None)
        return np.asarray(C, float)

    def update(self, k: int, step_index: int) -> Update:
        """Run update k at t_k = k T_u (once; later calls return it)."""
        if self.current is not None and self.current.k == k:
            return self.current

        t = k * self.cfg.update_s
        robots = self.scene.robots
        N = len(robots)
        prev = {r: (self.current.plans[r] if self.current is not None else self._rest(n, t))
                for n, r in enumerate(robots)}
        kn, T = self.basis.knots, self.cfg.horizon_s
        state = [prev[r].at(kn, T, np.array([t])) for r in robots]
        p0 = np.array([s[0][0] for s in state])
        v0 = np.array([s[1][0] for s in state])
        a0 = np.array([s[2][0] for s in state])
        old = {r: self.samples(prev[r], t) for r in robots}
        tasks = [RobotTask(p0=p0[n], v0=v0[n], a0=a0[n], goal=self.scene.goals[n],
                           guess=self._guess(old[r], self.scene.goals[n]), old=old[r])
                 for n, r in enumerate(robots)]  # fmt: skip
        t_wall = time.perf_counter()
        cont = {r: self._fit(old[r]) for r in robots}
        if self.cfg.scheme == "centralized":
            coll = np.ones((N, N)) - np.eye(N)
            com = np.zeros((N, N))
            for a, b in self.scene.edges:
                com[a, b] = com[b, a] = 1.0

            def central(guesses: Sequence[FloatArray]) -> Problem:
                return Problem(
                    self.basis, self.cfg.h,
                    tuple(RobotTask(tk.p0, tk.v0, tk.goal, g, a0=tk.a0)
                          for tk, g in zip(tasks, guesses, strict=True)),
                    self.limits, tuple((a, b) for a in range(N) for b in range(a + 1, N)),
                    tuple(self.scene.edges),
                )  # fmt: skip

            sol = solve_job((central([tk.guess for tk in tasks]), self.cfg.solver,
                             self.cfg.max_iter))
            if not _usable(sol):  # retry from the continuation of the plans in force
                sol = solve_job((central([cont[r] for r in robots]), self.cfg.solver,
                                 self.cfg.max_iter))
            sols = [Solution((C,), sol.stats, sol.violation) for C in sol.C]
        else:
            coll, com = conflict_sets(self.cfg, self.limits, p0, self.scene.edges)

            def local(n: int, guess: FloatArray) -> tuple[Problem, str, int]:
                tk = tasks[n]
                nb = {kind: np.array([old[robots[q]] for q in np.flatnonzero(mask[n])]
                                     ).reshape(-1, self.basis.tau.size, 2)
                      for kind, mask in (("coll", coll), ("com", com))}
                return (Problem(self.basis, self.cfg.h, (RobotTask(
                    tk.p0, tk.v0, tk.goal, guess, old=tk.old, a0=tk.a0, coll=nb["coll"],
                    com=nb["com"]),), self.limits), self.cfg.solver, self.cfg.max_iter)

            ex = self.executor

            def run(jobs: list[tuple[Problem, str, int]]) -> list[Solution]:
                return list(ex.map(solve_job, jobs) if ex is not None else map(solve_job, jobs))

            sols = run([local(n, tk.guess) for n, tk in enumerate(tasks)])
            bad = [n for n, s in enumerate(sols) if not _usable(s)]
            if bad:  # retry from the continuation of the plan in force
                for n, s in zip(bad, run([local(n, cont[robots[n]]) for n in bad]),
                                strict=True):
                    if _usable(s):
                        sols[n] = s
        wall = time.perf_counter() - t_wall
        plans, stats, fb = {}, {}, {}
        forced = step_index in self.fail_at_steps
        for n, r in enumerate(robots):
            s = sols[n]
            usable = _usable(s)
            if forced:
                s = Solution(s.C, SolverStats(s.stats.solver, SolveStatus.ERROR,
                                              s.stats.iterations, s.stats.solve_time_s),
                             s.violation)
                usable = False
            plans[r] = Plan(t, s.C[0]) if usable else prev[r]
            stats[r] = s.stats
            fb[r] = not usable
        self.current = Update(k, t, plans, stats, fb, coll, com, wall)
        self.history.append(self.current)
        return self.current

    def reference(self, robot: str, t: float, theta_prev: float
                  ) -> tuple[FloatArray, FloatArray]:
        """(q_r (3,), u_r (2,)) of the robot's plan in force at t (flatness (16))."""
        assert self.current is not None
        p, d1, d2 = self.current.plans[robot].at(self.basis.knots, self.cfg.horizon_s,
                                                 np.array([t]))
        th, v, w = flat_to_unicycle(d1, d2, theta_prev)
        return np.array([p[0, 0], p[0, 1], th[0]]), np.array([v[0], w[0]])

    def prediction(self, robot: str, t: float, theta0: float
                   ) -> tuple[FloatArray, FloatArray]:
        """The announced plan at t + tau_j as states (n_s + 1, 3), inputs (n_s, 2)."""
        assert self.current is not None
        p, d1, d2 = self.current.plans[robot].at(self.basis.knots, self.cfg.horizon_s,
                                                 t + self.basis.tau)
        th, v, w = flat_to_unicycle(d1, d2, theta0)
        return np.column_stack([p, th]), np.column_stack([v, w])[:-1]


@dataclass
class DefoortController:
    """One robot's controller: triggers the update at t_k, tracks its plan in force."""

    robot: str
    coordinator: Coordinator
    tracker: IsmTracker = field(init=False)
    theta_ref: float = field(init=False, default=0.0)
    last_update: Update | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        co = self.coordinator
        self.tracker = IsmTracker(co.model.dt, np.array([co.cfg.eps_v, co.cfg.eps_w]))

    @property
    def index(self) -> int:
        return self.coordinator.scene.robots.index(self.robot)

    def reset(self, z0: FloatArray, *, seed: int | None = None) -> None:
        del seed
        self.coordinator.reset(self.robot, z0)
        self.tracker.reset()
        self.theta_ref = float(z0[2])
        self.last_update = None

    def step(self, t: float, z: FloatArray, scenario: int) -> StepResult:
        del scenario
        co, cfg, m = self.coordinator, self.coordinator.cfg, self.coordinator.model
        kf = t / cfg.update_s
        k = int(round(kf))
        decision: dict[str, FloatArray] = {}
        stats = SolverStats.none()
        fallback = False
        self.last_update = None
        if abs(kf - k) < 1e-9 or co.current is None:
            upd = co.update(k, int(round(t / m.dt)))
            self.last_update = upd
            n = self.index
            stats, fallback = upd.stats[self.robot], upd.fallback[self.robot]
            plan = upd.plans[self.robot]
            decision.update({
                "update": np.array([float(k)]), "ctrl": plan.C, "plan_t0": np.array([plan.t0]),
                "coll": upd.coll[n].copy(), "com": upd.com[n].copy(),
                "update_wall_s": np.array([upd.wall_s]),
            })  # fmt: skip
        q_r, u_r = co.reference(self.robot, t, self.theta_ref)
        self.theta_ref = float(q_r[2])
        e = robot_frame_error(z, q_r)
        u_n = nominal_law(e, float(u_r[0]), float(u_r[1]), cfg.k1, cfg.k2, cfg.k3)
        u_n = np.clip(u_n, m.u_lower, m.u_upper)
        u_s = self.tracker.step(z, u_n)
        u = np.clip(u_n + u_s, m.u_lower, m.u_upper)
        decision.update({"q_ref": q_r, "u_ref": u_r, "e": e, "s": self.tracker.s.copy(),
                         "u_nom": u_n, "u_ism": u_s})
        mode = Mode.FALLBACK if fallback else Mode.NMPC
        return StepResult(u=u, mode=mode, stats=stats, decision=decision, fallback=fallback)


def controllers(cfg: DefoortConfig, model: Unicycle, scene: Scene, *,
                executor: Executor | None = None,
                fail_at_steps: frozenset[int] = frozenset()) -> dict[str, DefoortController]:
    """One controller per robot sharing one `Coordinator`."""
    co = Coordinator(cfg, model, scene, executor, fail_at_steps)
    return {r: DefoortController(r, co) for r in scene.robots}

