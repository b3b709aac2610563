"""The SOS moving chain along a guide (oatrace.controllers.sos.guide): trims, a short certified
guide chain re-checked with the recording checker's own assembly, and its closed loop on the
plant (the exact flow of (18))."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from oatrace.analysis.certificates.sos_chain import identity_target
from oatrace.analysis.sos import check_gram
from oatrace.controllers.sos import ChainOptions
from oatrace.controllers.sos.guide import (
    guide_chain,
    guide_loop,
    guide_profile,
    guide_trims,
    on_circle_levels,
    step_map_eval,
    turned_terminal,
)
from oatrace.controllers.sos.moving import MovingSet, trim_polys
from oatrace.core import DesignError
from oatrace.models import DynamicUnicycle

MODEL = DynamicUnicycle()
# a SHORT guide: two legs of 1.5 m with a left corner of 90 deg, radius 1 m
SHORT = np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 1.5]])
V0, DV, RADIUS = 0.25, 0.1, 1.0
RADII = (0.1, 0.25, 0.1, 0.1, 0.1, 0.1)
FRANZE = np.array([[20.0, 5.0], [18.0, 19.0], [5.0, 22.0]])


@cache
def _chain() -> tuple[list, list[tuple[int, int]]]:  # type: ignore[type-arg]
    path = guide_trims(MODEL, SHORT, V0, DV, RADIUS)
    calls: list[tuple[int, int]] = []
    chain = guide_chain(MODEL, turned_terminal(RADII, path[0].centre), SHORT, V0, DV, RADIUS,
                        ChainOptions(w_extent=0.0), progress=lambda k, n: calls.append((k, n)))
    return chain, calls


def _value(polys: list, w: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
    return np.array([float(p(np.zeros((1, 8)))[0]) for p in polys])


@pytest.mark.parametrize("waypoints", [SHORT, FRANZE], ids=["short", "franze2015"])
def test_rotation_trims_chain_exactly_and_stay_on_the_circle(waypoints: np.ndarray) -> None:
    path = guide_trims(MODEL, waypoints, V0, 0.05, 2.0 if waypoints is FRANZE else RADIUS)
    turning = 0
    for k in range(1, len(path)):
        w = np.concatenate([path[k].centre, path[k].tau])
        got = _value(trim_polys(MODEL, path[k], "trim_rotation"), w)
        assert got == pytest.approx(path[k - 1].centre, abs=1e-12)  # F_k(w_c(k)) = xi_c(k-1)
        assert step_map_eval(MODEL, MovingSet(k=k, centre=path[k].centre, Q=np.eye(6),
                                              tau_c=path[k].tau, step_map="trim_rotation"),
                             path[k].centre, path[k].tau) == pytest.approx(
            path[k - 1].centre, abs=1e-12)
        turning += path[k].centre[5] != 0.0
    assert turning > 10
    sc = np.array([t.centre[2:4] for t in path])
    assert np.abs(np.hypot(sc[:, 0], sc[:, 1]) - 1.0).max() < 1e-12
    # the chain ends ON the start, at rest, heading along leg 1
    h1 = math.atan2(*(waypoints[1] - waypoints[0])[::-1])
    assert path[-1].centre[:2] == pytest.approx(waypoints[0], abs=1e-9)
    assert math.atan2(path[-1].centre[2], path[-1].centre[3]) == pytest.approx(h1, abs=1e-9)


def test_euler_trims_leave_the_circle_in_the_turn() -> None:
    path = guide_trims(MODEL, SHORT, V0, DV, RADIUS, step_map="euler")
    r = [math.hypot(t.centre[2], t.centre[3]) for t in path]
    assert min(r) < 1.0 - 1e-3  # the reason for the rotation map
    for k in (1, len(path) // 2, len(path) - 1):
        got = _value(trim_polys(MODEL, path[k], "euler"), np.zeros(8))
        assert got == pytest.approx(path[k - 1].centre, abs=1e-12)


def test_speed_profile_is_at_rest_at_both_ends() -> None:
    prof = guide_profile(MODEL, SHORT, V0, DV, RADIUS)
    v, w = prof.speeds, prof.yaw_rates
    assert v[0] == 0.0 and v[-1] == 0.0 and w[0] == 0.0 and w[-1] == 0.0
    assert v[1] == pytest.approx(DV) and v[-2] == pytest.approx(DV)  # ramps of dv per set
    assert np.abs(np.diff(v)).max() <= DV + 1e-12
    assert v.max() == pytest.approx(V0) and np.all(v <= V0 + 1e-12)
    ((turn, n, r_eff),) = prof.turns
    assert turn == pytest.approx(math.pi / 2) and r_eff >= RADIUS
    assert np.count_nonzero(w) == n and w.max() == pytest.approx(turn / (n * MODEL.dt))


def test_bad_guides_are_refused_in_one_line() -> None:
    with pytest.raises(DesignError, match="waypoints"):
        guide_trims(MODEL, np.zeros((1, 2)), V0, DV, RADIUS)
    with pytest.raises(DesignError, match="too short"):
        guide_trims(MODEL, SHORT, V0, DV, 3.0)  # the arcs eat the legs
    with pytest.raises(DesignError, match="step map"):
        guide_trims(MODEL, SHORT, V0, DV, RADIUS, step_map="rk4")


def test_a_short_guide_certifies_and_holds_the_robots_states() -> None:
    chain, calls = _chain()
    n = len(chain) - 1
    assert 20 <= n <= 40 and calls == [(k, n) for k in range(1, n + 1)]
    # every identity, rebuilt by the recording checker's assembly with the named map
    for S in chain[1:]:
        assert S.step_map == "trim_rotation"
        one = lambda x: np.array([float(x)])  # noqa: E731
        data = {"centre": S.centre, "tau_c": S.tau_c, "P": S.P, "psi": S.psi_prev,
                "psi_centre": S.prev_centre, "s": one(S.s), "R": S.R, "dt": one(MODEL.dt),
                "mass": one(MODEL.m), "wheel_radius": one(MODEL.r), "inertia": one(MODEL.I),
                "arm": one(MODEL.R), "step_map": "trim_rotation"}
        (c,) = S.certificates
        assert check_gram(identity_target(data, exact=False), c.basis, c.gram, 1e-8).holds
        if S.centre[5] != 0.0:  # a turning set: the Euler map is not what it proves
            euler = {**data, "step_map": "euler"}
            assert not check_gram(identity_target(euler, exact=False), c.basis, c.gram,
                                  1e-8).holds
    assert on_circle_levels(chain).max() < 1e-12  # the centres are robot states
    # the closed loop on the plant from the start at rest reaches T_0, every plant step
    # inside the predicted set (measured here: worst landed level 0.77, not a theorem)
    h1 = math.atan2(*(SHORT[1] - SHORT[0])[::-1])
    for controller in ("online", "slice"):
        rec = guide_loop(chain, MODEL, np.array([*SHORT[0], h1, 0.0, 0.0, 0.0]),
                         controller=controller)
        assert rec.stopped == "terminal", rec.stopped
        assert rec.plant is not None
        assert rec.plant[-1, :2] == pytest.approx(SHORT[-1], abs=0.3)
        assert rec.predicted.max() <= 1.0 + 1e-9  # the design map lands in T_{k-1}
        assert not rec.left_predicted.any(), rec.landed.max()
        assert len(rec.tau) <= n
    with pytest.raises(DesignError, match="controller"):
        guide_loop(chain, MODEL, np.zeros(6), controller="pid")
