"""Full-state admission of a scenario change and the clearance of every claimed set (issue 9
item 0): the paper's position-only Assumption 2 admits a change at T_FORCE after which the
robot keeps T^1, whose sets overlap Ob2_1; the full-state test refuses it, and both new
certificates catch the run in which it is forced. (On the design before nesting and the
clearance radius, the change at 76.5 s drove the robot into the box; on the reference design
76.5 s is admissible, the state is in the ring of Ob2_1.)"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from oatrace.analysis.certificates import (
    SWITCHING_CERTIFICATES,
    Verdict,
    claimed_set_clearance,
    obstacle_clearance,
    scenario_changes,
    switching_admissible,
)
from oatrace.analysis.certificates._common import Polygon
from oatrace.analysis.certificates.switching_safety import separations
from oatrace.record.reader import load, recording_from_messages
from oatrace.trace import ControllerStep, Event, Obstacle, ScenarioChange

ROOT = Path(__file__).resolve().parents[2]
REC = ROOT / "recordings" / "franze2015-lti.mcap"
T_FORCE = 72.0
"""O1 -> O2 at 72 s: (58) admits it, z(t) is in no set of O2 (admissible from 73.5 s)."""


@pytest.fixture(scope="module")
def prep():
    from oatrace.sim import load_experiment
    from oatrace.sim._switching import families_from_sets
    from oatrace.sim.switching_sweep import reusing_controllers

    rec = load(str(REC))
    cfg = load_experiment(str(ROOT / "experiments" / "franze2015-lti.toml"))
    return reusing_controllers(families_from_sets(cfg, rec.sets,
                                                  rec.models["robot0"].params.switching))


def _run(prep, schedule, mode):
    from oatrace.sim.switching_sweep import run_messages, with_schedule

    meta, msgs = run_messages(with_schedule(prep, 1, schedule, assumption2=mode))
    return recording_from_messages(msgs, meta, prep.cfg.source), msgs


@pytest.fixture(scope="module")
def forced(prep):
    return _run(prep, ((T_FORCE, 2),), "force")


def test_suite_has_both_certificates():
    assert switching_admissible in SWITCHING_CERTIFICATES
    assert claimed_set_clearance in SWITCHING_CERTIFICATES


def test_position_only_assumption_admits_what_the_full_state_refuses(forced):
    rec, msgs = forced
    # the paper's (58): the robot is farther than d from Ob2_1 at T_FORCE ...
    assert scenario_changes(rec).verdict is Verdict.HOLDS
    # ... but its state is in no set of O2's families: the change is inadmissible
    c = switching_admissible(rec)
    assert c.verdict is Verdict.VIOLATED and "t=72 s" in c.where and c.margin < 0
    # and the robot keeps T^1 (Steps 1-2), whose claimed sets overlap Ob2_1: safety is not
    # certified (this run happens to stay clear: observed, which is not a certificate)
    c = claimed_set_clearance(rec)
    assert c.verdict is Verdict.VIOLATED and "Ob2_1" in c.where
    assert "old sequence kept" in c.reason and "d = " in c.reason
    # what the controller did is recorded, not silent
    kinds = [m.kind for m in msgs if isinstance(m, Event)]
    assert "scenario_inadmissible" in kinds and "old_scenario_kept" in kinds
    kept = [m for m in msgs if isinstance(m, ControllerStep) and m.t_ns == int(T_FORCE * 1e9)]
    assert kept and kept[0].scenario == 1 and kept[0].family == "scenario1"


def test_the_same_request_is_deferred_until_admissible(prep):
    rec, msgs = _run(prep, ((T_FORCE, 2),), "defer")
    ch = [m for m in msgs if isinstance(m, ScenarioChange)]
    assert len(ch) == 2 and ch[1].t_ns > int(T_FORCE * 1e9)
    assert any(isinstance(m, Event) and m.kind == "scenario_deferred" for m in msgs)
    for cert in (switching_admissible, claimed_set_clearance, obstacle_clearance):
        assert cert(rec).verdict is Verdict.HOLDS, cert.__name__


def test_refuse_stops_with_one_line(prep):
    from oatrace.sim._switching import Assumption2Error

    with pytest.raises(Assumption2Error, match=r"level \d") as e:
        _run(prep, ((T_FORCE, 2),), "refuse")
    assert "\n" not in str(e.value)


def test_the_committed_reference_certifies_both():
    rec = load(str(REC))
    for cert in (switching_admissible, claimed_set_clearance):
        assert cert(rec).verdict is Verdict.HOLDS, cert.__name__


def test_tampered_state_at_the_change_is_not_admissible():
    """The committed reference with the state at its O1 -> O2 change given a velocity away
    from the obstacle ring's sets: no set of O2 contains it."""
    rec = load(str(REC))
    t_ns = int(rec.scenarios()["t_ns"].iloc[1])
    st = rec.topics["/robot/robot0/state"]
    i = int(np.flatnonzero(st["t_ns"].to_numpy() == t_ns)[0])
    bad = st.copy()
    bad.loc[bad.index[i], ["vx", "vy"]] = [-0.4, -0.4]
    rec2 = dataclasses.replace(rec, topics={**rec.topics, "/robot/robot0/state": bad})
    c = switching_admissible(rec2)
    assert c.verdict is Verdict.VIOLATED and c.margin < 0


