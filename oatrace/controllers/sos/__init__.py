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

__all__ = [
    "ChainOptions",
    "FamilyOptions",
    "RigidMotion",
    "SosFamily",
    "family_along_path",
    "SosSet",
    "extent_along_heading",
    "one_step_chain",
    "projected_shape",
    "terminal_set",
]
