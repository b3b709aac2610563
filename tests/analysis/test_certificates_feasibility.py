"""Feasibility certificates: online re-check, solver status, offline set certificates."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from oatrace.analysis.certificates import (
    Verdict,
    offline_sets,
    online_feasibility,
    solver_status,
)
from oatrace.core import Mode, SolverStats, SolveStatus
from oatrace.trace import CertificateData, ControllerStep, EllipsoidSet, Event, Input, World
from tests.analysis import _scene as S


@pytest.fixture(scope="module")
def sets():
    return S.design_sets()


@pytest.fixture(scope="module")
def base(sets):
    return S.run(sets)


def _steps(msgs):
    return S.of_type(msgs, ControllerStep)


def _online(msgs):
    return next(i for i, s in enumerate(_steps(msgs)) if s.mode is Mode.ONLINE_QP)


def _local(msgs):
    return next(i for i, s in enumerate(_steps(msgs)) if s.mode is Mode.LOCAL_GAIN)


def test_baseline_holds(base):
    r = S.rec(base)
    for cert in (online_feasibility, solver_status, offline_sets):
        c = cert(r)
        assert c.verdict is Verdict.HOLDS, c


# ----------------------------------------------------------------- online_feasibility


def test_gamma_z_below_q_is_caught(base):
    i = _online(base)
    s = _steps(base)[i]
    dec = dict(s.decision, gamma_z=s.decision["gamma_z"] * 0.9)
    c = online_feasibility(S.rec(S.replace_at(base, ControllerStep, i, decision=dec)))
    assert c.verdict is Verdict.VIOLATED and "gamma_z" in c.where


def test_gamma_u_below_input_energy_is_caught(base):
    i = _online(base)
    s = _steps(base)[i]
    dec = dict(s.decision, gamma_u=np.array([-1.0]))
    c = online_feasibility(S.rec(S.replace_at(base, ControllerStep, i, decision=dec)))
    assert c.verdict is Verdict.VIOLATED and "gamma_u" in c.where


def test_input_outside_the_extended_ellipsoid_is_caught(sets, base):
    """u within the box but (z, u) outside E(W_k): q > 1 though gamma_z is 'logged' <= 1."""
    i = _online(base)
    inp = S.of_type(base, Input)[i]
    c = online_feasibility(S.rec(S.replace_at(base, Input, i, u=inp.u + np.array([0.3, -0.3]))))
    assert c.verdict is Verdict.VIOLATED
    assert c.evidence.loc[i, "q"] > 1


def test_local_gain_law_recomputed(base):
    j = _local(base)
    inp = S.of_type(base, Input)[j]
    c = online_feasibility(S.rec(S.replace_at(base, Input, j, u=inp.u + 1e-3)))
    assert c.verdict is Verdict.VIOLATED and "K (z - c)" in c.where
    assert c.margin == pytest.approx(-1e-3, rel=1e-6)


def test_flipped_gain_sign_breaks_the_local_law_and_the_rpi_certificate(sets, base):
    K = -sets[0].K
    msgs = S.replace_set(base, 0, K=K)
    r = S.rec(msgs)
    assert online_feasibility(r).verdict is Verdict.VIOLATED
    c = offline_sets(r)
    assert c.verdict is Verdict.VIOLATED and "T^f0_0" in c.where
    # flip it in the certificate data too: the LMI itself fails now
    cd = sets[0].certificates[0]
    cd2 = CertificateData(cd.kind, dict(cd.data, K=K), cd.tolerance)
    W = np.block([[sets[0].P, sets[0].P @ K.T], [K @ sets[0].P, K @ sets[0].P @ K.T]])
    r = S.rec(S.replace_set(base, 0, K=K, W=W, certificates=(cd2, *sets[0].certificates[1:])))
    ev = offline_sets(r).evidence
    bad = ev[~ev["ok"]]
    assert "rpi: LMI lambda_min" in set(bad["check"])


# ----------------------------------------------------------------------- solver_status


def test_failed_status_is_caught(base):
    i = _online(base)
    s = _steps(base)[i]
    st = dataclasses.replace(s.stats, status=SolveStatus.INFEASIBLE)
    c = solver_status(S.rec(S.replace_at(base, ControllerStep, i, stats=st)))
    assert c.verdict is Verdict.VIOLATED
    assert "t=0 s" in c.where and "failed status" in c.where
    assert c.values["failures"] == 1


def test_fallback_flag_or_mode_is_caught(base):
    i = _online(base)
    c = solver_status(S.rec(S.replace_at(base, ControllerStep, i, fallback=True)))
    assert c.verdict is Verdict.VIOLATED and "fallback" in c.where
    c = solver_status(S.rec(S.replace_at(base, ControllerStep, i, mode=Mode.FALLBACK)))
    assert c.verdict is Verdict.VIOLATED


def test_clearing_the_fallback_flag_does_not_hide_the_failure_event(base):
    """A recording that hides a fallback (flag off, status optimal) keeps its event."""
    i = _online(base)
    s = _steps(base)[i]
    msgs = list(base)
    msgs.append(Event(t_ns=s.t_ns, level="error", kind="solver_failure", text="x failed"))
    c = solver_status(S.rec(msgs))
    assert c.verdict is Verdict.VIOLATED and "solver_failure" in c.where


def test_inaccurate_accepted_only_when_the_recheck_holds(base):
    i = _online(base)
    s = _steps(base)[i]
    st = SolverStats("synthetic", SolveStatus.INACCURATE, 9, 1e-4)
    msgs = S.replace_at(base, ControllerStep, i, stats=st)
    c = solver_status(S.rec(msgs))
    assert c.verdict is Verdict.HOLDS and "accepted" in c.reason
    dec = dict(s.decision, gamma_z=np.array([1.2]))
    msgs = S.replace_at(msgs, ControllerStep, i, decision=dec)
    c = solver_status(S.rec(msgs))
    assert c.verdict is Verdict.VIOLATED and "re-check" in c.where


# ------------------------------------------------------------------------ offline_sets


def test_scaled_P_fails_its_one_step_lmi(sets, base):
    k = 5
    s = sets[k]
    P2, W2 = 1.5 * s.P, 1.5 * s.W
    cd = s.certificates[0]
    cd2 = CertificateData(cd.kind, dict(cd.data, W=W2), cd.tolerance)
    r = S.rec(S.replace_set(base, k, P=P2, W=W2, certificates=(cd2,)))
    c = offline_sets(r)
    assert c.verdict is Verdict.VIOLATED
    bad = c.evidence[~c.evidence["ok"]]
    assert ((bad["index"] == k) & (bad["check"] == "one_step: LMI lambda_min")).any()
    # and the next set's Q_prev no longer matches the (tampered) T_k
    assert ((bad["index"] == k + 1) & bad["check"].str.contains("Q_prev")).any()


def test_scaled_P_alone_breaks_the_projection(sets, base):
    r = S.rec(S.replace_set(base, 3, P=1.5 * sets[3].P))
    bad = offline_sets(r).evidence.query("not ok")
    assert ((bad["index"] == 3) & (bad["check"] == "P == W_zz (projection)")).any()


def test_dropped_obstacle_row_is_caught(sets, base):
    s = sets[2]
    keep = [i for i, lab in enumerate(s.halfspace_labels) if not lab.startswith("obstacle:")]
    r = S.rec(S.replace_set(base, 2, halfspaces=s.halfspaces[keep],
                            halfspace_labels=tuple(s.halfspace_labels[i] for i in keep)))
    c = offline_sets(r)
    assert c.verdict is Verdict.VIOLATED
    assert "obstacle box of scenario 0 has a separating row" in c.where


def test_obstacle_row_that_does_not_separate_is_caught(base):
    # move the obstacle so that the set's row x <= 5.4 no longer separates it
    w = S.of_type(base, World)[0]
    r = S.rec(S.replace_at(base, World, 0, obstacles=(S.box_obstacle("box", (5.0, 6.0, 3, 5)),)))
    c = offline_sets(r)
    assert c.verdict is Verdict.VIOLATED and "separates box" in c.where
    assert c.margin == pytest.approx((5.0 - (5.6 - w.robot_radius)) - w.robot_radius)


def test_set_outside_its_halfspace_is_caught(sets, base):
    s = sets[-1]
    hs = s.halfspaces.copy()
    hs[0, -1] = 0.1  # speed row vx <= 0.1: the set reaches further
    r = S.rec(S.replace_set(base, s.index, halfspaces=hs))
    assert offline_sets(r).verdict is Verdict.VIOLATED


def test_containment_tamper_is_caught(sets, base):
    cont = sets[0].certificates[1]
    assert cont.kind == "containment"
    gam = sets[1].P[0, 0] / sets[0].P[0, 0]
    cd = CertificateData("containment", dict(cont.data, tau=np.array([0.5 / gam])),
                         cont.tolerance)
    r = S.rec(S.replace_set(base, 0, certificates=(sets[0].certificates[0], cd)))
    bad = offline_sets(r).evidence.query("not ok")
    assert (bad["check"] == "containment: LMI lambda_min").any()
    # an outer ellipsoid that is no recorded set
    cd = CertificateData("containment", dict(cont.data, Q_outer=3 * cont.data["Q_outer"]),
                         cont.tolerance)
    r = S.rec(S.replace_set(base, 0, certificates=(sets[0].certificates[0], cd)))
    bad = offline_sets(r).evidence.query("not ok")
    assert bad["check"].str.contains("outer ellipsoid is a recorded set").any()


def test_missing_certificate_is_caught(sets, base):
    r = S.rec(S.replace_set(base, 4, certificates=()))
    c = offline_sets(r)
    assert c.verdict is Verdict.VIOLATED and "one_step certificate" in c.where


def test_certificate_disturbance_must_cover_the_model(sets, base):
    s = sets[6]
    cd = s.certificates[0]
    cd2 = CertificateData(cd.kind, dict(cd.data, G=0.5 * cd.data["G"]), cd.tolerance)
    bad = offline_sets(S.rec(S.replace_set(base, 6, certificates=(cd2,)))).evidence.query("not ok")
    assert bad["check"].str.contains("covers the model disturbance").any()


def test_recorded_tolerance_is_clamped(sets, base):
    s = sets[5]
    cd = s.certificates[0]
    cd2 = CertificateData(cd.kind, dict(cd.data, W=1.5 * cd.data["W"]), 1e3)
    r = S.rec(S.replace_set(base, 5, W=1.5 * s.W, P=1.5 * s.P, certificates=(cd2,)))
    assert offline_sets(r).verdict is Verdict.VIOLATED


def test_unknown_certificate_kind_is_inconclusive(sets, base):
    s = sets[5]
    extra = CertificateData("sos_gram", {"G": np.eye(2)}, 1e-7)
    r = S.rec(S.replace_set(base, 5, certificates=(*s.certificates, extra)))
    assert offline_sets(r).verdict is Verdict.INCONCLUSIVE


def test_no_sets_is_inconclusive(base):
    r = S.rec([m for m in base if not isinstance(m, EllipsoidSet)])
    assert offline_sets(r).verdict is Verdict.INCONCLUSIVE


def test_no_status_policy_is_looser_than_optimal_or_rechecked():
    from oatrace.analysis.certificates import STATUS_POLICIES, SUITES, ModeRule, StatusPolicy
    from oatrace.analysis.certificates._suites import OFFLINE_SUITES

    assert set(STATUS_POLICIES) == set(SUITES) - OFFLINE_SUITES
    for family, policy in STATUS_POLICIES.items():
        assert policy.name in {fn.__name__ for fn in SUITES[family]}  # the suite applies it
        for rule in policy.modes.values():
            assert rule.accept <= {"optimal", "not_solved"}
            assert not rule.recheck & {"infeasible", "error"}
    with pytest.raises(ValueError, match="without a re-check"):
        ModeRule(accept=frozenset({"optimal", "inaccurate"}))
    with pytest.raises(ValueError, match="cannot re-check"):
        ModeRule(accept=frozenset({"optimal"}), recheck=frozenset({"error"}))
    with pytest.raises(ValueError, match="needs a re-check function"):
        StatusPolicy("x", {"nmpc": ModeRule(frozenset({"optimal"}), frozenset({"inaccurate"}))})
    with pytest.raises(ValueError, match="fallback"):
        StatusPolicy("x", {"fallback": ModeRule(frozenset({"optimal"}))})

