"""Pan-camera robot: exact one-step prediction vs fine integration, equivalent control (3)."""

from __future__ import annotations

import numpy as np
import pytest

from oatrace.models import (
    arc_distance,
    arc_step,
    equivalent_control,
    integrate,
    pan_camera_robot,
    predict_features,
)
from oatrace.testing import check_model

LANDMARK = np.array([[8.5, -0.25, 0.25], [8.5, 0.25, 0.25], [8.5, 0.25, 0.75], [8.5, -0.25, 0.75]])


@pytest.fixture(scope="module")
def robot():
    return pan_camera_robot(dt=0.5, delta_rp=0.1, focal=1.0, camera_height=0.5,
                            landmark=LANDMARK, v_max=0.4, omega_r_max=0.1, omega_p_max=0.1)


def _cases(n: int = 12):
    rng = np.random.default_rng(1)
    out = [(np.zeros(4), np.array([0.4, 0.0, 0.0])), (np.array([1, 2, 0.3, -0.2]),
                                                      np.array([0.0, 0.1, -0.1]))]
    for _ in range(n):
        z = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-0.4, 0.4, 2)]
        u = np.r_[rng.uniform(0, 4), rng.uniform(-1, 1, 2)]
        out.append((z, u))
    return out


def test_conformance(robot):
    check_model(robot)


@pytest.mark.parametrize(("z", "u"), _cases())
def test_exact_step_matches_fine_integration(robot, z, u):
    np.testing.assert_allclose(robot.step(z, u), integrate(z, u, robot.dt, 2000), atol=1e-11)


@pytest.mark.parametrize(("z", "u"), _cases())
def test_feature_prediction_2_matches_projection_of_integrated_pose(robot, z, u):
    S, depth = robot.features(z)
    S1, d1, tp1 = predict_features(S, depth, z[3], u, robot.dt, robot.delta_rp, robot.focal)
    z_ref = integrate(z, u, robot.dt, 2000)
    S_ref, d_ref = robot.features(z_ref)
    np.testing.assert_allclose(S1, S_ref, atol=1e-10)
    np.testing.assert_allclose(d1, d_ref, atol=1e-10)
    assert abs(tp1 - z_ref[3]) < 1e-12


def test_small_omega_is_the_segment_limit(robot):
    z = np.array([0.3, -0.2, 0.7, 0.1])
    for w in (0.0, 1e-9, 1e-6, 1e-3):
        u = np.array([0.4, w, 0.05])
        np.testing.assert_allclose(arc_step(z, u, 0.5), integrate(z, u, 0.5, 500), atol=1e-12)


@pytest.mark.parametrize(("z", "u"), _cases())
def test_equivalent_control_round_trip(robot, z, u):
    """Apply Q~(z1 -> camera pose 2): the camera lands on the target pose; Q~ = u itself."""
    target = robot.camera(robot.step(z, u))
    q = equivalent_control(z, target, robot.dt, robot.delta_rp)
    np.testing.assert_allclose(robot.camera(robot.step(z, q)), target, atol=1e-10)
    np.testing.assert_allclose(q, u, atol=1e-9)


def test_equivalent_control_links_arbitrary_poses(robot):
    rng = np.random.default_rng(5)
    for _ in range(20):
        z = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)]
        target = np.r_[z[:2] + rng.uniform(-1.0, 1.5, 2), rng.uniform(-2, 2)]
        q = equivalent_control(z, target, robot.dt, robot.delta_rp)
        np.testing.assert_allclose(robot.camera(robot.step(z, q)), target, atol=1e-9)
        assert abs(q[1] * robot.dt) < np.pi  # the smallest rotation (arctan branch)


@pytest.mark.parametrize(("z", "u"), _cases(8))
def test_arc_distance_is_the_minimum_over_the_path(z, u):
    rng = np.random.default_rng(3)
    ts = np.linspace(0.0, 0.5, 4001)
    path = np.array([arc_step(z, u, t)[:2] for t in ts])
    for _ in range(5):
        p = z[:2] + rng.normal(size=2)
        dense = float(np.min(np.hypot(*(path - p).T)))
        d = arc_distance(p, z, u, 0.5)
        assert d <= dense + 1e-12 and dense - d < 1e-3
