"""The seams every layer plugs into: `Controller` (one robot's online law) and `Executor`
(how independent offline jobs are run: serially, in a process pool, later on Dask).

Both are `typing.Protocol`s: a user's class needs no base class, only these methods.
`oatrace.testing.check_controller` checks a `Controller` for conformance.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Protocol, TypeVar, runtime_checkable

from oatrace.core._types import FloatArray, StepResult

T = TypeVar("T")
R = TypeVar("R")


@runtime_checkable
class Controller(Protocol):
    """A discrete-time feedback law of one robot.

    ``reset(z0, seed=)`` starts a run from state z0 (n,); ``step(t, z, scenario)`` returns
    the input to apply over the next sample time for state z (n,) at simulated time t [s]
    under the obstacle scenario the robot is told, as a typed `StepResult`. A controller
    holds only its own run state (warm starts, step counters); randomness comes from
    ``seed``.
    """

    def reset(self, z0: FloatArray, *, seed: int | None = None) -> None: ...

    def step(self, t: float, z: FloatArray, scenario: int) -> StepResult: ...


@runtime_checkable
class Executor(Protocol):
    """Runs independent jobs ``fn(item)`` and yields their results in the order of ``items``.

    ``workers``: how many jobs may run at once (1: one after the other). ``fn`` and the
    items must be picklable for an executor that runs them in other processes (a
    module-level function, plain data).
    """

    @property
    def workers(self) -> int: ...

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]: ...
