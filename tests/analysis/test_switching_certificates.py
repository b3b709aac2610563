"""The switching certificates on the committed recording and on a closed-loop run of its
design; each must catch a recording that violates it (seed 000 §4.3, Steps 1-15, Prop. 4)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from oatrace.analysis.certificates import (
    SWITCHING_CERTIFICATES,
    Verdict,
    claimed_set_clearance,
    completeness,
    displacement,
    family_sets,
    family_transitions,
    obstacle_clearance,
    scenario_changes,
    suite_for,
    switching_admissible,
    uub_switching,
)
from oatrace.record.reader import load, recording_from_messages
from oatrace.trace import (
    ControllerStep,
    EllipsoidSet,
    ModelInfo,
    ScenarioChange,
    ScenarioEdge,
    State,
)

ROOT = Path(__file__).resolve().parents[2]
REC = ROOT / "recordings" / "franze2015-lti.mcap"
META = {"controller": "settheoretic-switching"}


@pytest.fixture(scope="module")
def committed():
    return load(str(REC))


@pytest.fixture(scope="module")
def run_msgs(committed):
    from oatrace.sim import load_experiment, run
    from oatrace.sim._switching import families_from_sets
    from oatrace.trace import MemoryRecorder

    cfg = load_experiment(str(ROOT / "experiments" / "franze2015-lti.toml"))
    prep = families_from_sets(cfg, committed.sets, committed.models["robot0"].params.switching)
    mem = MemoryRecorder()
    with mem:
        run(prep, mem)
    return cfg.source, list(mem.messages)


def _rec(src, msgs):
    return recording_from_messages(msgs, META, src)


def _replace(msgs, pred, **changes):
    out = list(msgs)
    j = next(i for i, m in enumerate(out) if pred(m))
    out[j] = dataclasses.replace(out[j], **changes)
    return out


def _with_switching(msgs, mi, **changes):
    """msgs with the ModelInfo mi's recorded SwitchingParams changed (dataclasses.replace)."""
    p = mi.params
    sw = dataclasses.replace(p.switching, **changes)
    return _replace(msgs, lambda m: m is mi, params=dataclasses.replace(p, switching=sw))


def _unnested(mi, family):
    return next(set(f.unnested) for f in mi.params.switching.families if f.name == family)


def test_committed_recording_certifies_and_tells_the_story(committed):
    assert suite_for(committed) == (completeness, *SWITCHING_CERTIFICATES)
    for cert in SWITCHING_CERTIFICATES:
        c = cert(committed)
        assert c.verdict is Verdict.HOLDS, (c.name, c.where, c.reason)
        if cert is family_sets:
            # nested by construction: no set declared or found unnested
            assert c.values["unnested"] == 0 and c.values["declared_unnested"] == 0
    steps = committed.steps()
    sc = committed.scenarios()
    t_sw = float(sc["t"].iloc[1])
    # requested at 56 s (the paper's time) while z(t) lies in no set of O2: deferred
    ev = committed.events()
    deferred = ev[ev["kind"] == "scenario_deferred"]
    assert len(deferred) == 1 and float(deferred["t"].iloc[0]) == 56.0 and t_sw > 56.0
    # until the change O1 is in force and T^1 is followed ...
    before = steps[(steps["t"] >= 56.0) & (steps["t"] < t_sw)]
    assert set(before["family"]) == {"scenario1"} and set(before["scenario"]) == {1}
    # ... at the change the state is in a family of O2 (curr = 2 at once), then T^2
    at = steps[steps["t"] == t_sw].iloc[0]
    assert int(at["scenario"]) == 2 and at["family"].startswith(("switch2_", "obstacle2_"))
    fams = steps[(steps["t"] >= t_sw) & (steps["t"] < float(sc["t"].iloc[2]))]["family"].tolist()
    runs = [f for i, f in enumerate(fams) if i == 0 or fams[i - 1] != f]
    # the paper's Fig. 6: T^1 -> the switching family -> T^2 (see the README), after a few
    # steps in the ring of Ob2_1 while z(t) is in no set of the switching family yet (Steps
    # 1-10 take the obstacle family then; family_transitions replays that choice)
    assert runs[-2:] == ["switch2_1", "scenario2"] and runs[:-2] in ([], ["obstacle2_1"]), runs


