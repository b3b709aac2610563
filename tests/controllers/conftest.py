"""The design of the shared one-box scene (tests/controllers/_box_scene.py), made once."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def box_free_design():
    """``design(MODEL, SCENE, CFG)`` of the one-box scene, unperturbed (read it, never
    change it: every test that requests it gets this same object)."""
    pytest.importorskip("cvxpy")
    from oatrace.controllers.settheoretic import design
    from tests.controllers._box_scene import CFG, MODEL, SCENE

    return design(MODEL, SCENE, CFG)
