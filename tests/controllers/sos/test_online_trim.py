"""The SOS online step about a set's trim (xi_c, tau_c), tau_c != 0 (issue 11 item 5): (55)-(57)
with d = (xi - xi_c, tau - tau_c) and gamma_u = tau^T R_u tau on the APPLIED torque, fast exact
solver vs the cvxpy/Clarabel LMI, on two families whose sets have tau_c != 0: a braking ramp
(``moving_chain`` on ``ramp_speeds``, 6 sets, 3 with tau_c != 0) and a guide chain with a
90 deg corner (``guide_chain``, trim-rotation map: the sets entering and leaving the arc and
the ramps carry tau_c != 0).

Measured (this file's seeds, 60 states per case; ``_cross_check`` returns the numbers the
asserts bound): inside (1 - level in [1e-6, 1]) the worst |tau_fast - tau_ref| is 1.2e-7 N m
(braking) and 2.2e-7 N m (guide) with beta = 0.01, 3.7e-8 / 9.3e-8 N m with beta = 1 (the
ellipse (56) then active in 23 / 32 of 60); the worst relative KKT residual of the fast
solution is 1.1e-13 / 5.6e-14 (beta = 0.01) and 3.3e-13 / 7.3e-13 (beta = 1). On the boundary
(level 1) the fast torque is the slice centre tau_c + K_k e within 1.3e-9 N m and the reference
within 1.4e-7 / 1.2e-6 N m. With a tight box (0.06 / 0.08 N m) the box is active in 8 / 10 of 80
states, 9 / 10 are refused by both, torques within 1.8e-7 / 1.1e-7 N m. Outside every set:
both refuse.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from oatrace.controllers.sos import ChainOptions, SosSet, terminal_set
from oatrace.controllers.sos.guide import guide_chain, guide_trims, step_map_eval, turned_terminal
from oatrace.controllers.sos.moving import moving_chain, ramp_speeds, trims
from oatrace.controllers.sos.online import (
    LEVEL_TOL,
    Active,
    OnlineInfeasible,
    OnlineWeights,
    OutsideFamily,
    SosOnline,
    set_trim_input,
)
from oatrace.models import DynamicUnicycle

MODEL = DynamicUnicycle()
HEAVY = OnlineWeights(alpha=0.2, beta=1.0, R_u=np.array([[1.0, 0.3], [0.3, 2.0]]))
REL = 1e-6
SHORT = np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 1.5]])


@cache
def _braking() -> tuple[SosSet, ...]:
    """6 sets braking from 0.25 m/s to rest in steps of 0.1 m/s (tau_c != 0 on the ramp)."""
    radii = (0.1, 0.25, 0.05, 0.03, 0.05, 0.05)
    return tuple(moving_chain(MODEL, terminal_set(radii), trims(MODEL, ramp_speeds(6, 0.25, 0.1))))


@cache
def _guide() -> tuple[SosSet, ...]:
    """test_guide's short guide (two 1.5 m legs, 90 deg left corner of radius 1 m)."""
    radii = (0.1, 0.25, 0.1, 0.1, 0.1, 0.1)
    path = guide_trims(MODEL, SHORT, 0.25, 0.1, 1.0)
    return tuple(guide_chain(MODEL, turned_terminal(radii, path[0].centre), SHORT, 0.25, 0.1,
                             1.0, ChainOptions(w_extent=0.0)))


FAMILIES = {"braking": _braking, "guide": _guide}


def _trim_sets(chain: tuple[SosSet, ...]) -> list[int]:
    return [k for k, S in enumerate(chain) if k > 0 and np.abs(set_trim_input(S)).max() > 1e-6]


def _in_set(S: SosSet, rng: np.random.Generator, level: float) -> np.ndarray:
    v = rng.normal(size=6)
    v /= np.linalg.norm(v)
    return np.asarray(S.centre + np.sqrt(level) * np.linalg.solve(np.linalg.cholesky(S.Q).T, v))


def _states(on: SosOnline, ks: list[int], n: int, seed: int, lo: float, hi: float
            ) -> list[tuple[int, np.ndarray]]:
    """n states located (Step 10) in a set with tau_c != 0, 1 - level of that set log-uniform
    in [lo, hi] (hi = lo = 0: on the boundary)."""
    rng = np.random.default_rng(seed)
    out: list[tuple[int, np.ndarray]] = []
    while len(out) < n:
        k = int(rng.choice(ks))
        gap = 0.0 if hi == 0 else 10.0 ** rng.uniform(np.log10(lo), np.log10(hi))
        xi = _in_set(on.family[k], rng, 1.0 - gap)
        if on.locate(xi)[0] == k:
            out.append((k, xi))
    return out


