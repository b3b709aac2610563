"""The SOS online step (seed 000 Steps 10-14, (55)-(57)): fast exact solver vs the cvxpy/Clarabel
LMI, KKT of the fast solution, refusals, and the closed loop on the design model and the plant.

The chain is designed once per module (12 sets, ~5 s). Tolerances: the fast and reference
torques agree within 1e-6 max(1, |tau|) [N m] wherever the program is well posed (torques
are below 0.45 N m, so this is 1e-6 N m; the measured worst case is 8.0e-7 N m, the
reference's own accuracy: Clarabel on the literal LMI form, while the fast solution is a KKT
point to 1e-9 and never has a worse objective); on the boundary of T_k the feasible slice is
a single point, the interior-point reference has no strictly feasible point and is accurate
only to ~sqrt(its tolerance) (measured ~5e-6 N m), so there the fast solution is held to the
exact answer (the slice centre K_k e) and the reference to 2e-5.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from oatrace.controllers.sos import SosSet, one_step_chain, terminal_set
from oatrace.controllers.sos.online import (
    LEVEL_TOL,
    Active,
    FamilyKind,
    Model,
    OnlineInfeasible,
    OnlineWeights,
    OutsideFamily,
    ScenarioFamilies,
    SosOaMpc,
    SosOnline,
    closed_loop,
    select_candidate,
)
from oatrace.core import ConfigError
from oatrace.models import DynamicUnicycle, nonholonomic_residual, plant_to_vform, vform_to_plant

N_SETS = 12
REL = 1e-6


@cache
def _chain() -> tuple[DynamicUnicycle, tuple[SosSet, ...]]:
    model = DynamicUnicycle()
    return model, tuple(one_step_chain(model, terminal_set(), N_SETS))


@pytest.fixture(scope="module")
def online() -> SosOnline:
    model, chain = _chain()
    return SosOnline(chain, model)


def _in_set(S: SosSet, rng: np.random.Generator, level: float) -> np.ndarray:
    """A state with e^T Q e = level in T_k (random direction)."""
    v = rng.normal(size=6)
    v /= np.linalg.norm(v)
    L = np.linalg.cholesky(S.Q)
    return np.asarray(S.centre + np.sqrt(level) * np.linalg.solve(L.T, v))


def _samples(online: SosOnline, n: int, seed: int, lo: float, hi: float):
    """n states with k(t) >= 1 and 1 - level of their own set in [lo, hi] (log-uniform)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        k = int(rng.integers(1, N_SETS + 1))
        gap = 10.0 ** rng.uniform(np.log10(lo), np.log10(hi))
        xi = _in_set(online.family[k], rng, 1.0 - gap)
        kk, _ = online.locate(xi)
        if kk >= 1:
            out.append(xi)
    return out


def _kkt_residual(online: SosOnline, k: int, xi: np.ndarray, tau: np.ndarray) -> float:
    """Stationarity of (55)-(57) reduced to tau: grad f + lam grad q = 0, lam >= 0, lam (q - 1)
    = 0 (box inactive); the least-squares lam, and the relative residual."""
    S = online.family[k]
    P, w = S.P, online.weights
    assert P is not None
    e = xi - S.centre
    b = P[6:, :6] @ e
    gq = 2.0 * (P[6:, 6:] @ tau + b)
    gf = w.alpha * gq + 2.0 * w.beta * w.R_u @ tau
    d = np.concatenate([e, tau])
    q = float(d @ P @ d)
    lam = max(0.0, -float(gf @ gq) / float(gq @ gq)) if q >= 1.0 - 1e-9 else 0.0
    return float(np.linalg.norm(gf + lam * gq) / max(np.linalg.norm(gq), 1.0))


def test_weights_are_validated() -> None:
    with pytest.raises(ConfigError, match="alpha"):
        OnlineWeights(alpha=0.0)
    with pytest.raises(ConfigError, match="R_u"):
        OnlineWeights(R_u=np.array([[1.0, 0.0], [0.0, -1.0]]))


def test_family_must_be_ordered() -> None:
    model, chain = _chain()
    with pytest.raises(ConfigError, match="in order"):
        SosOnline([chain[0], chain[2]], model)


HEAVY = OnlineWeights(alpha=0.2, beta=1.0, R_u=np.array([[1.0, 0.3], [0.3, 2.0]]))


