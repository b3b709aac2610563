"""The seam of the closed-loop experiment: the straight chain's speeds and T_0."""

from __future__ import annotations

import math

import numpy as np
import pytest

from oatrace.controllers.sos.design import terminal_set
from oatrace.controllers.sos.experiment import straight_speeds, terminal
from oatrace.controllers.sos.moving import trims
from oatrace.core import DesignError
from oatrace.models import DynamicUnicycle


@pytest.mark.parametrize("length", [0.7, 2.5, 22.67])
def test_the_ramp_covers_the_line_exactly(length):
    m = DynamicUnicycle()
    v = straight_speeds(length, 0.25, 0.2, m.dt, 400)
    assert v[0] == 0 and v[-1] == 0 and v.max() <= 0.25
    assert m.dt * v.sum() == pytest.approx(length, abs=1e-9)
    h = 2.3
    path = trims(m, v, goal=(5.0, 22.0), heading=h)
    start = np.array([5.0, 22.0]) - length * np.array([math.cos(h), math.sin(h)])
    assert np.allclose(path[-1].centre[:2], start, atol=1e-9)
    assert path[-1].centre[4] == 0  # set n centred at rest: the robot starts from rest


def test_too_many_sets_is_refused():
    with pytest.raises(DesignError, match="max_sets"):
        straight_speeds(22.0, 0.25, 0.2, 0.5, 50)


def test_the_terminal_set_turns_with_the_heading():
    r = (0.1, 0.25, 0.1, 0.1, 0.1, 0.1)
    h = 2.0
    T = terminal(r, 1.0, 2.0, h)
    base = terminal_set(r)
    # a deviation along the heading by the along radius is on the boundary, as at heading 0
    e = np.array([0.1 * math.cos(h), 0.1 * math.sin(h), 0, 0, 0, 0])
    assert e @ T.Q @ e == pytest.approx(1.0)
    across = np.array([-0.25 * math.sin(h), 0.25 * math.cos(h), 0, 0, 0, 0])
    assert across @ T.Q @ across == pytest.approx(1.0)
    assert np.allclose(np.sort(np.linalg.eigvalsh(T.Q)), np.sort(np.linalg.eigvalsh(base.Q)))
    assert T.centre.tolist() == pytest.approx([1.0, 2.0, math.sin(h), math.cos(h), 0, 0])