def _kkt(on: SosOnline, k: int, xi: np.ndarray, tau: np.ndarray) -> float:
    """Stationarity of alpha q(u) + beta tau^T R_u tau + lam (q(u) - 1) in tau (box inactive),
    u = tau - tau_c: the least-squares lam >= 0 (0 off the ellipse), relative residual."""
    S, w = on.family[k], on.weights
    assert S.P is not None
    e, u = xi - S.centre, tau - set_trim_input(S)
    gq = 2.0 * (S.P[6:, 6:] @ u + S.P[6:, :6] @ e)
    gf = w.alpha * gq + 2.0 * w.beta * w.R_u @ tau
    d = np.concatenate([e, u])
    on_ellipse = float(d @ S.P @ d) >= 1.0 - 1e-9
    lam = max(0.0, -float(gf @ gq) / float(gq @ gq)) if on_ellipse else 0.0
    return float(np.linalg.norm(gf + lam * gq) / max(float(np.linalg.norm(gf)), 1.0))


def _cross_check(name: str, weights: OnlineWeights | None, n: int = 60, seed: int = 1
                 ) -> dict[str, float]:
    """Fast vs reference on n inside states of the family's tau_c != 0 sets: worst torque
    difference [N m], worst KKT residual, how often the ellipse was active."""
    chain = FAMILIES[name]()
    on = SosOnline(chain, MODEL, weights)
    worst_gap = worst_kkt = 0.0
    ellipse = 0
    for k, xi in _states(on, _trim_sets(chain), n, seed, 1e-6, 1.0):
        a, b = on.step(xi), on.step_reference(xi)
        assert a.k == b.k == k
        assert a.active is b.active, (a, b)
        assert a.gamma_z <= 1.0 + 1e-12
        # the reference may be infeasible by its tolerance: never better beyond that
        assert a.objective <= b.objective + 1e-9
        worst_gap = max(worst_gap, float(np.max(np.abs(a.tau - b.tau))))
        worst_kkt = max(worst_kkt, _kkt(on, k, xi, a.tau))
        ellipse += a.active is Active.ELLIPSE
    return {"gap": worst_gap, "kkt": worst_kkt, "ellipse": float(ellipse)}


@pytest.mark.parametrize("name", list(FAMILIES))
def test_the_families_have_trim_inputs(name: str) -> None:
    chain = FAMILIES[name]()
    ks = _trim_sets(chain)
    assert len(ks) >= 3, ks
    assert max(float(np.abs(set_trim_input(chain[k])).max()) for k in ks) > 0.02


@pytest.mark.parametrize("name", list(FAMILIES))
@pytest.mark.parametrize("weights", [None, HEAVY], ids=["default", "heavy_beta"])
def test_fast_equals_reference_about_the_trim(name: str, weights: OnlineWeights | None) -> None:
    r = _cross_check(name, weights)
    assert r["gap"] <= REL, r
    assert r["kkt"] <= 1e-9, r
    if weights is HEAVY:  # the heavy input weight makes (56) active inside T_k
        assert r["ellipse"] >= 5, r


@pytest.mark.parametrize("name", list(FAMILIES))
def test_boundary_is_the_slice_centre_about_the_trim(name: str) -> None:
    """level = 1: the slice of E_k is the point u = K_k e, so tau = tau_c + K_k e."""
    chain = FAMILIES[name]()
    on = SosOnline(chain, MODEL)
    for k, xi in _states(on, _trim_sets(chain), 20, 3, 0.0, 0.0):
        S = chain[k]
        assert S.K is not None
        a, b = on.step(xi), on.step_reference(xi)
        want = set_trim_input(S) + S.K @ (xi - S.centre)
        assert np.max(np.abs(a.tau - want)) <= 1e-7
        assert np.max(np.abs(a.tau - b.tau)) <= 2e-5


@pytest.mark.parametrize("name", list(FAMILIES))
def test_outside_every_set_both_refuse(name: str) -> None:
    chain = FAMILIES[name]()
    on = SosOnline(chain, MODEL)
    far = chain[-1].centre + np.array([5.0, 5.0, 0, 0, 0, 0])
    for fn in (on.step, on.step_reference):
        with pytest.raises(OutsideFamily) as ei:
            fn(far)
        assert "\n" not in str(ei.value)
    # just outside T_k of a trim set: located elsewhere (both agree) or refused by both
    rng = np.random.default_rng(4)
    for k in _trim_sets(chain):
        for _ in range(5):
            xi = _in_set(chain[k], rng, 1.0 + 1e-3)
            if np.all(on.levels(xi) > 1.0 + LEVEL_TOL):
                for fn in (on.step, on.step_reference):
                    with pytest.raises(OutsideFamily):
                        fn(xi)
                continue
            a, b = on.step(xi), on.step_reference(xi)
            assert a.k == b.k != k
            assert np.max(np.abs(a.tau - b.tau)) <= 2e-5