@pytest.mark.parametrize("weights", [None, HEAVY], ids=["default", "heavy_beta"])
def test_fast_equals_reference_inside(weights: OnlineWeights | None) -> None:
    """150 seeded states with 1 - level in [1e-6, 1]: same k, same tau within 1e-6 N m, and
    the fast objective is never worse (it is the exact optimum) up to the reference's
    infeasibility. With the default weights
    (beta = 0.01) the ellipse (56) is active only within ~1e-6 of the boundary; the heavy
    input weight makes it active inside, so both branches are cross-checked."""
    model, chain = _chain()
    online = SosOnline(chain, model, weights)
    actives = []
    for xi in _samples(online, 150, seed=1, lo=1e-6, hi=1.0):
        a, b = online.step(xi), online.step_reference(xi)
        assert a.k == b.k
        assert np.max(np.abs(a.tau - b.tau)) <= REL * max(1.0, np.max(np.abs(b.tau))), (a, b)
        # the reference may be infeasible by its tolerance (gamma_z = 1 + 1e-11 seen)
        assert a.objective <= b.objective + 1e-9 * max(1.0, b.gamma_z - 1.0) + 1e-9
        assert a.gamma_z <= 1.0 + 1e-12
        assert a.active is b.active
        actives.append(a.active)
    assert Active.INTERIOR in actives
    if weights is HEAVY:
        assert actives.count(Active.ELLIPSE) >= 20


@pytest.mark.parametrize("weights", [None, HEAVY], ids=["default", "heavy_beta"])
def test_fast_solution_is_a_kkt_point(weights: OnlineWeights | None) -> None:
    """Independent of any solver: the fast tau satisfies the KKT conditions of (55)-(57),
    including right at the boundary where the reference is weak."""
    model, chain = _chain()
    online = SosOnline(chain, model, weights)
    for xi in _samples(online, 200, seed=2, lo=1e-13, hi=1.0):
        st = online.step(xi)
        assert _kkt_residual(online, st.k, xi, st.tau) <= 1e-9


def test_boundary_is_the_slice_centre(online: SosOnline) -> None:
    """On the boundary of T_k (level = 1 to rounding) the slice of E_k is the point K_k e."""
    rng = np.random.default_rng(3)
    n = 0
    while n < 40:
        k = int(rng.integers(1, N_SETS + 1))
        S = online.family[k]
        xi = _in_set(S, rng, 1.0)
        if online.locate(xi)[0] != k:
            continue
        n += 1
        assert S.K is not None
        a, b = online.step(xi), online.step_reference(xi)
        assert np.max(np.abs(a.tau - S.K @ (xi - S.centre))) <= 1e-7
        assert np.max(np.abs(a.tau - b.tau)) <= 2e-5
        assert a.gamma_z <= 1.0 + 1e-9


def test_near_boundary_agrees_within_reference_accuracy(online: SosOnline) -> None:
    for xi in _samples(online, 40, seed=4, lo=1e-12, hi=1e-6):
        a, b = online.step(xi), online.step_reference(xi)
        assert a.k == b.k
        assert np.max(np.abs(a.tau - b.tau)) <= 2e-5


def test_outside_every_set_is_refused(online: SosOnline) -> None:
    far = online.family[N_SETS].centre + np.array([5.0, 5.0, 0, 0, 0, 0])
    for fn in (online.step, online.step_reference):
        with pytest.raises(OutsideFamily, match="outside every set") as ei:
            fn(far)
        assert "\n" not in str(ei.value)
    # just outside the largest set along a direction no other set covers
    rng = np.random.default_rng(5)
    refused = 0
    for _ in range(50):
        xi = _in_set(online.family[N_SETS], rng, 1.0 + 1e-6)
        if np.all(online.levels(xi) > 1.0 + LEVEL_TOL):
            with pytest.raises(OutsideFamily):
                online.step(xi)
            refused += 1
    assert refused > 0


def test_terminal_set_reports_terminal(online: SosOnline) -> None:
    st = online.step(online.family[0].centre)
    assert st.k == 0 and st.active is Active.TERMINAL
    assert np.all(st.tau == 0.0)


