"""One offline design of tests/data/small.toml for every sweep test (133 sets, ~3 s)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def small_prep(small_cfg):
    pytest.importorskip("cvxpy")
    from oatrace.sim import prepare

    return prepare(small_cfg)


@pytest.fixture(scope="session")
def small_prep_mcap(tmp_path_factory, small_prep):
    """A recording of one run on that design (its sets: a --design-from source)."""
    from oatrace.record import McapRecorder
    from oatrace.sim import run

    path = tmp_path_factory.mktemp("design") / "small.mcap"
    with McapRecorder(str(path)) as rec:
        run(small_prep, rec)
    return path
