"""Family ``li2005``: the mobile modular manipulator of seed 003 (`Li2005Family`).

Tables: ``[model]`` (geometry of platform and arm, `ManipulatorGeometry` fields, the start
configuration, actuator limits, control period and integrator substeps), ``[path]`` (the
desired end-effector path, `SpatialPath`), ``[world]`` (ball obstacles), ``[controller]``
(`Li2005Config`), ``[check]`` (`Li2005CheckParams`), ``[sim]`` (duration; no disturbance).

State z = (zeta, q') = (x_m, y_m, phi_m, phi_r, beta_r, phi_L, phi_R, q_1..q_n, phi_L',
phi_R', q_1'..q_n'); input tau = (tau_L, tau_R, tau_1..tau_n) [N m]. Per step the
controller's named values go in ``ControllerStep.decision``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from oatrace.core import ConfigError, Executor, FloatArray
from oatrace.sim.experiment import ExperimentConfig, check_keys, check_tables, positive, vec
from oatrace.sim.family import FixedScenario, Prepared, Progress, RobotStep, StepOutput
from oatrace.sim.loop import ROBOT
from oatrace.trace import ControllerStep, Input, Message, ModelInfo, SetMessage, State, World

if TYPE_CHECKING:
    from oatrace.controllers.li2005 import Li2005Controller, MobileManipulator, SpatialPath

TABLES = ("model", "path", "world", "controller", "check")
MODEL_KEYS = ("dt", "substeps", "start", "tau_max", "geometry")
PATH_KEYS = ("a", "b", "c", "d")
WORLD_KEYS = ("obstacles",)
BALL_KEYS = ("name", "center", "radius")
CHECK_KEYS = ("track_tol", "settle_s", "sigma_min", "constraint_tol")


@dataclass(frozen=True)
class Li2005Ball:
    name: str
    center: FloatArray
    radius: float


@dataclass(frozen=True)
class Li2005Check:
    """What the checker requires (recorded as `Li2005CheckParams`)."""

    track_tol: float = 0.05
    """Ultimate bound required of ||x - x_d|| over the last settle_s [m]."""
    settle_s: float = 10.0
    """Window at the end of the run over which the ultimate bound is measured [s]."""
    sigma_min: float = 0.02
    """Singularity margin: the smallest singular value of J at least this [m/rad]."""
    constraint_tol: float = 1e-4
    """Nonholonomic residual |A^T (xi(k+1) - xi(k)) / dt| allowed [m/s] (an O(dt^2)
    midpoint rule on the recorded states)."""


@dataclass(frozen=True)
class Li2005Spec:
    geometry: Any  # ManipulatorGeometry (a controllers type: built lazily)
    dt: float
    substeps: int
    start: FloatArray
    tau_max: FloatArray
    path: tuple[FloatArray, FloatArray, FloatArray, FloatArray]
    obstacles: tuple[Li2005Ball, ...]
    controller_params: dict[str, Any]
    check: Li2005Check
    duration_s: float
    robots: tuple[str, ...] = (ROBOT,)


def parse(raw: dict[str, Any], origin: str) -> Li2005Spec:
    from oatrace.controllers.li2005.config import Li2005Config
    from oatrace.controllers.li2005.model import ManipulatorGeometry

    del origin
    check_tables(raw, TABLES)
    model = check_keys("[model]", raw.get("model", {}), MODEL_KEYS)
    gkeys = [f.name for f in fields(ManipulatorGeometry)]
    graw = dict(check_keys("[model.geometry]", model.get("geometry", {}), gkeys))
    for k in ("box_lower", "box_upper", "mount"):
        if k in graw:
            graw[k] = tuple(vec(f"model.geometry.{k}", graw[k], 3).tolist())
    if "dh" in graw:
        dh = np.asarray(graw["dh"], dtype=float)
        if dh.ndim != 2 or dh.shape[1] != 4 or dh.shape[0] < 2 or not np.all(np.isfinite(dh)):
            raise ConfigError("model.geometry.dh must be rows [d, a, alpha, theta_offset]")
        graw["dh"] = tuple(tuple(r) for r in dh.tolist())
    if "link_masses" in graw:
        graw["link_masses"] = tuple(vec("model.geometry.link_masses", graw["link_masses"]))
    try:
        geometry = ManipulatorGeometry(**graw)
    except ValueError as e:
        raise ConfigError(f"[model.geometry]: {e}") from None
    n = geometry.n
    dt = positive("model.dt", model.get("dt", 0.005))
    substeps = model.get("substeps", 2)
    if not isinstance(substeps, int) or isinstance(substeps, bool) or substeps < 1:
        raise ConfigError(f"model.substeps must be an integer >= 1, got {substeps!r}")
    start = vec("model.start", model.get("start"), 7 + n + n + 2)
    tau_max = vec("model.tau_max", model.get("tau_max"), n + 2)
    if np.any(tau_max <= 0):
        raise ConfigError("model.tau_max must be > 0")
    path = check_keys("[path]", raw.get("path", {}), PATH_KEYS)
    a, b, c, d = (vec(f"path.{k}", path.get(k, [0.0, 0.0, 0.0]), 3) for k in PATH_KEYS)
    w = check_keys("[world]", raw.get("world", {}), WORLD_KEYS)
    if not isinstance(w.get("obstacles", []), list):
        raise ConfigError("world.obstacles must be an array of tables [[world.obstacles]]")
    balls = []
    for i, o in enumerate(w.get("obstacles", [])):
        check_keys(f"[world.obstacles[{i}]]", o, BALL_KEYS)
        balls.append(Li2005Ball(name=str(o.get("name", f"ball{i}")),
                                center=vec(f"world.obstacles[{i}].center", o.get("center"), 3),
                                radius=positive(f"world.obstacles[{i}].radius", o.get("radius"))))
    ctrl = check_keys("[controller]", raw.get("controller", {}),
                      [f.name for f in fields(Li2005Config)])
    Li2005Config.from_dict(ctrl)
    craw = check_keys("[check]", raw.get("check", {}), CHECK_KEYS)
    check = Li2005Check(**{k: positive(f"check.{k}", v) for k, v in craw.items()})
    sim = raw.get("sim", {})
    if sim.get("disturbance", "uniform_ball") != "none":
        raise ConfigError('sim.disturbance must be "none" for li2005 (F_ext = 0)')
    duration = positive("sim.duration_s", sim.get("duration_s", 200.0))
    from oatrace.controllers.li2005 import MobileManipulator

    J = MobileManipulator(geometry).jacobian(start[: 7 + n])
    smin = float(np.linalg.svd(J, compute_uv=False).min())
    if smin < 1e-6:
        raise ConfigError(f"model.start is a singular configuration: sigma_min(J) = {smin:.3g} "
                          "(the law (20) needs J full rank)")
    return Li2005Spec(geometry=geometry, dt=dt, substeps=substeps, start=start,
                      tau_max=tau_max, path=(a, b, c, d), obstacles=tuple(balls),
                      controller_params=dict(ctrl), check=check, duration_s=duration)


def robot_of(spec: Li2005Spec) -> MobileManipulator:
    from oatrace.controllers.li2005 import MobileManipulator

    return MobileManipulator(spec.geometry)


def path_of(spec: Li2005Spec) -> SpatialPath:
    from oatrace.controllers.li2005 import SpatialPath

    a, b, c, d = spec.path
    return SpatialPath(a=a, b=b, c=c, d=d, T=spec.duration_s)


def _balls(spec: Li2005Spec) -> tuple[FloatArray, FloatArray]:
    centers = np.array([o.center for o in spec.obstacles], float).reshape(-1, 3)
    return centers, np.array([o.radius for o in spec.obstacles], float)


def state_names(n: int) -> tuple[str, ...]:
    return ("x_m", "y_m", "phi_m", "phi_r", "beta_r", "phi_L", "phi_R",
            *(f"q{i + 1}" for i in range(n)), "dphi_L", "dphi_R",
            *(f"dq{i + 1}" for i in range(n)))


def input_names(n: int) -> tuple[str, ...]:
    return ("tau_L", "tau_R", *(f"tau_{i + 1}" for i in range(n)))


@dataclass
class ManipulatorPlant:
    """The integrated model under tau held over dt, RK4 with ``substeps`` steps; no
    disturbance (F_ext = 0)."""

    robot: MobileManipulator
    z0: FloatArray
    dt: float
    substeps: int

    def step(self, z: FloatArray, u: FloatArray, rng: np.random.Generator) -> FloatArray:
        del rng
        return self.robot.step(z, u, self.dt, self.substeps)


Li2005Prepared = Prepared[Li2005Spec, None, "Li2005Controller"]


def _controller(prep: Li2005Prepared) -> Li2005Controller:
    from oatrace.controllers.li2005 import Li2005Config, Li2005Controller

    spec = prep.cfg.spec
    centers, radii = _balls(spec)
    return Li2005Controller(robot_of(spec), Li2005Config.from_dict(spec.controller_params),
                            path_of(spec), centers, radii, spec.tau_max, spec.dt)


@dataclass(frozen=True)
class Li2005Family:
    """Hooks of ``li2005``: no offline design; one robot; per-step values in the
    controller step's decision."""

    name: str = "li2005"
    per_step: tuple[str, ...] = ()

    def parse(self, raw: dict[str, Any], origin: str) -> Li2005Spec:
        return parse(raw, origin)

    def prepare(self, cfg: ExperimentConfig[Li2005Spec], *, progress: Progress | None,
                executor: Executor | None) -> None:
        """Nothing to design offline."""
        del cfg, progress, executor

    def from_recorded(self, cfg: ExperimentConfig[Li2005Spec],
                      sets: Mapping[str, Sequence[SetMessage]],
                      models: Mapping[str, ModelInfo]) -> None:
        del cfg, sets, models

    def controllers(self, prep: Li2005Prepared, robots: Sequence[str], *,
                    fail_at_steps: frozenset[int]) -> dict[str, Li2005Controller]:
        del fail_at_steps  # no solver to fail
        return {r: _controller(prep) for r in robots}

    def plant(self, prep: Li2005Prepared, robot: str) -> ManipulatorPlant:
        del robot
        spec = prep.cfg.spec
        return ManipulatorPlant(robot_of(spec), spec.start.copy(), spec.dt, spec.substeps)

    def params(self, prep: Li2005Prepared, robots: Sequence[str]) -> list[Message]:
        """ModelInfo with `Li2005Params` per robot, and the World (its box spans the path
        and the obstacles; the balls are in the params: World's discs are planar)."""
        spec = prep.cfg.spec
        ctrl = _controller(prep)
        ctrl.reset(spec.start)
        info = model_info(spec, ctrl)
        centers, _ = _balls(spec)
        x0 = ctrl.path.at(0.0)[0]
        pts = np.vstack([centers, x0[None, :], spec.start[None, :3] * [1, 1, 0]])
        return [
            *(replace(info, robot=r) for r in robots),
            World(lower=pts[:, :2].min(axis=0) - 1.5, upper=pts[:, :2].max(axis=0) + 2.5,
                  obstacles=(), scenarios=(0,), robot_radius=0.0, start=spec.start[:3],
                  goal=ctrl.path.at(spec.duration_s)[0]),
        ]

    def schedule(self, prep: Li2005Prepared) -> FixedScenario:
        del prep
        return FixedScenario(0)

    def step_messages(self, prep: Li2005Prepared,
                      step: RobotStep[Li2005Controller]) -> StepOutput:
        res, t_ns, r = step.result, step.t_ns, step.robot
        tau_max = prep.cfg.spec.tau_max
        return StepOutput((
            ControllerStep(t_ns=t_ns, robot=r, mode=res.mode, family="", k=-1,
                           target_family="", target_k=-1, stats=res.stats,
                           decision=res.decision, fallback=False, scenario=step.scenario),
            Input(t_ns=t_ns, robot=r, u=res.u, lower=-tau_max, upper=tau_max),
        ))

    def end_messages(self, prep: Li2005Prepared, robot: str, t_ns: int,
                     z: FloatArray) -> list[Message]:
        del prep
        return [State(t_ns=t_ns, robot=robot, z=z.copy())]

    def end_note(self, prep: Li2005Prepared, finals: Mapping[str, FloatArray]) -> str:
        spec = prep.cfg.spec
        robot = robot_of(spec)
        x_d = path_of(spec).at(spec.duration_s)[0]
        errs = [float(np.linalg.norm(robot.end_effector(z[:robot.nz]) - x_d))
                for z in finals.values()]
        return f"; final end-effector error {max(errs):.4g} m"

    def design_summary(self, prep: Li2005Prepared) -> tuple[int, float]:
        del prep
        return 0, 0.0


