"""Dynamic unicycle (18): the exact plant, the 8-state recast, the 6-state v-form (issue 11).

Measured on the driven run below (240 steps of T = 0.5 s from (20, 5, 2 rad) at rest, speed
up to 0.34 m/s, |theta'| up to 0.43 rad/s, default parameters):

- plant: |x' sin(theta) - y' cos(theta)| <= 5e-16 m/s over the whole run;
- one Euler step of the recast from the plant's own state: s^2 + c^2 - 1 up to 0.046, (17)'s
  residual up to 0.0076 m/s, position 0.039 m, heading 0.018 rad off the exact successor;
- Euler open loop over the run's torques: s^2 + c^2 - 1 = 0.050 / 1.47 / 4.67 / 101.4 after
  10 / 50 / 100 / 240 steps (= prod (1 + T^2 theta'_k^2) - 1 to rounding), positions
  0.097 / 1.23 / 2.83 / 32.7 m off; the v-form's Euler: the same circle drift, 32.8 m;
- the v-form rotation step (degree 3): one step 0.0012 m, circle 4.9e-4; open loop
  s^2 + c^2 - 1 = 1.7e-4 / 0.0067 / 0.012 / 0.035 and positions 0.0025 / 0.042 / 0.063 /
  0.125 m off after 10 / 50 / 100 / 240 steps.
"""

from __future__ import annotations

import numpy as np
import pytest

from oatrace.core import ConfigError
from oatrace.models import (
    DynamicUnicycle,
    PolyMap,
    manifold_residuals,
    nonholonomic_residual,
    plant_to_recast,
    plant_to_vform,
    recast_to_plant,
    recast_to_vform,
    vform_to_plant,
    vform_to_recast,
)
from oatrace.testing import check_model

M = DynamicUnicycle()
T = M.dt
ZERO = np.zeros(2)


def _on_manifold(rng: np.random.Generator, n: int) -> np.ndarray:
    """Plant states with (17) holding: x' = v cos(theta), y' = v sin(theta)."""
    th = rng.uniform(-7, 7, n)
    v = rng.uniform(-0.4, 0.4, n)
    return np.c_[rng.uniform(0, 25, n), rng.uniform(0, 30, n), th, v * np.cos(th),
                 v * np.sin(th), rng.uniform(-1, 1, n)]


