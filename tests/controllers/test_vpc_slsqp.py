"""The NLopt SLSQP backend of the VPC (seed 001's solver): same optimum as IPOPT on a small
problem, honest statuses when it cannot converge, config validation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from oatrace.core import ConfigError, SolveStatus

pytest.importorskip("casadi")
nlopt = pytest.importorskip("nlopt")


def _small(**kw):
    """A short-horizon version of the vpc2020 scene: model, config, obstacles, S*."""
    from oatrace.controllers.vpc import VpcConfig
    from oatrace.models import pan_camera_robot

    lm = np.array([[8.5, -0.25, 0.25], [8.5, 0.25, 0.25], [8.5, 0.25, 0.75], [8.5, -0.25, 0.75]])
    m = pan_camera_robot(dt=0.5, delta_rp=0.1, focal=1.0, camera_height=0.5, landmark=lm,
                         v_max=0.4, omega_r_max=0.1, omega_p_max=0.1)
    params = dict(N_p=6, N_c=6, N_r=2, terminal=False, delta_c=1.4) | kw
    cfg = VpcConfig(**params)
    obstacles = np.array([[2.5, 0.05]])
    desired = m.features_at_camera(np.array([6.5, 0.0, 0.0]))
    return m, cfg, obstacles, desired


def _first_step(solver: str, **kw):
    from oatrace.controllers.vpc import VpcController

    m, cfg, obstacles, desired = _small(solver=solver, **kw)
    ctrl = VpcController(m, cfg, obstacles, desired)
    return ctrl.step(0.0, np.zeros(4), 0)


def test_slsqp_reaches_the_ipopt_optimum_on_a_small_problem():
    a, b = _first_step("ipopt"), _first_step("slsqp")
    assert a.stats.status is SolveStatus.OPTIMAL
    assert b.stats.status is SolveStatus.OPTIMAL and b.stats.solver == "nlopt-slsqp"
    assert b.stats.iterations > 1 and b.stats.primal_residual <= 1e-8
    np.testing.assert_allclose(b.stats.objective, a.stats.objective, rtol=1e-6)
    # the cost is flat along the omega_r / omega_p trade-off: IPOPT (tol 1e-8) stops ~3e-3
    # from SLSQP's point there, with a cost 2.6e-8 higher
    np.testing.assert_allclose(b.decision["U_solver"], a.decision["U_solver"], atol=5e-3)
    assert not b.fallback and b.decision["clearance_margin"][0] >= 0.0


def test_slsqp_meets_an_active_terminal_constraint():
    """delta_tc = 0.254 is just reachable in 6 moves: (8) is active. SLSQP's plan meets it and
    (10); from the zero start it lands in another local minimum than IPOPT (cost 0.4208 vs
    0.4165, with other relaxed moves), as the paper's SQP run did."""
    a = _first_step("ipopt", terminal=True, delta_tc=0.254)
    b = _first_step("slsqp", terminal=True, delta_tc=0.254)
    assert a.stats.status is b.stats.status is SolveStatus.OPTIMAL
    assert 0.0 <= b.decision["terminal_margin"][0] < 1e-3  # active
    assert b.decision["clearance_margin"][0] >= 0.0 and not b.fallback


def test_evaluation_limit_is_never_optimal():
    r = _first_step("slsqp", max_iter=3)
    assert r.stats.status is SolveStatus.INACCURATE and r.stats.iterations == 3


def test_an_infeasible_problem_is_never_optimal():
    """An obstacle point on the robot: (10) fails at the first sample whatever the plan."""
    from oatrace.controllers.vpc import VpcController

    m, cfg, _, desired = _small(solver="slsqp")
    ctrl = VpcController(m, cfg, np.array([[0.3, 0.0]]), desired)
    r = ctrl.step(0.0, np.zeros(4), 0)
    assert r.stats.status in (SolveStatus.INACCURATE, SolveStatus.ERROR)
    assert r.fallback  # the controller does not apply a plan that violates (10)


def test_status_mapping_checks_the_returned_point():
    from oatrace.controllers.vpc.nlopt_slsqp import status_of

    tol = 1e-8
    for code in (nlopt.SUCCESS, nlopt.FTOL_REACHED, nlopt.XTOL_REACHED):
        assert status_of(code, 0.0, tol) is SolveStatus.OPTIMAL
        assert status_of(code, 1e-3, tol) is SolveStatus.INACCURATE
    assert status_of(nlopt.MAXEVAL_REACHED, 0.0, tol) is SolveStatus.INACCURATE
    assert status_of(nlopt.MAXTIME_REACHED, 0.0, tol) is SolveStatus.INACCURATE
    for code in (nlopt.FAILURE, nlopt.INVALID_ARGS, nlopt.ROUNDOFF_LIMITED, nlopt.FORCED_STOP):
        assert status_of(code, 0.0, tol) is SolveStatus.ERROR


def test_unknown_solver_is_refused_with_one_line():
    from oatrace.controllers.vpc import SOLVERS, VpcConfig

    assert "slsqp" in SOLVERS
    with pytest.raises(ConfigError) as e:
        VpcConfig(solver="snopt")
    msg = str(e.value)
    assert "controller.solver" in msg and "slsqp" in msg and "\n" not in msg


def test_retry_cold_recovers_a_failed_warm_started_ipopt_solve():
    """A multiplier-warm-started IPOPT solve that is not optimal is solved once more from the
    same primal start without multipliers (seen on vpc2020-omega2 at t = 23.5 s: the shifted
    plan clips a relaxed move into the last tight slot). The warm solve's failure is forced
    here, so the test does not depend on where this machine's IPOPT happens to fail."""
    from dataclasses import replace

    from oatrace.controllers.vpc import VpcConfig, VpcController
    from oatrace.sim import load_experiment
    from oatrace.sim._vpc import build_model_from

    cfg = load_experiment("vpc2020-omega2", search=Path(__file__).parents[2] / "experiments")
    model, w = build_model_from(cfg.spec.model, cfg.spec.world), cfg.world
    desired = model.features_at_camera(w.goal_camera)
    obstacles = np.array([o.center for o in w.obstacles])

    def controller(retry: bool) -> VpcController:
        c = VpcController(model, VpcConfig.from_dict(dict(cfg.controller_params,
                                                          retry_cold=retry,
                                                          restarts=False)),
                          obstacles, desired)
        nlp = c.nlp
        real = nlp._nlpsol
        calls: list[str] = []
        iters: list[int] = []

        def nlpsol(solver, args, x0):
            r = real(solver, args, x0)
            calls.append("warm" if solver is nlp.warm else "cold")
            iters.append(r.stats.iterations)
            if solver is nlp.warm:  # the warm-started solve fails
                return replace(r, stats=replace(r.stats, status=SolveStatus.ERROR))
            return r

        nlp._nlpsol = nlpsol
        c.calls, c.iters = calls, iters
        return c

    z = np.array(w.start, float)
    plain, retried = controller(False), controller(True)
    for c in (plain, retried):  # the first step is cold (no multipliers yet)
        assert c.step(0.0, z, 0).stats.status is SolveStatus.OPTIMAL
    p, r = plain.step(0.5, z, 0), retried.step(0.5, z, 0)
    assert p.stats.status is SolveStatus.ERROR and p.fallback
    assert plain.calls == ["cold", "warm"]
    assert r.stats.status is SolveStatus.OPTIMAL and not r.fallback
    assert retried.calls == ["cold", "warm", "cold"]
    assert r.stats.iterations == sum(retried.iters[1:])  # both calls counted
