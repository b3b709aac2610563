"""Family ``vpc``: the visual predictive controller of seed 001 (`VpcFamily`).

Tables: ``[model]`` (pan-camera robot), ``[world]`` (landmark, start, goal camera pose, disc
obstacles, display box), ``[controller]`` (`VpcConfig`), ``[check]`` (convergence bound and
stuck detector of the checker, recorded in the model's ``extra``), ``[sim]`` (duration,
hold after convergence; no disturbance).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from oatrace.core import ConfigError, Executor, FloatArray
from oatrace.models import PanCameraRobot, pan_camera_robot
from oatrace.sim.experiment import (
    ExperimentConfig,
    check_keys,
    check_tables,
    positive,
    table,
    vec,
)
from oatrace.sim.family import FixedScenario, Prepared, Progress, RobotStep, StepOutput
from oatrace.sim.loop import ROBOT
from oatrace.trace import (
    ControllerStep,
    Disc,
    Event,
    Features,
    Input,
    Message,
    ModelInfo,
    Prediction,
    SetMessage,
    State,
    World,
)

if TYPE_CHECKING:
    from oatrace.controllers.vpc import VpcController

TABLES = ("model", "world", "controller", "check")
"""Top-level tables read by the VPC family (besides ``[experiment]`` and ``[sim]``)."""
WORLD_KEYS = ("landmark", "start", "goal_camera", "obstacles", "env_lo", "env_hi")
DISC_KEYS = ("name", "center", "radius")


@dataclass(frozen=True)
class VpcModelConfig:
    """Differential robot + pan platform + pinhole camera (seed 001, section II)."""

    kind: str = "pan_camera_robot"
    """Model name; only ``pan_camera_robot``."""
    dt: float = 0.5
    """Sample time T_s [s] (inputs held over it)."""
    delta_rp: float = 0.1
    """Delta_rp: distance robot centre -> pan axis (the optical centre) [m]."""
    focal: float = 1.0
    """Focal length f (1: normalised image coordinates)."""
    camera_height: float = 0.5
    """Height of the optical centre above the floor [m]."""
    v_max: float = 0.4
    """Tight bound 0 <= v <= v_max [m/s]."""
    omega_r_max: float = 0.1
    """Tight bound |omega_r| <= omega_r_max [rad/s]."""
    omega_p_max: float = 0.1
    """Tight bound |omega_p| <= omega_p_max [rad/s]."""


@dataclass(frozen=True)
class DiscConfig:
    """A disc obstacle: centre C_m [m] (the obstacle point of (10)) and radius [m]."""

    name: str
    center: FloatArray
    radius: float


@dataclass(frozen=True)
class VpcWorldConfig:
    """Landmark, start, goal camera pose, obstacles, display box."""

    landmark: FloatArray
    """(N_v, 3) landmark points [m] (x, y, height)."""
    start: FloatArray
    """z(0) = (x, y, theta_r, theta_p)."""
    goal_camera: FloatArray
    """Desired camera pose chi_c* = (x_c, y_c, theta_c); S* is the landmark seen from it."""
    obstacles: tuple[DiscConfig, ...]
    """Disc obstacles (their centres are the points C_m of (10))."""
    env_lo: FloatArray
    """Lower corner of the displayed area [m]."""
    env_hi: FloatArray
    """Upper corner of the displayed area [m]."""


@dataclass(frozen=True)
class VpcCheckConfig:
    """What the checker calls converged and stuck (recorded with the run)."""

    converge_tol: float = 0.005
    """Final feature error ||S - S*|| at most this counts as converged [image units]."""
    stuck_window_s: float = 10.0
    """Window W [s] of the stuck detector."""
    stuck_progress: float = 0.01
    """Stalled: the error fell by less than this fraction over the last window W."""


@dataclass(frozen=True)
class VpcSpec:
    """What the VPC family reads: ``[model]``, ``[world]``, ``[controller]``, ``[check]``."""

    model: VpcModelConfig
    world: VpcWorldConfig
    controller_params: dict[str, Any]
    check: VpcCheckConfig
    robots: tuple[str, ...] = ("robot0",)
    """Robot ids; each starts at ``world.start`` with its own controller."""


def parse(raw: dict[str, Any], origin: str) -> VpcSpec:
    from oatrace.controllers.vpc.config import VpcConfig

    check_tables(raw, TABLES)
    model = table(VpcModelConfig, "[model]", raw.get("model", {}))
    if model.kind != "pan_camera_robot":
        raise ConfigError(f"model.kind {model.kind!r} unknown; known: ('pan_camera_robot',)")
    for f in ("dt", "focal", "v_max", "omega_r_max", "omega_p_max"):
        positive(f"model.{f}", getattr(model, f))
    positive("model.delta_rp", model.delta_rp, allow_zero=True)
    sim = raw.get("sim", {})
    if sim.get("disturbance", "uniform_ball") != "none":
        raise ConfigError("sim.disturbance must be \"none\" for the VPC (no disturbance model)")
    w = raw.get("world")
    if not isinstance(w, dict):
        raise ConfigError("missing [world] table")
    check_keys("[world]", w, WORLD_KEYS)
    lm = np.asarray(w.get("landmark", []), dtype=float)
    if lm.ndim != 2 or lm.shape[1] != 3 or lm.shape[0] < 3 or not np.all(np.isfinite(lm)):
        raise ConfigError("world.landmark must be a list of at least 3 points [x, y, z]")
    start = vec("world.start", w.get("start"), 4)
    goal = vec("world.goal_camera", w.get("goal_camera"), 3)
    lo, hi = vec("world.env_lo", w.get("env_lo"), 2), vec("world.env_hi", w.get("env_hi"), 2)
    if np.any(lo >= hi):
        raise ConfigError("world.env_lo must be below world.env_hi")
    obstacles = []
    if not isinstance(w.get("obstacles", []), list):
        raise ConfigError("world.obstacles must be an array of tables [[world.obstacles]]")
    for i, o in enumerate(w.get("obstacles", [])):
        check_keys(f"[world.obstacles[{i}]]", o, DISC_KEYS)
        if "name" not in o:
            raise ConfigError(f"world.obstacles[{i}] needs a name")
        obstacles.append(DiscConfig(
            name=str(o["name"]),
            center=vec(f"world.obstacles[{i}].center", o.get("center"), 2),
            radius=positive(f"world.obstacles[{i}].radius", o.get("radius", 0.0)),
        ))
    ctrl = check_keys("[controller]", raw.get("controller", {}),
                      [f.name for f in fields(VpcConfig)])
    ccfg = VpcConfig.from_dict(ctrl)
    check = table(VpcCheckConfig, "[check]", raw.get("check", {}))
    for f in ("converge_tol", "stuck_window_s", "stuck_progress"):
        positive(f"check.{f}", getattr(check, f))
    for o in obstacles:
        if ccfg.delta_c < o.radius:
            raise ConfigError(f"controller.delta_c {ccfg.delta_c} is smaller than obstacle "
                              f"{o.name!r}'s radius {o.radius}")
        if np.hypot(*(start[:2] - o.center)) < ccfg.delta_c:
            raise ConfigError(f"world.start {start[:2].tolist()} is inside the safety circle "
                              f"(delta_c = {ccfg.delta_c}) of obstacle {o.name!r}")
    world = VpcWorldConfig(landmark=lm, start=start, goal_camera=goal,
                           obstacles=tuple(obstacles), env_lo=lo, env_hi=hi)
    m = build_model_from(model, world)
    for name, cam in (("start", m.camera(start)), ("goal_camera", goal)):
        _, depth = m.features_at_camera(cam), _depths(m, cam)
        if np.any(depth <= 0.05):
            raise ConfigError(f"world.{name}: the landmark is not in front of the camera "
                              f"(depths {np.round(depth, 3).tolist()})")
    return VpcSpec(model=model, world=world, controller_params=dict(ctrl), check=check)


def _depths(m: PanCameraRobot, cam: FloatArray) -> FloatArray:
    c, s = np.cos(cam[2]), np.sin(cam[2])
    return (m.landmark[:, 0] - cam[0]) * c + (m.landmark[:, 1] - cam[1]) * s


def build_model_from(mc: VpcModelConfig, world: VpcWorldConfig) -> PanCameraRobot:
    return pan_camera_robot(
        dt=mc.dt, delta_rp=mc.delta_rp, focal=mc.focal, camera_height=mc.camera_height,
        landmark=world.landmark, v_max=mc.v_max, omega_r_max=mc.omega_r_max,
        omega_p_max=mc.omega_p_max,
    )


def model_info(model: PanCameraRobot, ccfg: Any, check: VpcCheckConfig,
               desired: FloatArray, goal: FloatArray, obstacles: FloatArray) -> ModelInfo:
    """The model as recorded; every parameter the checker re-derives from is in ``params``."""
    from oatrace.controllers.vpc import slot_bounds
    from oatrace.trace import PanCamera, VpcCheckParams, VpcControllerParams, VpcParams

    lo, hi = slot_bounds(model, ccfg)
    params = VpcParams(
        camera=PanCamera(delta_rp=float(model.delta_rp), focal=float(model.focal),
                         height=float(model.camera_height)),
        landmark=np.asarray(model.landmark, float), goal_camera=np.asarray(goal, float),
        goal_features=np.asarray(desired, float),
        obstacle_points=np.asarray(obstacles, float).reshape(-1, 2),
        controller=VpcControllerParams(
            N_p=ccfg.N_p, N_c=ccfg.N_c, N_r=ccfg.N_r, terminal=ccfg.terminal,
            obstacle=ccfg.obstacle, improve=ccfg.improve, delta_tc=float(ccfg.delta_tc),
            delta_c=float(ccfg.delta_c), relax=float(ccfg.relax), lower=lo, upper=hi,
        ),
        check=VpcCheckParams(converge_tol=float(check.converge_tol),
                             stuck_window_s=float(check.stuck_window_s),
                             stuck_progress=float(check.stuck_progress)),
    )  # fmt: skip
    return ModelInfo(
        robot=ROBOT, name=model.name, state_names=model.state_names,
        input_names=model.input_names, dt=model.dt, u_lower=np.asarray(model.u_lower, float),
        u_upper=np.asarray(model.u_upper, float), state_H=np.zeros((0, 4)),
        state_g=np.zeros(0), position_index=model.position_index, params=params,
    )


def _model(cfg: ExperimentConfig[VpcSpec]) -> tuple[PanCameraRobot, FloatArray]:
    """The robot of ``[model]`` and the desired features S* seen from ``goal_camera``."""
    model = build_model_from(cfg.spec.model, cfg.spec.world)
    return model, model.features_at_camera(np.asarray(cfg.spec.world.goal_camera, float))


def _obstacle_points(cfg: ExperimentConfig[VpcSpec]) -> FloatArray:
    """(N_o, 2) obstacle centres C_m [m]."""
    return np.array([o.center for o in cfg.spec.world.obstacles], float).reshape(-1, 2)


@dataclass(frozen=True)
class CameraRobotPlant:
    """The pan-camera robot, inputs held over T_s; no disturbance."""

    model: PanCameraRobot
    z0: FloatArray

    @property
    def dt(self) -> float:
        return self.model.dt

    def step(self, z: FloatArray, u: FloatArray, rng: np.random.Generator) -> FloatArray:
        del rng
        return self.model.step(z, u)


VpcPrepared = Prepared[VpcSpec, None, "VpcController"]


@dataclass(frozen=True)
class VpcFamily:
    """Hooks of ``vpc``: no offline design (the NLP is solved online), features per step."""

    name: str = "vpc"
    per_step: tuple[str, ...] = ("features",)

    def parse(self, raw: dict[str, Any], origin: str) -> VpcSpec:
        return parse(raw, origin)

    def prepare(self, cfg: ExperimentConfig[VpcSpec], *, progress: Progress | None,
                executor: Executor | None) -> None:
        """Nothing to design offline."""
        del cfg, progress, executor

    def from_recorded(self, cfg: ExperimentConfig[VpcSpec],
                      sets: Mapping[str, Sequence[SetMessage]],
                      models: Mapping[str, ModelInfo]) -> None:
        """No offline design to restore (``oatrace reproduce``)."""
        del cfg, sets, models

    def controllers(self, prep: VpcPrepared, robots: Sequence[str], *,
                    fail_at_steps: frozenset[int]) -> dict[str, VpcController]:
        from oatrace.controllers.vpc import VpcConfig, VpcController

        model, desired = _model(prep.cfg)
        ccfg = VpcConfig.from_dict(prep.cfg.spec.controller_params)
        return {r: VpcController(model, ccfg, _obstacle_points(prep.cfg), desired,
                                 fail_at_steps=fail_at_steps) for r in robots}

    def plant(self, prep: VpcPrepared, robot: str) -> CameraRobotPlant:
        del robot
        model, _ = _model(prep.cfg)
        return CameraRobotPlant(model, np.asarray(prep.cfg.spec.world.start, float))

    def params(self, prep: VpcPrepared, robots: Sequence[str]) -> list[Message]:
        """ModelInfo (`model_info`) per robot and the World with its disc obstacles."""
        from oatrace.controllers.vpc import VpcConfig

        spec = prep.cfg.spec
        w = spec.world
        model, desired = _model(prep.cfg)
        ccfg = VpcConfig.from_dict(spec.controller_params)
        goal = np.asarray(w.goal_camera, float)
        info = model_info(model, ccfg, spec.check, desired, goal, _obstacle_points(prep.cfg))
        return [
            *(replace(info, robot=r) for r in robots),
            World(
                lower=w.env_lo, upper=w.env_hi, obstacles=(), scenarios=(0,), robot_radius=0.0,
                start=w.start, goal=goal,
                discs=tuple(Disc(scenario=0, name=o.name, center=o.center, radius=o.radius,
                                 safety_radius=ccfg.delta_c) for o in w.obstacles),
            ),
        ]

    def schedule(self, prep: VpcPrepared) -> FixedScenario:
        del prep
        return FixedScenario(0)

    def step_messages(self, prep: VpcPrepared, step: RobotStep[VpcController]) -> StepOutput:
        """ControllerStep, Input, the predicted horizon, the image features (+ the solver
        failure); arrived: feature error ||S - S*|| <= check.converge_tol."""
        from oatrace.controllers.vpc import rollout
        from oatrace.controllers.vpc.plan import horizon_inputs

        ctrl, res, z, t_ns, r = step.controller, step.result, step.z, step.t_ns, step.robot
        model, ccfg, desired = ctrl.model, ctrl.cfg, ctrl.desired
        U = res.decision["U"]
        S, depth = model.features(z)
        msgs: list[Message] = [
            ControllerStep(
                t_ns=t_ns, robot=r, mode=res.mode, family="", k=-1, target_family="",
                target_k=-1, stats=res.stats, decision=res.decision, fallback=res.fallback,
                scenario=step.scenario,
            ),
            Input(t_ns=t_ns, robot=r, u=res.u, lower=model.u_lower, upper=model.u_upper),
            Prediction(t_ns=t_ns, robot=r, states=rollout(model, z, U, ccfg.N_p),
                       inputs=horizon_inputs(U, ccfg.N_p)),
            Features(t_ns=t_ns, robot=r, current=S, desired=desired, depth=depth,
                     camera=model.camera(z), predicted=ctrl.predicted_features(z, U)),
        ]
        cause = ctrl.last_cause or f"status {res.stats.status.value}"
        if res.fallback:
            did = "followed the previous plan" if step.i else "stopped (no previous plan)"
            n = ctrl.last_restarts
            tried = f"; {n} cold restarts gave no usable plan either" if n else ""
            msgs.append(Event(
                t_ns=t_ns, level="error", kind="solver_failure",
                text=f"{res.stats.solver} gave no usable plan: {cause}{tried}; fallback: {did}",
            ))
        elif ctrl.last_recovery:
            msgs.append(Event(
                t_ns=t_ns, level="warning", kind="solver_recovered",
                text=f"{res.stats.solver} gave no usable plan: {cause}; applied the "
                     f"{ctrl.last_recovery}, optimal and re-checked",
            ))
        err = float(np.linalg.norm(S - desired))
        tol = prep.cfg.spec.check.converge_tol
        arrived = None
        if err <= tol:
            arrived = Event(t_ns=t_ns, level="info", kind="converged",
                            text=f"feature error {err:.3g} <= {tol:g} at t={step.t:g} s")
        return StepOutput(tuple(msgs), arrived)

    def end_messages(self, prep: VpcPrepared, robot: str, t_ns: int,
                     z: FloatArray) -> list[Message]:
        model, desired = _model(prep.cfg)
        S, depth = model.features(z)
        return [
            State(t_ns=t_ns, robot=robot, z=z.copy()),
            Features(t_ns=t_ns, robot=robot, current=S, desired=desired, depth=depth,
                     camera=model.camera(z), predicted=np.zeros((0, S.size))),
        ]

    def end_note(self, prep: VpcPrepared, finals: Mapping[str, FloatArray]) -> str:
        """``; final feature error e`` (per robot when there are several)."""
        model, desired = _model(prep.cfg)
        err = {r: float(np.linalg.norm(model.features(z)[0] - desired)) for r, z in finals.items()}
        if len(err) == 1:
            return f"; final feature error {next(iter(err.values())):.4g}"
        return "; final feature error " + ", ".join(f"{r} {e:.4g}" for r, e in err.items())

    def design_summary(self, prep: VpcPrepared) -> tuple[int, float]:
        del prep
        return 0, 0.0


VPC = VpcFamily()
"""The ``vpc`` family."""
