"""Steps 1-15 of the on-line algorithm (seed 000 §5.3) on the committed families."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ctrl_rec():
    from oatrace.record.reader import load
    from oatrace.sim import load_experiment
    from oatrace.sim._switching import SWITCHING, families_from_sets

    rec = load(str(ROOT / "recordings" / "franze2015-lti.mcap"))
    cfg = load_experiment(str(ROOT / "experiments" / "franze2015-lti.toml"))
    prep = families_from_sets(cfg, rec.sets, rec.models["robot0"].params.switching)
    return SWITCHING.controllers(prep, ("robot0",), fail_at_steps=frozenset())["robot0"], rec


def _z(rec, t):
    st = rec.states()
    return st[st["t"] == t][["x", "y", "vx", "vy"]].to_numpy()[0]


def test_old_sequence_kept_when_no_new_family_contains_z(ctrl_rec):
    ctrl, rec = ctrl_rec
    ctrl.reset(np.zeros(4))
    ctrl.prec = 1
    curr, cand = ctrl.choose(_z(rec, 56.0), 2)
    assert (curr, cand) == (1, "scenario1")  # Step 2: curr := prec


def test_priority_sequence_then_switch_then_obstacle(ctrl_rec):
    ctrl, rec = ctrl_rec
    steps = rec.steps()
    used = set(steps["family"])
    fams = [f for f in ("obstacle2_1", "switch2_1", "scenario2") if f in used]
    assert "scenario2" in fams and len(fams) >= 2, used
    for fam in fams:  # every family the reference run used under O2
        row = steps[steps["family"] == fam].iloc[0]
        ctrl.reset(np.zeros(4))
        ctrl.prec = 1
        curr, cand = ctrl.choose(_z(rec, float(row["t"])), 2)
        assert (curr, cand) == (2, fam)


def test_step_claims_min_k_and_same_program(ctrl_rec):
    ctrl, rec = ctrl_rec
    ctrl.reset(np.zeros(4))
    z = _z(rec, 110.0)
    res = ctrl.step(110.0, z, 2)
    k = ctrl.ctrl[ctrl.candidate].locate(z)
    assert res.membership.family == ctrl.candidate and res.membership.k == k
    assert res.membership.target_k in (k, k - 1) and not res.fallback
    assert ctrl.curr == 2


def test_outside_every_family_is_a_flagged_fallback(ctrl_rec):
    ctrl, _ = ctrl_rec
    ctrl.reset(np.zeros(4))
    res = ctrl.step(0.0, np.array([24.5, 29.5, 0.4, 0.4]), 1)
    assert res.fallback and res.membership is None
    assert np.all(np.abs(res.u) <= 0.5 + 1e-12)
