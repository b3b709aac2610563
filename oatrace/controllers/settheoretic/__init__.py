"""Set-theoretic ellipsoidal MPC of Franzè & Lucia 2015 (seed 000), single-scenario LTI version.

Offline: :func:`design` builds T_0 (RPI at the goal) and one-step controllable ellipsoids
T_1, T_2, ... with new equilibria when growth saturates (OCSP). Online:
:class:`SetTheoreticController` finds k(t) = min k with z in T_k and solves a tiny convex
program putting the successor into T_{k-1}. The set conditions and the guide path are in
`oatrace.sets`. cvxpy/clarabel are imported only in ``cvx`` and `oatrace.sets.lmi`, and only
when a design or the cvxpy reference is actually run.
"""

from oatrace.controllers.settheoretic.config import SetTheoreticConfig
from oatrace.controllers.settheoretic.design import (
    Design,
    DesignedSet,
    DesignOptions,
    Scene,
    SetCertificate,
    design,
)
from oatrace.controllers.settheoretic.online import SetTheoreticController

__all__ = [
    "Design",
    "DesignOptions",
    "DesignedSet",
    "Scene",
    "SetCertificate",
    "SetTheoreticConfig",
    "SetTheoreticController",
    "design",
]
