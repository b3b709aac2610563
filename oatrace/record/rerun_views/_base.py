"""What every rerun view draws with: the `Canvas`, the `FamilyView` interface, colours, units.

The generic sink (`oatrace.record.rerun_sink`) owns one `Canvas` and one `FamilyView`
chosen by the recording's family; the view draws only through the canvas, so it never
touches the sink's lifecycle, buffers of robots' state and inputs, or its sinks.

Rules of a view (the generic sink follows them too; a new family's view must):

1. **One entity per kind of thing, never one per set or obstacle.** The viewer's cost is per
   entity: 2,178 set entities took minutes to load in a browser, one entity per family a
   few seconds. Batch the strips of a family into one `rr.LineStrips2D` with one colour
   per strip (`Canvas.static_strips`, `Canvas.strips`), and give each strip a label
   (shown on hover: ``show_labels=False``) naming what it is (``"scenario1 k=12"``).
2. **Colours come from `oatrace.trace.palette`**, so a family kind, a scenario's obstacles
   or the desired image features have the same colour in the viewer, the report and
   Foxglove. Only what the step claims (the active set) is drawn opaque and thick.
3. **Static is for what never changes.** What a scenario switch changes (obstacles) or
   what grows with time (the trail) is sent over time (``send_columns`` through the
   canvas): at t = 3 s the map shows the state at t = 3 s, not the future.
4. **Every view name carries its units** (``"Inputs ax, ay [m/s²]"``; `unit_of` knows the
   usual state and input names, a family's view may name others); one panel never mixes
   units. Time-series panels show the whole run (`time_series`).
5. **No panel that means nothing for the family**: a family whose steps claim no set
   index sets ``membership = False`` (no ``plots/membership``, no k panel).
6. **Layers**: pass the `DRAW_ORDER` layer of what you draw on a map (``layer=``), so the
   trail and the robot stay visible over hundreds of translucent sets.
7. **Maps are y-up, in metres** (the sink logs ``ViewCoordinates.RUB`` at ``map``, rulers
   and a white background); a family's 2-D panel of another space (the image plane) logs
   its own ``ViewCoordinates`` and names its axes with rulers (`plane_view`).
8. **Per-robot entities** use `Canvas.path` (a ``/<robot>`` suffix with several robots);
   a family with several robots draws each one's entities under its own path.
9. A view is one module of ``rerun_views`` and one line in `FAMILY_VIEWS`; it adds panels
   through `Panels` only, and never imports another family's view unless it extends it
   (the switching view extends the LTI one).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import rerun as rr
import rerun.blueprint as rrb

from oatrace.core import FloatArray
from oatrace.trace import ControllerStep, Features, Message, ModelInfo, State, World
from oatrace.trace import palette as pal

TIMELINE = "sim_time"
"""Name of the rerun timeline: simulated time, a duration since t = 0."""

RGBA = tuple[int, int, int, int]

# Colours (RGBA 0-255), from the shared palette.
ENVIRONMENT_COLOR = pal.rgba255(pal.ENVIRONMENT_COLOR)
OBSTACLE_COLOR = pal.rgba255(pal.OBSTACLE_COLOR)
INACTIVE_OBSTACLE_COLOR = pal.rgba255(pal.OBSTACLE_COLOR, 0.3)
ACTIVE_SET_COLOR = pal.rgba255(pal.SET_COLOR)
TRAIL_COLOR = pal.rgba255(pal.TRAJECTORY_COLOR)
ROBOT_COLOR = pal.rgba255(pal.ROBOT_COLOR)
PREDICTION_COLOR = pal.rgba255(pal.PREDICTION_COLOR)
START_COLOR = pal.rgba255(pal.START_COLOR)
GOAL_COLOR = pal.rgba255(pal.GOAL_COLOR)
DISC_COLOR = pal.rgba255(pal.DISC_COLOR)
SAFETY_COLOR = pal.rgba255(pal.SAFETY_COLOR)
BOUND_COLOR = (150, 150, 150, 255)
SERIES_COLORS = tuple(pal.rgba255(c) for c in pal.SERIES_COLORS)
DRAW_ORDER = {"environment": 0.0, "sets": 10.0, "safety": 19.0, "obstacles": 20.0,
              "active_set": 30.0, "prediction": 35.0, "trail": 40.0, "robot": 50.0,
              "markers": 60.0}
"""Which map layer is drawn over which (higher on top): the trail over the sets, the robot
and the markers over everything."""
MAP_BACKGROUND = (255, 255, 255, 255)
"""Maps and planes are drawn on white in both viewer themes (the report's background)."""

UNITS: dict[str, str] = {
    "x": "m", "y": "m", "z": "m",
    "vx": "m/s", "vy": "m/s", "vz": "m/s", "v": "m/s", "speed": "m/s",
    "v_x": "m/s", "v_y": "m/s", "xdot": "m/s", "ydot": "m/s", "dx": "m/s", "dy": "m/s",
    "ax": "m/s²", "ay": "m/s²", "az": "m/s²",
    "theta": "rad", "theta_r": "rad", "theta_p": "rad", "psi": "rad", "phi": "rad",
    "omega": "rad/s", "omega_r": "rad/s", "omega_p": "rad/s", "w": "rad/s",
    # the mobile manipulator (li2005): platform pose, wheel angles and rates, torques
    "x_m": "m", "y_m": "m", "phi_m": "rad", "phi_r": "rad", "beta_r": "rad",
    "phi_L": "rad", "phi_R": "rad", "dphi_L": "rad/s", "dphi_R": "rad/s",
    "tau_L": "N m", "tau_R": "N m", **{f"tau_{i}": "N m" for i in range(1, 10)},
    # the dynamic unicycle (seed 000 (18)): wheel torques, yaw rate
    "tau1": "N m", "tau2": "N m", "thetadot": "rad/s",
}
"""Units of the usual state and input names (SI; what the models record)."""


def unit_of(name: str) -> str:
    """The unit of a state or input called ``name``; ``"-"`` when it is not known.

    >>> unit_of("vx"), unit_of("theta_p"), unit_of("q3")
    ('m/s', 'rad', '-')
    """
    return UNITS.get(name, "-")


def by_unit(
    names: Sequence[str], unit: Callable[[str], str] = unit_of
) -> list[tuple[str, list[str]]]:
    """``names`` grouped by ``unit(name)``, in the order each unit first appears.

    >>> by_unit(["x", "y", "theta_r", "theta_p"])
    [('m', ['x', 'y']), ('rad', ['theta_r', 'theta_p'])]
    """
    groups: dict[str, list[str]] = {}
    for n in names:
        groups.setdefault(unit(n), []).append(n)
    return list(groups.items())


def esc(part: str) -> str:
    """``part`` escaped as one entity-path part."""
    return rr.escape_entity_path_part(str(part))


def ui(points: float) -> npt.ArrayLike:
    """A ``radii=`` value of ``points`` UI points (independent of the map's scale)."""
    return rr.components.Radius.ui_points(points)


def closed(v: FloatArray) -> FloatArray:
    """The (n + 1, 2) closed loop of the (n, 2) vertices ``v``."""
    return np.vstack([v, v[:1]])


def circle(center: FloatArray, radius: float, n: int = 64) -> FloatArray:
    """(n + 1, 2) closed circle of ``radius`` [m] around ``center`` ((2,) [m])."""
    t = np.linspace(0.0, 2.0 * np.pi, n + 1)
    c = np.asarray(center, dtype=np.float64).reshape(-1)[:2]
    return c + radius * np.column_stack([np.cos(t), np.sin(t)])


def times(t_ns: Sequence[int]) -> rr.TimeColumn:
    """The `TIMELINE` column of the times ``t_ns`` [ns]."""
    return rr.TimeColumn(
        TIMELINE, duration=np.asarray(t_ns, dtype=np.int64).astype("timedelta64[ns]")
    )


def time_series(
    name: str, origin: str, *, contents: Sequence[str] | None = None, legend: bool = True
) -> rrb.TimeSeriesView:
    """A time-series panel over the whole run (not a window around the cursor).

    name: the panel's title, with its unit (rule 4). contents: entity paths to show
    (default: everything under ``origin``). legend: in the top-left corner, or none.
    """
    whole = rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(),
                          end=rrb.TimeRangeBoundary.infinite())
    return rrb.TimeSeriesView(
        name=name,
        origin=origin,
        contents=list(contents) if contents is not None else "$origin/**",
        axis_x=rrb.TimeAxis(view_range=whole),
        time_ranges=rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                         end=rrb.TimeRangeBoundary.infinite()),
        plot_legend=rrb.PlotLegend(rrb.Corner2D.LeftTop, visible=legend),
    )


