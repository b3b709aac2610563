"""The defoort planner, tracking law and config (seed 002): exact Jacobians, a local problem
solved to a feasible plan, the conflict-set rule, ISM rejection of a held perturbation, and
one-line refusals of bad configs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import approx_fprime

from oatrace.controllers.defoort import DefoortConfig, Scene, conflict_sets, margins
from oatrace.controllers.defoort.problem import Limits, Problem, RobotTask, solve, violation
from oatrace.controllers.defoort.spline import basis, evaluate, flat_to_unicycle
from oatrace.controllers.defoort.tracking import IsmTracker, nominal_law, robot_frame_error
from oatrace.core import ConfigError, SolveStatus
from oatrace.models import Unicycle, applied_velocity, unicycle_step

ROOT = Path(__file__).resolve().parents[2]


def _problem(coll_at=(1.0, 3.6)):
    b = basis(8, 2.4, 12)
    p0 = np.array([1.0, 3.0])
    old = np.tile(p0, (13, 1))
    guess = np.linspace(0, 1, 8)[:, None] * np.array([0.1, 0.0]) + p0
    Q = np.tile(np.array(coll_at), (13, 1))[None]
    lim = Limits(v_bar=0.45, w_bar=1.2, obstacles=np.array([[1.5, 2.2, 0.5]]), D_coll=0.55,
                 D_com=0.9, delta=0.1, w_goal=1.0, w_input=0.1)
    task = RobotTask(p0, np.zeros(2), np.array([9.0, 3.0]), guess, old=old, coll=Q, com=Q)
    return Problem(b, 0.2, (task,), lim)


def test_jacobians_are_exact():
    pr = _problem()
    x = pr.x0() + 0.02 * np.random.default_rng(0).standard_normal(pr.n_x)
    g, J = pr.ineq(x)
    Jn = np.array([approx_fprime(x, lambda y, i=i: pr.ineq(y)[0][i], 1e-7)
                   for i in range(len(g))])
    assert np.abs(J - Jn).max() < 1e-4
    f, gf = pr.cost(x)
    assert np.abs(gf - approx_fprime(x, lambda y: pr.cost(y)[0], 1e-7)).max() < 1e-4
    e, Je = pr.eq(x)
    Jen = np.array([approx_fprime(x, lambda y, i=i: pr.eq(y)[0][i], 1e-7)
                    for i in range(len(e))])
    assert np.abs(Je - Jen).max() < 1e-5


def test_slsqp_returns_a_feasible_plan_that_moves_within_delta():
    pr = _problem()
    sol = solve(pr, "scipy-slsqp")
    assert sol.stats.status is SolveStatus.OPTIMAL
    x = np.concatenate([c.ravel() for c in sol.C])
    assert violation(pr, x) <= 1e-7
    end = pr.basis.B0[-1] @ sol.C[0]
    assert 0.05 < end[0] - 1.0 <= 0.1 + 1e-6  # progress, bounded by the compatibility delta


def test_flatness_of_a_circle():
    """x = R cos(w t), y = R sin(w t): v = R w, w = w, theta = w t + pi/2."""
    t = np.linspace(0.1, 1.0, 5)
    R, w = 2.0, 0.5
    d1 = np.column_stack([-R * w * np.sin(w * t), R * w * np.cos(w * t)])
    d2 = np.column_stack([-R * w * w * np.cos(w * t), -R * w * w * np.sin(w * t)])
    th, v, ww = flat_to_unicycle(d1, d2, 0.0)
    np.testing.assert_allclose(v, R * w)
    np.testing.assert_allclose(ww, w)
    np.testing.assert_allclose(th, w * t + np.pi / 2)


def test_plan_holds_at_rest_after_its_horizon():
    b = basis(8, 2.4, 12)
    C = np.column_stack([np.linspace(0, 1, 8), np.zeros(8)])
    p, d1, d2 = evaluate(b.knots, C, np.array([2.4, 3.0]), 2.4)
    np.testing.assert_allclose(p[1], p[0])
    assert np.all(d1[1] == 0) and np.all(d2[1] == 0)


def test_conflict_sets_follow_the_speed_bound_rule():
    cfg = DefoortConfig()
    m = Unicycle(0.1, 0.5, 1.5)
    sc = Scene(("a", "b", "c"), np.zeros((3, 3)), np.zeros((3, 2)), np.zeros((0, 3)), 0.1,
               ((0, 1),))
    lim = margins(cfg, m, sc)
    reach = 2 * lim.v_bar * cfg.horizon_s
    pos = np.array([[0.0, 0.0], [lim.D_coll + reach - 0.01, 0.0], [0.0, lim.D_coll + reach + 0.01]])
    coll, com = conflict_sets(cfg, lim, pos, sc.edges)
    assert coll[0, 1] == coll[1, 0] == 1 and coll[0, 2] == coll[2, 0] == 0
    assert com[0, 1] == 1 and com[0, 2] == 0  # (0, 2) is no edge


def test_applied_velocity_inverts_the_arc():
    z = np.array([0.3, -0.2, 0.7])
    for v, w in ((0.4, 0.0), (0.3, 1.2), (-0.2, -0.8)):
        np.testing.assert_allclose(applied_velocity(z, unicycle_step(z, v, w, 0.1), 0.1),
                                   [v, w], atol=1e-12)


def test_ism_cancels_a_held_perturbation():
    """Straight reference at 0.3 m/s, perturbation (-0.04, 0.2) held: with the ISM term the
    applied velocity equals the nominal one after one step, without it the robot drifts."""
    dt, d = 0.1, np.array([-0.04, 0.2])
    errs = {}
    for ism in (True, False):
        z = np.zeros(3)
        tr = IsmTracker(dt, np.array([0.05, 0.3]))
        worst = 0.0
        for k in range(60):
            q_r = np.array([0.3 * k * dt, 0.0, 0.0])
            e = robot_frame_error(z, q_r)
            u_n = nominal_law(e, 0.3, 0.0, 1.0, 10.0, 3.0)
            u = u_n + (tr.step(z, u_n) if ism else 0.0)
            z = unicycle_step(z, *(u + d), dt)
            worst = max(worst, float(np.hypot(*e[:2])))
        errs[ism] = worst
    assert errs[True] < 0.01 < errs[False]


@pytest.mark.parametrize(("edit", "msg"), [
    ({"scheme": "leader"}, "scheme"),
    ({"update_s": 0.3}, "multiple of"),
    ({"d_com": 0.2}, "d_com"),
])
def test_bad_controller_config_is_one_line(edit, msg):
    with pytest.raises(ConfigError, match=msg):
        DefoortConfig(**edit)


@pytest.mark.parametrize(("old", "new", "msg"), [
    ('dv_max = 0.04', 'dv_max = 0.06', "eps_v"),
    ('start = [0.5, 2.7, 0.0]', 'start = [0.5, 2.2, 0.0]', "start"),
    ('edges = [["a", "b"], ["a", "c"]]', 'edges = [["a", "z"]]', "graph.edges"),
    ('id = "b"', 'id = "a"', "used twice"),
])
def test_bad_experiment_is_one_line(old, new, msg):
    from oatrace.sim import parse_experiment

    text = (ROOT / "tests" / "data" / "defoort_small.toml").read_text()
    assert old in text
    with pytest.raises(ConfigError, match=msg):
        parse_experiment(text.replace(old, new, 1))


def test_local_problems_give_the_same_plans_through_a_process_pool():
    from oatrace.controllers.defoort import Coordinator
    from oatrace.sim.parallel import ProcessExecutor, SerialExecutor

    cfg = DefoortConfig(horizon_s=2.4, n_samples=12, update_s=0.4, d_safe=0.3, rho=0.06)
    m = Unicycle(0.1, 0.5, 1.5, 0.04, 0.25)
    starts = np.array([[0.5, 2.0, 0.0], [0.5, 2.7, 0.0], [0.5, 1.3, 0.0]])
    sc = Scene(("a", "b", "c"), starts, starts[:, :2] + [3.0, 0.0], np.zeros((0, 3)), 0.1,
               ((0, 1), (0, 2)))
    plans = []
    for ex in (SerialExecutor(), ProcessExecutor(2)):
        co = Coordinator(cfg, m, sc, ex)
        u = co.update(0, 0)
        plans.append(np.array([u.plans[r].C for r in sc.robots]))
    np.testing.assert_allclose(plans[0], plans[1], atol=1e-12)



def test_the_family_controller_and_model_conform():
    from oatrace.sim import load_experiment
    from oatrace.sim.family import Prepared
    from oatrace.testing import check_controller, check_model

    cfg = load_experiment(str(ROOT / "tests" / "data" / "defoort_small.toml"))
    fam = __import__("oatrace.sim.registry", fromlist=["FAMILIES"]).FAMILIES["defoort"]
    prep = Prepared(cfg=cfg, design=None, family=fam)
    ctrls = fam.controllers(prep, cfg.spec.robots, fail_at_steps=frozenset())
    plant = fam.plant(prep, "a")
    check_model(plant.model, n_disturbance=2)
    check_controller(ctrls["a"], plant.z0, n_inputs=2, dt=plant.dt, steps=5)
