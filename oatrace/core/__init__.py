"""numpy-only core: typed results, simulated time, errors."""

from oatrace.core._errors import ConfigError, DesignError, OatraceError, RecordingError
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
    "DesignError",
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
