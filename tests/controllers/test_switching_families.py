"""Offline families of the switching scheme (seed 000 §4.3) on a small scene, and their helpers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from oatrace.sets import Polytope

ROOT = Path(__file__).resolve().parents[2]
SMALL = ROOT / "tests" / "data" / "switching_small.toml"


@pytest.fixture(scope="module")
def small_prep():
    pytest.importorskip("cvxpy")
    from oatrace.sim import load_experiment, prepare

    return prepare(load_experiment(str(SMALL)))


def test_families_of_every_kind_with_eps(small_prep):
    from oatrace.controllers.settheoretic.families import FamilyKind

    F = small_prep.design
    assert set(F.designs) == {"scenario1", "scenario2", "obstacle1_1", "obstacle2_1",
                              "switch1_1", "switch2_1"}
    assert F.kind["obstacle2_1"] is FamilyKind.OBSTACLE and F.scenario["switch1_1"] == 1
    # (39)-(41): d is at least the robot radius (the IN sets are obstacle-free), eps = D - d
    assert F.d >= 0.2 - 1e-6 and F.eps == pytest.approx(F.D - F.d) and F.eps > 0
    for f, dz in F.designs.items():
        assert dz.sets[0].local_gain and dz.sets[0].index == 0, f
        assert all(s.scenario == F.scenario[f] for s in dz.sets)


def test_rings_encircle_their_obstacle(small_prep):
    """The obstacle family's equilibria go round the obstacle: their angles about its centre
    cover the full turn (no gap wider than a quarter turn)."""
    F = small_prep.design
    for f, c0 in (("obstacle1_1", np.array([4.0, 4.0])), ("obstacle2_1", np.array([6.25, 6.25]))):
        dz = F.designs[f]
        eq = np.array([dz.sets[k].center[:2] for k in dz.ir])
        ang = np.sort(np.arctan2(eq[:, 1] - c0[1], eq[:, 0] - c0[0]))
        gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
        assert gaps.max() < np.pi / 2, (f, gaps.max())


def test_switching_family_ends_inside_the_target_sequence(small_prep):
    F = small_prep.design
    for f in ("switch1_1", "switch2_1"):
        t0 = F.designs[f].sets[0]
        kinds = [c.kind for c in t0.certificates]
        assert "containment" in kinds
        cont = next(c for c in t0.certificates if c.kind == "containment")
        seq = F.designs[f"scenario{F.scenario[f]}"]
        assert any(np.allclose(s.P, cont.data["Q_outer"]) for s in seq.sets)
        # the switching family covers its obstacle family's equilibrium at rest
        z = F.equilibria[f"obstacle{F.scenario[f]}_1"]
        lv = [float((z - s.center) @ np.linalg.solve(s.P, z - s.center))
              for s in F.designs[f].sets]
        assert min(lv) <= 1.0 + 1e-9


def test_small_run_certifies(small_prep):
    from oatrace.analysis.certificates import SWITCHING_CERTIFICATES, Verdict
    from oatrace.record.reader import recording_from_messages
    from oatrace.sim import run
    from oatrace.trace import MemoryRecorder

    mem = MemoryRecorder()
    with mem:
        run(small_prep, mem)
    rec = recording_from_messages(mem.messages, {"controller": "settheoretic-switching"},
                                  small_prep.cfg.source)
    for cert in SWITCHING_CERTIFICATES:
        c = cert(rec)
        if c.name == "family_sets":  # nested by construction: nothing declared unnested
            assert c.values["unnested"] == 0 and c.values["declared_unnested"] == 0
        assert c.verdict is Verdict.HOLDS, (c.name, c.where, c.reason)


def test_parallel_stage_equals_serial():
    """Families of one stage are independent: the process pool returns the serial result."""
    pytest.importorskip("cvxpy")
    from oatrace.controllers.settheoretic import DesignOptions, Scene, SetTheoreticConfig
    from oatrace.controllers.settheoretic.families import _Job, _run_stage
    from oatrace.models import double_integrator
    from oatrace.sim.parallel import ProcessExecutor, SerialExecutor

    m = double_integrator(dt=0.5, a_max=0.5, v_max=0.4, w_bound=0.005)
    cfg = SetTheoreticConfig(lam=0.99, terminal_lam=0.95, saturation_tol=0.05, max_sets=200)
    jobs = {
        f"f{i}": _Job(m, Scene(goal=np.array([1.0, 2.5, 0, 0]), start=np.array([s, 1.0, 0, 0]),
                               obstacles=[], env_lo=np.zeros(2), env_hi=np.array([5.0, 5.0]),
                               robot_radius=0.2), cfg, DesignOptions(family=f"f{i}"))
        for i, s in enumerate((2.0, 2.5))
    }
    ser = _run_stage(jobs, SerialExecutor(), None, [0], 2)
    par = _run_stage(jobs, ProcessExecutor(2), None, [0], 2)
    for f in jobs:
        assert len(ser[f].sets) == len(par[f].sets)
        for a, b in zip(ser[f].sets, par[f].sets, strict=True):
            np.testing.assert_allclose(a.P, b.P, rtol=1e-9, atol=1e-12)


def test_geometry_helpers():
    from oatrace.controllers.settheoretic.families import ring_loop

    box = Polytope.box(np.array([0.0, 0.0]), np.array([2.0, 1.0]))
    loop = ring_loop(box, 0.5, np.array([1.0, -3.0]))
    np.testing.assert_allclose(loop[0], [1.0, -0.5])
    np.testing.assert_allclose(loop[-1], loop[0])
    per = np.sum(np.linalg.norm(np.diff(loop, axis=0), axis=1))
    assert per == pytest.approx(2 * (3.0 + 2.0))
    # toward: the loop runs first towards that side
    right = ring_loop(box, 0.5, np.array([1.0, -3.0]), np.array([3.0, 0.5]))
    left = ring_loop(box, 0.5, np.array([1.0, -3.0]), np.array([-1.0, 0.5]))
    assert right[1][0] > 1.0 and left[1][0] < 1.0
