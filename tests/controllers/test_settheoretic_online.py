"""Online program of the set-theoretic controller: fast exact solver vs Clarabel / cvxpy LMI."""

from __future__ import annotations

import numpy as np
import pytest

from oatrace.controllers.settheoretic import SetTheoreticConfig, qp_fast
from oatrace.core import ConfigError, SolveStatus


def _random_set(rng: np.random.Generator, n: int = 4, m: int = 2, thin: float = 1.0):
    """A random extended ellipsoid W over (x, v) with W_uu,ii <= 0.25 (inputs in [-0.5, 0.5])."""
    X = rng.normal(size=(n + m, n + m))
    X[n:] *= np.sqrt(thin)
    W = X @ X.T + 0.01 * thin * np.eye(n + m)
    d = np.sqrt(np.diag(W))
    scale = np.ones(n + m)
    scale[n:] = np.minimum(1.0, 0.5 / d[n:]) * rng.uniform(0.6, 1.6)  # some exceed the box
    W = W * np.outer(scale, scale)
    return W


def _state_in(rng, W, center, n, level):
    L = np.linalg.cholesky(W[:n, :n])
    s = rng.normal(size=n)
    s *= np.sqrt(level) / np.linalg.norm(s)
    return center + L @ s


def _cases(count: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    n, m = 4, 2
    out = []
    for i in range(count):
        W = _random_set(rng, thin=rng.choice([1.0, 0.2, 0.02]))
        c = rng.normal(size=n)
        u_eq = np.zeros(m)
        level = rng.choice([rng.uniform(0, 1), 1.0 - 1e-6, rng.uniform(0.9, 1.0)])
        z = _state_in(rng, W, c, n, level)
        alpha, beta = 1.0, [0.01, 0.5, 5.0, 50.0][i % 4]
        if i % 2:  # a box around the selector, often excluding 0: the box becomes active
            sel = u_eq + W[n:, :n] @ np.linalg.solve(W[:n, :n], z - c)
            lo = sel - rng.uniform(0.01, 0.3, size=m)
            hi = sel + rng.uniform(0.01, 0.3, size=m)
        else:
            lo, hi = -0.5 * np.ones(m), 0.5 * np.ones(m)
            if np.any(np.abs(W[n:, :n] @ np.linalg.solve(W[:n, :n], z - c)) > 0.5):
                continue
        out.append((W, c, u_eq, z, alpha, beta, lo, hi))
    return out


def _fast(W, c, u_eq, z, alpha, beta, lo, hi):
    s = qp_fast.FastSet(c, u_eq, W, alpha, beta, np.eye(2), lo, hi)
    u, obj, st, _ = qp_fast.solve(s, z.tolist())
    return np.array(u), obj, st


def _q(W, c, u_eq, z, u):
    d = np.concatenate([z - c, u - u_eq])
    return float(d @ np.linalg.solve(W, d))


def test_fast_solution_is_feasible_and_selector_is_feasible():
    for W, c, u_eq, z, a, b, lo, hi in _cases(300):
        u, obj, st = _fast(W, c, u_eq, z, a, b, lo, hi)
        assert st is SolveStatus.OPTIMAL
        assert np.all(u >= lo - 1e-12) and np.all(u <= hi + 1e-12)
        assert abs(obj - (a * _q(W, c, u_eq, z, u) + b * u @ u)) <= 1e-9 * max(1.0, abs(obj))
        assert _q(W, c, u_eq, z, u) <= 1.0 + 1e-9
        n = 4
        sel = u_eq + W[n:, :n] @ np.linalg.solve(W[:n, :n], z - c)
        lvl = float((z - c) @ np.linalg.solve(W[:n, :n], z - c))
        assert abs(_q(W, c, u_eq, z, sel) - lvl) <= 1e-9 * max(1.0, lvl)
        f_sel = a * lvl + b * sel @ sel
        assert obj <= f_sel + 1e-12


def test_fast_matches_clarabel_direct():
    pytest.importorskip("clarabel")
    from oatrace.controllers.settheoretic import cvx

    active = {"ellipse": 0, "box": 0}
    worst = 0.0
    for W, c, u_eq, z, a, b, lo, hi in _cases(300):
        u, obj, _ = _fast(W, c, u_eq, z, a, b, lo, hi)
        data = cvx.online_data(c, u_eq, W)
        u_ref, obj_ref, stats = cvx.solve_online_clarabel(data, z, a, b, np.eye(2), lo, hi)
        assert stats.status in (SolveStatus.OPTIMAL, SolveStatus.INACCURATE)
        worst = max(worst, float(np.max(np.abs(u - u_ref))))
        assert obj <= obj_ref + 1e-9 * max(1.0, abs(obj_ref))
        active["ellipse"] += _q(W, c, u_eq, z, u) > 1 - 1e-7
        active["box"] += bool(np.any(np.minimum(np.abs(u - lo), np.abs(u - hi)) < 1e-9))
    assert worst < 1e-6, worst  # Clarabel itself is ~1e-7 accurate on these random instances
    assert active["ellipse"] > 20 and active["box"] > 5, active


def test_fast_matches_cvxpy_lmi():
    pytest.importorskip("cvxpy")
    from oatrace.controllers.settheoretic import cvx

    lmis = {}
    worst = 0.0
    for W, c, u_eq, z, a, b, lo, hi in _cases(240, seed=1):
        if not np.all(lo == -0.5):
            continue  # the LMI problem is compiled once for the model's box
        lmi = lmis.get(b) or lmis.setdefault(b, cvx.LmiOnline(4, 2, a, b, np.eye(2), lo, hi))
        u, _, _ = _fast(W, c, u_eq, z, a, b, lo, hi)
        u_ref, gz, gu, stats = lmi.solve(cvx.online_data(c, u_eq, W), z)
        assert stats.status in (SolveStatus.OPTIMAL, SolveStatus.INACCURATE)
        assert gz <= 1 + 1e-7
        worst = max(worst, float(np.max(np.abs(u - u_ref))))
    assert worst < 1e-5, worst


def test_infeasible_state_is_reported():
    W, c, u_eq, z, a, b, lo, hi = _cases(1)[0]
    z_out = c + 3.0 * (z - c) / np.sqrt(_q(W, c, u_eq, z, np.zeros(2)) + 1e-9) + 10.0
    _, _, st = _fast(W, c, u_eq, z_out, a, b, lo, hi)
    assert st is SolveStatus.INFEASIBLE


@pytest.mark.parametrize(
    "kw",
    [{"lam": 1.0}, {"shrink": 0.0}, {"alpha": 0.0}, {"beta": -1.0}, {"solver": "scs"},
     {"R_u": np.array([[1.0, 2.0], [2.0, 1.0]])}, {"max_sets": 1}, {"terminal_lam": 0.0}],
)  # fmt: skip
def test_config_rejects_bad_values(kw):
    with pytest.raises(ConfigError):
        SetTheoreticConfig(**kw)