def test_the_input_penalty_is_on_the_applied_torque() -> None:
    """An independent oracle: no feasible torque of the slice (sampled densely inside the
    ellipse and the box) has a lower applied-torque objective than the fast optimum; and with
    a heavy beta the optimum differs from the one that penalises u = tau - tau_c (which would
    pull tau towards tau_c)."""
    chain = _braking()
    on = SosOnline(chain, MODEL, HEAVY)
    R, a, bt = HEAVY.R_u, HEAVY.alpha, HEAVY.beta
    rng = np.random.default_rng(5)
    differs = 0
    for k, xi in _states(on, _trim_sets(chain), 20, 6, 1e-3, 1.0):
        S = chain[k]
        assert S.P is not None
        tc = set_trim_input(S)
        st = on.step(xi)
        e = xi - S.centre
        U = st.tau - tc + rng.normal(size=(4000, 2)) * 10.0 ** rng.uniform(-6, -1, (4000, 1))
        D = np.hstack([np.broadcast_to(e, (len(U), 6)), U])
        q = np.einsum("ni,ij,nj->n", D, S.P, D)
        T = U + tc
        ok = (q <= 1.0) & (np.abs(T).max(axis=1) <= MODEL.tau_max)
        f = a * q + bt * np.einsum("ni,ij,nj->n", T, R, T)
        assert ok.sum() > 100
        assert np.all(f[ok] >= st.objective - 1e-12)
        # the deviation-penalised program: alpha q(u) + beta u^T R u, solved by a rest set
        dev = SosOnline([chain[0], _as_rest(S, k)], MODEL, HEAVY)
        u_dev = dev.step(xi).tau if dev.locate(xi)[0] == 1 else None
        if u_dev is not None and np.max(np.abs(u_dev + tc - st.tau)) > 1e-4:
            differs += 1
    assert differs >= 10


def _as_rest(S: SosSet, k: int) -> SosSet:
    """S with tau_c = 0 and index 1 (the same E_k in the deviation d): SosOnline on it
    penalises u instead of tau."""
    import dataclasses

    return dataclasses.replace(S, k=1, tau_c=np.zeros(2))


@pytest.mark.parametrize(("name", "tau_max"), [("braking", 0.06), ("guide", 0.08)])
def test_box_about_the_trim_matches_the_reference(name: str, tau_max: float) -> None:
    """A box tighter than the design's (the trim sets reach |tau_c,i| + max |u_i| = 0.11 N m
    braking, 0.2 N m on the guide): the faces tau_i = +-tau_max are offset from the slice by
    tau_c; fast equals reference, and both refuse an empty program."""
    chain = FAMILIES[name]()
    tight = SosOnline(chain, MODEL, tau_max=tau_max)
    got_box = got_infeasible = 0
    for _k, xi in _states(tight, _trim_sets(chain), 80, 7, 1e-4, 1.0):
        try:
            a = tight.step(xi)
        except OnlineInfeasible:
            with pytest.raises(OnlineInfeasible):
                tight.step_reference(xi)
            got_infeasible += 1
            continue
        b = tight.step_reference(xi)
        assert np.max(np.abs(a.tau - b.tau)) <= REL, (a, b)
        assert np.max(np.abs(a.tau)) <= tau_max + 1e-12
        got_box += a.active is Active.BOX
    assert got_box >= 5, (got_box, got_infeasible)


def test_design_model_lands_in_the_previous_set_with_beta() -> None:
    """The braking chain on its own design map (``step_map_eval``) with beta > 0: each step's
    (xi, tau) is in E_k, so F_k(xi, tau) is in T_{k-1}, k drops by one, T_0 is reached."""
    chain = _braking()
    on = SosOnline(chain, MODEL, HEAVY)
    rng = np.random.default_rng(8)
    n = len(chain) - 1
    for _ in range(10):
        xi = _in_set(chain[n], rng, float(rng.uniform(0.0, 1.0)))
        k = on.locate(xi)[0]
        while k > 0:
            st = on.step(xi)
            xi = step_map_eval(MODEL, chain[k], xi, st.tau)
            prev = chain[k - 1]
            e = xi - prev.centre
            assert float(e @ prev.Q @ e) <= 1.0 + LEVEL_TOL
            k_new = on.locate(xi)[0]
            assert k_new <= k - 1
            k = k_new
