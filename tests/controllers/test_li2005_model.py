"""The mobile manipulator model of seed 003: kinematics (1)-(5), constraint (3)-(4), the
reduction (10) and Remark 1, cross-checked against Pinocchio's own algorithms."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from oatrace.controllers.li2005.model import (
    A_matrix,
    MobileManipulator,
    S_bar,
    S_bar_dot,
    S_matrix,
)


@pytest.fixture(scope="module")
def robot() -> MobileManipulator:
    return MobileManipulator()


def _state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    zeta = rng.uniform(-1.0, 1.0, 11)
    zeta[4] = rng.uniform(-np.pi, np.pi)
    return zeta, rng.uniform(-1.0, 1.0, 6)


def test_constraint_annihilates_S_and_reproduces_equations_1_and_2(robot):
    g = robot.geometry
    rng = np.random.default_rng(1)
    for _ in range(20):
        zeta, qd = _state(rng)
        xi = zeta[:7]
        S, A = S_matrix(xi, g), A_matrix(xi, g)
        assert np.abs(A.T @ S).max() < 1e-14
        assert np.linalg.matrix_rank(A) == 5
        xd = S @ qd[:2]
        phi, beta = xi[2], xi[4]
        # (1): platform velocity from the wheel rates
        v = g.r_f * (qd[0] + qd[1]) / 2
        np.testing.assert_allclose(xd[:3], [v * np.cos(phi), v * np.sin(phi),
                                            -g.r_f / g.d_m * (qd[0] - qd[1])], atol=1e-14)
        # (2): castor spin and bar rate
        crm, srm = np.cos(beta + phi), np.sin(beta + phi)
        np.testing.assert_allclose(
            xd[3], (crm * xd[0] + srm * xd[1] - g.l_r * np.sin(beta) * xd[2]) / g.r_r, atol=1e-13)
        np.testing.assert_allclose(
            xd[4], (srm * xd[0] - crm * xd[1] - (g.d_r - g.l_r * np.cos(beta)) * xd[2]) / g.d_r,
            atol=1e-13)


def test_castor_contact_point_rolls_without_slipping(robot):
    """Independent of (2): the castor wheel centre, moved along S q', has no lateral
    velocity and a forward velocity r_r phi_r'."""
    g = robot.geometry
    rng = np.random.default_rng(2)
    for _ in range(10):
        zeta, qd = _state(rng)
        h = 1e-6

        def centre(z):
            phi, beta = z[2], z[4]
            pivot = z[:2] + np.array([np.cos(phi), np.sin(phi)]) * -g.l_r
            return pivot + g.d_r * np.array([np.cos(phi + beta), np.sin(phi + beta)])

        zd = S_bar(zeta, g) @ qd
        vel = (centre(zeta + h * zd) - centre(zeta - h * zd)) / (2 * h)
        head = zeta[2] + zeta[4]
        u, n = np.array([np.cos(head), np.sin(head)]), np.array([-np.sin(head), np.cos(head)])
        assert abs(n @ vel) < 1e-7
        np.testing.assert_allclose(u @ vel, g.r_r * zd[3], atol=1e-7)


def test_S_bar_dot_is_the_time_derivative(robot):
    g = robot.geometry
    zeta, qd = _state(np.random.default_rng(3))
    h = 1e-6
    zd = S_bar(zeta, g) @ qd
    fd = (S_bar(zeta + h * zd, g) - S_bar(zeta - h * zd, g)) / (2 * h)
    np.testing.assert_allclose(S_bar_dot(zeta, qd, g), fd, atol=1e-8)


def test_reduced_mass_is_positive_definite_and_symmetric(robot):
    rng = np.random.default_rng(4)
    for _ in range(10):
        zeta, qd = _state(rng)
        Mq, _, _ = robot.reduced(zeta, qd)
        np.testing.assert_allclose(Mq, Mq.T, atol=1e-12)
        assert np.linalg.eigvalsh(Mq).min() > 1e-3


