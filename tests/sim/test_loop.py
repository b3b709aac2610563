"""The closed loop end to end on the small scene: determinism, faults, recorded content."""

from __future__ import annotations

import pytest

from oatrace.core import Mode
from oatrace.trace import ControllerStep, EllipsoidSet, Event, MemoryRecorder, ModelInfo, State


def _run(cfg, **kw):
    from oatrace.sim import run_experiment

    rec = MemoryRecorder()
    with rec:
        summary = run_experiment(cfg, rec, **kw)
    return rec, summary


def _data(rec: MemoryRecorder) -> list:
    """Recorded data without wall-clock fields."""
    out = []
    for m in rec.messages:
        if isinstance(m, ControllerStep):
            out.append(
                (
                    m.t_ns,
                    m.mode,
                    m.family,
                    m.k,
                    m.target_k,
                    m.stats.status,
                    m.stats.iterations,
                    {k: v.tolist() for k, v in m.decision.items()},
                )
            )
        elif hasattr(m, "z"):
            out.append((m.t_ns, m.z.tolist()))
        elif hasattr(m, "u"):
            out.append((m.t_ns, m.u.tolist()))
        elif isinstance(m, EllipsoidSet):
            out.append((m.family, m.index, m.center.tolist(), m.P.tolist()))
    return out


def test_same_config_and_seed_give_identical_data(small_cfg, small_run):
    pytest.importorskip("cvxpy")
    rec, _ = _run(small_cfg)
    ref = MemoryRecorder()
    ref.messages = small_run[1]
    assert _data(rec) == _data(ref)
    other, _ = _run(small_cfg, seed=small_cfg.seed + 1)
    assert _data(other) != _data(rec)  # the seed matters (the disturbance)


def test_run_reaches_terminal_set_and_records_everything(small_run):
    meta, msgs, summary = small_run
    assert meta.experiment == "small" and meta.config_toml
    assert summary.reached_terminal_at is not None and summary.fallbacks == 0
    kinds = {type(m).__name__ for m in msgs}
    assert {
        "ModelInfo",
        "World",
        "EllipsoidSet",
        "State",
        "Input",
        "ControllerStep",
        "Event",
    } <= kinds
    model = next(m for m in msgs if isinstance(m, ModelInfo))
    assert model.state_names == ("x", "y", "vx", "vy")
    steps = [m for m in msgs if isinstance(m, ControllerStep)]
    assert {Mode.ONLINE_QP, Mode.LOCAL_GAIN} <= {s.mode for s in steps}
    ks = [s.k for s in steps]
    first0 = ks.index(0)
    assert all(a > b for a, b in zip(ks[:first0], ks[1 : first0 + 1], strict=True))
    states = [m for m in msgs if isinstance(m, State)]
    assert len(states) == len(steps) + 1  # the successor of the last step is recorded


def test_forced_solver_failure_is_logged_and_fallback_applied(small_cfg):
    pytest.importorskip("cvxpy")
    rec, summary = _run(small_cfg, fail_at_steps=frozenset({3, 4}))
    steps = rec.of_type(ControllerStep)
    assert [s.fallback for s in steps[:6]] == [False, False, False, True, True, False]
    assert steps[3].mode is Mode.FALLBACK
    ev = [e for e in rec.of_type(Event) if e.kind == "solver_failure"]
    assert len(ev) == 2 and summary.fallbacks == 2

    from oatrace.analysis.certificates import Verdict
    from oatrace.analysis.check import check_recording
    from oatrace.record.reader import recording_from_messages

    res = check_recording(recording_from_messages(rec.messages, dict(rec.meta.extra), None))
    verdicts = {c.name: c.verdict for c in res.certificates}
    assert verdicts["solver_status"] is Verdict.VIOLATED
    # the fallback law kept every constraint: only the solver failure is flagged
    assert verdicts["input_bounds"] is Verdict.HOLDS
    assert verdicts["obstacle_clearance"] is Verdict.HOLDS
