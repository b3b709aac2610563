"""Scenes nobody tuned for (issue 16): a corridor the robot fits through designs and
certifies; what cannot be designed is refused in one line in the scene's terms, never with
a solver's own message."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cvxpy")

import cvxpy

from oatrace.analysis.certificates import Verdict
from oatrace.analysis.check import check_recording
from oatrace.controllers.settheoretic import Scene, design
from oatrace.core import DesignError
from oatrace.record.reader import recording_from_messages
from oatrace.sets import Ellipsoid, Polytope
from oatrace.sets.conditions import containment_lmi, one_step_lmi, rpi_lmi
from oatrace.sets.geometry import polygon_2d
from oatrace.sim import load_experiment, run_experiment
from oatrace.trace import MemoryRecorder
from tests.controllers._box_scene import BOX, CFG, MODEL

DATA = Path(__file__).resolve().parents[1] / "data"
SOLVER_TEXT = ("Try another solver", "verbose", "Solver '")


def _scene(goal, start, radius, obstacles=(BOX,), names=("box",)):
    return Scene(goal=np.array([*goal, 0.0, 0.0]), start=np.array([*start, 0.0, 0.0]),
                 obstacles=list(obstacles), env_lo=np.zeros(2), env_hi=np.array([8.0, 8.0]),
                 robot_radius=radius, obstacle_names=list(names))  # fmt: skip


def _lambda_min(X):
    return float(np.linalg.eigvalsh(0.5 * (X + X.T))[0])


def _assert_certificates_recheck(D):
    for s in D.sets:
        for c in s.certificates:
            d = c.data
            if c.kind == "rpi":
                X = rpi_lmi(d["Q"], d["K"], d["lam"][0], d["A"], d["B"], d["G"])
            elif c.kind == "one_step":
                X = one_step_lmi(d["W"], d["lam"][0], d["M"], d["G"], d["Q_prev"])
            else:
                X = containment_lmi(d["c_inner"], d["Q_inner"], d["c_outer"], d["Q_outer"],
                                    d["tau"][0])  # fmt: skip
            assert _lambda_min(X) >= -c.tolerance, (s.index, c.kind)
        assert np.all(Ellipsoid(s.center, s.P).halfspace_slack(s.halfspaces) >= -c.tolerance)


def test_a_start_in_a_narrow_gap_designs_runs_and_certifies():
    cfg = load_experiment(str(DATA / "gap.toml"))
    mem = MemoryRecorder()
    with mem:
        summary = run_experiment(cfg, mem)
    rec = recording_from_messages(mem.messages, dict(mem.meta.extra), cfg.source)
    res = check_recording(rec)
    assert not res.problems, res.problems
    bad = [(c.name, c.verdict.value, c.reason) for c in res.certificates
           if c.verdict is not Verdict.HOLDS]  # fmt: skip
    assert not bad, bad
    assert summary.reached_terminal_at is not None


def test_a_goal_closer_than_the_radius_is_refused_by_its_distance():
    with pytest.raises(DesignError, match=r"^the goal \(2.90, 4.00\) is 0.10 m from box, closer "
                                          r"than the clearance 0.247 m$"):  # fmt: skip
        design(MODEL, _scene((2.9, 4.0), (6.5, 1.5), 0.2), CFG)


def test_a_terminal_set_without_room_is_refused_with_the_goals_clearance():
    # 0.18 m from the box, a radius of 0.09 m and a clearance of 0.17 m (the motion between
    # samples): 1 cm is too little for any invariant set
    with pytest.raises(DesignError) as e:
        design(MODEL, _scene((2.82, 4.0), (6.5, 1.5), 0.09), CFG)
    msg = str(e.value)
    assert msg == ("terminal set T_0 of family scenario0 infeasible at the goal (2.82, 4.00): it "
                   "is 0.18 m from box, the nearest obstacle or wall, which leaves 0.01 m beyond "
                   "the clearance 0.17 m (robot radius 0.09 m and the motion between samples) "
                   "for the set")  # fmt: skip


@pytest.mark.parametrize(("y_goal", "why"), [
    (7.7005, "it is 0.2995 m from the environment wall, closer than the robot radius 0.3 m"),
    (7.69, "it is 0.31 m from the environment wall, the nearest obstacle or wall, which leaves "
           "0.01 m beyond the robot radius 0.3 m for the set"),
])
def test_a_goal_at_a_wall_is_refused_with_its_distance_from_the_wall(y_goal, why):
    """The walls keep the robot radius (not the clearance): a goal inside it, or with 1 cm of
    room beyond it, is refused in the scene's terms, not by a violated half-space row."""
    with pytest.raises(DesignError) as e:
        design(MODEL, _scene((1.0, y_goal), (6.5, 1.5), 0.3), CFG)
    assert str(e.value) == (f"terminal set T_0 of family scenario0 infeasible at the goal "
                            f"(1.00, {y_goal:.2f}): {why}")


