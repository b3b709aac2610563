"""SOS (polynomial) set-theoretic design of seed 000, section 5, on the dynamic unicycle."""

from oatrace.controllers.sos.design import (
    ChainOptions,
    SosSet,
    extent_along_heading,
    one_step_chain,
    projected_shape,
    terminal_set,
)
from oatrace.controllers.sos.family import (
    FamilyOptions,
    RigidMotion,
    SosFamily,
    family_along_path,
)
from oatrace.controllers.sos.guide import (
    guide_chain,
    guide_loop,
    guide_trims,
    turned_terminal,
)
from oatrace.controllers.sos.moving import (
    MovingSet,
    Trim,
    design_trim_step,
    moving_chain,
    path_extents,
    ramp_speeds,
    trims,
)

__all__ = [
    "ChainOptions",
    "FamilyOptions",
    "MovingSet",
    "RigidMotion",
    "SosFamily",
    "family_along_path",
    "SosSet",
    "Trim",
    "design_trim_step",
    "extent_along_heading",
    "guide_chain",
    "guide_loop",
    "guide_trims",
    "moving_chain",
    "one_step_chain",
    "path_extents",
    "projected_shape",
    "ramp_speeds",
    "terminal_set",
    "trims",
    "turned_terminal",
]
