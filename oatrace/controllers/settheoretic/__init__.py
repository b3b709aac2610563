"""Set-theoretic ellipsoidal MPC of Franzè & Lucia 2015 (seed 000), single-scenario LTI version.

Offline: :func:`design` builds T_0 (RPI at the goal) and one-step controllable ellipsoids
T_1, T_2, ... with new equilibria when growth saturates (OCSP). Online:
:class:`SetTheoreticController` finds k(t) = min k with z in T_k and solves a tiny convex
program putting the successor into T_{k-1}. cvxpy/clarabel are imported only in ``cvx`` and
only when a design or the cvxpy reference is actually run.
"""

from oatrace.controllers.settheoretic.config import SetTheoreticConfig
from oatrace.controllers.settheoretic.design import (
    Design,
    DesignedSet,
    SetCertificate,
    containment_lmi,
    design,
    guide_path,
    one_step_lmi,
    rpi_lmi,
)
from oatrace.controllers.settheoretic.online import SetTheoreticController

__all__ = [
    "Design",
    "DesignedSet",
    "SetCertificate",
    "SetTheoreticConfig",
    "SetTheoreticController",
    "containment_lmi",
    "design",
    "guide_path",
    "one_step_lmi",
    "rpi_lmi",
]
