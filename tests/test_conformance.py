"""Our own components pass the conformance checks we ship for users (oatrace.testing):
every family's controller (on its committed design, so no solver designs here), every
model, a 3-D double integrator with a trivial controller, and every recorder."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from oatrace.core import FloatArray, Mode, SolverStats, StepResult
from oatrace.models import LinearModel, double_integrator
from oatrace.testing import check_controller, check_model, check_recorder
from oatrace.trace import MemoryRecorder, ModelInfo

ROOT = Path(__file__).resolve().parent.parent


def _recorded(name: str):
    """The `Prepared` of a committed recording (its design as recorded, not recomputed)."""
    from oatrace.record import load
    from oatrace.sim import parse_experiment, prepare_from_recorded

    rec = load(str(ROOT / "recordings" / f"{name}.mcap"))
    cfg = parse_experiment(rec.config_toml, origin=name)
    return prepare_from_recorded(cfg, rec.sets, rec.models)


@pytest.mark.parametrize("name", ["lti-single", "franze2015-lti", "vpc2020-omega1"])
def test_every_family_controller(name):
    if name.startswith("vpc"):
        pytest.importorskip("casadi")
    prep = _recorded(name)
    robots = prep.cfg.spec.robots
    ctrls = prep.family.controllers(prep, robots, fail_at_steps=frozenset())
    assert set(ctrls) == set(robots)
    plant = prep.family.plant(prep, robots[0])
    info = next(m for m in prep.family.params(prep, robots) if isinstance(m, ModelInfo))
    check_controller(ctrls[robots[0]], plant.z0, n_inputs=len(info.input_names), dt=plant.dt)


def test_models(small_cfg):
    from oatrace.sim import load_experiment
    from oatrace.sim._lti import build_model
    from oatrace.sim._vpc import build_model_from

    check_model(build_model(small_cfg))
    vpc = load_experiment(str(ROOT / "experiments" / "vpc2020-omega1.toml"))
    check_model(build_model_from(vpc.spec.model, vpc.spec.world))


@dataclass
class SaturatedPd:
    """u = clip(-kp (p - p*) - kd v): the trivial controller of a double integrator of any
    dimension (position z[:d], velocity z[d:])."""

    model: LinearModel
    goal: FloatArray
    kp: float = 0.5
    kd: float = 1.0

    def reset(self, z0: FloatArray, *, seed: int | None = None) -> None:
        del z0, seed

    def step(self, t: float, z: FloatArray, scenario: int) -> StepResult:
        del t, scenario
        d = len(self.model.position_index)
        u = -self.kp * (z[:d] - self.goal) - self.kd * z[d:]
        return StepResult(u=np.clip(u, self.model.u_lower, self.model.u_upper),
                          mode=Mode.LOCAL_GAIN, stats=SolverStats.none())


def test_a_3d_model_and_controller_conform():
    m = double_integrator(dt=0.1, a_max=1.0, v_max=2.0, w_bound=0.0, dim=3)
    check_model(m)
    assert m.position_index == (0, 1, 2) and m.input_names == ("ax", "ay", "az")
    check_controller(SaturatedPd(m, np.array([1.0, -1.0, 2.0])), np.zeros(6), n_inputs=3)


def test_the_planar_double_integrator_is_unchanged():
    m = double_integrator(dt=0.5, a_max=0.5, v_max=0.4, w_bound=0.005)
    assert m.state_names == ("x", "y", "vx", "vy") and m.position_index == (0, 1)
    np.testing.assert_array_equal(m.A, [[1, 0, 0.5, 0], [0, 1, 0, 0.5], [0, 0, 1, 0],
                                        [0, 0, 0, 1]])
    np.testing.assert_array_equal(m.state_H, [[0, 0, 1, 0], [0, 0, -1, 0], [0, 0, 0, 1],
                                              [0, 0, 0, -1]])


def test_conformance_check_catches_broken_controllers():
    m = double_integrator(dt=0.1, a_max=1.0, v_max=2.0, w_bound=0.0, dim=3)

    class NoStep:
        def reset(self, z0, *, seed=None):
            pass

    with pytest.raises(AssertionError, match="does not implement oatrace.core.Controller"):
        check_controller(NoStep(), np.zeros(6))

    @dataclass
    class Drifting(SaturatedPd):  # reset forgets to clear its run state
        n: int = 0

        def step(self, t: float, z: FloatArray, scenario: int) -> StepResult:
            self.n += 1
            return super().step(t, z + 0.01 * self.n, scenario)

    with pytest.raises(AssertionError, match="must be reset"):
        check_controller(Drifting(m, np.zeros(3)), np.zeros(6))
    with pytest.raises(AssertionError, match=r"shape \(2,\)"):
        check_controller(SaturatedPd(m, np.zeros(3)), np.zeros(6), n_inputs=2)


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


def test_conformance_check_catches_a_broken_recorder():
    class Broken:  # no close, no context manager
        def open(self, meta):
            pass

        def write(self, msg):
            pass

    with pytest.raises(AssertionError, match="Recorder"):
        check_recorder(Broken)