def test_a_fully_blocked_start_is_refused_naming_the_obstacles():
    walls = [Polytope.box([0.0, 3.0], [4.1, 4.0]), Polytope.box([4.3, 3.0], [8.0, 4.0]),
             Polytope.box([6.0, 6.0], [7.0, 7.0])]  # fmt: skip
    scene = _scene((1.5, 6.5), (6.5, 1.5), 0.3, walls, ("left", "right", "far"))
    with pytest.raises(DesignError, match=r"^no free corridor of width 0.666 m from "
                       r"start \(6.50, 1.50\) to goal \(1.50, 6.50\): blocked by left, right$"):
        design(MODEL, scene, CFG)


def test_a_goal_off_a_corner_gets_a_separating_line_normal_to_the_corner():
    # no face of the box inflated by 1 m separates the goal, 1.4 m off the corner (3, 3)
    goal = np.array([3.0, 3.0]) - 1.4 / np.sqrt(2)
    assert np.all(BOX.face_margins(goal, 1.0) < 0)
    D = design(MODEL, _scene(goal, goal + 0.01, 1.0), CFG)
    t0 = D.sets[0]
    (row,) = [hs for hs, lab in zip(t0.halfspaces, t0.halfspace_labels, strict=True)
              if lab == "obstacle:box"]  # fmt: skip
    hp, b = row[:2], row[-1]
    # the box lies in {hp^T p >= b + radius ||hp||} (as the checker recomputes it)
    V = polygon_2d(BOX.H, BOX.g)
    assert (np.min(V @ hp) - b) / np.linalg.norm(hp) - 1.0 >= -1e-12
    _assert_certificates_recheck(D)


def _failing_solves(monkeypatch, until_scs: bool) -> list[str]:
    """cvxpy's solve raises SolverError with Clarabel's text: for CLARABEL until SCS has been
    asked once (``until_scs``), or for every solver. Returns the solvers asked, in order."""
    calls: list[str] = []
    solve = cvxpy.Problem.solve

    def flaky(self, *args, **kwargs):
        calls.append(kwargs.get("solver"))
        if not until_scs or "SCS" not in calls:
            raise cvxpy.error.SolverError(
                "Solver 'CLARABEL' failed. Try another solver, or solve with verbose=True for "
                "more information."
            )
        return solve(self, *args, **kwargs)

    monkeypatch.setattr(cvxpy.Problem, "solve", flaky)
    return calls


def test_a_solver_failure_is_retried_with_another_solver_and_still_certifies(monkeypatch):
    calls = _failing_solves(monkeypatch, until_scs=True)
    D = design(MODEL, _scene((2.0, 6.0), (6.0, 2.0), 0.3), CFG)
    first_scs = calls.index("SCS")  # T_0: CLARABEL tight and default, at 4 multipliers
    assert first_scs == 8 and set(calls[:first_scs]) == {"CLARABEL"}
    assert calls[first_scs + 1] == "CLARABEL"  # the next set is Clarabel's again
    _assert_certificates_recheck(D)
    assert D.n_segments >= 2 and [s.index for s in D.sets] == list(range(len(D.sets)))


def test_a_solver_failing_everywhere_is_refused_in_one_line_without_its_text(monkeypatch):
    calls = _failing_solves(monkeypatch, until_scs=False)
    with pytest.raises(DesignError) as e:
        design(MODEL, _scene((2.0, 6.0), (6.0, 2.0), 0.3), CFG)
    msg = str(e.value)
    assert "\n" not in msg and not any(t in msg for t in SOLVER_TEXT), msg
    assert msg == ("terminal set T_0 of family scenario0 infeasible at the goal (2.00, 6.00): "
                   "every solver (CLARABEL, SCS) failed numerically on it; it is 1.41 m from "
                   "box, the nearest obstacle or wall")  # fmt: skip
    assert calls == ["CLARABEL"] * 8 + ["SCS"] * 4  # then SCS once per multiplier
