"""The SOS chain with moving (trim) centres: certified sets, re-checked independently.

The identity each moving set claims is rebuilt here, test-locally, from the set's numbers
(centre, tau_c, P, s, R, Psi_{k-1} and its centre) and the model's own polynomial map
(``vform_euler``), with the re-checker's polynomial arithmetic
(``oatrace.analysis.sos.Polynomial``), never with the design's assembly. The recording
checker's assembly (``oatrace.analysis.certificates.sos_chain.identity_target``) proves a
braking set (tau_c != 0) only when given its tau_c; recorded chains are re-certified in
tests/analysis/test_sos_moving_chain.py."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from functools import cache

import numpy as np
import pytest

from oatrace.analysis.certificates.sos_chain import identity_target as checker_identity
from oatrace.analysis.sos import GramVerdict, Polynomial, check_gram, check_gram_exact
from oatrace.controllers.sos import (
    MovingSet,
    Trim,
    design_trim_step,
    moving_chain,
    path_extents,
    ramp_speeds,
    terminal_set,
    trims,
)
from oatrace.controllers.sos.design import ChainOptions
from oatrace.core import DesignError
from oatrace.models import DynamicUnicycle

TOL = 1e-8
N = 8
RADII = (0.1, 0.25, 0.05, 0.03, 0.05, 0.05)


def _const(c: float | Fraction) -> Polynomial:
    return Polynomial(N, {(0,) * N: c})


def _var(i: int, one: float | Fraction) -> Polynomial:
    e = [0] * N
    e[i] = 1
    return Polynomial(N, {tuple(e): one})


def identity_target(S: MovingSet, model: DynamicUnicycle, exact: bool = False) -> Polynomial:
    """s (1 - Psi(F(w_c + d))) - (1 + d^T R d)(1 - d^T P d), w_c = (centre, tau_c), Psi
    centred on S.prev_centre."""
    num = Fraction if exact else float
    one = num(1)
    pm = model.vform_euler()
    assert S.prev_centre is not None
    wc = np.concatenate([S.centre, S.tau_c])
    shifted = [_var(i, one) + _const(num(float(wc[i]))) for i in range(N)]
    dev = []
    for j in range(6):
        f = _const(num(0))
        for e, c in zip(pm.exponents, pm.coefficients[j], strict=True):
            if c == 0.0:
                continue
            term = _const(num(float(c)))
            for i, k in enumerate(e):
                for _ in range(int(k)):
                    term = term * shifted[i]
            f = f + term
        dev.append(f - _const(num(float(S.prev_centre[j]))))
    assert S.psi_prev is not None and S.P is not None and S.R is not None
    psi = _const(num(0))
    for a in range(6):
        for b in range(6):
            psi = psi + (dev[a] * dev[b]).scale(num(float(S.psi_prev[a, b])))
    d = [_var(i, one) for i in range(N)]
    vq, rq = _const(num(0)), _const(one)
    for i in range(N):
        rq = rq + (d[i] * d[i]).scale(num(float(S.R[i, i])))
        for j in range(N):
            vq = vq + (d[i] * d[j]).scale(num(float(S.P[i, j])))
    return (_const(one) - psi).scale(num(S.s)) - rq * (_const(one) - vq)


def _checker_data(S: MovingSet, model: DynamicUnicycle) -> dict[str, np.ndarray]:
    assert S.P is not None and S.R is not None and S.psi_prev is not None
    assert S.prev_centre is not None
    one = lambda x: np.array([float(x)])  # noqa: E731
    return {"centre": S.centre, "P": S.P, "psi": S.psi_prev, "psi_centre": S.prev_centre,
            "s": one(S.s), "R": S.R, "dt": one(model.dt), "mass": one(model.m),
            "wheel_radius": one(model.r), "inertia": one(model.I), "arm": one(model.R)}


@cache
def _chain() -> tuple[MovingSet, ...]:
    model = DynamicUnicycle()
    path = trims(model, ramp_speeds(6, 0.25, 0.2))
    chain = moving_chain(model, terminal_set(RADII), path)
    return tuple(S for S in chain[1:] if isinstance(S, MovingSet))


def test_trims_map_exactly_onto_each_other() -> None:
    model = DynamicUnicycle()
    F = model.vform_euler()
    for w in (None, np.r_[0.0, np.full(8, 0.1)]):
        path = trims(model, ramp_speeds(8, 0.25, 0.2), w, goal=(3.0, -1.0), heading=0.7)
        for prev, tr in zip(path[:-1], path[1:], strict=True):
            np.testing.assert_allclose(F(np.r_[tr.centre, tr.tau]), prev.centre, atol=1e-15)
    straight = trims(model, ramp_speeds(8, 0.25, 0.2))
    assert [float(t.tau[0]) for t in straight[1:4]] == pytest.approx([-0.1, -0.025, 0.0])
    assert straight[-1].centre[0] == pytest.approx(-(0.2 + 7 * 0.25) * model.dt)


def test_six_set_moving_chain_certifies_and_widens() -> None:
    model = DynamicUnicycle()
    chain = _chain()
    assert [S.k for S in chain] == list(range(1, 7))
    assert np.abs(chain[0].tau_c).max() > 0.05 and np.all(chain[-1].tau_c == 0)
    for S in chain:
        (cert,) = S.certificates
        r = check_gram(identity_target(S, model), cert.basis, cert.gram, TOL)
        assert r.verdict is GramVerdict.HOLDS, (S.k, r.reason)
        # the limits about the trim: |tau_c,i| + max |d_tau_i| <= tau_max, same for v
        W = np.linalg.inv(S.P)
        for i, lim in ((6, model.tau_max), (7, model.tau_max)):
            assert abs(S.tau_c[i - 6]) + math.sqrt(W[i, i]) <= lim * (1 + 1e-6)
        assert abs(S.centre[4]) + math.sqrt(W[4, 4]) <= model.v_max * (1 + 1e-6)
    widths = [path_extents(S)[1] for S in chain]
    assert min(widths[2:]) >= widths[1] - 1e-3  # no sideways collapse (measured 0.237 -> 0.237)


def test_sampled_successors_land_in_the_previous_set() -> None:
    model, rng = DynamicUnicycle(), np.random.default_rng(0)
    F = model.vform_euler()
    chain = _chain()
    prevs = [terminal_set(RADII), *chain[:-1]]
    for prev, S in zip(prevs, chain, strict=True):
        assert S.P is not None
        L = np.linalg.cholesky(np.linalg.inv(S.P))
        u = rng.normal(size=(4000, 8))
        u *= (rng.uniform(size=(4000, 1)) ** (1 / 8)) / np.linalg.norm(u, axis=1, keepdims=True)
        w = u @ L.T + np.concatenate([S.centre, S.tau_c])
        e = F(w) - prev.centre
        assert np.einsum("ni,ij,nj->n", e, prev.Q, e).max() <= 1.0
        assert np.abs(w[:, 6:]).max() <= model.tau_max * (1 + 1e-6)


def test_checker_assembly_needs_the_trim_input_of_a_braking_set() -> None:
    """The recording checker reads tau_c = 0 when none is given: right for cruise sets,
    wrong for braking; given tau_c, it proves both."""
    model = DynamicUnicycle()
    cruise, braking = _chain()[-1], _chain()[0]
    for S, want in ((cruise, GramVerdict.HOLDS), (braking, GramVerdict.VIOLATED)):
        (cert,) = S.certificates
        target = checker_identity(_checker_data(S, model), exact=False)
        assert check_gram(target, cert.basis, cert.gram, TOL).verdict is want, S.k
        target = checker_identity({**_checker_data(S, model), "tau_c": S.tau_c}, exact=False)
        assert check_gram(target, cert.basis, cert.gram, TOL).verdict is GramVerdict.HOLDS


def test_some_sets_are_proved_exactly() -> None:
    for S in (_chain()[0], _chain()[-1]):  # a braking set and a cruise set
        (cert,) = S.certificates
        target = identity_target(S, DynamicUnicycle(), exact=True)
        r = check_gram_exact(target, cert.basis, cert.gram)
        assert r.verdict is GramVerdict.HOLDS, (S.k, r.reason)


def test_tampered_trim_gram_or_centre_fails() -> None:
    model = DynamicUnicycle()
    S = _chain()[0]
    (cert,) = S.certificates
    G = cert.gram.copy()
    G[0, 0] -= 1e-3
    assert check_gram(identity_target(S, model), cert.basis, G, TOL).verdict is \
        GramVerdict.VIOLATED
    for bad in (dataclasses.replace(S, tau_c=np.zeros(2)),
                dataclasses.replace(S, prev_centre=S.centre),
                dataclasses.replace(S, centre=S.centre + np.r_[0, 0, 0, 0, 0.01, 0])):
        assert check_gram(identity_target(bad, model), cert.basis, cert.gram, TOL).verdict \
            is GramVerdict.VIOLATED


def test_trim_beyond_the_limits_is_refused_in_one_line() -> None:
    model = DynamicUnicycle()
    with pytest.raises(DesignError) as err:  # a yaw rate of 3 rad/s stopped in one step
        trims(model, np.array([0.0, 0.2]), np.array([0.0, 3.0]))
    msg = str(err.value)
    assert "\n" not in msg and "set 1" in msg and "beyond" in msg
    with pytest.raises(DesignError) as err:
        trims(model, np.array([0.0, 0.2, 0.4]))
    assert "\n" not in str(err.value) and "set 2" in str(err.value)
    bad = Trim(np.array([-0.1, 0, 0, 1, 0.2, 0]), np.array([-0.46, -0.46]))
    with pytest.raises(DesignError) as err:
        design_trim_step(model, terminal_set(RADII), bad, ChainOptions(), 1)
    msg = str(err.value)
    assert "\n" not in msg and "set 1" in msg and "no room" in msg


def test_turning_and_rest_to_rest_trims_certify() -> None:
    """A left turn (theta' = 0.125 rad/s from set 3, centres off the circle, mapped exactly)
    and a chain ending at rest at its far end (the robot starts from rest: the last set
    holds rest states)."""
    model = DynamicUnicycle()
    v = ramp_speeds(6, 0.25, 0.2, rest_at_start=True)
    assert v.tolist() == pytest.approx([0, 0.2, 0.25, 0.25, 0.25, 0.2, 0])
    w = np.r_[0.0, 0.0, 0.0, np.full(4, 0.125)] * (v > 0)
    chain = moving_chain(model, terminal_set(RADII), trims(model, v, w))
    assert math.hypot(chain[4].centre[2], chain[4].centre[3]) < 1 - 1e-3  # off the circle
    for S in chain[1:]:
        assert isinstance(S, MovingSet)
        (cert,) = S.certificates
        r = check_gram(identity_target(S, model), cert.basis, cert.gram, TOL)
        assert r.verdict is GramVerdict.HOLDS, (S.k, r.reason)
    last = chain[-1]
    rest = np.r_[last.centre[:2], last.centre[2:4] / np.hypot(*last.centre[2:4]), 0, 0]
    e = rest - last.centre
    assert last.centre[4] == 0 and float(e @ last.Q @ e) < 1  # the start's rest state is held