def test_run_of_the_committed_design_certifies(run_msgs):
    rec = _rec(*run_msgs)
    for cert in (scenario_changes, switching_admissible, family_transitions,
                 claimed_set_clearance, displacement, uub_switching):
        assert cert(rec).verdict is Verdict.HOLDS, cert.__name__


def test_scenario_change_too_close_or_not_an_edge(run_msgs):
    src, msgs = run_msgs
    ch = [m for m in msgs if isinstance(m, ScenarioChange)][1]
    # the robot 0.1 m from Ob2_1 (right face x = 12) when the change to O2 fires
    bad = _replace(msgs, lambda m: isinstance(m, State) and m.t_ns == ch.t_ns,
                   z=np.array([12.1, 19.0, 0.0, 0.0]))
    c = scenario_changes(_rec(src, bad))
    assert c.verdict is Verdict.VIOLATED and "Assumption 2" in c.reason
    # a graph without the switch 2 -> 1
    mi = next(m for m in msgs if isinstance(m, ModelInfo))
    bad = _with_switching(msgs, mi, graph=(ScenarioEdge(1, 2),))
    assert scenario_changes(_rec(src, bad)).verdict is Verdict.VIOLATED


def test_family_transition_not_the_rule(run_msgs):
    src, msgs = run_msgs
    steps = [m for m in msgs if isinstance(m, ControllerStep)]
    # claim the obstacle family where Steps 4-6 give the scenario sequence: relabel a
    # scenario1 step as curr = 2 (the logged scenario must be the replayed curr)
    s = next(m for m in steps if m.family == "scenario1" and m.t_ns > 10**10)
    bad = _replace(msgs, lambda m: m is s, scenario=2)
    c = family_transitions(_rec(src, bad))
    assert c.verdict is Verdict.VIOLATED and "Steps 1-10" in c.reason
    # stay in the obstacle family although the state is in a switching family (Step 7)
    sw = next(m for m in steps if m.family.startswith("switch") or m.family == "scenario2")
    bad = _replace(msgs, lambda m: m is sw, family="obstacle2_1")
    assert family_transitions(_rec(src, bad)).verdict is Verdict.VIOLATED


def test_displacement_bound(run_msgs):
    src, msgs = run_msgs
    mi = next(m for m in msgs if isinstance(m, ModelInfo))
    bad = _with_switching(msgs, mi, eps=0.1)
    c = displacement(_rec(src, bad))
    assert c.verdict is Verdict.VIOLATED and c.margin < 0


def test_uub_union_and_terminal(run_msgs):
    src, msgs = run_msgs
    st = [m for m in msgs if isinstance(m, State)][40]
    bad = _replace(msgs, lambda m: m is st, z=np.array([24.0, 1.0, 0.0, 0.0]))
    c = uub_switching(_rec(src, bad))
    assert c.verdict is Verdict.VIOLATED and "outside every family" in c.reason
    last = [m for m in msgs if isinstance(m, State)][-1]
    bad = _replace(msgs, lambda m: m is last, z=np.array([24.0, 28.0, 0.0, 0.0]))
    assert uub_switching(_rec(src, bad)).verdict is Verdict.VIOLATED


def test_clearance_against_the_new_scenario_at_the_change(run_msgs):
    """The sample at which O1 -> O2 fires is checked against both scenarios."""
    src, msgs = run_msgs
    ch = [m for m in msgs if isinstance(m, ScenarioChange)][1]
    rec = _rec(src, msgs)
    ob = next(o for o in rec.world.obstacles if o.name == "Ob2_1")
    inside = np.array([10.0, 19.0])
    assert np.all(ob.H @ inside <= ob.g)
    bad = _replace(msgs, lambda m: isinstance(m, State) and m.t_ns == ch.t_ns,
                   z=np.array([*inside, 0.0, 0.0]))
    c = obstacle_clearance(_rec(src, bad))
    assert c.verdict is Verdict.VIOLATED and "Ob2_1" in c.where