def test_a_claim_of_a_set_that_overlaps_an_obstacle_in_force_is_violated():
    """Relabel a step under O2 as claiming a T^1 set that overlaps Ob2_1."""
    rec = load(str(REC))
    steps = rec.topics["/controller/robot0/step"]
    j = int(np.flatnonzero(steps["t_ns"].to_numpy() == 80_000_000_000)[0])
    bad = steps.copy()
    bad.loc[bad.index[j], ["family", "k", "scenario"]] = ["scenario1", 87, 2]
    rec2 = dataclasses.replace(rec, topics={**rec.topics, "/controller/robot0/step": bad})
    c = claimed_set_clearance(rec2)
    assert c.verdict is Verdict.VIOLATED and "T^scenario1_87 vs Ob2_1" in c.where
    assert c.margin < -0.2


def _box(x0, x1, y0, y1):
    H = np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]])
    return Polygon.of(Obstacle(name="b", scenario=1, H=H, g=np.array([x1, -x0, y1, -y0])))


def test_separation_bounds_bracket_the_exact_distance():
    box = _box(2.0, 3.0, -1.0, 1.0)
    # unit circle at the origin: 1 m from the box face x = 2
    lo, up = separations(np.zeros((1, 2)), np.eye(2)[None], box)
    assert lo[0] <= 1.0 + 1e-12 and lo[0] > 1.0 - 1e-6 and up[0] >= 1.0 - 1e-12
    # a long ellipse across the face: they meet; penetration depth 0.5 m along x
    lo, up = separations(np.array([[0.0, 0.0]]), np.diag([2.5**2, 0.1**2])[None], box,
                         upper_below=np.inf)
    assert up[0] == 0.0 and lo[0] == pytest.approx(-0.5, abs=1e-6)
    # corner: circle of radius 0.5 at (1, 2): the box corner (2, 1) is sqrt(2) - 0.5 away
    lo, _ = separations(np.array([[1.0, 2.0]]), (0.25 * np.eye(2))[None], box)
    assert lo[0] == pytest.approx(np.sqrt(2) - 0.5, abs=1e-6) and lo[0] <= np.sqrt(2) - 0.5


def test_a_run_without_changes_is_inconclusive_not_holds():
    rec = load(str(ROOT / "tests" / "data" / "switching_tiny.mcap"))
    # the tiny scene's recorded run: one change at 4 s, admissible
    assert switching_admissible(rec).verdict is Verdict.HOLDS
    no_change = dataclasses.replace(rec, topics={
        k: (v[v["t_ns"] == 0] if k.endswith("scenario") else v) for k, v in rec.topics.items()})
    assert switching_admissible(no_change).verdict is Verdict.INCONCLUSIVE


def test_the_schedule_and_the_checker_compute_the_same_level(prep):
    """The simulation's admission level (`Families.cover`) and the checker's own
    recomputation agree at every recorded change and at the 56 s request."""
    rec = load(str(REC))
    ev = switching_admissible(rec).evidence
    st = rec.states("robot0")
    for t, new, lvl in zip(ev["t"], ev["to"], ev["min_level"], strict=True):
        z = st[st["t"] == t][["x", "y", "vx", "vy"]].to_numpy()[0]
        assert prep.design.cover(z, int(new))[0] == pytest.approx(lvl, rel=1e-9)
    z56 = st[st["t"] == 56.0][["x", "y", "vx", "vy"]].to_numpy()[0]
    level, fam, k = prep.design.cover(z56, 2)
    deferred = rec.events().query("kind == 'scenario_deferred'")["text"].iloc[0]
    assert level > 1 and f"level {level:.4g} in T^{fam}_{k} " in deferred, deferred


def test_a_major1_recording_loads_and_checks():
    """The major-1 franze2015-lti reference (before the re-recording; all its sets but the
    first 3 of each family dropped): its change at 56 s is flagged; claims of sets it no
    longer holds are inconclusive, not violated and not holding."""
    rec = load(str(ROOT / "tests" / "data" / "switching_v1.mcap"))
    assert rec.meta["schema_major"] == "1"
    c = switching_admissible(rec)
    assert c.verdict is Verdict.VIOLATED and "t=56 s O1 -> O2" in c.where
    c = claimed_set_clearance(rec)
    assert c.verdict is Verdict.INCONCLUSIVE and "not recorded" in c.reason
