"""The family-specific parts of the rerun view, one module per controller family.

`FAMILY_VIEWS` is the one table from a recording's family (``RunMeta.extra["controller"]``)
to its view; a family missing from it gets the generic view only (`FamilyView`, which
adds nothing), never another family's. A new family adds one module here and one entry.
"""

from __future__ import annotations

from oatrace.record.rerun_views._base import Canvas, FamilyView, Panels
from oatrace.record.rerun_views.defoort import DefoortView
from oatrace.record.rerun_views.li2005 import Li2005View
from oatrace.record.rerun_views.settheoretic import SetTheoreticView
from oatrace.record.rerun_views.switching import SwitchingView
from oatrace.record.rerun_views.vpc import VpcView

FAMILY_VIEWS: dict[str, type[FamilyView]] = {
    "settheoretic-lti": SetTheoreticView,
    "settheoretic-switching": SwitchingView,
    "vpc": VpcView,
    "defoort": DefoortView,
    "li2005": Li2005View,
}
"""Controller family -> its view class."""


def view_class(family: str) -> type[FamilyView] | None:
    """The view class of ``family``; None when the family has no view (generic view only)."""
    return FAMILY_VIEWS.get(family)


__all__ = [
    "FAMILY_VIEWS",
    "Canvas",
    "FamilyView",
    "Li2005View",
    "Panels",
    "SetTheoreticView",
    "SwitchingView",
    "VpcView",
    "view_class",
]
