"""The one seam of the closed-loop SOS experiment ``franze2015``: the family the run uses.

``design_family(model, spec)`` returns the chain [T_0, E_1/T_1, ..., E_n/T_n] (T_0 first,
set k at position k) that the online Steps 10-15 (:mod:`oatrace.controllers.sos.online`)
run on and that the recording stores (``oatrace.trace.sos_chain_messages``).

Today (placeholder until the guide chain along the scenario-1 guide is merged): a STRAIGHT
moving chain (:mod:`oatrace.controllers.sos.moving`) from the first waypoint (the start) to
the last (the goal), whatever waypoints lie between: T_0 about the goal's rest state at the
heading of the line, then trims ``trims(model, ramp_speeds(n, v0', dv, rest_at_start=True),
goal, heading)``, set n centred at rest on the start. n is the smallest count whose ramp at
the cruise speed v0 reaches the start; the cruise speed is then lowered to v0' <= v0 (by
bisection) so that set n's centre is the start exactly (T sum_k v_k = |goal - start|).
``turn_radius`` is unused by the straight chain (it is the guide chain's).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from oatrace.controllers.sos.design import (
    IC,
    IS,
    IX,
    IY,
    ChainOptions,
    SosSet,
    rest_centre,
    terminal_set,
)
from oatrace.controllers.sos.moving import design_trim_step, ramp_speeds, trims
from oatrace.core import DesignError, FloatArray
from oatrace.models import DynamicUnicycle


@dataclass(frozen=True)
class FamilySpec:
    """What the family is designed from (``[families]`` of the experiment).

    waypoints: (p, 2) [m], start first, goal last. v0: cruise speed [m/s]; dv: speed change
    per set on the ramps [m/s]; turn_radius: the radius of a guide's corners [m] (unused
    by the straight chain); max_sets: refuse a chain longer than this; radii: T_0's radii
    (6,) in (x, y, s, c, v, theta') [m, m, -, -, m/s, rad/s]; options: the SOS step's
    :class:`ChainOptions`.
    """

    waypoints: FloatArray
    v0: float = 0.25
    dv: float = 0.2
    turn_radius: float = 2.0
    max_sets: int = 400
    radii: tuple[float, ...] = (0.1, 0.25, 0.1, 0.1, 0.1, 0.1)
    options: ChainOptions = ChainOptions(w_extent=0.0)


def _reach(n: int, v0: float, dv: float, T: float) -> float:
    return float(T * ramp_speeds(n, v0, dv, rest_at_start=True).sum())


def straight_speeds(length: float, v0: float, dv: float, T: float, max_sets: int) -> FloatArray:
    """v_0..v_n (n + 1,) [m/s]: the rest-to-rest ramp whose Euler steps cover ``length`` [m]
    exactly (module docstring). Raises DesignError past ``max_sets``."""
    n = 2
    while _reach(n, v0, dv, T) < length:
        n += 1
        if n > max_sets:
            raise DesignError(f"a straight chain of {length:.3g} m at {v0:g} m/s needs more "
                              f"than max_sets = {max_sets} sets")
    lo, hi = 1e-9, v0
    for _ in range(200):  # reach is continuous and non-decreasing in the cruise speed
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _reach(n, mid, dv, T) < length else (lo, mid)
    return ramp_speeds(n, hi, dv, rest_at_start=True)


def terminal(radii: tuple[float, ...], x: float, y: float, heading: float) -> SosSet:
    """T_0 about the rest state (x, y) at ``heading`` [rad] with the radii (6,) given in the
    heading's frame: along and across the heading for (x, y), and for (c, s) the pair turned
    by the heading (as the moving chain turns its caps), so the same radii give the same set
    up to the rigid motion whatever the heading."""
    base = terminal_set(radii)
    ch, sh = math.cos(heading), math.sin(heading)
    M = np.eye(6)  # heading-frame deviation = M @ world deviation
    M[np.ix_([IX, IY], [IX, IY])] = [[ch, sh], [-sh, ch]]
    M[np.ix_([IC, IS], [IC, IS])] = [[ch, sh], [-sh, ch]]
    Q = M.T @ base.Q @ M
    return SosSet(k=0, centre=rest_centre(x, y, heading), Q=0.5 * (Q + Q.T))


def design_family(model: DynamicUnicycle, spec: FamilySpec, *,
                  on_set: Callable[[int, int], None] | None = None) -> list[SosSet]:
    """[T_0, E_1/T_1, ..., E_n/T_n] for ``spec`` (module docstring: today the straight chain
    from the first waypoint to the last). on_set(done, total) after each set. Raises
    DesignError (one line) on a trim beyond the limits or a set the solver refuses."""
    w = np.asarray(spec.waypoints, dtype=np.float64)
    if w.ndim != 2 or w.shape[0] < 2 or w.shape[1] != 2:
        raise DesignError(f"the family needs at least two waypoints (x, y), got shape {w.shape}")
    start, goal = w[0], w[-1]
    d = goal - start
    length = float(np.hypot(*d))
    if length <= 0:
        raise DesignError("the start and the goal coincide")
    heading = math.atan2(float(d[1]), float(d[0]))
    speeds = straight_speeds(length, spec.v0, spec.dv, model.dt, spec.max_sets)
    path = trims(model, speeds, goal=(float(goal[0]), float(goal[1])), heading=heading)
    chain: list[SosSet] = [terminal(spec.radii, float(goal[0]), float(goal[1]), heading)]
    n = len(path) - 1
    for k, trim in enumerate(path[1:], start=1):
        chain.append(design_trim_step(model, chain[-1], trim, spec.options, k))
        if on_set is not None:
            on_set(k, n)
    return chain


__all__ = ["FamilySpec", "design_family", "straight_speeds", "terminal"]
