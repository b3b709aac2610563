"""Family ``defoort``: decentralized robust RHC of N unicycles (seed 002, SPEC 4.3) and its
centralized reference (``controller.scheme``).

Tables: ``[model]`` (dt, v_max, w_max), ``[world]`` (display box, robot radius, disc
obstacles), ``[[robots]]`` (id, start (x, y, theta), goal (x, y)), ``[graph]`` (edges as
pairs of robot ids), ``[controller]`` (`DefoortConfig`), ``[perturbation]`` (the input
perturbation |dv| <= dv_max, |dw| <= dw_max, uniform, redrawn every period_s; sim.disturbance
= "none" switches it off).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from oatrace.core import ConfigError, Executor, FloatArray
from oatrace.models import Unicycle
from oatrace.sim.experiment import ExperimentConfig, check_keys, check_tables, positive, table, vec
from oatrace.sim.family import FixedScenario, Prepared, Progress, RobotStep, StepOutput
from oatrace.sim.loop import step_messages
from oatrace.trace import Disc, Event, Message, ModelInfo, Prediction, SetMessage, State, World
from oatrace.trace._params import DefoortParams

if TYPE_CHECKING:
    from oatrace.controllers.defoort import DefoortConfig, DefoortController, Scene

TABLES = ("model", "world", "robots", "graph", "controller", "perturbation")
WORLD_KEYS = ("env_lo", "env_hi", "robot_radius", "obstacles")
DISC_KEYS = ("name", "center", "radius")
ROBOT_KEYS = ("id", "start", "goal")


@dataclass(frozen=True)
class DefoortModelConfig:
    """Kinematic unicycle (SPEC 4.3)."""

    dt: float = 0.1
    """Sample time of the tracking law and the simulation [s]."""
    v_max: float = 0.5
    """|v| <= v_max [m/s]."""
    w_max: float = 1.5
    """|w| <= w_max [rad/s]."""


@dataclass(frozen=True)
class PerturbationConfig:
    """Input perturbation (dv, dw), uniform in the box, held over period_s."""

    dv_max: float = 0.0
    """|dv| <= dv_max [m/s] (must be < controller.eps_v)."""
    dw_max: float = 0.0
    """|dw| <= dw_max [rad/s] (must be < controller.eps_w)."""
    period_s: float = 1.0
    """A new draw every period_s [s] (a multiple of model.dt)."""
    settle_s: float = 2.0
    """Transient [s] after which the tracking tube rho is promised (checked)."""


@dataclass(frozen=True)
class DefoortSpec:
    model: DefoortModelConfig
    perturbation: PerturbationConfig
    controller_params: dict[str, Any]
    robots: tuple[str, ...]
    starts: FloatArray
    goals: FloatArray
    obstacles: FloatArray
    obstacle_names: tuple[str, ...]
    radius: float
    edges: tuple[tuple[int, int], ...]
    env_lo: FloatArray
    env_hi: FloatArray
    perturbed: bool = True


def parse(raw: dict[str, Any], origin: str) -> DefoortSpec:
    del origin
    from oatrace.controllers.defoort import DefoortConfig

    check_tables(raw, TABLES)
    model = table(DefoortModelConfig, "[model]", raw.get("model", {}))
    for f in ("dt", "v_max", "w_max"):
        positive(f"model.{f}", getattr(model, f))
    ctrl = check_keys("[controller]", raw.get("controller", {}),
                      [f for f in DefoortConfig.__dataclass_fields__])
    cfg = DefoortConfig.from_dict(ctrl)
    pert = table(PerturbationConfig, "[perturbation]", raw.get("perturbation", {}))
    positive("perturbation.dv_max", pert.dv_max, allow_zero=True)
    positive("perturbation.dw_max", pert.dw_max, allow_zero=True)
    positive("perturbation.period_s", pert.period_s)
    positive("perturbation.settle_s", pert.settle_s, allow_zero=True)
    if not (pert.dv_max < cfg.eps_v or pert.dv_max == cfg.eps_v == 0):
        raise ConfigError(f"perturbation.dv_max {pert.dv_max} must be < controller.eps_v "
                          f"{cfg.eps_v} (the ISM term needs the margin)")
    if not (pert.dw_max < cfg.eps_w or pert.dw_max == cfg.eps_w == 0):
        raise ConfigError(f"perturbation.dw_max {pert.dw_max} must be < controller.eps_w "
                          f"{cfg.eps_w}")
    if cfg.eps_v >= model.v_max or cfg.eps_w >= model.w_max:
        raise ConfigError("controller.eps_v / eps_w must be below model.v_max / w_max")
    for name, period in (("perturbation.period_s", pert.period_s),
                         ("controller.update_s", cfg.update_s), ("controller.h", cfg.h)):
        r = period / model.dt
        if abs(r - round(r)) > 1e-9:
            raise ConfigError(f"{name} = {period:g} must be a multiple of model.dt = "
                              f"{model.dt:g}")
    w = check_keys("[world]", raw.get("world", {}), WORLD_KEYS)
    lo, hi = vec("world.env_lo", w.get("env_lo"), 2), vec("world.env_hi", w.get("env_hi"), 2)
    if np.any(lo >= hi):
        raise ConfigError("world.env_lo must be below world.env_hi")
    radius = positive("world.robot_radius", w.get("robot_radius", 0.1), allow_zero=True)
    obs, names = [], []
    if not isinstance(w.get("obstacles", []), list):
        raise ConfigError("world.obstacles must be an array of tables [[world.obstacles]]")
    for i, o in enumerate(w.get("obstacles", [])):
        check_keys(f"[world.obstacles[{i}]]", o, DISC_KEYS)
        c = vec(f"world.obstacles[{i}].center", o.get("center"), 2)
        obs.append([c[0], c[1], positive(f"world.obstacles[{i}].radius", o.get("radius"))])
        names.append(str(o.get("name", f"O{i + 1}")))
    rlist = raw.get("robots")
    if not isinstance(rlist, list) or not rlist:
        raise ConfigError("missing [[robots]]: one table per robot with id, start, goal")
    ids, starts, goals = [], [], []
    for i, r in enumerate(rlist):
        check_keys(f"[robots[{i}]]", r, ROBOT_KEYS)
        rid = r.get("id")
        if not isinstance(rid, str) or not rid or "/" in rid:
            raise ConfigError(f"robots[{i}].id must be a non-empty string without '/'")
        if rid in ids:
            raise ConfigError(f"robots[{i}].id {rid!r} is used twice")
        ids.append(rid)
        starts.append(vec(f"robots[{i}].start", r.get("start"), 3))
        goals.append(vec(f"robots[{i}].goal", r.get("goal"), 2))
    g = check_keys("[graph]", raw.get("graph", {}), ("edges",))
    edges = []
    for j, e in enumerate(g.get("edges", [])):
        if not (isinstance(e, list) and len(e) == 2 and all(x in ids for x in e)
                and e[0] != e[1]):
            raise ConfigError(f"graph.edges[{j}] must be a pair of two different robot ids "
                              f"of [[robots]] ({', '.join(ids)}), got {e!r}")
        a, b = sorted((ids.index(e[0]), ids.index(e[1])))
        edges.append((a, b))
    S, G = np.array(starts), np.array(goals)
    O = np.array(obs, float).reshape(-1, 3)
    from oatrace.controllers.defoort import margins

    lim = margins(cfg, Unicycle(model.dt, model.v_max, model.w_max), _scene(ids, S, G, O,
                                                                              radius, edges))
    for n, rid in enumerate(ids):
        for what, p in (("start", S[n, :2]), ("goal", G[n])):
            for m, o in enumerate(O):
                if math.hypot(*(p - o[:2])) < lim.obstacles[m, 2]:
                    raise ConfigError(f"robot {rid!r}: {what} {p.tolist()} is within the "
                                      f"clearance {lim.obstacles[m, 2]:.3g} m of obstacle "
                                      f"{names[m]!r}")
        for q in range(n + 1, len(ids)):
            d = float(np.hypot(*(S[n, :2] - S[q, :2])))
            if d < lim.D_coll:
                raise ConfigError(f"robots {rid!r} and {ids[q]!r} start {d:.3g} m apart, "
                                  f"below the planning distance {lim.D_coll:.3g} m")
            if (n, q) in edges and d > lim.D_com:
                raise ConfigError(f"robots {rid!r} and {ids[q]!r} start {d:.3g} m apart, "
                                  f"beyond the planning link distance {lim.D_com:.3g} m")
    sim = raw.get("sim", {})
    return DefoortSpec(
        model=model, perturbation=pert, controller_params=dict(ctrl), robots=tuple(ids),
        starts=S, goals=G, obstacles=O, obstacle_names=tuple(names), radius=radius,
        edges=tuple(edges), env_lo=lo, env_hi=hi,
        perturbed=sim.get("disturbance", "uniform_ball") != "none",
    )  # fmt: skip


def _scene(ids: Sequence[str], S: FloatArray, G: FloatArray, O: FloatArray, radius: float,
           edges: Sequence[tuple[int, int]]) -> Scene:
    from oatrace.controllers.defoort import Scene

    return Scene(tuple(ids), S, G, O, radius, tuple(edges))


def _cfg(spec: DefoortSpec) -> DefoortConfig:
    from oatrace.controllers.defoort import DefoortConfig

    return DefoortConfig.from_dict(spec.controller_params)


def _model(spec: DefoortSpec) -> Unicycle:
    m, p = spec.model, spec.perturbation
    return Unicycle(m.dt, m.v_max, m.w_max, p.dv_max if spec.perturbed else 0.0,
                    p.dw_max if spec.perturbed else 0.0)


@dataclass
class PerturbedUnicycle:
    """The unicycle under (dv, dw) uniform in the box, redrawn every ``hold`` steps."""

    model: Unicycle
    z0: FloatArray
    hold: int
    _i: int = 0
    _d: FloatArray = field(default_factory=lambda: np.zeros(2))

    @property
    def dt(self) -> float:
        return self.model.dt

    def step(self, z: FloatArray, u: FloatArray, rng: np.random.Generator) -> FloatArray:
        if self._i % self.hold == 0:
            b = np.array([self.model.eps_v, self.model.eps_w])
            self._d = rng.uniform(-b, b) if np.any(b > 0) else np.zeros(2)
        self._i += 1
        return self.model.step(z, u, self._d)


DefoortPrepared = Prepared[DefoortSpec, None, "DefoortController"]


def params_for(spec: DefoortSpec, robot: str) -> ModelInfo:
    """The robot's ModelInfo with its `DefoortParams`."""
    from oatrace.controllers.defoort.spline import clamped_knots

    cfg, m = _cfg(spec), _model(spec)
    p = DefoortParams(
        scheme=cfg.scheme, robots=spec.robots, goals=spec.goals,
        edges=np.array(spec.edges, dtype=np.int64).reshape(-1, 2), v_max=m.v_max,
        w_max=m.w_max, eps_v=cfg.eps_v, eps_w=cfg.eps_w, perturb_v=m.eps_v,
        perturb_w=m.eps_w, d_safe=cfg.d_safe, d_com=cfg.d_com, rho=cfg.rho, delta=cfg.delta,
        horizon_s=cfg.horizon_s, update_s=cfg.update_s, n_samples=cfg.n_samples,
        knots=clamped_knots(cfg.n_ctrl, cfg.horizon_s), solver_margin=cfg.solver_margin,
        goal_tol=cfg.goal_tol, settle_s=spec.perturbation.settle_s,
    )  # fmt: skip
    return ModelInfo(robot=robot, name=m.name, state_names=m.state_names,
                     input_names=m.input_names, dt=m.dt, u_lower=m.u_lower, u_upper=m.u_upper,
                     state_H=np.zeros((0, 3)), state_g=np.zeros(0),
                     position_index=m.position_index, radius=spec.radius, params=p)


