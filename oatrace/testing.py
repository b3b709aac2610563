"""Conformance checks for user-supplied components (like Gymnasium's ``check_env``).

``check_recorder(factory)``, ``check_controller(ctrl, z0)`` and ``check_model(model)``
raise AssertionError with a clear message when a component breaks its protocol.
Our own sinks, controllers and models are tested with them too.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from oatrace.core import Mode, SolverStats, SolveStatus, StepResult, to_ns
from oatrace.models import Model
from oatrace.trace import Event, Recorder, RunMeta, State


def check_model(model: Model) -> None:
    """Names, sample time and a deterministic, shape-preserving step."""
    assert isinstance(model, Model), "model does not implement oatrace.models.Model"
    n, m = len(model.state_names), len(model.input_names)
    assert n > 0 and m > 0, "state_names and input_names must be non-empty"
    assert model.dt > 0, "dt must be > 0 (seconds)"
    assert len(model.position_index) == 2, "position_index must name the two planar coordinates"
    z, u = np.zeros(n), np.zeros(m)
    w = np.zeros(getattr(model, "G_w", np.zeros((n, n))).shape[1])
    z1 = model.step(z, u, w)
    assert np.shape(z1) == (n,), f"step must return shape ({n},), got {np.shape(z1)}"
    assert np.array_equal(z1, model.step(z, u, w)), "step must be deterministic"


def check_controller(ctrl: object, z0: np.ndarray, *, steps: int = 3, scenario: int = 0) -> None:
    """reset(z0, seed=) then step(t, z, scenario) returns a well-formed StepResult."""
    assert hasattr(ctrl, "reset") and hasattr(ctrl, "step"), "controller needs reset() and step()"
    ctrl.reset(z0, seed=0)
    for i in range(steps):
        r = ctrl.step(float(i), z0, scenario)
        assert isinstance(r, StepResult), f"step must return StepResult, got {type(r).__name__}"
        assert isinstance(r.mode, Mode), "StepResult.mode must be a Mode"
        assert isinstance(r.stats, SolverStats) and isinstance(r.stats.status, SolveStatus)
        assert np.ndim(r.u) == 1 and np.all(np.isfinite(r.u)), "u must be a finite 1-D array"
        for k, v in r.decision.items():
            assert np.all(np.isfinite(np.asarray(v, float))), f"decision {k} must be finite"


def check_recorder(factory: Callable[[], Recorder]) -> None:
    """Context manager, open/write/close lifecycle, close idempotent, closes on exceptions."""
    meta = RunMeta(experiment="conformance", seed=0, config_toml="", config_hash="0")
    rec = factory()
    assert isinstance(rec, Recorder), "sink does not implement oatrace.trace.Recorder"
    with rec as r:
        r.open(meta)
        for i in range(3):
            r.write(State(t_ns=to_ns(0.5 * i), robot="r", z=np.arange(4.0) + i))
        r.write(Event(t_ns=to_ns(1.0), level="info", kind="end", text="end"))
    rec.close()  # idempotent
    rec2 = factory()
    try:
        with rec2 as r:
            r.open(meta)
            r.write(State(t_ns=0, robot="r", z=np.zeros(4)))
            raise RuntimeError("boom")
    except RuntimeError:
        pass
    rec2.close()
