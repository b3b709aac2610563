"""Certificates that apply to every controller family and know none of them: the sample
grid is complete, inputs and states within their recorded bounds, clearance from the
recorded obstacles, the residuals of a recorded linear model within its disturbance
bound, and solver statuses judged by the policy the family states (`StatusPolicy`)."""

from oatrace.analysis.certificates.generic.completeness import completeness
from oatrace.analysis.certificates.generic.constraints import (
    input_bounds,
    obstacle_clearance,
    state_bounds,
)
from oatrace.analysis.certificates.generic.dynamics import disturbance_bound
from oatrace.analysis.certificates.generic.solver import (
    ModeRule,
    StatusPolicy,
    check_solver_status,
    solver_status_certificate,
)

__all__ = [
    "ModeRule",
    "StatusPolicy",
    "check_solver_status",
    "completeness",
    "disturbance_bound",
    "input_bounds",
    "obstacle_clearance",
    "solver_status_certificate",
    "state_bounds",
]
