"""The one closed loop: every controller family, N robots, one `Recorder`.

`run` drives a `Prepared` experiment through its `Family` hooks (`oatrace.sim.family`):
per step i at t = i dt, for every robot: state, controller step, the family's messages,
the plant's successor. Controllers know nothing of recordings; the family's hooks turn
their typed results into trace messages. Time is simulated (integer ns); randomness comes
from one seeded numpy Generator, so the same config and seed give the same data.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from oatrace.core import Executor, FloatArray, OatraceError, StepResult, to_ns
from oatrace.sim.experiment import ExperimentConfig
from oatrace.sim.family import Family, Prepared, Progress, RobotStep
from oatrace.trace import (
    CertificateData,
    ControllerStep,
    EllipsoidSet,
    Event,
    Input,
    LinearDynamics,
    Message,
    ModelInfo,
    Recorder,
    RunMeta,
    SetMessage,
    SetTheoreticParams,
    State,
)

if TYPE_CHECKING:
    from oatrace.controllers.settheoretic import DesignedSet
    from oatrace.models import LinearModel

ROBOT = "robot0"
"""The robot id of a single-robot experiment (the specs' default ``robots``)."""


@dataclass(frozen=True)
class RunSummary:
    """What a run did, for the CLI's one-line report.

    reached_terminal_at [s]: when the last robot arrived (terminal set, converged), None
    when one never did; fallbacks: over all robots.
    """

    steps: int
    final_t: float
    reached_terminal_at: float | None
    fallbacks: int
    n_sets: int
    design_time_s: float


def ball_disturbance(rng: np.random.Generator, n: int, radius: float) -> FloatArray:
    """w uniform in {||w||_2 <= radius} of R^n."""
    if radius == 0.0:
        return np.zeros(n)
    d = rng.standard_normal(n)
    d /= np.linalg.norm(d)
    return d * radius * rng.random() ** (1.0 / n)


GRID_PER_STEP = ("state", "input", "step")
"""Per-robot topics (``/robot/<id>/state`` ...) that every step of the grid must carry."""


def run_meta(
    cfg: ExperimentConfig[Any],
    seed: int,
    *,
    dt: float,
    robots: tuple[str, ...] = (ROBOT,),
    per_step: tuple[str, ...] = GRID_PER_STEP,
    extra: Mapping[str, str] | None = None,
) -> RunMeta:
    """Run metadata with the declared sample grid (checked by ``completeness``).

    The grid: step i = 0, 1, ... at t = i * dt [s] (``grid.dt_ns``), for every robot of
    ``grid.robots`` one message on each topic kind of ``grid.per_step`` (state on
    ``/robot/<id>/state``, input, controller ``step``); after the last step N - 1 the
    successor state at t = N dt and the ``end`` event, whose time closes the grid.
    extra: the family's own metadata (its ``meta_extra(prep)`` hook, when it has one).
    """
    return RunMeta(
        experiment=cfg.name,
        seed=seed,
        config_toml=cfg.source,
        config_hash=cfg.config_hash,
        description=cfg.description,
        extra={
            "controller": cfg.controller,
            "grid.dt_ns": str(to_ns(dt)),
            "grid.first_step": "0",
            "grid.robots": ",".join(robots),
            "grid.per_step": ",".join(per_step),
            **(extra or {}),
        },
    )


def family(name: str) -> Family[Any, Any, Any]:
    """The family of a controller name (`oatrace.sim.registry.FAMILIES`)."""
    from oatrace.sim.registry import FAMILIES

    return FAMILIES[name]


def prepare(
    cfg: ExperimentConfig[Any],
    *,
    progress: Progress | None = None,
    executor: Executor | None = None,
) -> Prepared[Any, Any, Any]:
    """Run the controller's offline design (no output is written).

    executor: runs the design's independent jobs (`oatrace.sim.parallel`); None: the
    family's default (e.g. ``[families] workers`` of the switching family).
    """
    fam = family(cfg.controller)
    return Prepared(cfg=cfg, design=fam.prepare(cfg, progress=progress, executor=executor),
                    family=fam)


def prepare_from_recorded(
    cfg: ExperimentConfig[Any],
    sets: Mapping[str, Sequence[SetMessage]],
    models: Mapping[str, ModelInfo],
) -> Prepared[Any, Any, Any]:
    """The `Prepared` of a recorded run: its offline design rebuilt from the recorded sets
    (family name -> its sets, as `Recording.sets`).

    No design is recomputed: ``oatrace reproduce`` re-runs the online loop against exactly
    the design stored in the recording, which gives the same data on any machine where the
    online arithmetic does (it is tiny: closed-form steps, or one NLP per step).
    """
    fam = family(cfg.controller)
    return Prepared(cfg=cfg, design=fam.from_recorded(cfg, sets, models), family=fam)


def designed_sets(msgs: Sequence[SetMessage]) -> tuple[DesignedSet, ...]:
    """Recorded `EllipsoidSet` messages (sorted by index) as the controllers' `DesignedSet`.

    Raises OatraceError for a set of another kind: a set-theoretic design is made of
    ellipsoids.
    """
    from oatrace.controllers.settheoretic import DesignedSet, SetCertificate

    ells: list[EllipsoidSet] = []
    for s in msgs:
        if not isinstance(s, EllipsoidSet):
            raise OatraceError(
                f"recorded set {s.family}[{s.index}] is a {type(s).__name__}: a set-theoretic "
                "design is made of ellipsoids (EllipsoidSet)"
            )
        ells.append(s)
    return tuple(
        DesignedSet(
            s.family, s.index, s.scenario, np.asarray(s.center), np.asarray(s.P),
            np.asarray(s.u_eq), s.local_gain, None if s.K is None else np.asarray(s.K),
            np.asarray(s.W),
            tuple(SetCertificate(c.kind, dict(c.data), c.tolerance) for c in s.certificates),
            np.asarray(s.halfspaces), tuple(s.halfspace_labels),
        )  # fmt: skip
        for s in sorted(ells, key=lambda s: s.index)
    )


def run_experiment(
    cfg: ExperimentConfig[Any],
    recorder: Recorder,
    *,
    seed: int | None = None,
    progress: Progress | None = None,
    fail_at_steps: frozenset[int] = frozenset(),
) -> RunSummary:
    """Design the controller, run the closed loop and write every message to ``recorder``."""
    return run(
        prepare(cfg, progress=progress),
        recorder,
        seed=seed,
        progress=progress,
        fail_at_steps=fail_at_steps,
    )


def run(
    prep: Prepared[Any, Any, Any],
    recorder: Recorder,
    *,
    seed: int | None = None,
    progress: Progress | None = None,
    fail_at_steps: frozenset[int] = frozenset(),
) -> RunSummary:
    """Run the closed loop of a prepared experiment, writing every message to ``recorder``.

    Every robot of ``prep.cfg.spec.robots`` steps at t = i dt [s], i = 0 .. N - 1 with
    N = round(duration_s / dt); the run stops earlier once every robot has arrived (the
    family's ``arrived`` event) and hold_s [s] has passed since the last one did (hold_s 0:
    run to duration_s). ``seed`` (default: the config's) seeds the controllers' ``reset``
    and the one disturbance generator. The recorder is opened here and closed by the caller
    (use it as a context manager). ``fail_at_steps`` forces solver failures at those steps
    (fault tests).
    """
    cfg, fam = prep.cfg, prep.family
    seed = cfg.seed if seed is None else seed
    robots = tuple(cfg.spec.robots)
    plants = {r: fam.plant(prep, r) for r in robots}
    dt = plants[robots[0]].dt
    meta_extra = getattr(fam, "meta_extra", None)  # optional hook: the family's metadata
    recorder.open(run_meta(cfg, seed, dt=dt, robots=robots,
                           per_step=(*GRID_PER_STEP, *fam.per_step),
                           extra=meta_extra(prep) if meta_extra is not None else None))
    for msg in fam.params(prep, robots):
        recorder.write(msg)
    ctrls = fam.controllers(prep, robots, fail_at_steps=fail_at_steps)
    z: dict[str, FloatArray] = {}
    for r in robots:
        ctrls[r].reset(plants[r].z0, seed=seed)
        z[r] = np.array(plants[r].z0, dtype=float)
    schedule = fam.schedule(prep)
    rng = np.random.default_rng(seed)
    n_steps = int(round(cfg.sim.duration_s / dt))
    hold = int(round(cfg.sim.hold_s / dt))
    reached: dict[str, int | None] = dict.fromkeys(robots)
    fallbacks = 0
    i = 0
    for i in range(n_steps):
        t = i * dt
        t_ns = to_ns(t)
        for msg in schedule.advance(t, z):
            recorder.write(msg)
        results: dict[str, StepResult] = {}
        for r in robots:
            recorder.write(State(t_ns=t_ns, robot=r, z=z[r].copy()))
            res = ctrls[r].step(t, z[r], schedule.scenario)
            out = fam.step_messages(prep, RobotStep(
                robot=r, i=i, t=t, t_ns=t_ns, z=z[r], scenario=schedule.scenario,
                pending=schedule.pending, result=res, controller=ctrls[r],
            ))  # fmt: skip
            for msg in out.messages:
                recorder.write(msg)
            fallbacks += res.fallback
            if reached[r] is None and out.arrived is not None:
                reached[r] = i
                recorder.write(out.arrived)
            results[r] = res
        if progress is not None:
            progress(i + 1, n_steps, "run")
        for r in robots:
            z[r] = plants[r].step(z[r], results[r].u, rng)
        last = _all_arrived(reached)
        if last is not None and hold > 0 and i - last >= hold:
            break
    t_end = (i + 1) * dt
    for r in robots:
        for msg in fam.end_messages(prep, r, to_ns(t_end), z[r]):
            recorder.write(msg)
    recorder.write(Event(t_ns=to_ns(t_end), level="info", kind="end",
                         text=f"end of run after {i + 1} steps{fam.end_note(prep, z)}"))
    last = _all_arrived(reached)
    n_sets, design_time_s = fam.design_summary(prep)
    return RunSummary(
        steps=i + 1,
        final_t=t_end,
        reached_terminal_at=None if last is None else last * dt,
        fallbacks=fallbacks,
        n_sets=n_sets,
        design_time_s=design_time_s,
    )


def _all_arrived(reached: Mapping[str, int | None]) -> int | None:
    """The step at which the last robot arrived, None while one has not."""
    steps = list(reached.values())
    return None if any(s is None for s in steps) else max(s for s in steps if s is not None)


# Message builders shared by the families (the hooks differ; the messages do not).


def linear_model_info(model: LinearModel, params: SetTheoreticParams,
                      radius: float | None = None) -> ModelInfo:
    """ModelInfo of a `LinearModel`: its A, B, G_w, w_bound become ``params.dynamics``;
    params: the controller's `SetTheoreticParams`; radius [m]: the robot's clearance."""
    dynamics = LinearDynamics(A=model.A, B=model.B, G_w=model.G_w, w_bound=model.w_bound)
    return ModelInfo(
        robot=ROBOT, name=model.name, state_names=model.state_names,
        input_names=model.input_names, dt=model.dt, u_lower=model.u_lower,
        u_upper=model.u_upper, state_H=model.state_H, state_g=model.state_g,
        position_index=model.position_index, radius=radius,
        params=dataclasses.replace(params, dynamics=dynamics),
    )  # fmt: skip


def set_message(s: DesignedSet) -> EllipsoidSet:
    """A designed set (controllers' `DesignedSet`) as its trace message."""
    return EllipsoidSet(
        family=s.family, index=s.index, scenario=s.scenario, center=s.center, P=s.P,
        u_eq=s.u_eq, local_gain=s.local_gain, K=s.K, W=s.W,
        certificates=tuple(
            CertificateData(kind=c.kind, data=dict(c.data), tolerance=c.tolerance)
            for c in s.certificates
        ),
        halfspaces=s.halfspaces, halfspace_labels=tuple(s.halfspace_labels),
    )  # fmt: skip


def step_messages(
    t_ns: int, res: StepResult, robot: str, u_lower: FloatArray, u_upper: FloatArray,
    scenario: int,
) -> list[Message]:
    """ControllerStep + Input of one robot's step, and a solver_failure Event after a fallback.

    u_lower, u_upper: the input box (m,) recorded with the input.
    """
    mem = res.membership
    out: list[Message] = [
        ControllerStep(
            t_ns=t_ns, robot=robot, mode=res.mode, family=mem.family if mem else "",
            k=mem.k if mem else -1, target_family=mem.target_family if mem else "",
            target_k=mem.target_k if mem else -1, stats=res.stats, decision=res.decision,
            fallback=res.fallback, scenario=scenario,
        ),
        Input(t_ns=t_ns, robot=robot, u=res.u, lower=u_lower, upper=u_upper),
    ]  # fmt: skip
    if res.fallback:
        out.append(Event(
            t_ns=t_ns, level="error", kind="solver_failure",
            text=f"{res.stats.solver} returned {res.stats.status.value}; fallback law applied",
        ))  # fmt: skip
    return out
