"""Nested chains by construction and a tight terminal set (issue 9 items 1 and 3)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("cvxpy")

from oatrace.controllers.settheoretic import SetTheoreticConfig, design
from oatrace.core import ConfigError
from tests.controllers._box_scene import CFG, MODEL, SCENE


def _radius(s):
    """Largest distance [m] of a position in E(c, P) from c's position."""
    return float(np.sqrt(np.linalg.eigvalsh(s.P[:2, :2])[-1]))


@pytest.fixture(scope="module")
def tight():
    return design(MODEL, SCENE, dataclasses.replace(CFG, terminal_radius=0.5))


def test_every_one_step_set_contains_its_predecessor(tight):
    """No set is declared unnested, and each one-step T_k contains T_{k-1} (same centre,
    P_k - P_{k-1} >= 0 to the design tolerance) -- as family_sets checks it -- and to a tenth
    of it, the design's own acceptance (NEST_ACCEPT), so another machine's solve still
    lands inside the checker's tolerance; every LMI re-checks at lambda_min >= 0."""
    from oatrace.controllers.settheoretic.design import ACCEPT_LMI, NEST_ACCEPT
    from oatrace.sets.conditions import containment_lmi, one_step_lmi, rpi_lmi
    assert tight.unnested == () and tight.n_unnested == 0
    n_one_step = 0
    for a, b in zip(tight.sets[:-1], tight.sets[1:], strict=True):
        if b.local_gain:
            continue
        n_one_step += 1
        assert np.allclose(a.center, b.center)
        scale = max(1.0, float(np.max(np.abs(b.P))))
        assert np.linalg.eigvalsh(b.P - a.P)[0] / scale >= -NEST_ACCEPT * CFG.design_tol
    assert n_one_step > 10
    for s in tight.sets:
        for c in s.certificates:
            d = c.data
            X = (rpi_lmi(d["Q"], d["K"], d["lam"][0], d["A"], d["B"], d["G"]) if c.kind == "rpi"
                 else one_step_lmi(d["W"], d["lam"][0], d["M"], d["G"], d["Q_prev"])
                 if c.kind == "one_step" else
                 containment_lmi(d["c_inner"], d["Q_inner"], d["c_outer"], d["Q_outer"],
                                 d["tau"][0]))  # fmt: skip
            assert np.linalg.eigvalsh(0.5 * (X + X.T))[0] >= ACCEPT_LMI, (s.index, c.kind)


def test_the_terminal_set_certifies_the_requested_ultimate_bound(tight, box_free_design):
    """T_0 = the largest RPI set whose positions lie within terminal_radius of the goal."""
    free = box_free_design
    assert _radius(free.sets[0]) > 1.0  # without the bound T_0 is far larger
    assert 0.45 < _radius(tight.sets[0]) <= 0.5
    assert np.allclose(tight.sets[0].center, SCENE.goal)
    s = tight.sets[-1]
    x = SCENE.start - s.center
    assert x @ np.linalg.solve(s.P, x) <= 1.0  # the chain still reaches the start


def test_terminal_radius_must_be_positive():
    with pytest.raises(ConfigError, match="terminal_radius"):
        SetTheoreticConfig(terminal_radius=0.0)
