"""Recorded labels must not switch checks off (found in review): each tamper is caught."""

from __future__ import annotations

import dataclasses

from oatrace.analysis.certificates import Verdict, obstacle_clearance, offline_sets, solver_status
from oatrace.analysis.check import check_recording, exit_code
from oatrace.record.reader import recording_from_messages
from oatrace.trace import ControllerStep, EllipsoidSet, ScenarioChange, World


def _rec(msgs, meta=None):
    return recording_from_messages(msgs, meta or {}, None)


def test_wrong_controller_label_is_no_pass(small_run):
    _, msgs, _ = small_run
    res = check_recording(_rec(msgs, {"controller": "vpc"}))
    assert all(c.verdict is not Verdict.HOLDS for c in res.certificates)
    assert exit_code([res]) == 1


def test_no_obstacle_in_force_is_not_a_clearance_proof(small_run):
    _, msgs, _ = small_run
    out = [
        dataclasses.replace(m, scenarios=(5,)) if isinstance(m, World)
        else dataclasses.replace(m, scenario=5) if isinstance(m, ScenarioChange) else m
        for m in msgs
    ]
    c = obstacle_clearance(_rec(out))
    assert c.verdict is Verdict.INCONCLUSIVE, (c.reason, c.margin)


def test_new_local_pair_without_containment_certificate_is_violated(small_run):
    _, msgs, _ = small_run
    ir = [m for m in msgs if isinstance(m, EllipsoidSet) and m.local_gain and m.index > 0]
    assert ir, "the small run exercises the OCSP saturation step"
    victim = ir[0]
    out = [
        dataclasses.replace(m, certificates=tuple(c for c in m.certificates
                                                  if c.kind != "containment"))
        if m is victim else m
        for m in msgs
    ]
    c = offline_sets(_rec(out))
    assert c.verdict is Verdict.VIOLATED and "containment" in (c.where or "") + c.reason


def test_step_with_unknown_mode_or_no_claim_is_violated(small_run):
    _, msgs, _ = small_run
    steps = [m for m in msgs if isinstance(m, ControllerStep)]
    for change in ({"mode": dataclasses.replace(steps[3]).mode.__class__("nmpc")},
                   {"family": "", "target_family": "", "k": -1, "target_k": -1}):
        victim = steps[3]
        out = [dataclasses.replace(m, **change) if m is victim else m for m in msgs]
        c = solver_status(_rec(out))
        assert c.verdict is Verdict.VIOLATED, (change, c.reason)