def _torques(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(-M.tau_max, M.tau_max, (n, 2))


def _rk4(rhs, z, u, t: float, substeps: int) -> np.ndarray:
    h = t / substeps
    for _ in range(substeps):
        k1 = rhs(z, u)
        k2 = rhs(z + 0.5 * h * k1, u)
        k3 = rhs(z + 0.5 * h * k2, u)
        k4 = rhs(z + h * k3, u)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z


def _drive(n: int = 240, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The plant under a seeded speed/yaw-rate tracking law: states (n+1, 6), torques (n, 2)."""
    rng = np.random.default_rng(seed)
    q = np.array([20.0, 5.0, 2.0, 0.0, 0.0, 0.0])
    Q, U = [q], []
    for k in range(n):
        v_ref = 0.3 + 0.05 * rng.uniform(-1, 1)
        w_ref = 0.4 * np.sin(2 * np.pi * k * T / 30) + 0.05 * rng.uniform(-1, 1)
        v = q[3] * np.cos(q[2]) + q[4] * np.sin(q[2])
        s = 0.5 * (v_ref - v) / (T * M.k_v)
        d = 0.5 * (w_ref - q[5]) / (T * M.k_w)
        u = np.clip([(s + d) / 2, (s - d) / 2], -M.tau_max, M.tau_max)
        q = M.step(q, u, ZERO)
        Q.append(q)
        U.append(u)
    return np.array(Q), np.array(U)


@pytest.fixture(scope="module")
def run() -> tuple[np.ndarray, np.ndarray]:
    return _drive()


def test_conformance():
    check_model(M, n_disturbance=2)
    assert M.u_lower.tolist() == [-0.45, -0.45] and M.u_upper.tolist() == [0.45, 0.45]
    assert M.state_H.shape == (0, 6) and M.state_g.shape == (0,)


@pytest.mark.parametrize("bad", [{"m": 0.0}, {"r": -0.1}, {"dt": float("nan")}, {"I": "1"},
                                 {"radius": -1.0}])
def test_bad_parameters_are_one_config_error(bad):
    with pytest.raises(ConfigError, match="dynamic unicycle"):
        DynamicUnicycle(**bad)


def test_exact_step_matches_fine_rk4_of_the_printed_equations():
    """The closed-form/quadrature step against RK4 of (18) at 4,000 substeps, on and off (17)."""
    rng = np.random.default_rng(1)
    off = np.c_[rng.uniform(0, 5, (4, 2)), rng.uniform(-3, 3, 4), rng.uniform(-0.4, 0.4, (4, 2)),
                rng.uniform(-2, 2, 4)]
    states = np.r_[_on_manifold(rng, 6), off]
    taus = _torques(rng, len(states))
    ref = _rk4(M.rhs, states, taus, T, 4000)
    exact = np.array([M.step(q, tau, ZERO) for q, tau in zip(states, taus, strict=True)])
    np.testing.assert_allclose(exact, ref, atol=1e-11, rtol=0)


def test_disturbance_adds_to_the_torques():
    q = _on_manifold(np.random.default_rng(2), 1)[0]
    u, w = np.array([0.2, -0.1]), np.array([0.05, 0.02])
    np.testing.assert_array_equal(M.step(q, u, w), M.step(q, u + w, ZERO))
    assert not np.allclose(M.step(q, u, w), M.step(q, u, ZERO))


def test_plant_keeps_the_nonholonomic_constraint_along_a_run(run):
    Q, U = run
    assert np.abs(U).max() <= M.tau_max
    assert np.abs(nonholonomic_residual(Q)).max() < 1e-14
    # off (17) the lateral speed is conserved, not reset: (18) has nu' = 0
    q = Q[0].copy()
    q[3:5] += 0.01 * np.array([np.sin(q[2]), -np.cos(q[2])])
    for u in U[:40]:
        q = M.step(q, u, ZERO)
    assert abs(float(nonholonomic_residual(q)) - 0.01) < 1e-14


def test_zero_torque_keeps_speed_and_yaw_rate_on_a_circle():
    q = np.array([1.0, 2.0, 0.3, 0.3 * np.cos(0.3), 0.3 * np.sin(0.3), 0.2])
    centre = q[:2] + (0.3 / 0.2) * np.array([-np.sin(0.3), np.cos(0.3)])
    for _ in range(50):
        q = M.step(q, ZERO, ZERO)
        assert abs(np.hypot(q[3], q[4]) - 0.3) < 1e-14 and q[5] == 0.2
        assert abs(np.hypot(*(q[:2] - centre)) - 1.5) < 1e-12
    rest = np.array([3.0, 4.0, 1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(M.step(rest, ZERO, ZERO), rest)


def test_energy_changes_by_the_work_of_the_torques():
    """0.5 m v^2 + 0.5 I theta'^2 gains m a (distance travelled) + I alpha (angle turned)."""
    rng = np.random.default_rng(3)
    for q, tau in zip(_on_manifold(rng, 8), _torques(rng, 8), strict=True):
        q1 = M.step(q, tau, ZERO)
        a, alpha = M.k_v * tau.sum(), M.k_w * (tau[0] - tau[1])
        v0 = q[3] * np.cos(q[2]) + q[4] * np.sin(q[2])
        e0 = 0.5 * M.m * v0**2 + 0.5 * M.I * q[5] ** 2
        e1 = 0.5 * M.m * (q1[3] ** 2 + q1[4] ** 2) + 0.5 * M.I * q1[5] ** 2
        work = M.m * a * (v0 * T + 0.5 * a * T**2) + M.I * alpha * (q[5] * T + 0.5 * alpha * T**2)
        assert abs(e1 - e0 - work) < 1e-12


def test_recast_field_is_the_trigonometric_field_on_the_manifold():
    rng = np.random.default_rng(4)
    Q, U = _on_manifold(rng, 50), _torques(rng, 50)
    F = M.recast_field()(np.c_[plant_to_recast(Q), U])
    np.testing.assert_allclose(F[:, :6], M.rhs(Q, U), atol=1e-15, rtol=0)
    np.testing.assert_allclose(F[:, 6], np.cos(Q[:, 2]) * Q[:, 5], atol=1e-15)
    np.testing.assert_allclose(F[:, 7], -np.sin(Q[:, 2]) * Q[:, 5], atol=1e-15)


def test_recast_matches_the_plant_step_for_step():
    """Both discretisations, same inputs, state mapped: Euler of the recast = Euler of the
    printed (18) to rounding; the recast field integrated finely = the exact plant step."""
    rng = np.random.default_rng(5)
    Q, U = _on_manifold(rng, 20), _torques(rng, 20)
    Z1 = M.recast_euler()(np.c_[plant_to_recast(Q), U])
    np.testing.assert_allclose(recast_to_plant(Z1), M.euler_trig(Q, U), atol=1e-14, rtol=0)
    field = M.recast_field()
    Z1 = _rk4(lambda z, u: field(np.c_[z, u]), plant_to_recast(Q), U, T, 500)
    exact = np.array([M.step(q, u, ZERO) for q, u in zip(Q, U, strict=True)])
    np.testing.assert_allclose(Z1, plant_to_recast(exact), atol=1e-11, rtol=0)


def test_one_euler_step_leaves_the_manifold_as_derived():
    """s^2 + c^2 gains a factor (1 + T^2 theta'^2); (17) gains T^2 a theta' (z on (17))."""
    rng = np.random.default_rng(6)
    Q, U = _on_manifold(rng, 50), _torques(rng, 50)
    circle, nonhol = manifold_residuals(M.recast_euler()(np.c_[plant_to_recast(Q), U]))
    a = M.k_v * U.sum(axis=1)
    np.testing.assert_allclose(circle, T**2 * Q[:, 5] ** 2, atol=1e-14, rtol=0)
    np.testing.assert_allclose(nonhol, T**2 * a * Q[:, 5], atol=1e-14, rtol=0)
    assert np.abs(circle).max() > 0.05  # the drift is real, not rounding


def test_euler_drift_over_the_run(run):
    """240 Euler steps open loop with the run's torques: the circle residual follows
    prod (1 + T^2 theta'_k^2) - 1 (theta' is the same in Euler and exact: theta'+ = theta' +
    T alpha in both) and grows past 100; positions end tens of metres off."""
    Q, U = run
    F8, F6 = M.recast_euler(), M.vform_euler()
    z, xi = plant_to_recast(Q[0]), plant_to_vform(Q[0])
    predicted = np.cumprod(1 + T**2 * Q[:-1, 5] ** 2) - 1
    for k, u in enumerate(U):
        z, xi = F8(np.r_[z, u]), F6(np.r_[xi, u])
        assert z[5] == pytest.approx(Q[k + 1, 5], abs=1e-13)
        circle, _ = manifold_residuals(z)
        assert float(circle) == pytest.approx(predicted[k], rel=1e-9, abs=1e-14)
        assert xi[2] ** 2 + xi[3] ** 2 - 1 == pytest.approx(predicted[k], rel=1e-9, abs=1e-14)
    assert predicted[-1] > 100
    assert np.hypot(*(z[:2] - Q[-1, :2])) > 10 and np.hypot(*(xi[:2] - Q[-1, :2])) > 10


def test_vform_field_is_the_recast_field_in_vform_coordinates():
    """d/dt of (x, y, s, c, v = x' c + y' s, theta') along the recast field, on the manifold."""
    rng = np.random.default_rng(7)
    Q, U = _on_manifold(rng, 50), _torques(rng, 50)
    Z = plant_to_recast(Q)
    F = M.recast_field()(np.c_[Z, U])
    vdot = F[:, 3] * Z[:, 7] + Z[:, 3] * F[:, 7] + F[:, 4] * Z[:, 6] + Z[:, 4] * F[:, 6]
    chain = np.c_[F[:, 0], F[:, 1], F[:, 6], F[:, 7], vdot, F[:, 5]]
    np.testing.assert_allclose(M.vform_field()(np.c_[recast_to_vform(Z), U]), chain,
                               atol=1e-14, rtol=0)


def test_state_maps_are_exact_on_the_manifold():
    rng = np.random.default_rng(8)
    Q = _on_manifold(rng, 100)
    np.testing.assert_allclose(vform_to_plant(plant_to_vform(Q), Q[:, 2]), Q, atol=1e-14, rtol=0)
    np.testing.assert_allclose(recast_to_plant(plant_to_recast(Q)), Q, atol=0)
    Z = plant_to_recast(Q)
    np.testing.assert_allclose(vform_to_recast(recast_to_vform(Z), Q[:, 2]), Z, atol=1e-14)
    # the branch: without a reference theta comes back in (-pi, pi]
    back = vform_to_plant(plant_to_vform(Q))[:, 2]
    np.testing.assert_allclose(np.sin(back), np.sin(Q[:, 2]), atol=1e-14)
    assert np.all(np.abs(back) <= np.pi)
    # off (17) the v-form drops the lateral speed: the map is exact only on the manifold
    q = Q[0].copy()
    q[3:5] += 0.05 * np.array([np.sin(q[2]), -np.cos(q[2])])
    lost = vform_to_plant(plant_to_vform(q), q[2]) - q
    assert abs(np.hypot(lost[3], lost[4]) - 0.05) < 1e-14 and np.abs(lost[[0, 1, 2, 5]]).max() == 0


def test_the_nonholonomic_equality_is_17_not_the_printed_63(run):
    Q, _ = run
    Z = plant_to_recast(Q)
    h = M.equalities()(Z)
    assert M.equalities().outputs == ("circle", "nonholonomic")
    assert np.abs(h).max() < 1e-14
    printed_63 = Z[:, 3] * Z[:, 7] - Z[:, 4] * Z[:, 6]  # z4 z8 - z5 z7 = v cos(2 theta)
    assert np.abs(printed_63).max() > 0.1
    assert np.abs(M.equalities("vform")(plant_to_vform(Q))).max() < 1e-14


def test_polynomial_constraints_evaluate_as_the_original_ones():
    rng = np.random.default_rng(9)
    n = 400
    Q = np.c_[rng.uniform(0, 5, (n, 3)), rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-1, 1, n)]
    U = rng.uniform(-0.6, 0.6, (n, 2))
    g = M.constraints()(np.c_[plant_to_recast(Q), U])
    assert M.constraints().outputs == ("tau1_upper", "tau1_lower", "tau2_upper", "tau2_lower",
                                       "speed")
    np.testing.assert_allclose(g[:, 4], 0.16 - Q[:, 3] ** 2 - Q[:, 4] ** 2, atol=1e-15)
    np.testing.assert_array_equal(np.all(g >= 0, axis=1),
                                  (np.abs(U) <= 0.45).all(axis=1)
                                  & (np.hypot(Q[:, 3], Q[:, 4]) <= 0.4))
    P = _on_manifold(rng, n)
    gv = M.constraints("vform")(np.c_[plant_to_vform(P), U])
    gr = M.constraints()(np.c_[plant_to_recast(P), U])
    np.testing.assert_allclose(gv, gr, atol=1e-15)
    with pytest.raises(ConfigError, match="unknown state form"):
        M.constraints("polar")


def test_polymap_shapes_and_degree():
    f = M.recast_euler()
    assert f.variables[-2:] == ("tau1", "tau2") and len(f.variables) == 10
    assert f.outputs == f.variables[:8] and f.degree == 2
    assert f.exponents.dtype == np.int64
    assert len({tuple(e) for e in f.exponents}) == len(f.exponents)
    assert f(np.zeros((3, 4, 10))).shape == (3, 4, 8)
    assert M.vform_euler().degree == 2 and M.vform_euler().coefficients.shape[0] == 6
    with pytest.raises(ConfigError, match="PolyMap shapes"):
        PolyMap(("a",), np.zeros((2, 1), np.int64), ("o",), np.zeros((1, 3)))


def test_rotation_step_drifts_by_phi4_over_4_and_tracks_the_plant(run):
    """The v-form rotation step: v and theta' exact, s^2 + c^2 multiplied by 1 + phi^4/4 per
    step (phi = the plant's heading increment), positions within millimetres per step and
    0.13 m after 240 steps open loop, where Euler is 0.039 m per step and 32 m off."""
    Q, U = run
    FR, FE = M.vform_rotation(), M.vform_euler()
    assert FR.degree == 3
    X, X1 = plant_to_vform(Q[:-1]), plant_to_vform(Q[1:])
    one, euler = FR(np.c_[X, U]), FE(np.c_[X, U])
    np.testing.assert_allclose(one[:, 4:], X1[:, 4:], atol=1e-15, rtol=0)
    phi = np.diff(Q[:, 2])
    np.testing.assert_allclose(one[:, 2] ** 2 + one[:, 3] ** 2, 1 + phi**4 / 4, atol=1e-14, rtol=0)
    err_r = np.hypot(*(one[:, :2] - X1[:, :2]).T).max()
    err_e = np.hypot(*(euler[:, :2] - X1[:, :2]).T).max()
    assert err_r < 2e-3 and err_e > 0.03
    xi = X[0]
    for u in U:
        xi = FR(np.r_[xi, u])
    assert xi[2] ** 2 + xi[3] ** 2 - 1 == pytest.approx(np.prod(1 + phi**4 / 4) - 1, rel=1e-9)
    assert np.hypot(*(xi[:2] - Q[-1, :2])) < 0.2


def test_rotation_step_matches_its_formula_off_the_run():
    """Random (xi, tau): the PolyMap is the documented formula (no sign or factor slipped)."""
    rng = np.random.default_rng(10)
    X, U = plant_to_vform(_on_manifold(rng, 30)), _torques(rng, 30)
    x, y, s, c, v, w = X.T
    a, alpha = M.k_v * U.sum(axis=1), M.k_w * (U[:, 0] - U[:, 1])
    phi, vbar = T * w + 0.5 * T**2 * alpha, v + 0.5 * T * a
    p = 1 - phi**2 / 2
    ref = np.c_[x + T * vbar * (c - s * phi / 2), y + T * vbar * (s + c * phi / 2),
                p * s + phi * c, p * c - phi * s, v + T * a, w + T * alpha]
    np.testing.assert_allclose(M.vform_rotation()(np.c_[X, U]), ref, atol=1e-14, rtol=0)


def test_model_fills_a_recorded_model_info():
    """The fields a recording needs, through the protobuf codec (no linear state rows)."""
    from oatrace.trace import ModelInfo, decode, encode, schema_name

    info = ModelInfo(robot="r0", name=M.name, state_names=M.state_names,
                     input_names=M.input_names, dt=M.dt, u_lower=M.u_lower, u_upper=M.u_upper,
                     state_H=M.state_H, state_g=M.state_g, position_index=M.position_index,
                     radius=M.radius)
    back = decode(schema_name(info), encode(info).SerializeToString())
    assert isinstance(back, ModelInfo)
    assert back.state_names == ("x", "y", "theta", "xdot", "ydot", "thetadot")
    assert back.dt == 0.5 and back.u_upper.tolist() == [0.45, 0.45]
    assert back.state_H.shape == (0, 6) and back.state_g.shape == (0,)
