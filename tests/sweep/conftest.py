"""One offline design of tests/data/small.toml for every sweep test (133 sets, ~3 s)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def small_prep(small_cfg):
    pytest.importorskip("cvxpy")
    from oatrace.sim import prepare

    return prepare(small_cfg)
