"""Our own components pass the conformance checks we ship for users (oatrace.testing)."""

from __future__ import annotations

import pytest

from oatrace.testing import check_controller, check_model, check_recorder
from oatrace.trace import MemoryRecorder


def test_models(small_cfg):
    from oatrace.sim._lti import build_model

    check_model(build_model(small_cfg))


def test_memory_and_mcap_recorders(tmp_path):
    from oatrace.record import McapRecorder

    check_recorder(MemoryRecorder)
    n = iter(range(100))
    check_recorder(lambda: McapRecorder(str(tmp_path / f"c{next(n)}.mcap")))


def test_rerun_recorder(tmp_path):
    pytest.importorskip("rerun")
    from oatrace.record import RerunRecorder

    n = iter(range(100))
    check_recorder(lambda: RerunRecorder(str(tmp_path / f"c{next(n)}.rrd")))


def test_settheoretic_controller(small_cfg):
    pytest.importorskip("cvxpy")
    from oatrace.controllers.settheoretic import SetTheoreticController
    from oatrace.sim import prepare

    prep = prepare(small_cfg)
    ctrl = SetTheoreticController(prep.design, prep.model, prep.ccfg)
    check_controller(ctrl, small_cfg.world.start)


def test_conformance_check_catches_a_broken_recorder():
    class Broken:  # no close, no context manager
        def open(self, meta):  # noqa: ANN001
            pass

        def write(self, msg):  # noqa: ANN001
            pass

    with pytest.raises(AssertionError, match="Recorder"):
        check_recorder(Broken)
