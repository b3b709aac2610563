"""What every rerun view draws with: the `Canvas`, the `FamilyView` interface, colours.

The generic sink (`oatrace.record.rerun_sink`) owns one `Canvas` and one `FamilyView`
chosen by the recording's family; the view draws only through the canvas, so it never
touches the sink's lifecycle, buffers of robots' state and inputs, or its sinks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import rerun as rr
import rerun.blueprint as rrb

from oatrace.core import FloatArray
from oatrace.trace import ControllerStep, Features, Message, ModelInfo, World

TIMELINE = "sim_time"
"""Name of the rerun timeline: simulated time, a duration since t = 0."""

# Colours (RGBA).
ENVIRONMENT_COLOR = (90, 90, 90, 255)
OBSTACLE_COLOR = (210, 40, 40, 255)
INACTIVE_OBSTACLE_COLOR = (210, 40, 40, 70)
ACTIVE_SET_COLOR = (20, 70, 220, 255)
TRAIL_COLOR = (0, 0, 0, 255)
ROBOT_COLOR = (255, 140, 0, 255)
PREDICTION_COLOR = (30, 160, 60, 255)
START_COLOR = (30, 160, 60, 255)
GOAL_COLOR = (150, 30, 180, 255)
BOUND_COLOR = (150, 150, 150, 255)
DISC_COLOR = (40, 150, 40, 255)
SAFETY_COLOR = (40, 150, 40, 120)
SERIES_COLORS = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
)


def esc(part: str) -> str:
    """``part`` escaped as one entity-path part."""
    return rr.escape_entity_path_part(str(part))


def ui(points: float) -> npt.ArrayLike:
    """A ``radii=`` value of ``points`` UI points (independent of the map's scale)."""
    return rr.components.Radius.ui_points(points)


def closed(v: FloatArray) -> FloatArray:
    """The (n + 1, 2) closed loop of the (n, 2) vertices ``v``."""
    return np.vstack([v, v[:1]])


def times(t_ns: Sequence[int]) -> rr.TimeColumn:
    """The `TIMELINE` column of the times ``t_ns`` [ns]."""
    return rr.TimeColumn(
        TIMELINE, duration=np.asarray(t_ns, dtype=np.int64).astype("timedelta64[ns]")
    )


def membership_panel() -> rrb.TimeSeriesView:
    """The panel of the steps' claimed index k and promised target k (``plots/membership``)."""
    return rrb.TimeSeriesView(name="Set membership index k (Fig. 6)", origin="/plots/membership")


@dataclass
class Canvas:
    """The recording stream plus what views need to know to draw on it.

    ``models``: ModelInfo by robot id (filled before any view sees a static message).
    ``multi``: several robots, so per-robot entities get a ``/<robot>`` suffix.
    ``outlines``: the 2-D boundary ((n, 2) points) of each set ``(family, index)`` a
    view drew; the sink draws the one a `ControllerStep` claims at ``map/active_set``.
    """

    rec: rr.RecordingStream
    models: dict[str, ModelInfo] = field(default_factory=dict)
    multi: bool = False
    world: World | None = None
    outlines: dict[tuple[str, int], FloatArray] = field(default_factory=dict)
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

    def static(self, entity: str, archetype: rr.AsComponents) -> None:
        """Log ``archetype`` at ``entity`` as static data."""
        self.rec.log(entity, archetype, static=True)

    def once(self, entity: str, archetype: rr.AsComponents) -> None:
        """Log the static styling of ``entity`` the first time it receives data."""
        if entity not in self.styled:
            self.styled.add(entity)
            self.rec.log(entity, archetype, static=True)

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
    ) -> None:
        """One row per time: a batch of (n, 2) strips (possibly empty: nothing drawn then)."""
        self.once(entity, rr.LineStrips2D.from_fields(colors=[color], radii=ui(width)))
        flat = [s for row in rows for s in row]
        lengths = [len(row) for row in rows]
        if labels is not None:
            flat_labels = [x for row in labels for x in row]
            cols = rr.LineStrips2D.columns(strips=flat, labels=flat_labels)
        else:
            cols = rr.LineStrips2D.columns(strips=flat)
        self.rec.send_columns(entity, indexes=[times(t)], columns=cols.partition(lengths))


@dataclass(frozen=True)
class Panels:
    """A view's panels in the right column of the layout.

    ``top``: above the generic "Inputs and bounds" panel; ``middle``: between it and
    "Solver time". The map (left) and the generic panels are the sink's.
    """

    top: tuple[rrb.View, ...] = ()
    middle: tuple[rrb.View, ...] = ()


class FamilyView:
    """The part of the rerun view that belongs to one controller family.

    The generic sink calls, in this order: `static` for every static message (ModelInfo,
    World, EllipsoidSet; after its own drawing of it), `step` and `features` for every
    `ControllerStep` / `Features` (times in ns), `flush` when it sends its buffers, and
    `panels` once, for the layout. This base class is the generic view: it adds nothing.
    """

    def __init__(self, canvas: Canvas) -> None:
        self.canvas = canvas

    def static(self, msg: Message) -> None:
        """Draw what the family reads from a static message (ModelInfo, World, EllipsoidSet)."""

    def step(self, t: int, msg: ControllerStep) -> None:
        """Buffer the family's part of a controller step at time ``t`` [ns]."""

    def features(self, t: int, msg: Features) -> None:
        """Buffer (or draw) the image features of a robot at time ``t`` [ns]."""

    def flush(self) -> None:
        """Send everything buffered (called with the sink's own flush)."""

    def panels(self) -> Panels:
        """The family's panels of the layout."""
        return Panels()


__all__ = [
    "TIMELINE",
    "Canvas",
    "FamilyView",
    "Panels",
    "closed",
    "esc",
    "membership_panel",
    "times",
    "ui",
]
