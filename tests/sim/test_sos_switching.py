"""The SOS run under scenario changes (family ``sos``, several guide chains): route limits,
the claim rule, the admission test (admit / defer / refuse / force), the small switching
run end to end and its certificates, the config's one-line errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from oatrace.analysis.certificates import SUITES, Verdict
from oatrace.controllers.sos import SosSet
from oatrace.core import ConfigError
from oatrace.record import recording_from_messages
from oatrace.sim import parse_experiment
from oatrace.sim._sos import best_claim, route_limits
from oatrace.sim._switching import Assumption2Error
from oatrace.sim.experiment import WorldConfig, obstacle
from oatrace.sim.loop import prepare, run
from oatrace.sim.switching_sweep import with_schedule
from oatrace.trace import ControllerStep, Event, MemoryRecorder, ScenarioChange

SHORT = Path(__file__).resolve().parents[2] / "experiments" / "franze2015-switch-short.toml"


@pytest.fixture(scope="module")
def prep():
    return prepare(parse_experiment(SHORT.read_text(), origin=str(SHORT)))


def _record(prep) -> MemoryRecorder:
    mem = MemoryRecorder()
    with mem:
        run(prep, mem)
    return mem


@pytest.fixture(scope="module")
def switched(prep) -> MemoryRecorder:
    return _record(prep)


def _rec(mem: MemoryRecorder):
    assert mem.meta is not None
    return recording_from_messages(list(mem.messages), dict(mem.meta.extra), None, ())


def _events(mem: MemoryRecorder, kind: str) -> list[Event]:
    return [e for e in mem.of_type(Event) if e.kind == kind]


def _world(boxes: list[tuple[int, list[float]]]) -> WorldConfig:
    obst = tuple(obstacle(f"b{i}", {"name": f"b{i}", "scenario": s, "box": b})
                 for i, (s, b) in enumerate(boxes))
    return WorldConfig(np.zeros(2), np.array([20.0, 20.0]), np.array([1.0, 1.0]),
                       np.array([10.0, 1.0]), 0.3, obst, (1, 2))


def _chain(xs: list[float]) -> list[SosSet]:
    """Round sets of radius 0.2 m in (x, y) at (x, 1), set k at xs[k]."""
    return [SosSet(k=k, centre=np.array([x, 1.0, 0.0, 1.0, 0.0, 0.0]), Q=np.eye(6) / 0.04)
            for k, x in enumerate(xs)]


def test_route_limits_stop_below_the_first_set_that_meets_a_box():
    fam = _chain([10.0, 9.0, 8.0, 7.0, 6.0])
    # scenario 2's box touches set 3 (x = 7) only: sets 0..2 are clear under O2
    w = _world([(2, [6.8, 7.2, 1.3, 2.0]), (1, [0.0, 0.5, 10.0, 11.0])])
    assert route_limits(fam, w) == {1: 4, 2: 2}
    # 0.3 m radius + 0.2 m set + 0.01 margin: a box 0.505 m above a centre is too near
    near = _world([(2, [9.5, 10.5, 1.505, 2.0])])
    assert route_limits(fam, near)[2] == -1
    assert route_limits(fam, _world([(2, [9.5, 10.5, 1.52, 2.0])]))[2] == 4


class _Levels:
    """What `best_claim` reads of an online family: the levels of a state in its sets."""

    def __init__(self, fam: list[SosSet]) -> None:
        self.fam = fam

    def levels(self, xi: np.ndarray) -> np.ndarray:
        return np.array([float((xi - S.centre) @ S.Q @ (xi - S.centre)) for S in self.fam])


def test_the_claim_keeps_the_current_family_else_takes_the_least_k():
    on = {"A": _Levels(_chain([10.0, 9.0, 8.0])), "B": _Levels(_chain([10.0, 9.1, 8.9, 8.0]))}
    routes = {"A": {1: 2, 2: 0}, "B": {1: 3, 2: 3}}
    xi = np.array([9.05, 1.0, 0.0, 1.0, 0.0, 0.0])  # in A_1, B_1 and B_2
    c = best_claim(on, routes, xi, 1)  # type: ignore[arg-type]
    assert c is not None and (c.family, c.k, c.admissible) == ("A", 1, True)  # ties: order
    c = best_claim(on, routes, xi, 1, prefer="B")  # type: ignore[arg-type]
    assert c is not None and c.family == "B"
    c = best_claim(on, routes, xi, 2)  # type: ignore[arg-type]  # A's O2 route: k <= 0
    assert c is not None and (c.family, c.k) == ("B", 1)
    far = np.array([5.0, 1.0, 0.0, 1.0, 0.0, 0.0])
    c = best_claim(on, routes, far, 1)  # type: ignore[arg-type]
    assert c is not None and not c.admissible and c.level > 1


def test_the_switching_run_takes_the_switching_family_and_reaches_its_t0(switched):
    changes = switched.of_type(ScenarioChange)
    assert [(c.t_ns / 1e9, c.previous, c.scenario) for c in changes] == [(2.5, 1, 2),
                                                                         (15.0, 2, 1)]
    steps = switched.of_type(ControllerStep)
    fam = {round(s.t_ns / 1e9, 3): (s.family, s.scenario) for s in steps}
    assert fam[0.0] == ("T1", 1) and fam[2.5] == ("SW21", 2) and fam[16.0] == ("SW21", 1)
    assert not any(s.fallback for s in steps)
    assert _events(switched, "terminal_set")
    assert switched.meta is not None
    extra = dict(switched.meta.extra)
    assert extra["sos.families"] == "T1,SW21" and extra["sos.kind.SW21"] == "switch"


def test_the_switching_run_certifies(switched):
    rec = _rec(switched)
    out = {fn.__name__: fn(rec) for fn in SUITES["sos"]}
    bad = {n: (c.verdict, c.reason) for n, c in out.items() if c.verdict is not Verdict.HOLDS}
    assert not bad


def test_a_change_on_the_first_leg_waits_for_an_admissible_state(prep):
    # at 8 s the robot is on T1's first leg, past the shared stretch: T1's route crosses
    # Ob2 and the state is in no set of SW21 -> deferred
    mem = _record(with_schedule(prep, 1, ((8.0, 2),), assumption2="defer"))
    (d,) = _events(mem, "scenario_deferred")
    assert d.t_ns == 8_000_000_000 and "O1 -> O2" in d.text
    later = [c.t_ns for c in mem.of_type(ScenarioChange)]
    assert all(t > 8_000_000_000 for t in later)
    rec = _rec(mem)
    out = {fn.__name__: fn(rec).verdict for fn in SUITES["sos"]}
    assert all(v is Verdict.HOLDS for v in out.values()), out


def test_refuse_stops_with_one_line(prep):
    with pytest.raises(Assumption2Error, match="O1 -> O2 at t=8 s breaks Assumption 2") as e:
        _record(with_schedule(prep, 1, ((8.0, 2),), assumption2="refuse"))
    assert "\n" not in str(e.value)


def test_a_forced_change_is_recorded_and_flagged(prep):
    mem = _record(with_schedule(prep, 1, ((8.0, 2),), assumption2="force"))
    assert _events(mem, "scenario_inadmissible")
    steps = [s for s in mem.of_type(ControllerStep) if s.t_ns == 8_000_000_000]
    assert steps[0].family == "T1" and "inadmissible" in steps[0].decision
    rec = _rec(mem)
    out = {fn.__name__: fn(rec).verdict for fn in SUITES["sos"]}
    assert out["sos_switching_admissible"] is Verdict.VIOLATED
    assert out["sos_route_clearance"] is Verdict.VIOLATED


@pytest.mark.parametrize(("old", "new", "msg"), [
    ('name = "SW21"', 'name = "T1"', "names must be unique"),
    ('kind = "switch"', 'kind = "ring"', "kind must be one of"),
    ("scenario = 2\nwaypoints", "scenario = 3\nwaypoints", "must be one of world.scenarios"),
    ("waypoints = [[0.6, 1.0], [2.5, 1.0]", "waypoints = [[0.7, 1.0], [2.5, 1.0]",
     "families.guide[1].waypoints must start at world.start"),
    ("max_sets = 120", "max_sets = 120\nwaypoints = [[0.6, 1.0], [8.0, 1.0]]", "either waypoints"),
    ("{ t = 15.0, scenario = 1 }", "{ t = 1.0, scenario = 1 }", "must increase"),
])
def test_config_errors_are_one_line(old, new, msg):
    src = SHORT.read_text()
    assert old in src
    with pytest.raises(ConfigError) as e:
        parse_experiment(src.replace(old, new, 1), origin="t")
    assert msg in str(e.value) and "\n" not in str(e.value)


def test_a_change_at_any_second_is_safe_and_every_failure_is_flagged(prep):
    """Counter-examples near the boundaries: a change requested at every 1 s of the small
    scene, both directions, forced where inadmissible. Every admitted run keeps the robot
    and its claimed routes clear of the obstacles in force; a run in which the plant leaves
    every set of its family (this scene's 1.5 m arcs: the plant's gap from the design map at
    a turn's end, README "Switching times") is flagged, never "holds"; every forced change
    is flagged. The franze2015 sweep (4 m arcs) has no such run: `test_committed_sweep_result`.
    """
    from oatrace.analysis.inmemory import certify_messages
    from oatrace.sim.switching_sweep import sweep

    once = ("sos_one_step", "sos_chain_links", "sos_limits")
    fell: list[bool] = []

    def certify(meta, msgs, src, shared):
        fell.append(any(isinstance(m, ControllerStep) and m.fallback for m in msgs))
        return certify_messages(meta, msgs, src, shared, skip=once)

    runs = sweep(prep, [float(t) for t in range(1, 31)], certify, two_changes=False)
    fell = fell[1:]  # the first call certifies the shared prefix run
    assert {r.initial for r in runs} == {1, 2} and len(runs) >= 50 and len(fell) == len(runs)
    admitted = [(r, f) for r, f in zip(runs, fell, strict=True) if r.admitted]
    for r, f in admitted:
        assert r.verdicts["obstacle_clearance"] == "holds", r.schedule
        assert r.verdicts["sos_route_clearance"] == "holds", r.schedule
        assert r.verdicts["sos_switching_admissible"] == "holds", r.schedule
        assert (r.verdicts["sos_solver_status"] == "violated") == f, r.schedule
        assert r.certified == (not f), (r.schedule, r.verdicts)
    assert sum(not f for _, f in admitted) >= 0.9 * len(admitted)
    flagged = [r for r in runs if not r.admitted]
    assert flagged, "no inadmissible change: the flagging is untested"
    assert all(r.verdicts["sos_switching_admissible"] == "violated" for r in flagged)


def test_committed_sweep_result():
    """The franze2015 sweep (tools/sweep_switching.py --scene sos, committed in
    benchmarks/results/franze2015-sweep.json): made on today's reference design, internally
    consistent, every admitted run certified, every forced one flagged; three of its runs
    repeated here."""
    import sys

    root = Path(__file__).resolve().parents[2]
    sys.path.insert(0, str(root / "tools"))
    import sweep_switching

    from oatrace.analysis.inmemory import certify_messages
    from oatrace.record.reader import load
    from oatrace.sim import load_experiment
    from oatrace.sim.loop import prepare_from_recorded
    from oatrace.sim.switching_sweep import reusing_controllers, run_messages

    path = root / "benchmarks" / "results" / "franze2015-sweep.json"
    res = sweep_switching.read(path)
    rec = load(str(root / "recordings" / "franze2015.mcap"))
    assert res["design_sha256"] == sweep_switching.design_digest(rec.sets)
    rows = res["rows"]
    assert res["summary"] == sweep_switching.summarize(rows)
    assert {r["initial"] for r in rows} == {1, 2} and any(len(r["schedule"]) == 2 for r in rows)
    admitted = [r for r in rows if all(r["admissible"])]
    flagged = [r for r in rows if not all(r["admissible"])]
    assert admitted and flagged
    assert all(not r["not_holding"] for r in admitted)
    assert all(r["not_holding"].get("sos_switching_admissible") == "violated" for r in flagged)
    prep = reusing_controllers(prepare_from_recorded(
        load_experiment(str(root / "experiments" / "franze2015.toml")), rec.sets, rec.models))
    once = ("sos_one_step", "sos_chain_links", "sos_limits")
    again = [admitted[0], flagged[0], next(r for r in reversed(rows) if len(r["schedule"]) == 2)]
    for r in again:
        sched = tuple((float(t), int(s)) for t, s in r["schedule"])
        meta, msgs = run_messages(with_schedule(prep, int(r["initial"]), sched))
        v = certify_messages(meta, msgs, prep.cfg.source, skip=once)
        assert {k: x for k, x in v.items() if x != "holds"} == r["not_holding"], sched
