"""Typed results shared by every layer: solver statistics, step results, statuses.

Timestamps are simulated time in integer nanoseconds (``t_ns``); wall-clock
durations (solve times) are statistics, never timestamps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

NS_PER_S = 1_000_000_000


def to_ns(t_s: float) -> int:
    """Simulated time in seconds -> integer nanoseconds (rounded, not truncated)."""
    return int(round(t_s * NS_PER_S))


def to_s(t_ns: int | npt.NDArray[np.int64]) -> float | FloatArray:
    """Integer nanoseconds -> seconds."""
    return (
        np.asarray(t_ns, dtype=np.float64) / NS_PER_S
        if not isinstance(t_ns, int)
        else t_ns / NS_PER_S
    )


class SolveStatus(Enum):
    """Outcome of one solver call, normalised across solvers."""

    OPTIMAL = "optimal"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    ERROR = "error"
    NOT_SOLVED = "not_solved"  # no solver was called this step (e.g. local gain)

    @property
    def ok(self) -> bool:
        return self in (SolveStatus.OPTIMAL, SolveStatus.NOT_SOLVED)


class Mode(Enum):
    """How a controller computed its input at one step."""

    LOCAL_GAIN = "local_gain"  # u = u_eq + K (z - z_eq), k in IR
    ONLINE_QP = "online_qp"  # the online convex program (55)-(57)
    NMPC = "nmpc"
    FALLBACK = "fallback"  # a backup law replaced a failed solve


@dataclass(frozen=True, slots=True)
class SolverStats:
    """Statistics of one solver call (wall-clock solve time is a statistic, not a timestamp)."""

    solver: str
    status: SolveStatus
    iterations: int = 0
    solve_time_s: float = 0.0
    objective: float = float("nan")
    primal_residual: float = float("nan")
    dual_residual: float = float("nan")

    @staticmethod
    def none() -> SolverStats:
        return SolverStats(solver="none", status=SolveStatus.NOT_SOLVED)


@dataclass(frozen=True, slots=True)
class Membership:
    """A set-membership claim ``z(t) in T^family_k`` and the set promised for the successor."""

    family: str
    k: int
    target_family: str
    target_k: int


@dataclass(frozen=True, slots=True)
class StepResult:
    """What a controller returns for one step.

    u: (m,) applied input. decision: named decision values needed to re-check the
    step (e.g. ``gamma_z``, ``gamma_u``), each an array.
    """

    u: FloatArray
    mode: Mode
    stats: SolverStats
    membership: Membership | None = None
    decision: dict[str, FloatArray] = field(default_factory=dict)
    fallback: bool = False
