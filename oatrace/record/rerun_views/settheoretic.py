"""The rerun view of the set-theoretic controller (``settheoretic-lti``, seed 000).

Entities: ``map/sets/<family>``, one per family: the boundaries
``c + chol(P_pp) [cos t, sin t]`` of all its recorded ellipsoids ``T^family_k``, projected
on the position block of the first robot's state, as one static batch of strips coloured
by the family's kind (`oatrace.trace.palette`), more opaque for small k (the sets nearer
the target) and labelled ``"<family> k=<k>"`` on hover. The sink draws the set each step
claims (``map/active_set``, opaque, in the kind's colour) from the outlines this view
registers. Panel: the membership index k and its promised target (Fig. 6 of the paper).
"""

from __future__ import annotations

from oatrace.core import FloatArray
from oatrace.record.rerun_views._base import Canvas, FamilyView, Panels, esc, membership_panel
from oatrace.sets.geometry import ellipse_2d
from oatrace.trace import EllipsoidSet, Message, ModelInfo, SetTheoreticParams

SET_ALPHA = (0.4, 0.08)
"""Opacity of the sets of a family: of its smallest and of its largest index."""


class SetTheoreticView(FamilyView):
    """Ellipsoid families on the map (one entity each), the membership panel on the right."""

    def __init__(self, canvas: Canvas) -> None:
        super().__init__(canvas)
        self._sets: dict[str, dict[int, FloatArray]] = {}
        self._dirty: set[str] = set()

    def static(self, msg: Message) -> None:
        c = self.canvas
        if isinstance(msg, ModelInfo):
            p = msg.params
            if isinstance(p, SetTheoreticParams) and p.switching is not None:
                c.family_kinds.update({f.name: f.kind for f in p.switching.families})
            return
        if not isinstance(msg, EllipsoidSet):
            return
        index = c.pos_index(next(iter(c.models))) if c.models else [0, 1]
        strip = ellipse_2d(msg.center, msg.P, index)
        if strip is None:
            return
        c.outlines[(msg.family, int(msg.index))] = strip
        self._sets.setdefault(msg.family, {})[int(msg.index)] = strip
        self._dirty.add(msg.family)

    def flush(self) -> None:
        c = self.canvas
        for family in sorted(self._dirty):
            sets = self._sets[family]
            ks = sorted(sets)
            top = max(ks[-1], 1)
            hi, lo = SET_ALPHA
            c.static_strips(
                f"map/sets/{esc(family)}",
                [sets[k] for k in ks],
                colors=[c.family_color(family, hi + (lo - hi) * k / top) for k in ks],
                width=0.5,
                labels=[f"{family} k={k}" for k in ks],
            )
        self._dirty.clear()

    def panels(self) -> Panels:
        return Panels(top=(membership_panel(),))


__all__ = ["SET_ALPHA", "SetTheoreticView"]
