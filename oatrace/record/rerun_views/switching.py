"""The rerun view of the switching set-theoretic controller (``settheoretic-switching``).

The families of every scenario and of every switch are ellipsoid families like the
LTI controller's, drawn the same way (`SetTheoreticView`); the scenario in force and
its obstacles are generic (the sink's ``plots/scenario``, ``map/obstacles``); the sets of
every family are coloured by the family's kind (scenario, obstacle, switch).
"""

from __future__ import annotations

from oatrace.record.rerun_views.settheoretic import SetTheoreticView


class SwitchingView(SetTheoreticView):
    """The set-theoretic view, for the switching families (scenario, obstacle, switch)."""


__all__ = ["SwitchingView"]