def test_box_branch_matches_reference() -> None:
    """With a torque box tighter than the design's, the box becomes active; the fast face
    search must still equal the reference, and both must refuse an empty program."""
    model, chain = _chain()
    tight = SosOnline(chain, model, tau_max=0.05)
    got_box = got_infeasible = 0
    for xi in _samples(tight, 200, seed=6, lo=1e-4, hi=1.0):
        try:
            a = tight.step(xi)
        except OnlineInfeasible:
            with pytest.raises(OnlineInfeasible):
                tight.step_reference(xi)
            got_infeasible += 1
            continue
        b = tight.step_reference(xi)
        assert np.max(np.abs(a.tau - b.tau)) <= REL, (a, b)
        assert np.max(np.abs(a.tau)) <= 0.05 + 1e-12
        got_box += a.active is Active.BOX
    assert got_box > 10 and got_infeasible > 0


def test_closed_loop_design_model_lands_in_the_previous_set(online: SosOnline) -> None:
    """From states in T_n (inside and on the boundary), on the Euler v-form: every step lands
    in T_{k-1}, k drops every step, and T_0 is reached in at most n steps."""
    rng = np.random.default_rng(7)
    S = online.family[N_SETS]
    starts = [_in_set(S, rng, lv) for lv in (1.0, 1.0, 0.999, 0.9, 0.5, 0.1)]
    starts += [_in_set(S, rng, float(rng.uniform(0.0, 1.0))) for _ in range(14)]
    for xi0 in starts:
        rec = closed_loop(online, xi0, Model.DESIGN, max_steps=3 * N_SETS)
        assert rec.stopped == "terminal"
        assert np.all(rec.predicted <= 1.0 + LEVEL_TOL)
        assert np.array_equal(rec.predicted, rec.landed)
        assert np.all(np.diff(rec.ks) <= -1)
        assert rec.ks[-1] == 0 and len(rec.ks) <= N_SETS + 1


def test_closed_loop_on_the_plant_measures_the_gap(online: SosOnline) -> None:
    """On the exact flow of (18): the loop runs on the plant's own states (nonholonomic
    residual stays 0), the prediction is the design model's, and ``landed`` is the level of
    the true successor; the two differ (the gap exists and is measured, not assumed)."""
    rng = np.random.default_rng(8)
    S = online.family[N_SETS]
    gaps = []
    for _ in range(10):
        while True:
            q0 = vform_to_plant(_in_set(S, rng, float(rng.uniform(0.0, 1.0))))
            if online.locate(plant_to_vform(q0))[0] >= 1:
                break
        rec = closed_loop(online, q0, Model.PLANT, max_steps=3 * N_SETS)
        assert rec.plant is not None
        assert np.allclose(plant_to_vform(rec.plant), rec.xi, atol=0.0, rtol=0.0)
        assert np.max(np.abs(nonholonomic_residual(rec.plant))) <= 1e-12
        assert np.all(rec.predicted <= 1.0 + LEVEL_TOL)
        assert rec.stopped in ("terminal", "outside", "max_steps")
        gaps.append(np.max(np.abs(rec.landed - rec.predicted)))
    assert max(gaps) > 1e-6


def test_levels_match_the_quadratic_form_with_several_centres() -> None:
    """The grouped level computation (one product per shared centre) equals e^T Q_k e, also
    for a family whose sets have different centres (geometry only: shifted sets)."""
    import dataclasses

    model, chain = _chain()
    shifted = [chain[0], *(dataclasses.replace(S, centre=S.centre + np.array([0.1 * (k % 3), 0, 0,
                                                                             0, 0, 0]))
                           for k, S in enumerate(chain[1:], start=1))]
    rng = np.random.default_rng(9)
    for fam in (list(chain), shifted):
        on = SosOnline(fam, model)
        for _ in range(20):
            xi = fam[5].centre + 0.2 * rng.normal(size=6)
            want = [float((xi - S.centre) @ S.Q @ (xi - S.centre)) for S in fam]
            np.testing.assert_allclose(on.levels(xi), want, rtol=1e-12, atol=1e-14)


def test_closed_loop_with_the_reference_takes_the_same_path(online: SosOnline) -> None:
    rng = np.random.default_rng(10)
    for _ in range(3):
        xi0 = _in_set(online.family[N_SETS], rng, 0.7)
        a = closed_loop(online, xi0, Model.DESIGN)
        b = closed_loop(online, xi0, Model.DESIGN, reference=True)
        assert np.array_equal(a.ks, b.ks)
        np.testing.assert_allclose(a.tau, b.tau, atol=1e-6)


