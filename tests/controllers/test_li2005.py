"""Seed 003's planner (6)-(8), (11)-(14), neural-fuzzy systems (15), (18), (22), (23) and
the controller's protocol."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from oatrace.controllers.li2005 import (
    Li2005Config,
    Li2005Controller,
    MobileManipulator,
    NeuralFuzzy,
    SpatialPath,
    candidate_points,
    self_motion,
    task_space,
)
from oatrace.controllers.li2005.planner import null_seed
from oatrace.core import ConfigError
from oatrace.testing import check_controller


@pytest.fixture(scope="module")
def robot() -> MobileManipulator:
    return MobileManipulator()


def _zeta() -> np.ndarray:
    z = np.zeros(11)
    z[2], z[4], z[7:] = 0.98, np.pi, [0.1, 0.6, -1.2, 0.3]
    return z


@pytest.mark.parametrize("weighted", [False, True])
def test_null_space_identities_7(robot, weighted):
    zeta = _zeta()
    J = robot.jacobian(zeta)
    W = robot.reduced(zeta, np.zeros(6))[0] if weighted else np.eye(6)
    E = null_seed(J, W)
    ts = task_space(robot.jacobian(zeta + 0.05), W, E)  # the basis away from its seed
    Jn, Jp = ts.J_null, ts.J_pinv
    np.testing.assert_allclose(ts.J @ Jn, 0, atol=1e-12)
    np.testing.assert_allclose(Jn.T @ W @ Jp, 0, atol=1e-12)
    np.testing.assert_allclose(Jn.T @ W @ Jn, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(Jn @ Jn.T @ W, np.eye(6) - Jp @ ts.J, atol=1e-12)
    np.testing.assert_allclose(ts.J_E @ ts.J_E_inv, np.eye(6), atol=1e-10)
    if not weighted:  # the paper's Moore-Penrose inverse
        np.testing.assert_allclose(Jp, np.linalg.pinv(ts.J), atol=1e-12)


def test_null_basis_is_smooth_along_a_motion(robot):
    """The basis of `task_space` moves by O(step), unlike an SVD basis that may flip."""
    zeta = _zeta()
    E = null_seed(robot.jacobian(zeta), np.eye(6))
    prev = task_space(robot.jacobian(zeta), np.eye(6), E).J_null
    for k in range(1, 30):
        z = zeta.copy()
        z[7:] += 0.01 * k
        cur = task_space(robot.jacobian(z), np.eye(6), E).J_null
        assert np.abs(cur - prev).max() < 0.05
        prev = cur


def test_repulsive_gradient_is_minus_the_derivative_of_the_potential(robot):
    """q_sd' of (13)-(14) against central differences of Phi (12) along S_bar."""
    from oatrace.controllers.li2005.model import S_bar

    zeta = _zeta()
    pts = candidate_points(robot)
    P, _ = robot.point_jacobians(zeta, [(c.joint, c.offset) for c in pts])
    centers = (P[0] + np.array([0.0, 0.0, 0.4]))[None, :]  # a ball 0.2 m above link2's middle
    radii = np.array([0.2])
    sm = self_motion(robot, zeta, pts, centers, radii, d_c=0.5, k_phi=1.0)
    assert sm.critical.sum() >= 1 and sm.potential > 0
    Sb = S_bar(zeta, robot.geometry)
    h = 1e-6
    fd = np.array([
        (self_motion(robot, zeta + h * Sb[:, k], pts, centers, radii, d_c=0.5,
                     k_phi=1.0).potential
         - self_motion(robot, zeta - h * Sb[:, k], pts, centers, radii, d_c=0.5,
                       k_phi=1.0).potential) / (2 * h) for k in range(6)])
    np.testing.assert_allclose(sm.qsd, -fd, rtol=1e-5, atol=1e-7)
    far = self_motion(robot, zeta, pts, centers + 10.0, radii, d_c=0.5, k_phi=1.0)
    assert far.potential == 0 and not far.critical.any() and not far.qsd.any()


