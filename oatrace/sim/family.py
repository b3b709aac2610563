"""The `Family` protocol: what a controller family gives the one closed loop (`sim.loop.run`).

A family is one object (listed in `oatrace.sim.registry.FAMILIES`) with

* ``parse(raw, origin) -> S``: its tables of the experiment TOML as a frozen, validated spec
  (`check_tables` / `check_keys` of `oatrace.sim.experiment`); ``S.robots`` names the robots;
* ``prepare(cfg, progress=, executor=) -> D``: the offline design (D: the controller's own
  artefact, ``None`` when there is none); ``from_recorded(cfg, sets, models) -> D`` rebuilds
  it from a recording (``oatrace reproduce``) without recomputing it;
* ``controllers(prep, robots, fail_at_steps=) -> {robot: C}``: one `Controller` per robot;
* ``plant(prep, robot) -> Plant``: the simulated robot (dynamics, disturbance, z(0));
* ``params(prep, robots)``: the static messages (ModelInfo, World, sets, design events);
* ``schedule(prep) -> Schedule``: the obstacle scenario in force at each step;
* ``step_messages(prep, step) -> StepOutput``: one robot's step as messages (controller
  step, input, predictions, features, events) and whether it has arrived;
* ``end_messages(prep, robot, t_ns, z)`` / ``end_note(prep, finals)``: the last sample;
* ``design_summary(prep) -> (n_sets, design_time_s)``; ``per_step``: the family's per-step
  topic kinds beyond ``state``, ``input``, ``step`` (e.g. ``features``);
* optional ``meta_extra(prep) -> {key: value}``: the family's own run metadata (e.g. the
  ``sos`` family's ``sos.family``, ``sos.sets`` and tolerances), merged by ``run_meta``.

Every hook gets the `Prepared` run (the parsed experiment and the design); none holds state
between runs. The loop owns time, randomness, the robots' states and the recorder.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, Protocol, TypeVar

import numpy as np

from oatrace.core import Controller, Executor, FloatArray, StepResult

if TYPE_CHECKING:
    from oatrace.sim.experiment import ExperimentConfig
    from oatrace.trace import Event, Message, ModelInfo, SetMessage

Progress = Callable[[int, int, str], None]
"""progress(done, total, text): called during design and during the run."""

S = TypeVar("S", bound="Spec")
D = TypeVar("D")
C = TypeVar("C", bound=Controller)


class Spec(Protocol):
    """What every family's spec carries besides its own tables."""

    @property
    def robots(self) -> tuple[str, ...]:
        """Robot ids, one controller and one plant each (topics ``/robot/<id>/...``)."""
        ...


class Plant(Protocol):
    """One simulated robot: z(0), sample time dt [s] and z+ = f(z, u, w) with w drawn from
    the loop's generator ``rng`` (a plant without disturbance draws nothing)."""

    @property
    def z0(self) -> FloatArray: ...

    @property
    def dt(self) -> float: ...

    def step(self, z: FloatArray, u: FloatArray, rng: np.random.Generator) -> FloatArray: ...


class Schedule(Protocol):
    """The obstacle scenario in force: ``scenario`` now, ``pending`` while a requested change
    is still to come; ``advance`` is called at the start of every step, before any state is
    recorded, with every robot's state, and returns the messages of the changes it made."""

    @property
    def scenario(self) -> int: ...

    @property
    def pending(self) -> bool: ...

    def advance(self, t: float, states: Mapping[str, FloatArray]) -> list[Message]: ...


@dataclass
class FixedScenario:
    """A schedule that never changes: one scenario for the whole run."""

    scenario: int = 0
    pending: bool = False

    def advance(self, t: float, states: Mapping[str, FloatArray]) -> list[Message]:
        del t, states
        return []


@dataclass(frozen=True)
class RobotStep(Generic[C]):
    """One robot's step as the loop saw it: step i at t [s] (t_ns), state z (n,), the
    scenario told to the controller, whether a scenario change is pending, the result."""

    robot: str
    i: int
    t: float
    t_ns: int
    z: FloatArray
    scenario: int
    pending: bool
    result: StepResult
    controller: C


@dataclass(frozen=True)
class StepOutput:
    """The messages of one robot's step, in order; ``arrived``: the event to record the
    first time the robot is where it is going (terminal set, converged), else None."""

    messages: tuple[Message, ...]
    arrived: Event | None = None


@dataclass(frozen=True)
class Prepared(Generic[S, D, C]):
    """An experiment with its offline design done: reusable for many seeds (sweeps).

    cfg: the parsed experiment (its ``spec`` is the family's); design: the family's offline
    artefact; family: the family that made it and runs it.
    """

    cfg: ExperimentConfig[S]
    design: D
    family: Family[S, D, C]


class Family(Protocol[S, D, C]):
    """A controller family's hooks into the closed loop (see the module docstring)."""

    @property
    def name(self) -> str: ...

    @property
    def per_step(self) -> tuple[str, ...]: ...

    def parse(self, raw: dict[str, Any], origin: str) -> S: ...

    def prepare(
        self, cfg: ExperimentConfig[S], *, progress: Progress | None, executor: Executor | None
    ) -> D: ...

    def from_recorded(
        self,
        cfg: ExperimentConfig[S],
        sets: Mapping[str, Sequence[SetMessage]],
        models: Mapping[str, ModelInfo],
    ) -> D: ...

    def controllers(
        self, prep: Prepared[S, D, C], robots: Sequence[str], *, fail_at_steps: frozenset[int]
    ) -> Mapping[str, C]: ...

    def plant(self, prep: Prepared[S, D, C], robot: str) -> Plant: ...

    def params(self, prep: Prepared[S, D, C], robots: Sequence[str]) -> list[Message]: ...

    def schedule(self, prep: Prepared[S, D, C]) -> Schedule: ...

    def step_messages(self, prep: Prepared[S, D, C], step: RobotStep[C]) -> StepOutput: ...

    def end_messages(
        self, prep: Prepared[S, D, C], robot: str, t_ns: int, z: FloatArray
    ) -> list[Message]: ...

    def end_note(self, prep: Prepared[S, D, C], finals: Mapping[str, FloatArray]) -> str: ...

    def design_summary(self, prep: Prepared[S, D, C]) -> tuple[int, float]: ...


__all__ = [
    "Family",
    "FixedScenario",
    "Plant",
    "Progress",
    "Prepared",
    "RobotStep",
    "Schedule",
    "Spec",
    "StepOutput",
]
