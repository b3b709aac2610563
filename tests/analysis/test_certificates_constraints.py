"""Constraint certificates: input bounds, state bounds, obstacle clearance (samples + segments)."""

from __future__ import annotations

import numpy as np
import pytest

from oatrace.analysis.certificates import (
    Verdict,
    input_bounds,
    obstacle_clearance,
    state_bounds,
)
from oatrace.analysis.certificates._common import Polygon
from oatrace.trace import Input, ScenarioChange, State
from tests.analysis import _scene as S


@pytest.fixture(scope="module")
def base():
    return S.run()


def test_baseline_holds(base):
    r = S.rec(base)
    for cert in (input_bounds, state_bounds, obstacle_clearance):
        c = cert(r)
        assert c.verdict is Verdict.HOLDS, c
        assert c.margin > 0
        assert c.evidence is not None and len(c.evidence) > 0


def test_input_beyond_bound_is_caught(base):
    u = np.array([S.A_MAX + 0.05, 0.0])
    r = S.rec(S.replace_at(base, Input, 7, u=u))
    c = input_bounds(r)
    assert c.verdict is Verdict.VIOLATED
    assert c.margin == pytest.approx(-0.05)
    assert "t=3.5 s" in c.where and "ax" in c.where


def test_input_with_loosened_recorded_bounds_still_caught_by_model(base):
    u = np.array([0.0, -(S.A_MAX + 0.1)])
    r = S.rec(S.replace_at(base, Input, 3, u=u, lower=-np.ones(2), upper=np.ones(2)))
    c = input_bounds(r)
    assert c.verdict is Verdict.VIOLATED
    assert "(model)" in c.where


def test_nan_input_is_a_violation(base):
    r = S.rec(S.replace_at(base, Input, 2, u=np.array([np.nan, 0.0])))
    assert input_bounds(r).verdict is Verdict.VIOLATED


def test_speed_and_environment_violations(base):
    st = S.of_type(base, State)[5]
    z = st.z.copy()
    z[2] = S.V_MAX + 0.01
    c = state_bounds(S.rec(S.replace_at(base, State, 5, z=z)))
    assert c.verdict is Verdict.VIOLATED and "vx" in c.where
    assert c.margin == pytest.approx(-0.01, abs=1e-9)
    z = st.z.copy()
    z[1] = S.ENV_HI[1] + 0.3
    c = state_bounds(S.rec(S.replace_at(base, State, 5, z=z)))
    assert c.verdict is Verdict.VIOLATED and "(env - radius)" in c.where
    # inside the box but closer to the wall than the robot radius
    z = st.z.copy()
    z[1] = S.ENV_HI[1] - 0.5 * S.R_ROBOT
    c = state_bounds(S.rec(S.replace_at(base, State, 5, z=z)))
    assert c.verdict is Verdict.VIOLATED
    assert c.margin == pytest.approx(-0.5 * S.R_ROBOT, abs=1e-9)


def test_state_moved_into_obstacle_is_caught(base):
    z = S.of_type(base, State)[10].z.copy()
    z[:2] = [6.0, 4.0]  # inside the box
    c = obstacle_clearance(S.rec(S.replace_at(base, State, 10, z=z)))
    assert c.verdict is Verdict.VIOLATED
    assert c.values["min_sample_clearance_m"] == pytest.approx(-0.4 - S.R_ROBOT)
    assert "box" in c.where


def _two_point_run(p0, p1, *, obstacles=None, changes=()):
    """A recording of just states (no sets): p0 at t=0, p1 at t=0.5."""
    msgs = [S.model_info(), S.world(obstacles)]
    msgs += [ScenarioChange(t_ns=t, scenario=s, previous=p) for t, s, p in changes]
    for i, p in enumerate((p0, p1)):
        msgs.append(State(t_ns=i * 500_000_000, robot="r0", z=np.array([*p, 0.0, 0.0])))
    return S.rec(msgs)


def test_segment_cutting_a_corner_is_caught_while_samples_are_clear():
    # box corner at (5.6, 5.0); samples 0.7 m left / 0.5 m above, the segment cuts the corner
    p0 = (4.9, 4.2)
    p1 = (6.2, 5.5)
    r = _two_point_run(p0, p1)
    c = obstacle_clearance(r)
    assert c.values["min_sample_clearance_m"] > 0.1  # every sample is clear
    assert c.values["min_segment_clearance_m"] < 0
    assert c.verdict is Verdict.VIOLATED
    assert "segment" in c.where and "between samples only" in c.reason


