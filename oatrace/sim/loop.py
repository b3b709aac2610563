"""The closed loop, generic part: dispatch to the controller's sim plugin, shared helpers.

Controllers know nothing of recordings; the plugin (e.g. `oatrace.sim._lti`) turns their
typed results into trace messages for a Recorder. Time is simulated (integer ns); randomness comes
from one seeded numpy Generator, so the same config and seed give the same data.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from oatrace.core import FloatArray, StepResult, to_ns
from oatrace.sim.experiment import ExperimentConfig, plugin
from oatrace.trace import (
    CertificateData,
    ControllerStep,
    EllipsoidSet,
    Event,
    Input,
    Message,
    ModelInfo,
    Recorder,
    RunMeta,
    State,
)

ROBOT = "robot0"

Progress = Callable[[int, int, str], None]
"""progress(done, total, text): called during design and during the run."""


@dataclass(frozen=True)
class RunSummary:
    """What a run did, for the CLI's one-line report."""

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
    cfg: ExperimentConfig,
    seed: int,
    *,
    dt: float,
    robots: tuple[str, ...] = (ROBOT,),
    per_step: tuple[str, ...] = GRID_PER_STEP,
) -> RunMeta:
    """Run metadata with the declared sample grid (checked by ``completeness``).

    The grid: step i = 0, 1, ... at t = i * dt [s] (``grid.dt_ns``), for every robot of
    ``grid.robots`` one message on each topic kind of ``grid.per_step`` (state on
    ``/robot/<id>/state``, input, controller ``step``); after the last step N - 1 the
    successor state at t = N dt and the ``end`` event, whose time closes the grid.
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
        },
    )


@dataclass(frozen=True)
class Prepared:
    """An experiment with its offline design done: reusable for many seeds (sweeps).

    model: the robot model; ccfg: the controller's config; design: its offline
    artefact (e.g. the ellipsoid families); scenario: the scenario in force at t = 0.
    """

    cfg: ExperimentConfig
    model: Any
    ccfg: Any
    design: Any
    scenario: int


def prepare(cfg: ExperimentConfig, *, progress: Progress | None = None) -> Prepared:
    """Build the model and run the controller's offline design (no output is written)."""
    return plugin(cfg.controller).prepare(cfg, progress=progress)


def prepare_from_recorded(
    cfg: ExperimentConfig, sets: dict[str, list[EllipsoidSet]], models: dict[str, ModelInfo]
) -> Prepared:
    """The `Prepared` of a recorded run: its offline design rebuilt from the recorded sets.

    No design is recomputed: ``oatrace reproduce`` re-runs the online loop against exactly
    the design stored in the recording, which gives the same data on any machine where the
    online arithmetic does (it is tiny: closed-form steps, or one NLP per step).
    """
    return plugin(cfg.controller).from_recorded(cfg, sets, models)


def designed_sets(msgs: list[EllipsoidSet]) -> tuple[Any, ...]:
    """Recorded `EllipsoidSet` messages (sorted by index) as the controllers' `DesignedSet`."""
    from oatrace.controllers.settheoretic import DesignedSet, SetCertificate

    return tuple(
        DesignedSet(
            s.family, s.index, s.scenario, np.asarray(s.center), np.asarray(s.P),
            np.asarray(s.u_eq), s.local_gain, None if s.K is None else np.asarray(s.K),
            np.asarray(s.W),
            tuple(SetCertificate(c.kind, dict(c.data), c.tolerance) for c in s.certificates),
            np.asarray(s.halfspaces), tuple(s.halfspace_labels),
        )  # fmt: skip
        for s in sorted(msgs, key=lambda s: s.index)
    )


def run_experiment(
    cfg: ExperimentConfig,
    recorder: Recorder,
    *,
    seed: int | None = None,
    progress: Progress | None = None,
    fail_at_steps: frozenset[int] = frozenset(),
) -> RunSummary:
    """Design the controller, run the closed loop and write every message to ``recorder``."""
    return run_prepared(
        prepare(cfg, progress=progress),
        recorder,
        seed=seed,
        progress=progress,
        fail_at_steps=fail_at_steps,
    )


def run_prepared(
    prep: Prepared,
    recorder: Recorder,
    *,
    seed: int | None = None,
    progress: Progress | None = None,
    fail_at_steps: frozenset[int] = frozenset(),
) -> RunSummary:
    """Run the closed loop of a prepared experiment, writing every message to ``recorder``.

    The recorder is opened here and closed by the caller (use it as a context manager).
    ``fail_at_steps`` forces solver failures at those steps (fault tests).
    """
    return plugin(prep.cfg.controller).run(
        prep, recorder, seed=seed, progress=progress, fail_at_steps=fail_at_steps
    )


# Message builders shared by the plugins (the loops differ; the messages do not).


def linear_model_info(model: Any, params: Any, radius: float | None = None) -> ModelInfo:
    """ModelInfo of a `LinearModel` (its A, B, G_w, w_bound become ``params.dynamics``).

    params: the controller's `SetTheoreticParams` (or, transition, a major-1 ``controller.*``
    dict); radius [m]: the robot's clearance (None: the world's ``robot_radius``).
    """
    import dataclasses

    from oatrace.trace import LinearDynamics, SetTheoreticParams, params_from_extra

    if not isinstance(params, SetTheoreticParams):
        params = params_from_extra(params) or SetTheoreticParams()
    dynamics = LinearDynamics(A=model.A, B=model.B, G_w=model.G_w, w_bound=model.w_bound)
    return ModelInfo(
        robot=ROBOT, name=model.name, state_names=model.state_names,
        input_names=model.input_names, dt=model.dt, u_lower=model.u_lower,
        u_upper=model.u_upper, state_H=model.state_H, state_g=model.state_g,
        position_index=model.position_index, radius=radius,
        params=dataclasses.replace(params, dynamics=dynamics),
    )  # fmt: skip


def set_message(s: Any) -> EllipsoidSet:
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


def step_messages(t_ns: int, res: StepResult, model: Any, scenario: int) -> list[Message]:
    """ControllerStep + Input of one step, and a solver_failure Event after a fallback."""
    mem = res.membership
    out: list[Message] = [
        ControllerStep(
            t_ns=t_ns, robot=ROBOT, mode=res.mode, family=mem.family if mem else "",
            k=mem.k if mem else -1, target_family=mem.target_family if mem else "",
            target_k=mem.target_k if mem else -1, stats=res.stats, decision=res.decision,
            fallback=res.fallback, scenario=scenario,
        ),
        Input(t_ns=t_ns, robot=ROBOT, u=res.u, lower=model.u_lower, upper=model.u_upper),
    ]  # fmt: skip
    if res.fallback:
        out.append(Event(
            t_ns=t_ns, level="error", kind="solver_failure",
            text=f"{res.stats.solver} returned {res.stats.status.value}; fallback law applied",
        ))  # fmt: skip
    return out


def disturbance(rng: np.random.Generator, model: Any, kind: str) -> FloatArray:
    """The next disturbance sample w of the configured kind (``uniform_ball`` or ``none``)."""
    q = model.G_w.shape[1]
    return ball_disturbance(rng, q, model.w_bound) if kind == "uniform_ball" else np.zeros(q)


def end_messages(t_end: float, z: FloatArray, steps: int) -> list[Message]:
    """The successor state of the last step and the end-of-run event."""
    return [
        State(t_ns=to_ns(t_end), robot=ROBOT, z=z.copy()),
        Event(t_ns=to_ns(t_end), level="info", kind="end", text=f"end of run after {steps} steps"),
    ]
