"""The one seam of the closed-loop SOS experiment ``franze2015``: the family the run uses.

``design_family(model, spec)`` returns the chain [T_0, E_1/T_1, ..., E_n/T_n] (T_0 first,
set k at position k) that the online Steps 10-15 (:mod:`oatrace.controllers.sos.online`)
run on and that the recording stores (``oatrace.trace.sos_chain_messages``): the guide chain
of :mod:`oatrace.controllers.sos.guide` along the waypoints (start first, goal last), arcs of
``turn_radius`` at the corners, speeds ramped from rest at the start and down to rest at the
goal, every set designed with the trim-rotation map (the trims stay on s^2 + c^2 = 1), T_0
the rest ellipsoid of ``radii`` turned to the goal's heading (:func:`turned_terminal`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from oatrace.controllers.sos.design import ChainOptions, SosSet
from oatrace.controllers.sos.guide import (
    TERMINAL_RADII,
    guide_chain,
    guide_trims,
    turned_terminal,
)
from oatrace.core import DesignError, FloatArray
from oatrace.models import DynamicUnicycle


@dataclass(frozen=True)
class FamilySpec:
    """What the family is designed from (``[families]`` of the experiment).

    waypoints: (p, 2) [m], start first, goal last. v0: cruise speed [m/s]; dv: speed change
    per set on the ramps [m/s]; turn_radius: the radius of the guide's corner arcs [m];
    max_sets: refuse a chain longer than this; radii: T_0's radii (6,) in (along, across,
    s, c, v, theta') [m, m, -, -, m/s, rad/s], turned to the goal's heading; options: the SOS
    step's :class:`ChainOptions`; step_map: the design map of every set ("trim_rotation";
    "euler" leaves the circle in the turns, benchmarks/results/sos-guide.md).
    """

    waypoints: FloatArray
    v0: float = 0.25
    dv: float = 0.05
    turn_radius: float = 4.0
    max_sets: int = 400
    radii: tuple[float, ...] = TERMINAL_RADII
    options: ChainOptions = ChainOptions(w_extent=0.0)
    step_map: str = "trim_rotation"


def design_family(model: DynamicUnicycle, spec: FamilySpec, *,
                  on_set: Callable[[int, int], None] | None = None) -> list[SosSet]:
    """[T_0, E_1/T_1, ..., E_n/T_n] for ``spec`` (module docstring); on_set(done, total)
    after each set. Raises DesignError (one line) past max_sets, on a trim beyond the limits
    or a set the solver refuses."""
    path = guide_trims(model, spec.waypoints, spec.v0, spec.dv, spec.turn_radius,
                       spec.step_map)
    if len(path) - 1 > spec.max_sets:
        raise DesignError(f"the guide needs {len(path) - 1} sets at {spec.v0:g} m/s, more than "
                          f"max_sets = {spec.max_sets}")
    return guide_chain(model, turned_terminal(spec.radii, path[0].centre), spec.waypoints,
                       spec.v0, spec.dv, spec.turn_radius, spec.options, progress=on_set,
                       step_map=spec.step_map)


__all__ = ["FamilySpec", "design_family"]
