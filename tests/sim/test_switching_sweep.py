"""Switching-time sweeps (issue 9 item 0): every admitted schedule certifies, every
inadmissible one is flagged by `switching_admissible`.

Run here: the tiny test scene (tests/data/switching_tiny.{toml,mcap}, a 31 s run on a
486-set design) with one change at every odd 0.5 s sample (0.5, 1.5, ...: those the
committed 1 s sweep below does not hold) in both directions and two changes on a 10 s grid
of them (plus the back-to-back t2 = t1 + 0.5 s). The two-change sweep of that scene at every
1 s (t1 and t2) and the franze2015-lti sweep are made by ``tools/sweep_switching.py``; their
committed results (benchmarks/results/*-sweep.json) are re-checked here: internal
consistency, the design they were made on, and a few of their runs repeated.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY_TOML = ROOT / "tests" / "data" / "switching_tiny.toml"
TINY_REC = ROOT / "tests" / "data" / "switching_tiny.mcap"
RESULTS = ROOT / "benchmarks" / "results"
sys.path.insert(0, str(ROOT / "tools"))


def _prep(rec_path: Path, toml: Path):
    from oatrace.record.reader import load
    from oatrace.sim import load_experiment
    from oatrace.sim._switching import families_from_sets
    from oatrace.sim.switching_sweep import reusing_controllers

    rec = load(str(rec_path))
    prep = families_from_sets(load_experiment(str(toml)), rec.sets,
                              rec.models["robot0"].params.switching)
    return rec, reusing_controllers(prep)


@pytest.fixture(scope="module")
def tiny():
    return _prep(TINY_REC, TINY_TOML)[1]


def test_reused_controllers_give_the_same_run(tiny):
    """The sweep hands one set of controllers to every run: a run after another one equals
    a run with fresh controllers."""
    import dataclasses

    from oatrace.sim.switching_sweep import run_messages, with_schedule
    from oatrace.trace import ControllerStep, Input, State

    def trace(p) -> list:
        msgs = run_messages(with_schedule(p, 1, ((3.0, 2),)))[1]
        return [(type(m).__name__, m.t_ns, tuple(m.z)) if isinstance(m, State) else
                (type(m).__name__, m.t_ns, tuple(m.u)) if isinstance(m, Input) else
                (type(m).__name__, m.t_ns, m.family, m.k, m.scenario)
                for m in msgs if isinstance(m, State | Input | ControllerStep)]

    fresh = dataclasses.replace(tiny, family=tiny.family._family)
    a = trace(tiny)
    run_messages(with_schedule(tiny, 2, ((9.0, 1),)))
    b = trace(tiny)
    c = trace(fresh)
    assert len(a) > 100 and a == b == c


def test_tiny_sweep_admitted_certify_inadmissible_flagged(tiny):
    from oatrace.analysis.inmemory import certify_messages
    from oatrace.sim.switching_sweep import sweep

    times = [i + 0.5 for i in range(int(tiny.cfg.sim.duration_s))]
    coarse = [t for t in times if (t - 0.5) % 10 == 0]

    def second(t1: float) -> list[float]:
        return sorted({round(t1 + 0.5, 9), *(t for t in coarse if t > t1)}) \
            if t1 in coarse else []

    runs = sweep(tiny, times, certify_messages, second_times=second)
    one = [r for r in runs if len(r.schedule) == 1]
    two = [r for r in runs if len(r.schedule) == 2]
    assert {r.initial for r in one} == {1, 2}
    assert len(one) >= 2 * 30 and len(two) >= 8  # each odd 0.5 s of a ~31 s run, both ways
    admitted = [r for r in runs if r.admitted]
    flagged = [r for r in runs if not r.admitted]
    bad = [(r.initial, r.schedule, {k: v for k, v in r.verdicts.items() if v != "holds"})
           for r in admitted if not r.certified]
    assert not bad, bad
    assert all(r.verdicts["obstacle_clearance"] == "holds" for r in admitted)
    # some requested changes are inadmissible on this scene, and each is flagged
    assert flagged, "no inadmissible change in the sweep: the flagging is untested"
    assert all(r.verdicts["switching_admissible"] == "violated" for r in flagged)


def _result(name: str) -> dict:
    import sweep_switching

    path = RESULTS / name
    if not path.exists():
        pytest.fail(f"{path} missing: run tools/sweep_switching.py")
    return sweep_switching.read(path)


@pytest.mark.parametrize("name, rec_path, toml", [
    ("franze2015-lti-sweep.json", ROOT / "recordings" / "franze2015-lti.mcap",
     ROOT / "experiments" / "franze2015-lti.toml"),
    ("switching-tiny-sweep.json", TINY_REC, TINY_TOML),
])
def test_committed_sweep_result(name, rec_path, toml):
    import sweep_switching

    from oatrace.analysis.inmemory import certify_messages
    from oatrace.sim.switching_sweep import run_messages, with_schedule

    res = _result(name)
    rec, prep = _prep(rec_path, toml)
    # made on the design committed today
    assert res["design_sha256"] == sweep_switching.design_digest(rec.sets)
    rows = res["rows"]
    assert res["summary"] == sweep_switching.summarize(rows)
    assert {r["initial"] for r in rows} == {1, 2}
    assert any(len(r["schedule"]) == 2 for r in rows)
    n_cert = {r["n_certificates"] for r in rows}
    assert len(n_cert) == 1 and n_cert.pop() >= 15
    admitted = [r for r in rows if all(r["admissible"])]
    flagged = [r for r in rows if not all(r["admissible"])]
    assert admitted and flagged
    assert all(not r["not_holding"] for r in admitted), [
        r for r in admitted if r["not_holding"]][:3]
    assert all(r["not_holding"].get("switching_admissible") == "violated" for r in flagged)
    # repeat three runs: the first admitted, the first flagged, the last two-change one
    again = [admitted[0], flagged[0], next(r for r in reversed(rows) if len(r["schedule"]) == 2)]
    for r in again:
        sched = tuple((float(t), int(s)) for t, s in r["schedule"])
        meta, msgs = run_messages(with_schedule(prep, int(r["initial"]), sched))
        v = certify_messages(meta, msgs, prep.cfg.source)
        assert {k: x for k, x in v.items() if x != "holds"} == r["not_holding"], sched
