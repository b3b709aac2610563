"""The seam of the closed-loop experiment: the family is the guide chain, refused past max_sets."""

from __future__ import annotations

import numpy as np
import pytest

from oatrace.controllers.sos.experiment import FamilySpec, design_family
from oatrace.controllers.sos.guide import guide_trims
from oatrace.core import DesignError
from oatrace.models import DynamicUnicycle

FRANZE = np.array([[20.0, 5.0], [18.0, 19.0], [5.0, 22.0]])


def test_too_many_sets_is_refused_before_any_solve():
    m = DynamicUnicycle()
    n = len(guide_trims(m, FRANZE, 0.25, 0.05, 4.0)) - 1
    with pytest.raises(DesignError, match=f"needs {n} sets .* max_sets = 50"):
        design_family(m, FamilySpec(FRANZE, max_sets=50))
