"""A failed VPC solve is explained and, with ``restarts``, rescued by a cold restart (issue 16)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("casadi")

from oatrace.core import SolveStatus

EXPERIMENTS = Path(__file__).parents[2] / "experiments"


def _controller(fail_first: int, **overrides):
    """An Omega_2 controller whose first ``fail_first`` NLP calls of every step are forced
    to report IPOPT's Infeasible_Problem_Detected; records the calls' initial guesses."""
    from oatrace.controllers.vpc import VpcConfig, VpcController
    from oatrace.sim import load_experiment
    from oatrace.sim._vpc import build_model_from

    cfg = load_experiment("vpc2020-omega2", search=EXPERIMENTS)
    model, w = build_model_from(cfg.spec.model, cfg.spec.world), cfg.world
    desired = model.features_at_camera(w.goal_camera)
    c = VpcController(model, VpcConfig.from_dict(dict(cfg.controller_params, **overrides)),
                      np.array([o.center for o in w.obstacles]), desired)
    real = c.nlp.solve
    guesses: list[np.ndarray] = []
    scales: list[float] = []

    def solve(*args, **kw):
        r = real(*args, **kw)
        guesses.append(np.asarray(args[5], float).copy())
        scales.append(kw.get("terminal_scale", 1.0))
        if len(guesses) <= fail_first:
            return replace(r, stats=replace(r.stats, status=SolveStatus.INFEASIBLE),
                           raw_status="Infeasible_Problem_Detected")
        return r

    c.nlp.solve = solve
    c.guesses, c.scales = guesses, scales
    return c, np.array(w.start, float)


def test_a_failed_first_solve_is_rescued_through_the_relaxed_terminal_constraint():
    """The first restart solves the shifted plan (zero at the first step) with delta_tc x 10,
    then the exact problem from that plan."""
    from oatrace.controllers.vpc.online import RELAXED_TERMINAL

    c, z = _controller(fail_first=1)
    r = c.step(0.0, z, 0)
    assert r.stats.status is SolveStatus.OPTIMAL and not r.fallback
    assert c.last_recovery.startswith("restart from the shifted plan through the relaxed")
    assert c.last_cause.startswith("local infeasibility") and "initial guess" in c.last_cause
    assert c.scales == [1.0, RELAXED_TERMINAL, 1.0]
    assert np.all(c.guesses[0] == 0) and np.all(c.guesses[1] == 0)  # the zero plan
    assert not np.all(c.guesses[2] == 0)  # the exact problem starts from the relaxed plan


def test_when_the_relaxed_restart_fails_the_fixed_guesses_follow():
    from oatrace.controllers.vpc.plan import restart_guesses

    c, z = _controller(fail_first=2)
    r = c.step(0.0, z, 0)
    assert not r.fallback and c.last_recovery == "restart from the straight guess"
    straight = restart_guesses(c.lower, c.upper)[0][1]
    assert len(c.guesses) == 3 and np.array_equal(c.guesses[2], straight)


def test_when_every_restart_fails_the_step_falls_back_and_names_the_cause():
    c, z = _controller(fail_first=10)
    r = c.step(0.0, z, 0)
    assert r.fallback and r.stats.status is SolveStatus.INFEASIBLE
    # the first solve, the relaxed one (failed: no exact solve after it), three fixed guesses
    assert len(c.guesses) == 5 and c.last_restarts == 4
    assert c.last_recovery == ""
    assert c.last_cause == ("local infeasibility (IPOPT found no feasible plan from its "
                            "initial guess), from an infeasible initial guess")
    assert np.all(r.u == 0)  # first step, no previous plan: stop


def test_restarts_off_keeps_the_single_solve():
    c, z = _controller(fail_first=1, restarts=False)
    r = c.step(0.0, z, 0)
    assert r.fallback and len(c.guesses) == 1 and c.last_cause


def test_restart_guesses_lie_in_the_slot_bounds_and_differ():
    from oatrace.controllers.vpc.plan import restart_guesses

    c, _ = _controller(fail_first=0)
    gs = restart_guesses(c.lower, c.upper)
    assert [n for n, _ in gs] == ["straight", "left detour", "right detour"]
    for _, U in gs:
        assert U.shape == c.lower.shape
        assert np.all(U >= c.lower) and np.all(U <= c.upper)
    assert not np.array_equal(gs[1][1], gs[2][1])


@pytest.mark.parametrize(("raw", "cause"), [
    ("Maximum_Iterations_Exceeded", "iteration limit (300)"),
    ("Infeasible_Problem_Detected", "local infeasibility"),
    ("Restoration_Failed", "numerical failure (casadi-ipopt Restoration_Failed)"),
    ("Invalid_Number_Detected", "numerical failure (casadi-ipopt Invalid_Number_Detected)"),
    ("MAXEVAL_REACHED", "evaluation limit (300)"),
    ("ROUNDOFF_LIMITED", "numerical failure (casadi-ipopt ROUNDOFF_LIMITED)"),
    ("", "numerical failure (casadi-ipopt raised)"),
])
def test_failure_cause_from_the_return_status(raw, cause):
    from oatrace.controllers.vpc.casadi_nlp import failure_cause

    assert failure_cause("casadi-ipopt", raw, 300).startswith(cause)


def test_the_recording_names_the_cause_and_what_the_fallback_did(tmp_path):
    """A forced failure at step 3 of a short Omega_2 run: the solver_failure event and the
    vpc_solver_status reason say why and that the previous plan was followed."""
    from oatrace.analysis.check import check_paths
    from oatrace.record import McapRecorder
    from oatrace.record.reader import load
    from oatrace.sim import load_experiment, prepare, run

    cfg = load_experiment("vpc2020-omega2", search=EXPERIMENTS)
    cfg = replace(cfg, sim=replace(cfg.sim, duration_s=3.0))
    out = tmp_path / "o2.mcap"
    with McapRecorder(str(out)) as rec:
        run(prepare(cfg), rec, fail_at_steps=frozenset({3}))
    ev = load(out).events()
    fail = ev[ev["kind"] == "solver_failure"]
    assert len(fail) == 1
    assert fail["text"].iloc[0] == ("casadi-ipopt gave no usable plan: failure forced by "
                                    "fail_at_steps; fallback: followed the previous plan")
    (res,) = check_paths([out])
    cert = next(c for c in res.certificates if c.name == "vpc_solver_status")
    assert cert.verdict.value == "violated"
    assert "fallback: followed the previous plan" in cert.reason


def test_the_paused_shift_keeps_every_move_in_its_kind_of_slot_and_the_end_pose():
    """[Q_1 .. Q_{n_t - 1}, 0, Q_{n_t} .. Q_{N_c - 1}]: a relaxed move never lands in a
    tight slot, and the rollout from the predicted next state ends where the plan did."""
    from oatrace.controllers.vpc.plan import paused_shift, rollout

    c, z = _controller(fail_first=0)
    nt, N = c.cfg.n_tight, c.cfg.N_c
    rng = np.random.default_rng(0)
    U = rng.uniform(c.lower, c.upper)
    P = paused_shift(U, nt)
    assert P.shape == U.shape and np.all(P >= c.lower) and np.all(P <= c.upper)
    assert np.array_equal(P[:nt - 1], U[1:nt]) and np.all(P[nt - 1] == 0)
    assert np.array_equal(P[nt:], U[nt:])
    Z = rollout(c.model, z, U, c.cfg.N_p)
    Zp = rollout(c.model, Z[1], P, c.cfg.N_p)
    assert np.allclose(Zp[-1], Z[-1], atol=1e-12)
    # the plain shift puts the first relaxed move into the last tight slot
    shifted = np.vstack([U[1:], np.zeros((1, 3))])
    assert np.any(shifted[nt - 1] > c.upper[nt - 1]) or np.any(shifted[nt - 1] < c.lower[nt - 1])
    assert N > nt


def test_a_failed_step_with_a_previous_plan_restarts_from_it_paused_on_a_near_start():
    """After one good step, a forced first failure is rescued by the paused previous plan,
    solved with IPOPT started on it (near=True)."""
    c, z = _controller(fail_first=0)
    r0 = c.step(0.0, z, 0)
    assert not r0.fallback
    z1 = c.model.step(z, r0.u)
    real = c.nlp.solve
    calls: list[dict] = []

    def solve(*args, **kw):
        r = real(*args, **kw)
        calls.append(kw)
        if len(calls) == 1:
            return replace(r, stats=replace(r.stats, status=SolveStatus.INFEASIBLE),
                           raw_status="Infeasible_Problem_Detected")
        return r

    c.nlp.solve = solve
    r1 = c.step(0.5, z1, 0)
    assert not r1.fallback and r1.stats.status is SolveStatus.OPTIMAL
    assert c.last_recovery == "restart from the previous plan with a stop before its relaxed moves"
    assert calls[1].get("near") is True