def model_info(spec: Li2005Spec, ctrl: Li2005Controller) -> ModelInfo:
    """The model as recorded; what the checker recomputes from is in ``params``."""
    from oatrace.trace._params import (
        Li2005Ball as BallP,
    )
    from oatrace.trace._params import (
        Li2005CheckParams,
        Li2005ControllerParams,
        Li2005Geometry,
        Li2005Params,
    )

    g, c = spec.geometry, ctrl.cfg
    n = g.n
    params = Li2005Params(
        geometry=Li2005Geometry(
            d_m=g.d_m, r_f=g.r_f, l_r=g.l_r, d_r=g.d_r, r_r=g.r_r,
            box_lower=np.array(g.box_lower, float), box_upper=np.array(g.box_upper, float),
            mount=np.array(g.mount, float), dh=np.array(g.dh, float),
            link_radius=g.link_radius),
        obstacles=tuple(BallP(name=o.name, center=o.center, radius=o.radius)
                        for o in spec.obstacles),
        controller=Li2005ControllerParams(
            K_P=c.K_P, K_I=c.K_I, K=c.K, gamma_mu=c.gamma_mu, gamma_sigma=c.gamma_sigma,
            gamma_w=c.gamma_w, Lambda=c.Lambda, N_r=c.N_r, d_c=c.d_c, k_phi=c.k_phi,
            boundary_layer=c.boundary_layer, weighting=c.weighting,
            posture_gain=c.posture_gain, qsd_max=float(c.qsd_max),
            h_lower=ctrl.h_lo, h_upper=ctrl.h_hi, x_in_lower=ctrl.x_lo,
            x_in_upper=ctrl.x_hi),
        check=Li2005CheckParams(track_tol=spec.check.track_tol,
                                settle_s=spec.check.settle_s, sigma_min=spec.check.sigma_min,
                                constraint_tol=spec.check.constraint_tol),
        candidate_labels=tuple(p.label for p in ctrl.points),
        tau_max=np.asarray(spec.tau_max, float),
    )  # fmt: skip
    return ModelInfo(
        robot=ROBOT, name="mobile_modular_manipulator", state_names=state_names(n),
        input_names=input_names(n), dt=spec.dt, u_lower=-spec.tau_max, u_upper=spec.tau_max,
        state_H=np.zeros((0, 7 + n + n + 2)), state_g=np.zeros(0), position_index=(0, 1),
        params=params,
    )


LI2005 = Li2005Family()
"""The ``li2005`` family."""

__all__ = ["LI2005", "Li2005Family", "Li2005Spec", "parse"]


