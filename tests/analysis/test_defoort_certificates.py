"""Certificates of the defoort family: every one holds on a small run and is violated by a
recording tampered to break exactly its promise (the run itself is solver-dependent: scipy)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from oatrace.analysis.certificates import Verdict, suite_for
from oatrace.analysis.certificates.defoort import (
    defoort_arrival,
    defoort_clearance,
    defoort_conflict_sets,
    defoort_links,
    defoort_perturbation,
    defoort_plans,
    defoort_separation,
    defoort_tracking,
)
from oatrace.record.reader import recording_from_messages
from oatrace.trace import ControllerStep, Input, MemoryRecorder, Prediction, State

ROOT = Path(__file__).resolve().parents[2]
SMALL = ROOT / "tests" / "data" / "defoort_small.toml"


def _run(fail_at_steps=frozenset()):
    from oatrace.sim import load_experiment
    from oatrace.sim.loop import run_experiment

    cfg = load_experiment(str(SMALL))
    m = MemoryRecorder()
    run_experiment(cfg, m, fail_at_steps=fail_at_steps)
    assert m.meta is not None
    return m.messages, {**m.meta.extra, "experiment": cfg.name}, cfg.source


@pytest.fixture(scope="module")
def small():
    return _run()


def _rec(run, msgs=None):
    messages, meta, toml = run
    return recording_from_messages(messages if msgs is None else msgs, meta, toml)


def _tamper(run, cls, robot, pred, fn):
    """The run's messages with fn applied to every message of class cls of robot whose time
    satisfies pred(t_ns)."""
    out = []
    for m in run[0]:
        if isinstance(m, cls) and m.robot == robot and pred(m.t_ns):
            m = fn(m)
        out.append(m)
    return out


def _state_at(run, robot, t_ns):
    return next(m for m in run[0] if isinstance(m, State) and m.robot == robot
                and m.t_ns == t_ns)


def test_every_certificate_but_arrival_holds_on_the_small_run(small):
    rec = _rec(small)
    verdicts = {c(rec).name: c(rec).verdict for c in suite_for(rec)}
    assert verdicts.pop("defoort_arrival") is Verdict.VIOLATED  # 5 s: not there yet
    assert set(verdicts.values()) == {Verdict.HOLDS}, verdicts
    assert defoort_tracking(rec).values["max_error_m"] < 0.06


def test_separation_violated_when_two_robots_meet(small):
    t = 2_000_000_000
    a = _state_at(small, "a", t)
    msgs = _tamper(small, State, "b", lambda x: x == t,
                   lambda m: dataclasses.replace(m, z=a.z + np.array([0.2, 0.0, 0.0])))
    c = defoort_separation(_rec(small, msgs))
    assert c.verdict is Verdict.VIOLATED and "a-b" in (c.where or "")


def test_links_violated_when_a_robot_strays(small):
    msgs = _tamper(small, State, "c", lambda x: x == 3_000_000_000,
                   lambda m: dataclasses.replace(m, z=m.z + np.array([0.0, -1.0, 0.0])))
    c = defoort_links(_rec(small, msgs))
    assert c.verdict is Verdict.VIOLATED and "a-c" in (c.where or "")


def test_clearance_violated_inside_a_disc(small):
    msgs = _tamper(small, State, "b", lambda x: x == 2_500_000_000,
                   lambda m: dataclasses.replace(m, z=np.array([2.2, 2.3, 0.0])))
    assert defoort_clearance(_rec(small, msgs)).verdict is Verdict.VIOLATED


def test_perturbation_violated_by_a_wrong_input(small):
    msgs = _tamper(small, Input, "a", lambda x: x == 1_000_000_000,
                   lambda m: dataclasses.replace(m, u=m.u + np.array([0.1, 0.0])))
    c = defoort_perturbation(_rec(small, msgs))
    assert c.verdict is Verdict.VIOLATED and "robot a" in (c.where or "")


def test_plans_violated_when_a_plan_breaks_its_constraints(small):
    """A plan moved by 0.3 m (prediction and control points alike): its compatibility with
    the plan announced before, and its start, fail."""
    t = 1_200_000_000

    def shift_step(m):
        d = dict(m.decision)
        d["ctrl"] = d["ctrl"] + np.array([0.3, 0.0])
        return dataclasses.replace(m, decision=d)

    msgs = _tamper(small, ControllerStep, "a", lambda x: x == t, shift_step)
    msgs = _tamper((msgs, *small[1:]), Prediction, "a", lambda x: x == t,
                   lambda m: dataclasses.replace(
                       m, states=m.states + np.array([0.3, 0.0, 0.0])))
    c = defoort_plans(_rec(small, msgs))
    assert c.verdict is Verdict.VIOLATED and "robot a" in (c.where or "")


def test_plans_violated_when_the_announced_plan_is_not_the_solved_one(small):
    msgs = _tamper(small, Prediction, "b", lambda x: x == 800_000_000,
                   lambda m: dataclasses.replace(
                       m, states=m.states + np.array([0.0, 0.01, 0.0])))
    c = defoort_plans(_rec(small, msgs))
    assert c.verdict is Verdict.VIOLATED and "prediction" in (c.where or "")


def _drop(m, q):
    d = dict(m.decision)
    if "coll" in d:
        d["coll"] = d["coll"].copy()
        d["coll"][q] = 0.0
    return dataclasses.replace(m, decision=d)


def test_conflict_sets_sound_when_a_dropped_pair_stays_apart(small):
    """b and c stay > 1 m apart: dropping them from each other's collision sets is sound."""
    msgs = _tamper(small, ControllerStep, "b", lambda x: True, lambda m: _drop(m, 2))
    c = defoort_conflict_sets(_rec(small, msgs))
    assert c.verdict is Verdict.HOLDS and c.values["dropped"] > 0


