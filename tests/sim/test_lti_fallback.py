"""The LTI design's fallback when max_sets is used up (issue 16): designed again with a larger
saturation_tol (fewer one-step sets per segment) before refusing; the refusal says what was
tried, in one line."""

from __future__ import annotations

import importlib
from dataclasses import replace

import pytest

pytest.importorskip("cvxpy")

from oatrace.controllers.settheoretic.design import SATURATION_FALLBACK, SetsExhausted, Stalled
from oatrace.sim import parse_experiment, prepare
from oatrace.sim.scenes import generate

SMALL = {"env": (12.0, 12.0), "n_boxes": 1, "duration_s": 150.0, "hold_s": 5.0}


def test_an_exhausted_design_is_designed_again_with_a_larger_saturation_tol(monkeypatch):
    """The first design uses up max_sets; the second (saturation_tol x 3) is returned with a
    note that the design event records."""
    dm = importlib.import_module("oatrace.controllers.settheoretic.design")  # the module

    real, tols = dm._design_once, []

    def fake(model, scene, cc, options=None, *, progress=None):
        tols.append(cc.saturation_tol)
        if len(tols) == 1:
            raise SetsExhausted("family scenario0: the design used its 600 sets (max_sets)")
        return real(model, scene, replace(cc, saturation_tol=0.1), options, progress=progress)

    monkeypatch.setattr(dm, "_design_once", fake)
    cfg = parse_experiment(generate("settheoretic-lti", 0, **SMALL), origin="scene-0")
    prep = prepare(cfg)
    assert tols == [pytest.approx(0.01), pytest.approx(0.01 * SATURATION_FALLBACK[0])]
    (note,) = prep.design.notes
    assert note == ("saturation_tol 0.01 used up max_sets = 600; designed with saturation_tol "
                    "0.03 (fallback)")
    text = next(m.text for m in prep.family.params(prep, ["robot0"])
                if getattr(m, "kind", "") == "design")
    assert text.endswith(f"; {note}")


def test_when_every_fallback_uses_up_max_sets_the_refusal_says_what_was_tried():
    cfg = parse_experiment(generate("settheoretic-lti", 0, max_sets=3, **SMALL),
                           origin="scene-0")
    with pytest.raises(SetsExhausted) as e:
        prepare(cfg)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith("family scenario0: the design used its 3 sets (max_sets) before "
                          "reaching the start")
    assert msg.endswith("; the fallback designs with saturation_tol 0.03 (used up max_sets = 3), "
                        "0.1 (used up max_sets = 3) failed too")


def test_a_stalled_family_is_designed_again_and_every_family_kind_gets_the_fallback(
    monkeypatch,
):
    """The fallback lives in `design` itself, so the switching families (designed through
    it in workers) get it too; a stall is retried like an exhausted design."""
    dm = importlib.import_module("oatrace.controllers.settheoretic.design")  # the module

    real, tols = dm._design_once, []

    def fake(model, scene, cc, options=None, *, progress=None):
        tols.append(cc.saturation_tol)
        if len(tols) <= 2:
            raise Stalled("family scenario0 stalled at the equilibrium (1.00, 2.00): ...")
        return real(model, scene, cc, options, progress=progress)

    monkeypatch.setattr(dm, "_design_once", fake)
    cfg = parse_experiment(generate("settheoretic-lti", 0, **SMALL), origin="scene-0")
    d = prepare(cfg).design
    assert tols == [pytest.approx(0.01), pytest.approx(0.03), pytest.approx(0.1)]
    assert d.notes == ("saturation_tol 0.01 stalled; designed with saturation_tol 0.1 "
                       "(fallback)",)