def plane_view(
    name: str, origin: str, *, x: str, y: str, bounds: tuple[FloatArray, FloatArray] | None = None
) -> rrb.Spatial2DView:
    """A 2-D panel on white with rulers named ``x`` and ``y`` (rule 6).

    The entity at ``origin`` must carry the ``ViewCoordinates`` (y-up: ``RUB``).
    bounds: (lower (2,), upper (2,)) shown at start, padded by 5 %.
    """
    vb = None
    if bounds is not None:
        lo, hi = (np.asarray(b, dtype=np.float64).reshape(-1)[:2] for b in bounds)
        if np.all(np.isfinite(np.r_[lo, hi])):
            pad = 0.05 * float(np.max(hi - lo))
            vb = rrb.VisualBounds2D(x_range=[lo[0] - pad, hi[0] + pad],
                                    y_range=[lo[1] - pad, hi[1] + pad])
    return rrb.Spatial2DView(
        name=name, origin=origin, visual_bounds=vb, background=MAP_BACKGROUND,
        rulers=rrb.Rulers(True, name_x=x, name_y=y),
    )


TRAIL_POINTS = 500
"""Most points of one row of a trail: a longer history is drawn every s-th sample."""


def trail_rows(history: FloatArray, start: int) -> list[list[FloatArray]]:
    """The trail at samples ``start, start + 1, ...`` of ``history`` ((n, 2) positions [m]).

    Row i is the path up to sample i: every s-th sample, s = ceil((i + 1) / TRAIL_POINTS),
    and sample i itself; empty before there are two samples.

    >>> [len(r[0]) if r else 0 for r in trail_rows(np.zeros((3, 2)), 0)]
    [0, 2, 3]
    """
    rows: list[list[FloatArray]] = []
    for i in range(start, len(history)):
        n = i + 1
        if n < 2:
            rows.append([])
            continue
        stride = math.ceil(n / TRAIL_POINTS)
        pts = history[:n:stride]
        if (n - 1) % stride:
            pts = np.vstack([pts, history[n - 1 : n]])
        rows.append([pts])
    return rows


