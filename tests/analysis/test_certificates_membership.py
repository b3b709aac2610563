"""Set-membership claims (smallest k) and successors (the algorithm's rule), and UUB."""

from __future__ import annotations

import numpy as np
import pytest

from oatrace.analysis.certificates import Verdict, membership_claims, membership_successor, uub
from oatrace.record.reader import ProblemKind, ReadProblem
from oatrace.trace import ControllerStep, EllipsoidSet, State
from tests.analysis import _scene as S


@pytest.fixture(scope="module")
def sets():
    return S.design_sets()


@pytest.fixture(scope="module")
def base(sets):
    return S.run(sets)


def _first_online(msgs):
    steps = S.of_type(msgs, ControllerStep)
    return next(i for i, s in enumerate(steps) if s.k >= 2), steps


def test_baseline_holds(base):
    r = S.rec(base)
    for cert in (membership_claims, membership_successor, uub):
        c = cert(r)
        assert c.verdict is Verdict.HOLDS, c
        assert c.margin >= 0


def test_claiming_a_larger_k_than_the_smallest_is_caught(base):
    i, steps = _first_online(base)
    s = steps[i]
    r = S.rec(S.replace_at(base, ControllerStep, i, k=s.k + 1, target_k=s.k))
    c = membership_claims(r)
    assert c.verdict is Verdict.VIOLATED
    assert "smaller" in c.reason or "but z is in" in c.where
    assert c.evidence.loc[i, "k_min"] == s.k


def test_claiming_a_set_that_does_not_contain_z_is_caught(base):
    i, steps = _first_online(base)
    s = steps[i]
    r = S.rec(S.replace_at(base, ControllerStep, i, k=s.k - 1, target_k=s.k - 2))
    c = membership_claims(r)
    assert c.verdict is Verdict.VIOLATED
    assert c.evidence.loc[i, "level"] > 1


def test_claim_of_a_missing_set_is_caught(base):
    r = S.rec(S.replace_at(base, ControllerStep, 0, family="nope", target_family="nope"))
    assert membership_claims(r).verdict is Verdict.VIOLATED
    assert membership_successor(r).verdict is Verdict.VIOLATED


def test_successor_moved_out_of_the_promised_set_is_caught(sets, base):
    i, steps = _first_online(base)
    s = steps[i]
    target = sets[s.target_k]
    # put z(t + dt) just outside T_{k-1} (level 1.05) along +x
    d = np.array([1.0, 0.0, 0.0, 0.0])
    d = d / np.sqrt(d @ np.linalg.solve(target.P, d))
    z_bad = target.center + np.sqrt(1.05) * d
    r = S.rec(S.replace_at(base, State, i + 1, z=z_bad))
    c = membership_successor(r)
    assert c.verdict is Verdict.VIOLATED
    assert c.margin == pytest.approx(-0.05, abs=1e-9)
    assert f"T^f0_{s.k} -> T^f0_{s.target_k}" in c.where


def test_logged_target_not_the_rule_is_caught(base):
    i, steps = _first_online(base)
    s = steps[i]
    r = S.rec(S.replace_at(base, ControllerStep, i, target_k=s.k))  # claims invariance
    c = membership_successor(r)
    assert c.verdict is Verdict.VIOLATED and "rule" in c.reason


def test_local_gain_target_is_invariance(base):
    steps = S.of_type(base, ControllerStep)
    j = next(i for i, s in enumerate(steps) if s.k == 0)
    r = S.rec(S.replace_at(base, ControllerStep, j, target_k=-1))
    assert membership_successor(r).verdict is Verdict.VIOLATED


def test_no_sets_is_inconclusive(base):
    from oatrace.trace import EllipsoidSet

    r = S.rec([m for m in base if not isinstance(m, EllipsoidSet)])
    for cert in (membership_claims, membership_successor, uub):
        assert cert(r).verdict is Verdict.INCONCLUSIVE


# ------------------------------------------------------------------------------ UUB


def test_uub_reports_entry_time_and_ultimate_bound(base):
    c = uub(S.rec(base))
    assert c.verdict is Verdict.HOLDS
    z = np.array([m.z for m in S.of_type(base, State)])
    t = np.array([m.t_ns for m in S.of_type(base, State)]) / 1e9
    e = np.searchsorted(t, c.values["entry_time_s"])
    observed = np.max(np.linalg.norm(z[e:, :2] - S.GOAL[:2], axis=1))
    assert c.values["observed_max_m"] == pytest.approx(observed)
    # the bound T_0 certifies: its position projection's extent around the goal
    t0 = next(m for m in base if isinstance(m, EllipsoidSet) and m.index == 0)
    certified = np.linalg.norm(t0.center[:2] - S.GOAL[:2]) + np.sqrt(
        np.linalg.eigvalsh(t0.P[:2, :2]).max())
    assert c.values["ultimate_bound_m"] == pytest.approx(certified)
    assert c.evidence.attrs["ultimate_bound_m"] == pytest.approx(certified)
    assert certified >= observed
    assert "bound certified by" in c.reason and "largest distance observed" in c.reason


def test_run_ended_before_reaching_t0_is_violated(sets):
    msgs = S.run(sets, steps=4)
    c = uub(S.rec(msgs))
    assert c.verdict is Verdict.VIOLATED
    assert c.margin < 0 and "never entered" in c.reason


def test_truncated_before_reaching_t0_is_inconclusive(sets):
    msgs = S.run(sets, steps=4)
    prob = ReadProblem(ProblemKind.TRUNCATED, "truncated at t=2 s")
    c = uub(S.rec(msgs, problems=(prob,)))
    assert c.verdict is Verdict.INCONCLUSIVE


def test_leaving_t0_after_entry_is_violated(sets, base):
    states = S.of_type(base, State)
    T0 = sets[0]
    d = np.array([1.0, 0.0, 0.0, 0.0])
    d = d / np.sqrt(d @ np.linalg.solve(T0.P, d))
    c = uub(S.rec(S.replace_at(base, State, len(states) - 3, z=T0.center + 1.2 * d)))
    assert c.verdict is Verdict.VIOLATED
    assert c.margin == pytest.approx(1 - 1.44)