def test_remark1_skew_symmetry_along_a_trajectory(robot):
    """r^T (dM_q/dt - 2 V_q) r = 0, dM_q/dt by central differences along the motion."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        zeta, qd = _state(rng)
        h = 1e-6
        zd = S_bar(zeta, robot.geometry) @ qd
        Mp, _, _ = robot.reduced(zeta + h * zd, qd)
        Mm, _, _ = robot.reduced(zeta - h * zd, qd)
        _, Vq, _ = robot.reduced(zeta, qd)
        N = (Mp - Mm) / (2 * h) - 2 * Vq
        for _ in range(5):
            r = rng.standard_normal(6)
            assert abs(r @ N @ r) < 1e-6 * (1 + np.abs(N).max()) * (r @ r)
        assert np.abs(N).max() > 1e-3  # not trivially zero: N is skew, not null


def test_reduced_dynamics_agree_with_rnea_and_aba(robot):
    """M_q q'' + V_q q' + G_q (CRBA, Coriolis matrix, gravity) equals S_bar^T rnea(zeta,
    zeta', S_bar q'' + S_bar' q'); in zeta, ABA inverts M zeta'' + C zeta' + G."""
    import pinocchio as pin

    rng = np.random.default_rng(6)
    g = robot.geometry
    for _ in range(5):
        zeta, qd = _state(rng)
        qdd = rng.standard_normal(6)
        Mq, Vq, Gq = robot.reduced(zeta, qd)
        Sb = S_bar(zeta, g)
        zdd = Sb @ qdd + S_bar_dot(zeta, qd, g) @ qd
        np.testing.assert_allclose(Mq @ qdd + Vq @ qd + Gq,
                                   Sb.T @ robot.rnea(zeta, Sb @ qd, zdd), atol=1e-9)
        zd = rng.standard_normal(11)
        tau = rng.standard_normal(11)
        a = pin.aba(robot._model, robot._data, robot._pin_q(zeta), robot._to_pin(zd),
                    robot._to_pin(tau))
        a_zeta = np.empty(11)
        a_zeta[robot._perm()] = a
        M, C, G = robot.mass(zeta), robot.coriolis(zeta, zd), robot.gravity_vector(zeta)
        np.testing.assert_allclose(a_zeta, np.linalg.solve(M, tau - C @ zd - G), atol=1e-8)


def test_energy_balance_of_the_constrained_motion(robot):
    """Constraint forces do no work: the change of kinetic + potential energy over a
    simulated interval equals the work of tau (trapezoid over fine steps)."""
    g = robot.geometry
    zeta = np.zeros(11)
    zeta[4], zeta[7:] = np.pi, [0.2, 0.6, -1.2, 0.3]
    z = np.concatenate([zeta, [1.0, 2.0, 0.3, -0.2, 0.1, 0.4]])
    tau = np.array([0.5, -0.3, 2.0, 40.0, 15.0, 2.0])
    dt, steps = 1e-3, 300

    def energy(z):
        ke, pe = robot.energy(z[:11], S_bar(z[:11], g) @ z[11:])
        return ke + pe

    e0, work = energy(z), 0.0
    for _ in range(steps):
        z1 = robot.step(z, tau, dt, 1)
        work += tau @ (z1[11:] + z[11:]) / 2 * dt
        z = z1
    assert abs(energy(z) - e0 - work) < 1e-4 * max(1.0, abs(work))
    assert abs(work) > 0.1
    # and the platform stays on its constraint manifold
    A = A_matrix(z[:7], g)
    assert np.abs(A.T @ (S_bar(z[:11], g) @ z[11:])[:7]).max() < 1e-12


def test_jacobian_is_the_derivative_of_the_end_effector(robot):
    g = robot.geometry
    zeta, _ = _state(np.random.default_rng(7))
    J = robot.jacobian(zeta)
    h = 1e-6
    Sb = S_bar(zeta, g)
    fd = np.column_stack([(robot.end_effector(zeta + h * Sb[:, k])
                           - robot.end_effector(zeta - h * Sb[:, k])) / (2 * h) for k in range(6)])
    np.testing.assert_allclose(J, fd, atol=1e-7)