def test_segment_passing_the_corner_holds():
    r = _two_point_run((4.0, 5.5), (5.6, 5.0 + S.R_ROBOT + 0.6))
    c = obstacle_clearance(r)
    assert c.verdict is Verdict.HOLDS


def test_scenario_change_sample_checked_against_both_scenarios():
    obs = (S.box_obstacle("old", (1.0, 2.0, 1.0, 2.0), 0),
           S.box_obstacle("new", (5.0, 6.0, 5.0, 6.0), 1))
    # at t = 0.5 s (second sample) the scenario changes 0 -> 1; the robot is inside "old"
    r = _two_point_run((0.3, 1.5), (1.5, 1.5), obstacles=obs,
                       changes=((0, 0, -1), (500_000_000, 1, 0)))
    c = obstacle_clearance(r)
    assert c.verdict is Verdict.VIOLATED and "old" in c.where
    # inside "new" while scenario 0 is in force (and "new" never applies then): holds
    r = _two_point_run((5.5, 5.5), (5.5, 5.6), obstacles=obs, changes=((0, 0, -1),))
    assert obstacle_clearance(r).verdict is Verdict.HOLDS


@pytest.mark.parametrize(("t_change", "verdict"), [
    (500_000_000, Verdict.HOLDS),  # at the end sample: "new" is in force from there on only
    (250_000_000, Verdict.VIOLATED),  # inside the segment: where the robot is then is unknown
    (0, Verdict.VIOLATED),  # at its start: in force along the whole segment
])
def test_segment_against_an_obstacle_that_appears_with_a_scenario_change(t_change, verdict):
    """The scenario signal is right-continuous: an obstacle that appears at t_c applies to a
    segment [t_i, t_{i+1}) only if t_c < t_{i+1}; both samples here are 1 m clear of it."""
    obs = (S.box_obstacle("old", (1.0, 2.0, 1.0, 2.0), 0),
           S.box_obstacle("new", (5.0, 6.0, 5.0, 6.0), 1))
    changes = ((0, 0, -1), (t_change, 1, 0)) if t_change else ((0, 1, -1),)
    c = obstacle_clearance(_two_point_run((4.0, 5.5), (7.0, 5.5), obstacles=obs,
                                          changes=changes))
    assert c.values["min_sample_clearance_m"] == pytest.approx(1.0 - S.R_ROBOT)
    assert c.verdict is verdict, c
    if verdict is Verdict.VIOLATED:
        assert "new" in c.where and "segment" in c.where


def test_segment_distance_is_exact_against_dense_sampling():
    rng = np.random.default_rng(3)
    poly = Polygon.of(S.box_obstacle("b", (0.0, 1.0, 0.0, 2.0)))
    A = rng.uniform(-2, 3, size=(400, 2))
    B = rng.uniform(-2, 3, size=(400, 2))
    got = poly.segment_signed_distance(A, B)
    s = np.linspace(0, 1, 4001)
    pts = A[:, None, :] + s[None, :, None] * (B - A)[:, None, :]
    dense = poly.signed_distance(pts.reshape(-1, 2)).reshape(400, -1).min(axis=1)
    assert np.all(got <= dense + 1e-12)  # exact minimum is never above a sampled one
    np.testing.assert_allclose(got, dense, atol=2e-3)


def test_point_signed_distance_exact():
    poly = Polygon.of(S.box_obstacle("b", (0.0, 1.0, 0.0, 2.0)))
    P = np.array([[2.0, 3.0], [0.5, 1.0], [-1.0, 1.0], [0.5, 1.9]])
    np.testing.assert_allclose(poly.signed_distance(P), [np.sqrt(2), -0.5, 1.0, -0.1])


def test_no_world_is_inconclusive(base):
    from oatrace.trace import World

    msgs = [m for m in base if not isinstance(m, World)]
    c = obstacle_clearance(S.rec(msgs))
    assert c.verdict is Verdict.INCONCLUSIVE and c.reason
