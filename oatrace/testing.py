"""Conformance checks for user-supplied components (like Gymnasium's ``check_env``).

``check_recorder(factory)``, ``check_controller(ctrl, z0)`` and ``check_model(model)``
raise AssertionError with a clear message when a component breaks its protocol.
Our own sinks, controllers and models are tested with them too.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from oatrace.core import (
    Controller,
    FloatArray,
    Membership,
    Mode,
    SolverStats,
    SolveStatus,
    StepResult,
    to_ns,
)
from oatrace.models import Model
from oatrace.trace import Event, Recorder, RunMeta, State


def check_model(model: Model, *, n_disturbance: int | None = None) -> None:
    """Names, sample time, a 2-D or 3-D position, a deterministic, shape-preserving step.

    n_disturbance: the size of w (default: the columns of ``model.G_w`` if it has one,
    else n).
    """
    assert isinstance(model, Model), "model does not implement oatrace.models.Model"
    n, m = len(model.state_names), len(model.input_names)
    assert n > 0 and m > 0, "state_names and input_names must be non-empty"
    assert model.dt > 0, "dt must be > 0 (seconds)"
    pi = tuple(model.position_index)
    assert len(pi) in (2, 3), f"position_index must name 2 or 3 coordinates, got {pi}"
    assert len(set(pi)) == len(pi) and all(0 <= i < n for i in pi), (
        f"position_index {pi} must be distinct indices of the state (n = {n})"
    )
    q = n_disturbance
    if q is None:
        G_w = getattr(model, "G_w", None)
        q = n if G_w is None else int(np.shape(G_w)[1])
    rng = np.random.default_rng(0)
    z, u, w = rng.standard_normal(n), rng.standard_normal(m), np.zeros(q)
    z1 = model.step(z, u, w)
    assert np.shape(z1) == (n,), f"step must return shape ({n},), got {np.shape(z1)}"
    assert np.all(np.isfinite(z1)), "step must return a finite state"
    assert np.array_equal(z1, model.step(z, u, w)), "step must be deterministic"


def check_controller(
    ctrl: object,
    z0: FloatArray,
    *,
    steps: int = 3,
    scenario: int = 0,
    n_inputs: int | None = None,
    dt: float = 1.0,
) -> None:
    """The `oatrace.core.Controller` protocol, by type and by behaviour.

    ``reset(z0, seed=0)`` then ``steps`` calls ``step(i dt, z0, scenario)`` must return
    well-formed `StepResult`s (a `Mode`, `SolverStats` with a `SolveStatus`, a finite 1-D
    input of ``n_inputs`` entries if given, a `Membership` or None, finite decision
    values), and a second ``reset`` with the same seed must give the same inputs.
    """
    assert isinstance(ctrl, Controller), (
        f"{type(ctrl).__name__} does not implement oatrace.core.Controller "
        "(reset(z0, *, seed=None), step(t, z, scenario) -> StepResult)"
    )
    z0 = np.asarray(z0, dtype=float)

    def episode() -> list[FloatArray]:
        ctrl.reset(z0.copy(), seed=0)
        us = []
        for i in range(steps):
            r = ctrl.step(i * dt, z0.copy(), scenario)
            _check_result(r, n_inputs)
            us.append(np.asarray(r.u, float))
        return us

    first, again = episode(), episode()
    for i, (a, b) in enumerate(zip(first, again, strict=True)):
        assert np.array_equal(a, b), (
            f"step {i}: u {a.tolist()} after reset(seed=0) differs from {b.tolist()} after a "
            "second reset(seed=0): a controller's run state must be reset"
        )


def _check_result(r: object, n_inputs: int | None) -> None:
    assert isinstance(r, StepResult), f"step must return StepResult, got {type(r).__name__}"
    assert isinstance(r.mode, Mode), "StepResult.mode must be a Mode"
    assert isinstance(r.stats, SolverStats) and isinstance(r.stats.status, SolveStatus), (
        "StepResult.stats must be SolverStats with a SolveStatus"
    )
    assert np.ndim(r.u) == 1 and np.all(np.isfinite(r.u)), "u must be a finite 1-D array"
    if n_inputs is not None:
        assert np.shape(r.u) == (n_inputs,), f"u must have shape ({n_inputs},), got {np.shape(r.u)}"
    assert r.membership is None or isinstance(r.membership, Membership), (
        "StepResult.membership must be a Membership or None"
    )
    assert isinstance(r.fallback, bool), "StepResult.fallback must be a bool"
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
