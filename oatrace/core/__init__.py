"""numpy-only core: typed results, simulated time, errors, the Controller and Executor seams."""

from oatrace.core._errors import ConfigError, DesignError, OatraceError, RecordingError
from oatrace.core._protocols import Controller, Executor
from oatrace.core._types import (
    NS_PER_S,
    FloatArray,
    Membership,
    Mode,
    SolverStats,
    SolveStatus,
    StepResult,
    to_ns,
    to_s,
)

__all__ = [
    "NS_PER_S",
    "ConfigError",
    "Controller",
    "DesignError",
    "Executor",
    "FloatArray",
    "Membership",
    "Mode",
    "OatraceError",
    "RecordingError",
    "SolveStatus",
    "SolverStats",
    "StepResult",
    "to_ns",
    "to_s",
]