def _shifted(dx: float, dy: float) -> SosOnline:
    """The chain translated in the plane: still certified (the v-form step is invariant
    under translations of (x, y))."""
    import dataclasses

    model, chain = _chain()
    t = np.array([dx, dy, 0, 0, 0, 0])
    return SosOnline([dataclasses.replace(S, centre=S.centre + t) for S in chain], model)


def _scenarios() -> dict[int, ScenarioFamilies]:
    return {
        0: ScenarioFamilies(sequence=_shifted(0, 0), switching=(_shifted(0, 3),),
                            obstacle=(_shifted(3.05, 0), _shifted(3, 0))),
        1: ScenarioFamilies(sequence=_shifted(10, 0)),
    }


def _at(dx: float, dy: float) -> np.ndarray:
    _, chain = _chain()
    return chain[N_SETS].centre + np.array([dx - 0.3, dy, 0, 0, 0, 0])


def test_steps_1_to_9_choose_the_candidate_family() -> None:
    sc = _scenarios()
    c = select_candidate(sc, _at(0, 0), 0, 0)
    assert (c.curr, c.kind) == (0, FamilyKind.SEQUENCE)
    c = select_candidate(sc, _at(0, 3), 0, 0)
    assert (c.curr, c.kind, c.j) == (0, FamilyKind.SWITCHING, 0)
    # x = 2.8 m at rest lies in both obstacle families: the one with the smaller k(t) (the
    # second, centred at 3.0 m) is chosen, not the first
    c = select_candidate(sc, _at(3.1, 0), 0, 0)
    assert (c.curr, c.kind) == (0, FamilyKind.OBSTACLE)
    k0 = sc[0].obstacle[0].locate(_at(3.1, 0))[0]
    k1 = sc[0].obstacle[1].locate(_at(3.1, 0))[0]
    assert k1 < k0 and c.j == 1
    # the scenario changes to 1 while the state is in no set of scenario 1: curr := prec
    c = select_candidate(sc, _at(0, 0), 1, 0)
    assert (c.curr, c.kind) == (0, FamilyKind.SEQUENCE)
    c = select_candidate(sc, _at(10, 0), 1, 0)
    assert (c.curr, c.kind) == (1, FamilyKind.SEQUENCE)
    with pytest.raises(OutsideFamily):
        select_candidate(sc, _at(20, 20), 0, 0)
    with pytest.raises(ConfigError, match="unknown scenario"):
        select_candidate(sc, _at(0, 0), 7, 0)


def test_sos_oa_mpc_keeps_the_old_scenario_until_the_state_enters_the_new_one() -> None:
    mpc = SosOaMpc(_scenarios(), sc0=0)
    cand, st = mpc.step(_at(0, 0), 0)
    assert cand.curr == 0 and st.k >= 1
    cand, _ = mpc.step(_at(0, 0), 1)  # switch announced, state only in scenario 0's sets
    assert cand.curr == 0 and mpc.prec == 0
    cand, st = mpc.step(_at(10, 0), 1)
    assert cand.curr == 1 and mpc.prec == 1 and cand.online is mpc.scenarios[1].sequence
    ref = SosOaMpc(_scenarios(), sc0=0, reference=True)
    _, st_ref = ref.step(_at(0, 0), 0)
    _, st_fast = SosOaMpc(_scenarios(), sc0=0).step(_at(0, 0), 0)
    assert np.max(np.abs(st_ref.tau - st_fast.tau)) <= REL


def test_without_input_weight_the_optimum_is_the_slice_centre() -> None:
    """beta = 0: (55) is alpha d^T P_k d, minimised by the slice centre K_k e (exact)."""
    model, chain = _chain()
    on = SosOnline(chain, model, OnlineWeights(alpha=1.0, beta=0.0))
    for xi in _samples(on, 30, seed=11, lo=1e-6, hi=1.0):
        st = on.step(xi)
        S = on.family[st.k]
        assert S.K is not None and st.active is Active.INTERIOR
        np.testing.assert_allclose(st.tau, S.K @ (xi - S.centre), rtol=0, atol=1e-12)
        assert st.gamma_z == pytest.approx(st.level, abs=1e-12)
