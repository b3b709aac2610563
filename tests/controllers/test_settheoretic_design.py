"""Offline design + closed loop of the set-theoretic controller on a small scene."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from oatrace.controllers.settheoretic import Scene, SetTheoreticConfig, SetTheoreticController
from oatrace.core import Mode
from oatrace.models import double_integrator
from oatrace.sets import Polytope
from oatrace.sets.conditions import containment_lmi, one_step_lmi, rpi_lmi

CFG = SetTheoreticConfig(
    lam=0.99, terminal_lam=0.95, saturation_tol=1e-2, position_weight=10.0, shrink=0.8
)


@pytest.fixture(scope="module")
def scene():
    pytest.importorskip("cvxpy")
    from oatrace.controllers.settheoretic import design

    model = double_integrator(dt=0.5, a_max=0.5, v_max=0.4, w_bound=0.005)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # cvxpy "may be inaccurate" on retries
        scene = Scene(
            goal=np.array([2.0, 6.0, 0, 0]),
            start=np.array([6.0, 2.0, 0, 0]),
            obstacles=[Polytope.box([3.2, 3.2], [4.8, 4.8])],
            env_lo=np.zeros(2), env_hi=np.array([8.0, 8.0]), robot_radius=0.3,
        )  # fmt: skip
        D = design(model, scene, CFG)
    return model, D


def test_design_small_scene(scene):
    _, D = scene
    assert D.n_segments >= 2
    assert D.timings["total_s"] > 0  # recorded (speed is for benchmarks/, not tests)
    assert [s.index for s in D.sets] == list(range(len(D.sets)))
    assert D.ir[0] == 0 and all(D.sets[k].local_gain for k in D.ir)
    assert len(D.sets[0].halfspace_labels) == D.sets[0].halfspaces.shape[0]


def test_every_certificate_rechecks(scene):
    _, D = scene
    kinds = set()
    for s in D.sets:
        for c in s.certificates:
            d = c.data
            kinds.add(c.kind)
            if c.kind == "rpi":
                X = rpi_lmi(d["Q"], d["K"], d["lam"][0], d["A"], d["B"], d["G"])
            elif c.kind == "one_step":
                X = one_step_lmi(d["W"], d["lam"][0], d["M"], d["G"], d["Q_prev"])
                n = s.center.size
                A, B = d["M"][:, :n], d["M"][:, n:]
                assert np.allclose(A @ s.center + B @ d["u_eq"], s.center, atol=1e-12)
            else:
                X = containment_lmi(d["c_inner"], d["Q_inner"], d["c_outer"], d["Q_outer"],
                                    d["tau"][0])  # fmt: skip
            assert np.linalg.eigvalsh(0.5 * (X + X.T))[0] >= -c.tolerance, (s.index, c.kind)
    assert kinds == {"rpi", "one_step", "containment"}


def _run(model, D, z0, steps, seed, fail=frozenset()):
    ctl = SetTheoreticController(D, model, CFG, fail_at_steps=fail)
    ctl.reset(z0, seed=seed)
    rng = np.random.default_rng(seed)
    z = z0.copy()
    out = []
    for i in range(steps):
        r = ctl.step(i * model.dt, z, 0)
        w = rng.normal(size=4)
        w *= model.w_bound * rng.uniform() ** 0.25 / np.linalg.norm(w)
        z_next = model.step(z, r.u, w)
        out.append((z, r, z_next))
        z = z_next
    return ctl, out


def test_closed_loop_reaches_T0_and_keeps_promises(scene):
    model, D = scene
    z0 = np.array([6.0, 2.0, 0, 0])
    ctl, out = _run(model, D, z0, 3 * len(D.sets), seed=7)
    reached = False
    for _, r, z_next in out:
        assert np.all(r.u <= model.u_upper + 1e-12) and np.all(r.u >= model.u_lower - 1e-12)
        assert r.membership is not None and not r.fallback
        tgt = D.sets[r.membership.target_k]
        d = z_next - tgt.center
        assert d @ np.linalg.solve(tgt.P, d) <= 1 + 1e-7
        for h, b in zip(D.sets[r.membership.k].halfspaces[:, :-1],
                        D.sets[r.membership.k].halfspaces[:, -1], strict=True):  # fmt: skip
            assert h @ z_next <= b + 1e-7 or r.membership.k == 0
        reached |= r.membership.k == 0
    assert reached and out[-1][1].mode is Mode.LOCAL_GAIN


def test_fallback_on_forced_failure_and_outside(scene):
    model, D = scene
    z0 = np.array([6.0, 2.0, 0, 0])
    _, out = _run(model, D, z0, 5, seed=1, fail=frozenset({2}))
    r = out[2][1]
    assert r.fallback and r.mode is Mode.FALLBACK and not r.stats.status.ok
    d = out[2][2] - D.sets[r.membership.target_k].center
    assert d @ np.linalg.solve(D.sets[r.membership.target_k].P, d) <= 1 + 1e-7
    ctl = SetTheoreticController(D, model, CFG)
    ctl.reset(z0)
    r = ctl.step(0.0, np.array([50.0, 50.0, 0, 0]), 0)
    assert r.fallback and r.membership is None and r.mode is Mode.FALLBACK
