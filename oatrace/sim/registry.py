"""The controller families, by the name an experiment gives in ``[experiment] controller``.

One explicit table: adding a family is one line here (and its module). Importing this
module imports the families' sim modules, which import their controllers' solver adapters
(cvxpy, casadi) only inside the hooks that design or run.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from oatrace.sim._defoort import DEFOORT
from oatrace.sim._li2005 import LI2005
from oatrace.sim._lti import LTI
from oatrace.sim._sos import SOS
from oatrace.sim._switching import SWITCHING
from oatrace.sim._vpc import VPC
from oatrace.sim.family import Family

FAMILIES: Mapping[str, Family[Any, Any, Any]] = {
    LTI.name: LTI,
    VPC.name: VPC,
    SWITCHING.name: SWITCHING,
    DEFOORT.name: DEFOORT,
    LI2005.name: LI2005,
    SOS.name: SOS,
}
"""Controller name -> its `Family` (parse, design, controllers, plant, messages)."""

__all__ = ["FAMILIES"]
