"""Visual predictive control of a pan-camera differential robot (seed 001, Durand-Petiteville
& Cadenat 2020).

- `VpcConfig`: horizons, terminal constraint, relaxed bounds, obstacle constraint,
  improvement (Table I), solver choice.
- `VpcController`: the online step (`casadi_nlp` is the only module that imports casadi,
  `nlopt_slsqp` the only one that imports nlopt; both are imported on the controller's
  construction, nlopt only for ``solver = "slsqp"``).
- `plan`: numpy rollout, constraint margins and the trajectory improvement (section IV).
"""

from oatrace.controllers.vpc.config import SOLVERS, VpcConfig
from oatrace.controllers.vpc.online import VpcController
from oatrace.controllers.vpc.plan import Margins, evaluate, improve, rollout, slot_bounds

__all__ = [
    "SOLVERS",
    "Margins",
    "VpcConfig",
    "VpcController",
    "evaluate",
    "improve",
    "rollout",
    "slot_bounds",
]