def test_family_sets_nesting_and_eps(run_msgs):
    src, msgs = run_msgs
    # shrink a one-step set that is declared nested: T_{k-1} no longer inside T_k
    mi = next(m for m in msgs if isinstance(m, ModelInfo))
    declared = _unnested(mi, "scenario2")
    s = next(m for m in msgs if isinstance(m, EllipsoidSet) and m.family == "scenario2"
             and not m.local_gain and m.index > 1 and m.index not in declared
             and (m.index + 1) not in declared)
    bad = _replace(msgs, lambda m: m is s, P=0.5 * s.P, W=0.5 * s.W)
    assert family_sets(_rec(src, bad)).verdict is Verdict.VIOLATED
    # a recorded eps larger than (38)-(41) give
    bad = _with_switching(msgs, mi, eps=5.0)
    c = family_sets(_rec(src, bad))
    assert c.verdict is Verdict.VIOLATED and "(38)-(41)" in c.where


def _declare_all_unnested(msgs):
    """Copy of msgs whose ModelInfo declares every one-step set of every family unnested."""
    idx: dict[str, list[int]] = {}
    for m in msgs:
        if isinstance(m, EllipsoidSet) and not m.local_gain and m.index > 0:
            idx.setdefault(m.family, []).append(int(m.index))
    mi = next(m for m in msgs if isinstance(m, ModelInfo))
    fams = tuple(dataclasses.replace(f, unnested=tuple(idx.get(f.name, f.unnested)))
                 for f in mi.params.switching.families)
    return _with_switching(msgs, mi, families=fams)


def test_declared_unnested_sets_are_not_exempt(run_msgs):
    """A recording cannot switch the nesting check off by declaring its sets unnested."""
    src, msgs = run_msgs
    honest = family_sets(_rec(src, msgs))
    assert honest.verdict is Verdict.HOLDS and honest.values["unnested"] == 0
    # declaring everything unnested changes nothing about the sets: still every one nested
    c = family_sets(_rec(src, _declare_all_unnested(msgs)))
    assert c.values["unnested"] == 0
    # shrink a one-step set: it no longer contains its predecessor. Claimed nested ->
    # violated; declared unnested -> counted, and not HOLDS (the design says it dropped it)
    fam = {m.index: m for m in msgs if isinstance(m, EllipsoidSet) and m.family == "scenario2"}
    s = next(m for i, m in sorted(fam.items()) if i > 1 and not m.local_gain
             and i + 1 in fam and not fam[i + 1].local_gain)  # no containment rests on s
    shrunk = _replace(msgs, lambda m: m is s, P=0.5 * s.P, W=0.5 * s.W)
    assert family_sets(_rec(src, shrunk)).verdict is Verdict.VIOLATED  # claimed nested
    c = family_sets(_rec(src, _declare_all_unnested(shrunk)))
    assert c.verdict is Verdict.INCONCLUSIVE, (c.where, c.reason)
    assert c.values["unnested"] == 1
    assert "not nested" in c.reason and "dropped by the design" in c.reason


def test_new_equilibrium_set_needs_its_containment_certificate(run_msgs):
    src, msgs = run_msgs
    s = next(m for m in msgs if isinstance(m, EllipsoidSet) and m.family == "scenario1"
             and m.local_gain and m.index > 0)
    assert any(cd.kind == "containment" for cd in s.certificates)
    kept = tuple(cd for cd in s.certificates if cd.kind != "containment")
    c = family_sets(_rec(src, _replace(msgs, lambda m: m is s, certificates=kept)))
    assert c.verdict is Verdict.VIOLATED
    assert c.where == f"scenario1 {s.index}: new-equilibrium set has a containment " \
        "certificate with outer T_{k-1}"
    # a containment certificate about another outer ellipsoid does not certify T_k in T_{k-1}
    other = tuple(
        dataclasses.replace(cd, data=dict(cd.data, Q_outer=2.0 * np.asarray(cd.data["Q_outer"])))
        if cd.kind == "containment" else cd for cd in s.certificates)
    c = family_sets(_rec(src, _replace(msgs, lambda m: m is s, certificates=other)))
    assert c.verdict is Verdict.VIOLATED and "containment" in c.where