def test_nfs_initialisation_18_and_output_15():
    lo, hi = np.array([0.0, -1.0]), np.array([2.0, 1.0])
    nfs = NeuralFuzzy.initial(lo, hi, np.array([-3.0]), np.array([5.0]), n_rules=4)
    np.testing.assert_allclose(nfs.m[0, :, 0], [0.5, 1.0, 1.5, 2.0])
    np.testing.assert_allclose(nfs.m[0, :, 1], [-0.5, 0.0, 0.5, 1.0])
    np.testing.assert_allclose(nfs.sigma[0], [[0.5, 0.5]] * 4)
    np.testing.assert_allclose(nfs.w[0], [-1.0, 1.0, 3.0, 5.0])
    x = np.array([1.2, 0.1])
    mu = np.exp(-(((x - nfs.m[0]) / nfs.sigma[0]) ** 2).sum(axis=1))
    h, p, _ = nfs.evaluate(x)
    np.testing.assert_allclose(h[0], mu @ nfs.w[0] / mu.sum(), rtol=1e-12)
    np.testing.assert_allclose(p[0], mu / mu.sum(), rtol=1e-12)
    # with N_r = 200 widths the raw products underflow; the normalised form does not
    big = NeuralFuzzy.initial(np.zeros(35), np.ones(35), np.zeros(1), np.ones(1), 200)
    hb, pb, _ = big.evaluate(np.random.default_rng(0).random(35))
    assert np.isfinite(hb).all() and abs(pb.sum() - 1) < 1e-12


def test_nfs_adaptation_22_follows_the_gradients_23():
    rng = np.random.default_rng(1)
    nfs = NeuralFuzzy.initial(-np.ones(3), np.ones(3), -np.ones(2), np.ones(2), n_rules=5)
    nfs.sigma = nfs.sigma * 4  # overlapping rules, so every derivative is visible
    nfs.sigma0 = nfs.sigma.copy()
    x, s, dt, g = rng.uniform(-1, 1, 3), np.array([0.3, -0.2]), 1e-3, (0.1, 0.2, 0.3)
    before = NeuralFuzzy(nfs.m.copy(), nfs.sigma.copy(), nfs.w.copy(), nfs.sigma0)
    nfs.adapt(x, s, dt, g, sigma_floor=0.0)
    h = 1e-7
    for name, gamma in (("w", g[2]), ("m", g[0]), ("sigma", g[1])):
        theta = getattr(before, name)
        for idx in [(0, 1) + (() if name == "w" else (2,)), (1, 3) + (() if name == "w" else (0,))]:
            plus, minus = theta.copy(), theta.copy()
            plus[idx] += h
            minus[idx] -= h
            def f(val, name=name, k=idx[0]):
                other = NeuralFuzzy(before.m.copy(), before.sigma.copy(), before.w.copy(),
                                    before.sigma0)
                setattr(other, name, val)
                return other.evaluate(x)[0][k]
            grad = (f(plus) - f(minus)) / (2 * h)
            step = getattr(nfs, name)[idx] - theta[idx]
            np.testing.assert_allclose(step, -dt * gamma * s[idx[0]] * grad, rtol=1e-5,
                                       atol=1e-13)


def test_config_refuses_bad_values():
    with pytest.raises(ConfigError, match="weighting"):
        Li2005Config(weighting="nope")
    with pytest.raises(ConfigError, match="K_P"):
        Li2005Config(K_P=0.0)
    with pytest.raises(ConfigError, match="N_r"):
        Li2005Config(N_r=0)


def _controller(robot, **kw) -> tuple[Li2005Controller, np.ndarray]:
    zeta = _zeta()
    x0 = robot.end_effector(zeta)
    path = SpatialPath(a=x0, b=np.array([1.0, 1.5, 0.0]), c=np.zeros(3), d=np.zeros(3), T=20)
    ctrl = Li2005Controller(robot, Li2005Config(N_r=20, weighting="inertia", **kw), path,
                            np.array([[1.0, 1.0, 0.2]]), np.array([0.2]),
                            np.array([60.0, 60, 150, 150, 80, 30]), 0.005)
    return ctrl, np.concatenate([zeta, np.zeros(6)])


def test_controller_conforms(robot):
    ctrl, z0 = _controller(robot)
    check_controller(ctrl, z0, n_inputs=6, dt=0.005)


@pytest.mark.parametrize("layer", [0.0, 0.2])
def test_robust_term_sgn_and_boundary_layer(robot, layer):
    """tau = J_E^T (h_hat - K r(s) - K_P s - K_I int s) with r = sgn or sat(s / phi)."""
    ctrl, z0 = _controller(robot, boundary_layer=layer)
    ctrl.reset(z0)
    z0 = z0.copy()
    z0[11:] = [0.5, -0.3, 0.1, 0.05, -0.1, 0.2]
    res = ctrl.step(0.0, z0, 0)
    d = res.decision
    s = d["s"]
    r = np.sign(s) if layer == 0 else np.clip(s / layer, -1, 1)
    ts = task_space(robot.jacobian(z0[:11]), ctrl.W, ctrl._run.E)
    tau = ts.J_E.T @ (ctrl.last["h_hat"] - 50.0 * r - 100.0 * s)  # int s = 0 at the first step
    np.testing.assert_allclose(ctrl.last["tau_raw"], tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res.u, np.clip(tau, -ctrl.tau_max, ctrl.tau_max))
