"""The SOS one-step chain on the unicycle's v-form: certified sets, re-checked independently.

The identity each set claims is rebuilt here from the recorded-style numbers (centre, P,
s, R, Psi_{k-1}) and the model's own polynomial map (``vform_euler``), with the re-checker's
polynomial arithmetic (``oatrace.analysis.sos.Polynomial``), never with the design's
assembly (``oatrace.sets.poly``)."""

from __future__ import annotations

import dataclasses
from fractions import Fraction
from functools import cache

import numpy as np
import pytest

from oatrace.analysis.sos import (
    Definiteness,
    GramVerdict,
    Polynomial,
    check_gram,
    check_gram_exact,
    ldl_psd,
)
from oatrace.controllers.sos import (
    ChainOptions,
    SosSet,
    extent_along_heading,
    one_step_chain,
    projected_shape,
    terminal_set,
)
from oatrace.core import DesignError
from oatrace.models import DynamicUnicycle

TOL = 1e-8
N = 8


def _const(c: float | Fraction) -> Polynomial:
    return Polynomial(N, {(0,) * N: c})


def _var(i: int, one: float | Fraction) -> Polynomial:
    e = [0] * N
    e[i] = 1
    return Polynomial(N, {tuple(e): one})


def identity_target(S: SosSet, model: DynamicUnicycle, exact: bool = False) -> Polynomial:
    """s (1 - Psi(F(w_c + d))) - (1 + d^T R d)(1 - d^T P d), in the deviation d (8 vars);
    Psi centred on S.prev_centre when the chain was re-centred (else S.centre)."""
    num = Fraction if exact else float
    one = num(1)
    pm = model.vform_euler()
    prev_centre = S.centre if S.prev_centre is None else S.prev_centre
    wc = np.concatenate([S.centre, np.zeros(2)])
    shifted = [_var(i, one) + _const(num(float(wc[i]))) for i in range(N)]
    dev = []
    for j in range(6):
        f = _const(num(0.0) if exact else 0.0)
        for e, c in zip(pm.exponents, pm.coefficients[j], strict=True):
            if c == 0.0:
                continue
            term = _const(num(float(c)))
            for i, k in enumerate(e):
                for _ in range(int(k)):
                    term = term * shifted[i]
            f = f + term
        dev.append(f - _const(num(float(prev_centre[j]))))
    assert S.psi_prev is not None and S.P is not None and S.R is not None
    psi = _const(num(0.0))
    for a in range(6):
        for b in range(6):
            psi = psi + (dev[a] * dev[b]).scale(num(float(S.psi_prev[a, b])))
    d = [_var(i, one) for i in range(N)]
    vq = _const(num(0.0))
    rq = _const(one)
    for i in range(N):
        rq = rq + (d[i] * d[i]).scale(num(float(S.R[i, i])))
        for j in range(N):
            vq = vq + (d[i] * d[j]).scale(num(float(S.P[i, j])))
    return (_const(one) - psi).scale(num(S.s)) - rq * (_const(one) - vq)


@cache
def _chain() -> tuple[SosSet, ...]:
    return tuple(one_step_chain(DynamicUnicycle(), terminal_set(), 5))


def test_five_set_chain_certifies_and_grows() -> None:
    model = DynamicUnicycle()
    chain = _chain()
    assert [S.k for S in chain] == list(range(6))
    for S in chain[1:]:
        (cert,) = S.certificates
        r = check_gram(identity_target(S, model), cert.basis, cert.gram, TOL)
        assert r.verdict is GramVerdict.HOLDS, (S.k, r.reason)
        # T_k = L^T P L is the projection of E_k on xi (up to rounding)
        np.testing.assert_allclose(S.Q, projected_shape(S.P), rtol=1e-6, atol=1e-9)
        # limits are LMIs on P: |tau_i| <= tau_max, |v| <= v_max on E_k
        W = np.linalg.inv(S.P)
        assert np.sqrt(W[6, 6]) <= model.tau_max * (1 + 1e-6)
        assert np.sqrt(W[4, 4]) <= model.v_max * (1 + 1e-6)
    ext = [extent_along_heading(S.Q) for S in chain]
    assert ext[-1] > ext[1] + 0.1  # grows along the heading (measured 0.10 -> 0.40 m)


