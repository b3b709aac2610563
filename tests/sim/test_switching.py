"""The switching family: config validation, Assumption 2 in the schedule, and a grid of
switching times on the committed design (recordings/franze2015-lti.mcap), every run certified."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from oatrace.core import ConfigError

ROOT = Path(__file__).resolve().parents[2]
TOML = ROOT / "experiments" / "franze2015-lti.toml"
REC = ROOT / "recordings" / "franze2015-lti.mcap"
DESIGN_ONLY = {"offline_sets", "family_sets"}  # same design every run: checked once (analysis)


@pytest.fixture(scope="module")
def prep():
    from oatrace.record.reader import load
    from oatrace.sim import load_experiment
    from oatrace.sim._switching import families_from_sets

    rec = load(str(REC))
    sw = rec.models["robot0"].params.switching
    return families_from_sets(load_experiment(str(TOML)), rec.sets, sw)


def _run(prep, schedule, assumption2="defer"):
    from oatrace.record.reader import recording_from_messages
    from oatrace.sim import run
    from oatrace.trace import MemoryRecorder

    spec = dataclasses.replace(prep.cfg.spec, schedule=tuple(schedule), assumption2=assumption2)
    p = dataclasses.replace(prep, cfg=dataclasses.replace(prep.cfg, spec=spec))
    mem = MemoryRecorder()
    with mem:
        run(p, mem)
    return recording_from_messages(mem.messages, {"controller": "settheoretic-switching"},
                                   prep.cfg.source)


def _edit(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new)


def test_schedule_must_follow_the_graph():
    from oatrace.sim import parse_experiment

    text = TOML.read_text()
    bad = _edit(text, "graph = [[1, 2], [2, 1]]", "graph = [[1, 2]]")
    with pytest.raises(ConfigError, match=r"2 -> 1 at t=150 s is not an admissible switch"):
        parse_experiment(bad, origin="x.toml")
    with pytest.raises(ConfigError, match="assumption2 must be"):
        parse_experiment(_edit(text, 'assumption2 = "defer"', 'assumption2 = "maybe"'))
    with pytest.raises(ConfigError, match="ring_offset must exceed"):
        parse_experiment(_edit(text, "ring_offset = 0.8", "ring_offset = 0.2"))
    with pytest.raises(ConfigError, match=r"\[families.obstacle\]|saturation_tol"):
        parse_experiment(_edit(text, "saturation_tol = 0.1", "saturation_tol = -1"))


def test_assumption2_defers_or_refuses(prep):
    from oatrace.analysis.certificates import Verdict, scenario_changes
    from oatrace.sim._switching import Assumption2Error

    t_near = _near_time(prep)
    rec = _run(prep, [(t_near, 2)])
    ev = rec.events()
    assert (ev["kind"] == "scenario_deferred").sum() == 1
    sc = rec.scenarios()
    assert float(sc["t"].iloc[-1]) > t_near  # fired later, once the robot was >= d away
    assert scenario_changes(rec).verdict is Verdict.HOLDS
    with pytest.raises(Assumption2Error, match="breaks Assumption 2"):
        _run(prep, [(t_near, 2)], assumption2="refuse")


def _near_time(prep) -> float:
    """A time at which the O1-only reference run is within d of Ob2_1."""
    rec = _run(prep, [])
    st = rec.states()
    ob = next(o for o in rec.world.obstacles if o.name == "Ob2_1")
    P = st[["x", "y"]].to_numpy()
    nrm = np.linalg.norm(ob.H, axis=1)
    dist = np.max((P @ ob.H.T - ob.g) / nrm, axis=1)
    near = np.flatnonzero(dist < prep.design.d)
    assert len(near), "the reference path never comes within d of Ob2_1"
    return float(st["t"].iloc[near[0]])


GRID = [5.0, 20.0, 35.0, 45.0, 56.0, 62.0, 66.0, 70.0, 72.0, 74.0, 76.0, 90.0]


def test_grid_of_switching_times_all_certify(prep):
    """O1 -> O2 at each grid time (and back at 150 s): every run-dependent certificate holds.
    72-76 s put the switch while the robot passes next to Ob2_1 (deferred when within d)."""
    from oatrace.analysis.certificates import SWITCHING_CERTIFICATES, Verdict

    rows = []
    for t_sw in GRID:
        rec = _run(prep, [(t_sw, 2), (150.0, 1)])
        res = {c.__name__: c(rec) for c in SWITCHING_CERTIFICATES if c.__name__ not in DESIGN_ONLY}
        bad = {k: (v.where, v.reason) for k, v in res.items() if v.verdict is not Verdict.HOLDS}
        assert not bad, (t_sw, bad)
        rows.append((t_sw, res["obstacle_clearance"].margin, res["scenario_changes"].margin,
                     res["membership_successor"].margin, res["family_transitions"].where))
    worst = min(r[1] for r in rows)
    assert worst > 0.0
    for r in rows:  # shown with pytest -s
        print(f"switch at {r[0]:5.1f} s: clearance {r[1]:.3f} m, Assumption-2 slack "
              f"{r[2]:.3f} m, successor slack {r[3]:.4f}; {r[4]}")
