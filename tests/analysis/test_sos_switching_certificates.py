"""The multi-family SOS certificates (`sos_loop` read per family, `sos_switching`): built in
memory from the short closed loop of ``franze2015-short.toml`` (one chain, scenario 0, one
box), rewritten as a two-family switching run:

- family "A" = the recorded chain renamed, family "B" = a copy of it (centres optionally
  shifted), meta ``sos.families`` = "A,B"; the steps claim A before T_C and B from T_C on;
- a second scenario 1 with the box BOX2 = [0, 0.6] x [0.5, 1.5] behind the start: it overlaps
  the (x, y) projections (+ the 0.3 m radius) of the sets the robot leaves in its first
  second (k >= 20, by 0.08 m and more) and misses those of k <= 19 (by 0.05 m and more);
- changes 0 -> 1 at T_C = 2 s (the step claims k = 17: route 0..17 clear of BOX2) and back
  1 -> 0 at T_BACK = 12 s (in T_0); the steps log the scenario in force.

Each certificate holds on that recording and is violated / inconclusive on a copy tampered
in one respect.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from oatrace.analysis.certificates import Verdict
from oatrace.analysis.certificates.sos_loop import (
    family_names,
    recorded_family_sets,
    recorded_sets,
    sos_membership,
    sos_step_admissible,
    sos_uub,
)
from oatrace.analysis.certificates.sos_switching import (
    sos_route_clearance,
    sos_switching_admissible,
)
from oatrace.record import recording_from_messages
from oatrace.sim import parse_experiment
from oatrace.sim.loop import prepare, run
from oatrace.trace import (
    ControllerStep,
    Event,
    MemoryRecorder,
    Obstacle,
    PolynomialSet,
    ScenarioChange,
    State,
    World,
)

SHORT = Path(__file__).resolve().parents[2] / "experiments" / "franze2015-short.toml"
S = 1_000_000_000
T_C, T_BACK = 2 * S, 12 * S
NEVER = 10**15


def box(name: str, scenario: int, x0: float, x1: float, y0: float, y1: float) -> Obstacle:
    H = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    return Obstacle(scenario, name, H, np.array([x1, y1, -x0, -y0]))


BOX2 = box("box2", 1, 0.0, 0.6, 0.5, 1.5)


@pytest.fixture(scope="module")
def short() -> MemoryRecorder:
    prep = prepare(parse_experiment(SHORT.read_text(), origin=str(SHORT)))
    mem = MemoryRecorder()
    with mem:
        run(prep, mem)
    return mem


def _shifted(m: PolynomialSet, family: str, shift: tuple[float, float]) -> PolynomialSet:
    certs = []
    for c in m.certificates:
        d = dict(c.data)
        if "centre" in d and any(shift):
            ctr = np.array(d["centre"], dtype=np.float64).copy()
            ctr[:2] += shift
            d["centre"] = ctr
        certs.append(dataclasses.replace(c, data=d))
    return dataclasses.replace(m, family=family, certificates=tuple(certs))


def _legacy(short: MemoryRecorder, msgs=None):
    assert short.meta is not None
    return recording_from_messages(list(short.messages if msgs is None else msgs),
                                   dict(short.meta.extra), None, ())


def _schedule(changes: list[tuple[int, int]], t_ns: int) -> int:
    sc = 0
    for t, s in changes:
        if t_ns >= t:
            sc = s
    return sc


def multi(short: MemoryRecorder, *, shift_b: tuple[float, float] = (0.0, 0.0),
          changes: tuple[tuple[int, int], ...] = ((T_C, 1), (T_BACK, 0)),
          b_from: int = T_C, extra: tuple[Obstacle, ...] = (), events: tuple[Event, ...] = (),
          drop: str | None = None, step_fn=None, state_fn=None):
    """The two-family switching recording of the module docstring (tampered by the
    keywords: B's centres shifted by ``shift_b`` [m], other change times, B claimed from
    ``b_from``, extra obstacles, events, a family's sets dropped, steps / states edited)."""
    assert short.meta is not None
    ch = sorted(changes)
    out: list = []
    n_sets = 0
    for m in short.messages:
        if isinstance(m, PolynomialSet):
            n_sets = max(n_sets, m.index)
            for fam, sh in (("A", (0.0, 0.0)), ("B", shift_b)):
                if fam != drop:
                    out.append(_shifted(m, fam, sh))
            continue
        if isinstance(m, ControllerStep):
            fam = "B" if m.t_ns >= b_from else "A"
            m = dataclasses.replace(m, family=fam, target_family=fam,
                                    scenario=_schedule(ch, m.t_ns))
            m = step_fn(m) if step_fn is not None else m
        elif isinstance(m, World):
            m = dataclasses.replace(m, obstacles=(*m.obstacles, BOX2, *extra), scenarios=(0, 1))
        elif isinstance(m, State) and state_fn is not None:
            m = state_fn(m)
        out.append(m)
    prev = 0
    for t, s in ch:
        out.append(ScenarioChange(t, s, prev))
        prev = s
    out.extend(events)
    meta = {k: v for k, v in short.meta.extra.items() if k not in ("sos.family", "sos.sets")}
    meta.update({"sos.families": "A,B", "sos.sets.A": str(n_sets), "sos.sets.B": str(n_sets),
                 "sos.kind.A": "scenario", "sos.kind.B": "switch", "sos.scenario.A": "0",
                 "sos.scenario.B": "1"})
    return recording_from_messages(out, meta, None, ())


@pytest.fixture(scope="module")
def good(short):
    return multi(short)


# --------------------------------------------------------------------------- holds


def test_the_two_family_switching_run_holds(good):
    assert family_names(good) == ["A", "B"]
    route = sos_route_clearance(good)
    assert route.verdict is Verdict.HOLDS, route.reason
    assert route.values["claims"] == 60 and route.values["scenarios"] == 2
    ev = route.evidence
    assert set(ev["family"]) == {"A", "B"}
    # after T_C the B routes are checked against BOX2 (scenario 1), and they clear it
    s1 = ev[ev["scenario"] == 1]
    assert len(s1) == 20 and set(s1["family"]) == {"B"}
    assert (s1["obstacle"] == "box2").all() and s1["slack"].min() > 0.05
    adm = sos_switching_admissible(good)
    assert adm.verdict is Verdict.HOLDS, adm.reason
    assert adm.values["changes"] == 2
    assert adm.evidence["k"].tolist() == [17, 0]
    assert 0 < adm.margin < 1
    for fn in (sos_membership, sos_step_admissible, sos_uub):
        c = fn(good)
        assert c.verdict is Verdict.HOLDS, (fn.__name__, c.reason)
    # the claims of B are read in B: the membership evidence names both families
    assert set(sos_membership(good).evidence["family"]) == {"A", "B"}


def test_the_schedule_is_what_decides_a_change(short):
    """Without the later change the same claims hold; BOX2 stays in force to the end and the
    B routes of every later step (down to T_0 at the goal) are checked against it."""
    rec = multi(short, changes=((T_C, 1),))
    assert sos_route_clearance(rec).verdict is Verdict.HOLDS
    c = sos_switching_admissible(rec)
    assert c.verdict is Verdict.HOLDS and c.values["changes"] == 1


# --------------------------------------------------------------------------- route clearance


def test_a_box_touching_a_lower_route_set_violates_the_route(short):
    """A small box of scenario 1 at the goal: the claimed set at T_C (B_17, 1.5 m from the
    goal) is clear of it, but T_0 on its route is not."""
    tiny = box("tiny", 1, 2.48, 2.52, 2.48, 2.52)
    rec = multi(short, extra=(tiny,))
    c = sos_route_clearance(rec)
    assert c.verdict is Verdict.VIOLATED
    assert "T^B_0" in c.reason and "tiny" in c.reason and c.margin < -0.3
    first = c.evidence[c.evidence["t"] == T_C / S].iloc[0]
    assert first["route"] == "blocked" and first["k"] == 17 and first["worst_j"] < 17
    # the claimed set alone misses the box: centre distance - largest semi-axis - radius > 0
    ctr, Q = recorded_family_sets(rec)["B"][17]
    W = np.linalg.inv(Q)[:2, :2]
    gap = np.linalg.norm(ctr[:2] - [2.5, 2.5]) - 0.03 - math.sqrt(np.linalg.eigvalsh(W).max())
    assert gap - 0.3 > 0.5
    # the change itself is then not admissible either: no route of any family is clear
    a = sos_switching_admissible(rec)
    assert a.verdict is Verdict.VIOLATED and "no admissible set" in a.reason


def test_a_logged_scenario_that_is_not_in_force_violates(short):
    def told_old(m: ControllerStep) -> ControllerStep:
        return dataclasses.replace(m, scenario=0) if m.t_ns == 5 * S else m

    c = sos_route_clearance(multi(short, step_fn=told_old))
    assert c.verdict is Verdict.VIOLATED and c.margin == -math.inf
    assert "logged 0, in force 1" in c.reason and "t=5 s" in (c.where or "")


def test_a_box_of_the_single_scenario_is_checked_the_same_way(short):
    """A legacy (single-family, single-scenario) recording: its routes must clear its own
    obstacles; a box over T_3's projection blocks every route from k = 3 on."""
    rec0 = _legacy(short)
    c0 = sos_route_clearance(rec0)
    assert c0.verdict is Verdict.HOLDS and c0.values["scenarios"] == 1
    assert set(c0.evidence["family"]) == {"sos_chain"}
    out = []
    for m in short.messages:
        if isinstance(m, World):
            m = dataclasses.replace(m, obstacles=(*m.obstacles, box("b3", 0, 2.9, 3.0, 2.2,
                                                                   2.3)))
        out.append(m)
    c = sos_route_clearance(_legacy(short, out))
    assert c.verdict is Verdict.VIOLATED and "b3" in c.reason


def test_a_claimed_family_without_sets_is_inconclusive(short):
    rec = multi(short, drop="B")
    for fn in (sos_route_clearance, sos_switching_admissible, sos_membership,
               sos_step_admissible):
        c = fn(rec)
        assert c.verdict is Verdict.INCONCLUSIVE, (fn.__name__, c.verdict, c.reason)
    assert "T^B_" in sos_membership(rec).reason


def test_a_missing_route_set_is_inconclusive(short):
    """B without its set 5: claims of B with k >= 5 have a route with no evidence; those
    below are decided."""
    rec = multi(short)
    sets = dict(rec.sets)
    sets["B"] = tuple(s for s in sets["B"] if s.index != 5)
    rec = dataclasses.replace(rec, sets=sets)
    c = sos_route_clearance(rec)
    assert c.verdict is Verdict.INCONCLUSIVE and "not recorded" in c.reason
    ev = c.evidence
    assert set(ev[(ev["family"] == "B") & (ev["k"] >= 5)]["route"]) == {"missing"}
    assert set(ev[(ev["family"] == "B") & (ev["k"] < 5)]["route"]) == {"clear"}


def test_a_scenario_the_world_does_not_list_is_inconclusive(short):
    """A change to scenario 7 (no obstacles of it recorded): its routes have no evidence."""
    rec = multi(short, changes=((T_C, 7),))
    c = sos_route_clearance(rec)
    assert c.verdict is Verdict.INCONCLUSIVE and "does not list" in c.reason
    a = sos_switching_admissible(rec)
    assert a.verdict is Verdict.INCONCLUSIVE and "not in the world" in a.reason


# --------------------------------------------------------------------------- admission


def test_a_change_where_the_state_is_in_no_admissible_set_violates(short):
    """The change moved to 0.5 s: the step claims k = 20, whose route meets BOX2, and no
    set whose route clears BOX2 contains the state (the run should have deferred)."""
    rec = multi(short, changes=((S // 2, 1), (T_BACK, 0)), b_from=S // 2)
    c = sos_switching_admissible(rec)
    assert c.verdict is Verdict.VIOLATED and c.margin < 0
    assert "no admissible set" in c.reason and "not clear" in c.reason
    assert c.evidence.iloc[0]["k"] == 20 and c.evidence.iloc[0]["claim"] == "blocked"
    r = sos_route_clearance(rec)
    assert r.verdict is Verdict.VIOLATED and "box2" in r.reason


def test_a_claim_that_does_not_contain_the_state_violates_the_change(short):
    """At T_C the step claims B_3 (route clear of BOX2, but z(T_C) is not in it)."""
    def wrong(m: ControllerStep) -> ControllerStep:
        return dataclasses.replace(m, k=3, target_k=2) if m.t_ns == T_C else m

    c = sos_switching_admissible(multi(short, step_fn=wrong))
    assert c.verdict is Verdict.VIOLATED and "does not contain" in c.reason
    assert "is in T^" in c.reason  # an admissible set containing z(T_C) existed


def test_a_forced_change_violates(short):
    ev = Event(T_C, "error", "scenario_inadmissible", "forced 0 -> 1")
    c = sos_switching_admissible(multi(short, events=(ev,)))
    assert c.verdict is Verdict.VIOLATED and "forced" in c.reason


def test_two_scenarios_without_a_change_are_inconclusive(short):
    c = sos_switching_admissible(multi(short, changes=(), b_from=NEVER))
    assert c.verdict is Verdict.INCONCLUSIVE and "no scenario change" in c.reason
    assert sos_route_clearance(multi(short, changes=(), b_from=NEVER)).verdict is Verdict.HOLDS


def test_one_scenario_has_nothing_to_admit(short):
    c = sos_switching_admissible(_legacy(short))
    assert c.verdict is Verdict.HOLDS and c.reason == "one scenario: no change to admit"


# --------------------------------------------------------------------------- multi-family reading


def test_membership_reads_the_steps_own_family(short):
    """B shifted 1 m along x: the claims of B after T_C fail membership; the same
    recording with every claim on A holds."""
    rec = multi(short, shift_b=(1.0, 0.0))
    c = sos_membership(rec)
    assert c.verdict is Verdict.VIOLATED and "T^B_" in (c.where or "")
    assert sos_step_admissible(rec).verdict is Verdict.VIOLATED
    assert sos_membership(multi(short, shift_b=(1.0, 0.0), b_from=NEVER)).verdict is \
        Verdict.HOLDS
    fs = recorded_family_sets(rec)
    assert set(fs) == {"A", "B"}
    assert np.allclose(fs["B"][7][0][:2] - fs["A"][7][0][:2], [1.0, 0.0])


def test_uub_is_the_union_of_the_terminal_sets(short):
    """B's T_0 lies 0.6 m east of A's: the last states moved 0.6 m east leave A's T_0 (its
    (x, y) radius is 0.25 m) into B's, and stay in the union (holds, the bound the larger
    one, 0.6 + 0.25 m); moved 1.2 m east they are in neither (violated). The legacy
    recording with the same move (one T_0) is violated."""
    n = sum(isinstance(m, State) for m in short.messages)
    idx = {id(m): i for i, m in enumerate(m for m in short.messages if isinstance(m, State))}

    def east(dx: float):
        def fn(m: State) -> State:
            if idx[id(m)] < n - 10:
                return m
            z = m.z.copy()
            z[0] += dx
            return dataclasses.replace(m, z=z)
        return fn

    rec = multi(short, shift_b=(0.6, 0.0), b_from=NEVER, state_fn=east(0.6))
    c = sos_uub(rec)
    assert c.verdict is Verdict.HOLDS, c.reason
    assert c.values["ultimate_bound_m"] == pytest.approx(0.85, abs=1e-9)
    assert set(c.evidence["terminal"].iloc[-10:]) == {"B"}
    assert "union of 2 T_0s" in c.reason
    far = sos_uub(multi(short, shift_b=(0.6, 0.0), b_from=NEVER, state_fn=east(1.2)))
    assert far.verdict is Verdict.VIOLATED and "left it" in far.reason
    moved = [east(0.6)(m) if isinstance(m, State) else m for m in short.messages]
    assert sos_uub(_legacy(short, moved)).verdict is Verdict.VIOLATED


def test_the_legacy_reading_is_unchanged(short):
    rec = _legacy(short)
    assert family_names(rec) == ["sos_chain"]
    fs = recorded_family_sets(rec)
    assert list(fs) == ["sos_chain"] and len(fs["sos_chain"]) == 25
    legacy = recorded_sets(rec)
    assert sorted(legacy) == list(range(25))
    assert all(np.array_equal(legacy[k][1], fs["sos_chain"][k][1]) for k in legacy)
    m = sos_membership(rec)
    assert m.verdict is Verdict.HOLDS and m.where is not None and "T_" in m.where
    assert "T^" not in m.where  # single-family names as before
    u = sos_uub(rec)
    assert u.verdict is Verdict.HOLDS and u.values["ultimate_bound_m"] == pytest.approx(0.25)