@dataclass(frozen=True)
class DefoortFamily:
    """Hooks of ``defoort``: no offline design; the plans are updated online every T_u."""

    name: str = "defoort"
    per_step: tuple[str, ...] = ()
    workers: int = 1
    """Executor of the local problems of one update (1: serial)."""

    def parse(self, raw: dict[str, Any], origin: str) -> DefoortSpec:
        return parse(raw, origin)

    def prepare(self, cfg: ExperimentConfig[DefoortSpec], *, progress: Progress | None,
                executor: Executor | None) -> None:
        del cfg, progress, executor

    def from_recorded(self, cfg: ExperimentConfig[DefoortSpec],
                      sets: Mapping[str, Sequence[SetMessage]],
                      models: Mapping[str, ModelInfo]) -> None:
        del cfg, sets, models

    def controllers(self, prep: DefoortPrepared, robots: Sequence[str], *,
                    fail_at_steps: frozenset[int]) -> dict[str, DefoortController]:
        from oatrace.controllers.defoort import controllers
        from oatrace.sim.parallel import executor_for

        spec = prep.cfg.spec
        scene = _scene(spec.robots, spec.starts, spec.goals, spec.obstacles, spec.radius,
                       spec.edges)
        ctrls = controllers(_cfg(spec), _model(spec), scene,
                            executor=executor_for(self.workers), fail_at_steps=fail_at_steps)
        return {r: ctrls[r] for r in robots}

    def plant(self, prep: DefoortPrepared, robot: str) -> PerturbedUnicycle:
        spec = prep.cfg.spec
        hold = max(1, int(round(spec.perturbation.period_s / spec.model.dt)))
        return PerturbedUnicycle(_model(spec), spec.starts[spec.robots.index(robot)].copy(),
                                 hold)

    def params(self, prep: DefoortPrepared, robots: Sequence[str]) -> list[Message]:
        spec = prep.cfg.spec
        return [
            *(params_for(spec, r) for r in robots),
            World(lower=spec.env_lo, upper=spec.env_hi, obstacles=(), scenarios=(0,),
                  robot_radius=spec.radius, start=spec.starts[0], goal=spec.goals[0],
                  discs=tuple(Disc(scenario=0, name=n, center=o[:2], radius=float(o[2]),
                                   safety_radius=float(o[2]) + spec.radius)
                              for n, o in zip(spec.obstacle_names, spec.obstacles,
                                              strict=True))),
        ]  # fmt: skip

    def schedule(self, prep: DefoortPrepared) -> FixedScenario:
        del prep
        return FixedScenario(0)

    def step_messages(self, prep: DefoortPrepared,
                      step: RobotStep[DefoortController]) -> StepOutput:
        """ControllerStep (tracking errors, ISM surface, reference; at an update the plan's
        control points and conflict sets), Input, and at an update the announced plan as a
        Prediction; arrived: ||p - p_fin|| <= goal_tol."""
        spec = prep.cfg.spec
        ctrl, res = step.controller, step.result
        m = _model(spec)
        msgs = step_messages(step.t_ns, res, step.robot, m.u_lower, m.u_upper, step.scenario)
        if ctrl.last_update is not None:
            states, inputs = ctrl.coordinator.prediction(step.robot, step.t,
                                                         float(res.decision["q_ref"][2]))
            msgs.append(Prediction(t_ns=step.t_ns, robot=step.robot, states=states,
                                   inputs=inputs))
        n = spec.robots.index(step.robot)
        err = float(np.hypot(*(step.z[:2] - spec.goals[n])))
        tol = _cfg(spec).goal_tol
        arrived = None
        if err <= tol:
            arrived = Event(t_ns=step.t_ns, level="info", kind="arrived",
                            text=f"{step.robot} within {err:.3g} m of its target at "
                                 f"t={step.t:g} s")
        return StepOutput(tuple(msgs), arrived)

    def end_messages(self, prep: DefoortPrepared, robot: str, t_ns: int,
                     z: FloatArray) -> list[Message]:
        del prep
        return [State(t_ns=t_ns, robot=robot, z=z.copy())]

    def end_note(self, prep: DefoortPrepared, finals: Mapping[str, FloatArray]) -> str:
        spec = prep.cfg.spec
        d = [float(np.hypot(*(finals[r][:2] - spec.goals[spec.robots.index(r)])))
             for r in finals]
        return f"; largest distance to a target {max(d):.3g} m"

    def design_summary(self, prep: DefoortPrepared) -> tuple[int, float]:
        del prep
        return 0, 0.0


DEFOORT = DefoortFamily()
"""The ``defoort`` family."""
