"""The cvxpy builders (sets.lmi) state the same conditions as the numeric re-checks."""

import numpy as np
import pytest

from oatrace.models import double_integrator
from oatrace.sets.conditions import displacement_lmi, lambda_min, one_step_lmi, rpi_lmi

cp = pytest.importorskip("cvxpy")
lmi = pytest.importorskip("oatrace.sets.lmi")

MODEL = double_integrator(dt=0.5, a_max=0.5, v_max=0.4, w_bound=0.005)
A, B, G = MODEL.A, MODEL.B, MODEL.w_bound * MODEL.G_w


def _spd(rng, k):
    X = rng.normal(size=(k, k))
    return X @ X.T + k * np.eye(k)


def test_rpi_and_one_step_match_the_numeric_matrices():
    rng = np.random.default_rng(3)
    Qv, K, lam = _spd(rng, 4), rng.normal(size=(2, 4)), 0.9
    Q, Y = cp.Variable((4, 4), symmetric=True), cp.Variable((2, 4))
    Q.value, Y.value = Qv, K @ Qv
    c = lmi.rpi(Q, Y, A, B, G, lam, 1 - lam, margin=0.1)
    X = rpi_lmi(Qv, K, lam, A, B, G)
    assert np.allclose(c.expr.value, 0.5 * (X + X.T) - 0.1 * np.eye(X.shape[0]))

    Wv, Q_prev = _spd(rng, 6), _spd(rng, 4)
    M = np.hstack([A, B])
    W = cp.Variable((6, 6), symmetric=True)
    W.value = Wv
    lam_p = cp.Parameter(nonneg=True, value=lam)
    c = lmi.one_step(W, M, G, Q_prev, lam_p, 1 - lam, margin=0.0)
    X = one_step_lmi(Wv, lam, M, G, Q_prev)
    assert np.allclose(c.expr.value, 0.5 * (X + X.T))


def test_gain_forms_agree_with_the_extended_ellipsoid():
    """Input and displacement bounds on (Q, Y = K Q) hold iff they hold on
    W = [[Q, Q K^T], [K Q, K Q K^T]] (Schur complements)."""
    rng = np.random.default_rng(5)
    Qv, K = _spd(rng, 4), rng.normal(size=(2, 4))
    Wv = np.block([[Qv, Qv @ K.T], [K @ Qv, K @ Qv @ K.T]])
    Q, Y, W = cp.Variable((4, 4), symmetric=True), cp.Variable((2, 4)), cp.Variable((6, 6))
    Q.value, Y.value, W.value = Qv, K @ Qv, Wv
    E = np.hstack([A - np.eye(4), B])[:2]  # position rows of z+ - z = [A - I, B] d
    worst = np.sqrt(np.linalg.eigvalsh(E @ Wv @ E.T)[-1])  # max ||E d|| on E(0, W)
    for eps in (0.9 * worst, 1.1 * worst):
        gain = lambda_min(lmi.gain_displacement(Q, Y, E, eps).expr.value)
        ext = lambda_min(lmi.extended_displacement(W, E, eps).expr.value)
        assert ext == pytest.approx(lambda_min(displacement_lmi(Wv, E, eps)))
        assert (gain >= 0) == (ext >= 0) == (eps > worst)
    u_room = np.sqrt(np.diag(K @ Qv @ K.T))  # max |K_i x| on E(0, Q)
    for scale in (0.9, 1.1):
        u_sq = (scale * u_room) ** 2
        gain_ok = [lambda_min(c.expr.value) >= 0 for c in lmi.gain_input_bounds(Q, Y, u_sq)]
        ext_ok = [bool(c.value()) for c in lmi.extended_input_bounds(W, 4, u_sq)]
        assert gain_ok == ext_ok == [scale > 1] * 2


def test_halfspace_rows_and_nesting():
    rng = np.random.default_rng(7)
    Qv = _spd(rng, 4)
    Q = cp.Variable((4, 4), symmetric=True)
    Q.value = Qv
    h = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    support = np.sqrt(np.einsum("ij,jk,ik->i", h, Qv, h))  # max h^T x on E(0, Q)
    r_sq = np.array([1.1, 0.9]) ** 2 * support**2
    assert [bool(c.value()) for c in lmi.in_halfspaces(Q, h, r_sq)] == [True, False]
    S = [cp.Parameter((4, 4), symmetric=True, value=np.outer(hi, hi)) for hi in h]
    r2 = [cp.Parameter(nonneg=True, value=v) for v in r_sq]
    assert [bool(c.value()) for c in lmi.in_halfspaces_dpp(Q, S, r2)] == [True, False]
    assert lambda_min(lmi.nested(0.5 * Qv, Q).expr.value) > 0
    assert lambda_min(lmi.shape_inside(Q, 0.5 * Qv).expr.value) < 0