def membership_panel() -> rrb.TimeSeriesView:
    """The panel of the steps' claimed index k and promised target k (``plots/membership``)."""
    return time_series("Set index k and target k [-] (Fig. 6)", "/plots/membership")


@dataclass
class Canvas:
    """The recording stream plus what views need to know to draw on it.

    ``models``: ModelInfo by robot id (filled before any view sees a static message).
    ``multi``: several robots, so per-robot entities get a ``/<robot>`` suffix.
    ``outlines``: the 2-D boundary ((n, 2) points) of each set ``(family, index)`` a
    view drew; the sink draws the one a `ControllerStep` claims at ``map/active_set``.
    ``family_kinds``: family name -> its kind (`oatrace.trace.FAMILY_KINDS`), when known;
    the active set takes the colour of its family's kind.
    """

    rec: rr.RecordingStream
    models: dict[str, ModelInfo] = field(default_factory=dict)
    multi: bool = False
    world: World | None = None
    outlines: dict[tuple[str, int], FloatArray] = field(default_factory=dict)
    family_kinds: dict[str, str] = field(default_factory=dict)
    styled: set[str] = field(default_factory=set)

    def path(self, base: str, robot: str) -> str:
        """Entity ``base`` of ``robot``: ``base/<robot>`` with several robots, else ``base``."""
        return f"{base}/{esc(robot)}" if self.multi else base

    def pos_index(self, robot: str) -> list[int]:
        """Indices of the planar position (x, y) in the state of ``robot``; default (0, 1)."""
        m = self.models.get(robot)
        if m is not None and len(m.position_index) >= 2:
            return [int(m.position_index[0]), int(m.position_index[1])]
        return [0, 1]

    def family_color(self, family: str, alpha: float = 1.0) -> RGBA:
        """The colour of ``family``'s kind (palette), with opacity ``alpha`` in [0, 1]."""
        return pal.rgba255(pal.family_color(self.family_kinds.get(family)), alpha)

    def static(self, entity: str, archetype: rr.AsComponents) -> None:
        """Log ``archetype`` at ``entity`` as static data."""
        self.rec.log(entity, archetype, static=True)

    def once(self, entity: str, archetype: rr.AsComponents) -> None:
        """Log the static styling of ``entity`` the first time it receives data."""
        if entity not in self.styled:
            self.styled.add(entity)
            self.rec.log(entity, archetype, static=True)

    def static_strips(
        self,
        entity: str,
        strips: Sequence[FloatArray],
        *,
        colors: Sequence[Sequence[int]],
        width: float,
        labels: Sequence[str] | None = None,
        show_labels: bool = False,
        layer: str = "sets",
    ) -> None:
        """A static batch of (n_i, 2) strips at ``entity``, one colour (and label) per strip,
        drawn at the `DRAW_ORDER` of ``layer``."""
        self.static(
            entity,
            rr.LineStrips2D(list(strips), colors=list(colors), radii=ui(width),
                            labels=None if labels is None else list(labels),
                            show_labels=show_labels, draw_order=DRAW_ORDER[layer]),
        )

    def scalars(
        self,
        entity: str,
        t: Sequence[int],
        values: FloatArray,
        *,
        name: str,
        color: Sequence[int],
        width: float = 1.5,
    ) -> None:
        """One scalar series: ``values[i]`` at time ``t[i]`` [ns]."""
        self.once(entity, rr.SeriesLines(colors=[color], names=[name], widths=[width]))
        self.rec.send_columns(
            entity,
            indexes=[times(t)],
            columns=rr.Scalars.columns(scalars=np.asarray(values, np.float64)),
        )

    def strips(
        self,
        entity: str,
        t: Sequence[int],
        rows: Sequence[Sequence[FloatArray]],
        *,
        color: Sequence[int],
        width: float,
        labels: Sequence[Sequence[str]] | None = None,
        colors: Sequence[Sequence[Sequence[int]]] | None = None,
        show_labels: bool | None = None,
        layer: str | None = None,
    ) -> None:
        """One row per time: a batch of (n, 2) strips (possibly empty: nothing drawn then).

        color: the entity's colour; colors: one colour per strip of each row instead (then
        ``color`` is not used).
        labels: one label per strip of each row; show_labels: draw them (None: rerun's rule).
        layer: a key of `DRAW_ORDER` (None: rerun's default order).
        """
        # static components shadow temporal ones: per-strip colours leave the colour unset
        self.once(entity, rr.LineStrips2D.from_fields(
            colors=None if colors else [color], radii=ui(width), show_labels=show_labels,
            draw_order=None if layer is None else DRAW_ORDER[layer]))
        flat = [s for row in rows for s in row]
        lengths = [len(row) for row in rows]
        kw: dict[str, object] = {}
        if labels is not None:
            kw["labels"] = [x for row in labels for x in row]
        if colors is not None:
            kw["colors"] = [c for row in colors for c in row]
        cols = rr.LineStrips2D.columns(strips=flat, **kw)  # type: ignore[arg-type]
        self.rec.send_columns(entity, indexes=[times(t)], columns=cols.partition(lengths))


