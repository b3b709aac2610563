"""VPC controller (seed 001): short closed-loop runs of the three presets, improvement, config."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from oatrace.core import ConfigError, Mode, SolveStatus

pytest.importorskip("casadi")

ROOT = Path(__file__).resolve().parents[2]


def _cfg(name: str, duration: float = 3.0, **controller):
    from oatrace.sim import parse_experiment

    text = (ROOT / "experiments" / f"{name}.toml").read_text()
    text = text.replace("duration_s = 70.0", f"duration_s = {duration}")
    for k, v in controller.items():
        val = str(v).lower() if isinstance(v, bool) else repr(v)
        text = text.replace("[controller]\n", f"[controller]\n{k} = {val}\n".replace("'", '"'))
        text = _drop_later(text, k)
    return parse_experiment(text, origin=name)


def _drop_later(text: str, key: str) -> str:
    """Keep the first `key = ...` line of [controller] (the injected one), drop the original."""
    lines, seen, out = text.splitlines(), False, []
    for ln in lines:
        if ln.split("=")[0].strip() == key:
            if seen:
                continue
            seen = True
        out.append(ln)
    return "\n".join(out) + "\n"


def _run(cfg):
    from oatrace.sim import run_experiment
    from oatrace.trace import MemoryRecorder

    rec = MemoryRecorder()
    with rec:
        run_experiment(cfg, rec)
    return rec


@pytest.mark.parametrize("name", ["vpc2020-omega1", "vpc2020-omega2", "vpc2020-omega3"])
def test_presets_smoke_run_and_record_everything(name):
    from oatrace.trace import ControllerStep, Features, Input, Prediction, World

    rec = _run(_cfg(name, duration=2.0))
    steps = rec.of_type(ControllerStep)
    assert len(steps) == 4 and all(s.mode is Mode.NMPC for s in steps)
    assert all(s.stats.status is SolveStatus.OPTIMAL for s in steps)
    d = steps[0].decision
    assert d["U"].shape == (15, 3) and d["lower"].shape == (15, 3)
    assert {"terminal_margin", "clearance_margin", "N_m", "cost", "feature_error"} <= set(d)
    n_r = int(name[-1] != "1") * 5
    np.testing.assert_allclose(d["upper"][-1], [4.0, 1.0, 1.0] if n_r else [0.4, 0.1, 0.1])
    assert (d["U"][: 15 - n_r] <= d["upper"][0] + 1e-12).all()
    inp = rec.of_type(Input)
    np.testing.assert_array_equal(inp[0].upper, [0.4, 0.1, 0.1])
    assert np.allclose(inp[0].u, d["U"][0])
    pred = rec.of_type(Prediction)[0]
    assert pred.states.shape == (16, 4) and pred.inputs.shape == (15, 3)
    f = rec.of_type(Features)[0]
    assert f.current.shape == (8,) and f.predicted.shape == (15, 8)
    (world,) = rec.of_type(World)
    assert world.discs[0].safety_radius == 1.4


def test_runs_are_deterministic():
    from oatrace.record import recording_from_messages
    from oatrace.trace import ControllerStep

    cfg = _cfg("vpc2020-omega3", duration=1.5)
    a, b = _run(cfg), _run(cfg)
    ra = recording_from_messages(a.messages, {}, None)
    rb = recording_from_messages(b.messages, {}, None)
    for topic in ra.topics:
        fa, fb = ra.topics[topic], rb.topics[topic]
        wall = [c for c in fa.columns if c == "solve_time_s"]
        assert fa.drop(columns=wall).equals(fb.drop(columns=wall)), topic
    sa, sb = a.of_type(ControllerStep), b.of_type(ControllerStep)
    assert [s.stats.iterations for s in sa] == [s.stats.iterations for s in sb]


def test_forced_solver_failure_falls_back_to_the_previous_plan():
    from oatrace.sim import prepare

    cfg = _cfg("vpc2020-omega2", duration=2.0)
    prep = prepare(cfg)
    w = cfg.world
    ctrl = prep.family.controllers(prep, ("robot0",), fail_at_steps=frozenset({1}))["robot0"]
    model = ctrl.model
    z = np.array(w.start)
    r0 = ctrl.step(0.0, z, 0)
    z = model.step(z, r0.u)
    r1 = ctrl.step(0.5, z, 0)
    assert r1.fallback and r1.mode is Mode.FALLBACK and r1.stats.status is SolveStatus.ERROR
    # the previous plan advanced one step, a stop before its relaxed moves (each move keeps
    # its kind of slot); the applied move is the previous plan's second
    nt = ctrl.cfg.n_tight
    U0, U1 = r0.decision["U"], r1.decision["U"]
    np.testing.assert_allclose(U1[:nt - 1], U0[1:nt])
    np.testing.assert_array_equal(U1[nt - 1], 0.0)
    np.testing.assert_allclose(U1[nt:], U0[nt:])
    assert np.all(U1 >= r1.decision["lower"]) and np.all(U1 <= r1.decision["upper"])
    np.testing.assert_allclose(r1.u, np.clip(U0[1], model.u_lower, model.u_upper))


def test_improvement_merges_null_tight_moves_and_keeps_the_camera_path():
    """A plan whose tight moves are null and whose relaxed moves do the work (the paper's
    local minimum, Fig. 3b): the improvement makes the first move non-null (N_m > 1) and
    conserves the terminal camera pose."""
    from oatrace.controllers.vpc import VpcConfig, evaluate, improve
    from oatrace.models import pan_camera_robot

    lm = np.array([[8.5, -0.25, 0.25], [8.5, 0.25, 0.25], [8.5, 0.25, 0.75], [8.5, -0.25, 0.75]])
    m = pan_camera_robot(dt=0.5, delta_rp=0.1, focal=1.0, camera_height=0.5, landmark=lm,
                         v_max=0.4, omega_r_max=0.1, omega_p_max=0.1)
    cfg = VpcConfig(N_p=9, N_c=9, N_r=2, terminal=True, improve=True, delta_tc=0.01,
                    delta_c=0.5)
    U = np.zeros((9, 3))
    U[7:] = [1.6, 0.2, -0.2]  # relaxed moves only
    z0 = np.zeros(4)
    S_star = m.features(m.step(m.step(z0, U[7]), U[8]))[0]
    obstacles = np.array([[0.0, 5.0]])
    before = evaluate(m, cfg, z0, U, obstacles, S_star)
    assert before.feasible(cfg)
    U2, n_m, merges = improve(m, cfg, z0, U, obstacles, S_star)
    after = evaluate(m, cfg, z0, U2, obstacles, S_star)
    assert after.feasible(cfg) and merges >= 1
    assert np.linalg.norm(U2[0]) > 0.1  # the first move is no longer null
    np.testing.assert_allclose(m.camera(after.states[-1]), m.camera(before.states[-1]),
                               atol=1e-9)
    assert after.cost < before.cost
    lo, hi = m.u_lower, m.u_upper
    assert np.all(U2[:7] >= lo - 1e-9) and np.all(U2[:7] <= hi + 1e-9)
    assert n_m >= 1


def test_bad_configs_give_one_line():
    from oatrace.sim import parse_experiment

    text = (ROOT / "experiments" / "vpc2020-omega3.toml").read_text()
    for edit, needle in [
        (text.replace("N_r = 5", "N_r = 15"), "N_r"),
        (text.replace('solver = "ipopt"', 'solver = "fatrop"'), "solver"),
        (text.replace("start = [0.0, 0.0, 0.0, 0.0]", "start = [3.5, 0.0, 0.0, 0.0]"),
         "safety circle"),
        (text.replace("goal_camera = [6.5, 0.0, 0.0]", "goal_camera = [6.5, 0.0, 3.14]"),
         "not in front"),
        (text.replace('disturbance = "none"', 'disturbance = "uniform_ball"'), "disturbance"),
        (text.replace("N_c = 15", "N_c = 12"), "improve needs N_c == N_p"),
    ]:
        with pytest.raises(ConfigError) as e:
            parse_experiment(edit, origin="bad.toml")
        assert needle in str(e.value) and "\n" not in str(e.value), str(e.value)