def test_conflict_sets_violated_when_a_dropped_pair_meets(small):
    t = 2_000_000_000
    b = _state_at(small, "b", t)
    msgs = _tamper(small, ControllerStep, "b", lambda x: True, lambda m: _drop(m, 2))
    msgs = _tamper((msgs, *small[1:]), State, "c", lambda x: x == t,
                   lambda m: dataclasses.replace(m, z=b.z + np.array([0.0, -0.1, 0.0])))
    c = defoort_conflict_sets(_rec(small, msgs))
    assert c.verdict is Verdict.VIOLATED and "without c" in (c.where or "")


def test_tracking_violated_off_the_tube(small):
    msgs = _tamper(small, State, "a", lambda x: x == 3_000_000_000,
                   lambda m: dataclasses.replace(m, z=m.z + np.array([0.0, 0.1, 0.0])))
    c = defoort_tracking(_rec(small, msgs))
    assert c.verdict is Verdict.VIOLATED and "robot a" in (c.where or "")


def test_tracking_violated_when_the_reference_is_not_the_plan(small):
    def move_ref(m):
        d = dict(m.decision)
        d["q_ref"] = d["q_ref"] + np.array([0.0, 0.02, 0.0])
        return dataclasses.replace(m, decision=d)

    msgs = _tamper(small, ControllerStep, "c", lambda x: x == 300_000_000, move_ref)
    assert defoort_tracking(_rec(small, msgs)).verdict is Verdict.VIOLATED


def test_arrival_holds_at_the_targets(small):
    from oatrace.trace import ModelInfo
    from oatrace.trace._params import DefoortParams

    last = max(m.t_ns for m in small[0] if isinstance(m, State))
    finals = {m.robot: m for m in small[0] if isinstance(m, State) and m.t_ns == last}

    def goals_at_end(m):
        if isinstance(m, ModelInfo) and isinstance(m.params, DefoortParams):
            g = np.array([finals[r].z[:2] for r in m.params.robots]) + 0.05
            return dataclasses.replace(m, params=dataclasses.replace(m.params, goals=g))
        return m

    c = defoort_arrival(_rec(small, [goals_at_end(m) for m in small[0]]))
    assert c.verdict is Verdict.HOLDS
    assert defoort_arrival(_rec(small)).verdict is Verdict.VIOLATED


def test_a_forced_solver_failure_is_a_violated_status():
    run = _run(fail_at_steps=frozenset({8}))
    rec = _rec(run)
    status = next(c(rec) for c in suite_for(rec) if c.__name__ == "defoort_solver_status")
    assert status.verdict is Verdict.VIOLATED
    # the kept plan is still re-checked against what was announced
    assert defoort_plans(rec).values["fallbacks"] >= 3.0  # the three robots of step 8


def test_the_rerun_view_draws_links_and_circles(small, tmp_path):
    pytest.importorskip("rerun")
    from oatrace.record import McapRecorder
    from oatrace.record.view import view
    from oatrace.trace import RunMeta

    messages, meta, toml = small
    path = tmp_path / "d.mcap"
    with McapRecorder(str(path)) as r:
        r.open(RunMeta(experiment="defoort-small", seed=1, config_toml=toml, config_hash="x",
                       extra=meta))
        for m in messages:
            r.write(m)
    out = view(str(path), rrd_out=str(tmp_path / "d.rrd"))
    assert Path(out).stat().st_size > 20_000


def test_plans_inconclusive_when_an_announced_plan_is_missing(small):
    msgs = [m for m in small[0] if not (isinstance(m, Prediction) and m.robot == "b"
                                        and m.t_ns == 800_000_000)]
    c = defoort_plans(_rec(small, msgs))
    assert c.verdict is Verdict.INCONCLUSIVE and "missing" in c.reason


def test_ism_violated_when_the_surface_is_not_the_integral(small):
    def bump(m):
        d = dict(m.decision)
        d["s"] = d["s"] + np.array([0.001, 0.0])
        return dataclasses.replace(m, decision=d)

    from oatrace.analysis.certificates.defoort import defoort_ism

    assert defoort_ism(_rec(small)).verdict is Verdict.HOLDS
    msgs = _tamper(small, ControllerStep, "a", lambda x: x == 2_000_000_000, bump)
    c = defoort_ism(_rec(small, msgs))
    assert c.verdict is Verdict.VIOLATED and "robot a" in (c.where or "")