def test_sampled_successors_land_in_the_previous_set() -> None:
    model, rng = DynamicUnicycle(), np.random.default_rng(0)
    F = model.vform_euler()
    for prev, S in zip(_chain()[:-1], _chain()[1:], strict=True):
        L = np.linalg.cholesky(np.linalg.inv(S.P))
        u = rng.normal(size=(4000, 8))
        u *= (rng.uniform(size=(4000, 1)) ** (1 / 8)) / np.linalg.norm(u, axis=1, keepdims=True)
        w = u @ L.T + np.concatenate([S.centre, np.zeros(2)])
        e = F(w) - prev.centre
        assert np.einsum("ni,ij,nj->n", e, prev.Q, e).max() <= 1.0


def test_every_set_is_proved_exactly() -> None:
    for S in _chain()[1:]:  # ~10 ms each with python-flint
        (cert,) = S.certificates
        target = identity_target(S, DynamicUnicycle(), exact=True)
        r = check_gram_exact(target, cert.basis, cert.gram)
        assert r.verdict is GramVerdict.HOLDS, (S.k, r.reason)


def test_each_target_lies_in_the_previous_set_exactly() -> None:
    """{Psi_{k-1} <= 1} in E_{k-1}'s projection: psi_{k-1} - L^T P_{k-1} L PD, L = [I; K],
    in rationals from the recorded floats (xi in it puts (xi, K xi) in E_{k-1})."""
    chain = _chain()
    for prev, S in zip(chain[1:-1], chain[2:], strict=True):
        assert prev.P is not None and prev.K is not None and S.psi_prev is not None
        P = [[Fraction(float(v)) for v in row] for row in prev.P]
        K = [[Fraction(float(v)) for v in row] for row in prev.K]
        L = [[Fraction(int(i == j)) for j in range(6)] for i in range(6)] + K
        LtPL = [[sum((L[a][i] * P[a][b] * L[b][j] for a in range(8) for b in range(8)),
                     Fraction(0)) for j in range(6)] for i in range(6)]
        A = [[Fraction(float(S.psi_prev[i, j])) - LtPL[i][j] for j in range(6)]
             for i in range(6)]
        assert ldl_psd(A).definiteness is Definiteness.PD, S.k
        A[0][0] -= Fraction(1, 10**3) * (1 + abs(A[0][0]))  # a tampered psi is refused
        assert ldl_psd(A).definiteness is Definiteness.NOT_PSD, S.k


def test_tampered_gram_or_multiplier_fails() -> None:
    model = DynamicUnicycle()
    S = _chain()[3]
    (cert,) = S.certificates
    G = cert.gram.copy()
    G[0, 0] -= 1e-3
    assert check_gram(identity_target(S, model), cert.basis, G, TOL).verdict is \
        GramVerdict.VIOLATED
    bad = dataclasses.replace(S, s=S.s * 1.01)
    assert check_gram(identity_target(bad, model), cert.basis, cert.gram, TOL).verdict is \
        GramVerdict.VIOLATED
    R = S.R.copy()
    R[2, 2] *= 0.5
    bad = dataclasses.replace(S, R=R)
    assert check_gram(identity_target(bad, model), cert.basis, cert.gram, TOL).verdict is \
        GramVerdict.VIOLATED


def test_constant_multiplier_is_refused_in_one_line() -> None:
    with pytest.raises(DesignError) as err:
        one_step_chain(DynamicUnicycle(), terminal_set(), 2, ChainOptions(r_scale=0.0))
    msg = str(err.value)
    assert "\n" not in msg and "set 1" in msg and "infeasible" in msg


def test_recentred_set_certifies_and_a_wrong_centre_fails() -> None:
    """OCSP's new equilibrium: E centred 0.3 m behind T_5's centre, its identity with Psi
    centred on T_5's; the same numbers read as one centre do not prove it."""
    from oatrace.controllers.sos.design import design_step

    model, prev = DynamicUnicycle(), _chain()[5]
    c = prev.centre.copy()
    c[0] -= 0.3
    S = design_step(model, prev, ChainOptions(), 6, centre=c)
    assert S.prev_centre is not None and np.array_equal(S.prev_centre, prev.centre)
    (cert,) = S.certificates
    assert check_gram(identity_target(S, model), cert.basis, cert.gram, TOL).verdict is \
        GramVerdict.HOLDS
    bad = dataclasses.replace(S, prev_centre=None)
    assert check_gram(identity_target(bad, model), cert.basis, cert.gram, TOL).verdict is \
        GramVerdict.VIOLATED