@dataclass(frozen=True)
class Panels:
    """A view's panels, and which panel is the main one (the left, large column).

    ``top``: above the generic input panels of the right column; ``middle``: between them
    and the tabs; ``tabs``: extra tabs beside the generic state / solver / scenario /
    events tabs. ``main``: the panel of the left column instead of the 2-D map (None: the
    map); the map then heads the right column. ``column_shares``: the widths of the left
    and right columns (relative). The map and the generic panels are the sink's.
    """

    top: tuple[rrb.View | rrb.Container, ...] = ()
    middle: tuple[rrb.View | rrb.Container, ...] = ()
    tabs: tuple[rrb.View, ...] = ()
    main: rrb.View | None = None
    column_shares: tuple[float, float] = (3.0, 2.0)


class FamilyView:
    """The part of the rerun view that belongs to one controller family.

    The generic sink calls, in this order: `static` for every static message (ModelInfo,
    World, EllipsoidSet; after its own drawing of it), `state`, `step` and `features` for
    every `State` / `ControllerStep` / `Features` (times in ns), `flush` when it sends its
    buffers, and `panels` and `unit_of` once, for the layout. This base class is the
    generic view: it adds nothing.

    ``membership``: the family's steps claim a set index k (the sink then plots
    ``plots/membership`` and the view may show `membership_panel`); False for a family
    whose ``ControllerStep.k`` means nothing (rule 5).
    """

    membership: bool = True

    def __init__(self, canvas: Canvas) -> None:
        self.canvas = canvas

    def static(self, msg: Message) -> None:
        """Draw what the family reads from a static message (ModelInfo, World, EllipsoidSet)."""

    def state(self, t: int, msg: State) -> None:
        """Buffer what the family draws from a robot's state at time ``t`` [ns]."""

    def step(self, t: int, msg: ControllerStep) -> None:
        """Buffer the family's part of a controller step at time ``t`` [ns]."""

    def features(self, t: int, msg: Features) -> None:
        """Buffer (or draw) the image features of a robot at time ``t`` [ns]."""

    def flush(self) -> None:
        """Send everything buffered (called with the sink's own flush)."""

    def panels(self) -> Panels:
        """The family's panels of the layout."""
        return Panels()

    def unit_of(self, name: str) -> str:
        """The unit of the family's state or input ``name`` (the panel titles' units);
        the usual names' `unit_of` unless the family knows better."""
        return unit_of(name)


__all__ = [
    "DRAW_ORDER",
    "TIMELINE",
    "TRAIL_POINTS",
    "UNITS",
    "Canvas",
    "FamilyView",
    "Panels",
    "by_unit",
    "circle",
    "closed",
    "esc",
    "membership_panel",
    "plane_view",
    "time_series",
    "times",
    "trail_rows",
    "ui",
    "unit_of",
]
