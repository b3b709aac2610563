"""Decentralized robust receding-horizon control of N unicycles (seed 002, Defoort, Floquet,
Kokosy, Perruquetti; SPEC 4.3) and its centralized reference.

- `DefoortConfig`: horizon, update period, B-spline size, d_safe, d_com, tube rho,
  compatibility delta, tightening (eps_v, eps_w), tracking gains, scheme and solver;
- `spline`: clamped cubic B-spline bases (17) and the unicycle's flatness (16);
- `problem`: the local / centralized planning problem with exact Jacobians, scipy SLSQP;
  `casadi_nlp` (the only module importing casadi): the same problem for IPOPT / sqpmethod;
- `tracking`: robot-frame errors (21), the saturated tracking law, the ISM term (22);
- `online`: the `Coordinator` of the updates (conflict sets, local problems through an
  `Executor`, or one centralized problem) and the per-robot `DefoortController`.
"""

from oatrace.controllers.defoort.config import SCHEMES, SOLVERS, DefoortConfig
from oatrace.controllers.defoort.online import (
    Coordinator,
    DefoortController,
    Plan,
    Scene,
    conflict_sets,
    controllers,
    margins,
    solve_job,
)

__all__ = [
    "SCHEMES",
    "SOLVERS",
    "Coordinator",
    "DefoortConfig",
    "DefoortController",
    "Plan",
    "Scene",
    "conflict_sets",
    "controllers",
    "margins",
    "solve_job",
]
