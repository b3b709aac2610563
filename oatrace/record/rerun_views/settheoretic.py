"""The rerun view of the set-theoretic controller (``settheoretic-lti``, seed 000).

Entities: ``map/sets/<family>/<index>``, the boundary ``c + chol(P_pp) [cos t, sin t]``
of every recorded ellipsoid ``T^family_index`` (static, translucent), projected on the
position block of the first robot's state. The sink draws the set each step claims
(``map/active_set``) from the outlines this view registers. Panel: the membership index
k and its promised target (Fig. 6 of the paper).
"""

from __future__ import annotations

import rerun as rr

from oatrace.record.rerun_views._base import FamilyView, Panels, esc, membership_panel, ui
from oatrace.sets.geometry import ellipse_2d
from oatrace.trace import EllipsoidSet, Message

SET_COLOR = (40, 100, 230, 90)


class SetTheoreticView(FamilyView):
    """Ellipsoid families on the map, the membership panel on the right."""

    def static(self, msg: Message) -> None:
        if not isinstance(msg, EllipsoidSet):
            return
        c = self.canvas
        index = c.pos_index(next(iter(c.models))) if c.models else [0, 1]
        strip = ellipse_2d(msg.center, msg.P, index)
        if strip is None:
            return
        c.outlines[(msg.family, int(msg.index))] = strip
        c.static(
            f"map/sets/{esc(msg.family)}/{int(msg.index)}",
            rr.LineStrips2D([strip], colors=[SET_COLOR], radii=ui(0.75)),
        )

    def panels(self) -> Panels:
        return Panels(middle=(membership_panel(),))


__all__ = ["SetTheoreticView"]
