"""VPC certificates (seed 001): they hold on honest runs and catch tampered ones."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from oatrace.analysis.certificates import Verdict, suite_for, vpc_solver_status
from oatrace.analysis.certificates.vpc import (
    STUCK_CLASSES,
    vpc_clearance,
    vpc_convergence,
    vpc_input_bounds,
    vpc_model_consistency,
    vpc_online_feasibility,
    vpc_stuck,
    vpc_terminal_constraint,
)
from oatrace.record import load, recording_from_messages
from oatrace.trace import ControllerStep, Features, Input, ModelInfo, State, params_from_extra
from oatrace.trace._legacy import extra_from_params

ROOT = Path(__file__).resolve().parents[2]
REC = {k: ROOT / "recordings" / f"vpc2020-omega{k}.mcap" for k in (1, 2, 3)}


@pytest.fixture(scope="module")
def short_run():
    """(meta, messages) of a 3 s run of Omega_2 (terminal constraint, relaxed moves)."""
    pytest.importorskip("casadi")
    from oatrace.sim import parse_experiment, run_experiment
    from oatrace.trace import MemoryRecorder

    text = (ROOT / "experiments" / "vpc2020-omega2.toml").read_text()
    cfg = parse_experiment(text.replace("duration_s = 70.0", "duration_s = 3.0"))
    rec = MemoryRecorder()
    with rec:
        run_experiment(cfg, rec)
    return {"controller": "vpc"}, list(rec.messages)


def _rec(meta, msgs):
    return recording_from_messages(msgs, meta, None)


def _replace(msgs, cls, index, **changes):
    """Copy of msgs with the index-th message of type cls changed."""
    out, n = [], 0
    for m in msgs:
        if isinstance(m, cls):
            if n == index:
                m = dataclasses.replace(m, **changes)
            n += 1
        out.append(m)
    return out


def test_short_run_holds_everything_that_applies(short_run):
    rec = _rec(*short_run)
    assert {c.__name__ for c in suite_for(rec)} >= {"vpc_clearance", "vpc_stuck"}
    for cert in (vpc_input_bounds, vpc_model_consistency, vpc_clearance,
                 vpc_terminal_constraint, vpc_online_feasibility, vpc_solver_status):
        c = cert(rec)
        assert c.verdict is Verdict.HOLDS, (c.name, c.reason)
    assert vpc_convergence(rec).verdict is Verdict.VIOLATED  # 3 s is not enough to converge
    assert vpc_stuck(rec).verdict is Verdict.INCONCLUSIVE  # shorter than the window


def test_input_outside_tight_bounds_is_caught(short_run):
    meta, msgs = short_run
    u = [m for m in msgs if isinstance(m, Input)][2].u.copy()
    u[1] = 0.15  # |omega_r| <= 0.1
    c = vpc_input_bounds(_rec(meta, _replace(msgs, Input, 2, u=u)))
    assert c.verdict is Verdict.VIOLATED and "omega_r" in c.where


def test_loosened_recorded_bounds_do_not_hide_a_violation(short_run):
    meta, msgs = short_run
    u = [m for m in msgs if isinstance(m, Input)][1].u.copy()
    u[0] = 0.5
    bad = _replace(msgs, Input, 1, u=u, upper=np.array([4.0, 1.0, 1.0]))
    assert vpc_input_bounds(_rec(meta, bad)).verdict is Verdict.VIOLATED


def test_state_off_the_model_is_caught(short_run):
    meta, msgs = short_run
    z = [m for m in msgs if isinstance(m, State)][3].z.copy()
    z[1] += 0.01
    c = vpc_model_consistency(_rec(meta, _replace(msgs, State, 3, z=z)))
    assert c.verdict is Verdict.VIOLATED and c.margin < 0


def test_obstacle_on_the_executed_arc_is_caught(short_run):
    """Move the recorded obstacle point next to the middle of an executed arc: the samples
    are far from it, only the arc between them passes within delta_c."""
    meta, msgs = short_run
    states = [m for m in msgs if isinstance(m, State)]
    inputs = [m for m in msgs if isinstance(m, Input)]
    z, u = states[2].z, inputs[2].u
    eta = 0.5 * u[1] * 0.25
    mid = z[:2] + u[0] * 0.25 * np.sinc(eta / np.pi) * np.array([np.cos(z[2] + eta),
                                                                  np.sin(z[2] + eta)])
    model = next(m for m in msgs if isinstance(m, ModelInfo))
    dc = float(model.params.controller.delta_c)
    normal = np.array([-np.sin(z[2]), np.cos(z[2])])
    point = mid + (dc - 0.002) * normal
    ends = [np.hypot(*(s.z[:2] - point)) for s in states]
    assert min(ends) > dc  # every sample clears it
    params = dataclasses.replace(model.params, obstacle_points=point[None, :])
    bad = [dataclasses.replace(m, params=params) if isinstance(m, ModelInfo) else m
           for m in msgs]
    c = vpc_clearance(_rec(meta, bad))
    assert c.verdict is Verdict.VIOLATED and -0.003 < c.margin < 0


def test_plan_missing_the_terminal_set_is_caught(short_run):
    meta, msgs = short_run
    step = [m for m in msgs if isinstance(m, ControllerStep)][2]
    U = step.decision["U"].copy()
    U[-1, 2] += 0.3  # the last (relaxed) move turns the camera away from S*
    dec = dict(step.decision, U=U)
    c = vpc_terminal_constraint(_rec(meta, _replace(msgs, ControllerStep, 2, decision=dec)))
    assert c.verdict is Verdict.VIOLATED and "recursive feasibility" in c.reason


def test_plan_whose_first_move_was_not_applied_is_caught(short_run):
    meta, msgs = short_run
    step = [m for m in msgs if isinstance(m, ControllerStep)][1]
    U = step.decision["U"].copy()
    U[0, 0] *= 0.5
    dec = dict(step.decision, U=U)
    c = vpc_terminal_constraint(_rec(meta, _replace(msgs, ControllerStep, 1, decision=dec)))
    assert c.verdict is Verdict.VIOLATED and "first move" in c.reason


def test_relaxed_move_in_a_tight_slot_is_caught(short_run):
    meta, msgs = short_run
    step = [m for m in msgs if isinstance(m, ControllerStep)][0]
    U = step.decision["U"].copy()
    U[3, 0] = 1.0  # slot 3 is tight: v <= 0.4
    dec = dict(step.decision, U=U)
    c = vpc_online_feasibility(_rec(meta, _replace(msgs, ControllerStep, 0, decision=dec)))
    assert c.verdict is Verdict.VIOLATED and "move bound" in c.reason


def test_failed_solve_is_flagged(short_run):
    from oatrace.core import SolverStats, SolveStatus

    meta, msgs = short_run
    step = [m for m in msgs if isinstance(m, ControllerStep)][1]
    st = SolverStats(solver=step.stats.solver, status=SolveStatus.ERROR)
    c = vpc_solver_status(_rec(meta, _replace(msgs, ControllerStep, 1, stats=st,
                                                fallback=True)))
    assert c.verdict is Verdict.VIOLATED


def test_inaccurate_solve_is_accepted_only_when_its_plan_rechecks(short_run):
    """The VPC policy: optimal, or inaccurate with the logged plan re-checked from the
    recorded numbers (move bounds, arc clearance, terminal set); never inaccurate as is."""
    from oatrace.core import SolverStats, SolveStatus

    meta, msgs = short_run
    step = [m for m in msgs if isinstance(m, ControllerStep)][0]
    st = SolverStats(solver=step.stats.solver, status=SolveStatus.INACCURATE)
    ok = vpc_solver_status(_rec(meta, _replace(msgs, ControllerStep, 0, stats=st)))
    assert ok.verdict is Verdict.HOLDS and "accepted after re-check" in ok.reason
    U = step.decision["U"].copy()
    U[3, 0] = 1.0  # a tight move beyond its bound: the plan does not re-check
    bad = vpc_solver_status(_rec(meta, _replace(msgs, ControllerStep, 0, stats=st,
                                                decision=dict(step.decision, U=U))))
    assert bad.verdict is Verdict.VIOLATED and "re-check fails" in bad.where


def test_unsolved_nmpc_step_is_not_accepted(short_run):
    from oatrace.core import SolverStats, SolveStatus

    meta, msgs = short_run
    step = [m for m in msgs if isinstance(m, ControllerStep)][2]
    st = SolverStats(solver=step.stats.solver, status=SolveStatus.NOT_SOLVED)
    c = vpc_solver_status(_rec(meta, _replace(msgs, ControllerStep, 2, stats=st)))
    assert c.verdict is Verdict.VIOLATED and "not accepted" in c.where


def test_logged_features_must_be_the_projection_of_the_states(short_run):
    meta, msgs = short_run
    f = [m for m in msgs if isinstance(m, Features)][-1]
    fake = f.desired.copy()  # claim convergence at the end
    c = vpc_convergence(_rec(meta, _replace(msgs, Features, len(
        [m for m in msgs if isinstance(m, Features)]) - 1, current=fake)))
    assert c.verdict is Verdict.VIOLATED and "projection" in c.reason


def test_committed_recordings_classification():
    """Omega_1 is stuck in front of the obstacle; Omega_2 and Omega_3 converge (recorded)."""
    r1, r3 = load(REC[1]), load(REC[3])
    c1 = vpc_stuck(r1)
    assert c1.verdict is Verdict.VIOLATED and c1.values["class"] == STUCK_CLASSES["stuck"]
    assert 0 <= c1.values["clearance_at_stall_m"] < 0.2  # right at the safety circle
    assert vpc_convergence(r1).verdict is Verdict.VIOLATED
    assert vpc_stuck(r3).values["class"] == STUCK_CLASSES["converged"]
    assert vpc_convergence(r3).verdict is Verdict.HOLDS


def test_a_converged_run_truncated_before_convergence_is_not_called_stuck():
    r3 = load(REC[3])
    msgs = [m for m in _messages(REC[3]) if getattr(m, "t_ns", 0) <= 20_000_000_000]
    c = vpc_stuck(recording_from_messages(msgs, r3.meta, None))
    assert c.verdict is Verdict.INCONCLUSIVE and c.values["class"] == STUCK_CLASSES["progressing"]


def test_stuck_detector_catches_a_stalled_tail():
    """Omega_3 with its last 12 s replaced by a robot that stops short of the goal."""
    r3 = load(REC[3])
    msgs = [m for m in _messages(REC[3]) if getattr(m, "t_ns", 0) <= 25_000_000_000]
    last = [m for m in msgs if isinstance(m, State)][-1]
    for i in range(1, 25):
        msgs.append(State(t_ns=last.t_ns + i * 500_000_000, robot=last.robot, z=last.z))
    c = vpc_stuck(recording_from_messages(msgs, r3.meta, None))
    assert c.verdict is Verdict.VIOLATED and c.values["class"] == STUCK_CLASSES["stuck"]


def _messages(path):
    from oatrace.record import iter_messages

    return iter_messages(path).messages


def test_check_of_a_vpc_recording_imports_no_solver_or_viewer(tmp_path):
    code = (
        "import sys\n"
        "from oatrace.cli.app import app\n"
        "try:\n"
        f"    app(['check', {str(REC[1])!r}, '--json', {str(tmp_path / 'v.json')!r}])\n"
        "except SystemExit as e:\n"
        "    pass\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('cvxpy', 'clarabel', 'casadi', 'rerun', 'matplotlib') or "
        "m.startswith(('oatrace.controllers', 'oatrace.sim', 'oatrace.models')))\n"
        "print('IMPORTED', bad)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert "IMPORTED []" in r.stdout, r.stdout + r.stderr
    assert (tmp_path / "v.json").read_text().count("vpc_stuck") == 1


# --------------------------------------------------------------------------- recorded knobs
# A recording must not be able to switch a check off through its own configuration keys.


def _with_extra(msgs, drop=(), **set_):
    """Copy of msgs whose ModelInfo params, as major 1's flat keys, have the keys in drop
    removed and set_ set (``__`` in a keyword stands for ``.``)."""
    out = []
    for m in msgs:
        if isinstance(m, ModelInfo):
            extra = {k: v for k, v in extra_from_params(m.params).items() if k not in drop}
            extra.update({k.replace("__", "."): np.array([float(v)]) for k, v in set_.items()})
            m = dataclasses.replace(m, params=params_from_extra(extra))
        out.append(m)
    return out


def test_missing_terminal_key_is_inconclusive_and_says_so():
    r2 = load(REC[2])
    assert vpc_terminal_constraint(r2).verdict is Verdict.HOLDS
    bad = _with_extra(_messages(REC[2]), drop=("controller.terminal",))
    c = vpc_terminal_constraint(recording_from_messages(bad, r2.meta, None))
    assert c.verdict is Verdict.INCONCLUSIVE
    assert "controller.terminal" in c.reason and "no (finite)" in c.reason
    # Omega_1 records terminal = 0: its legitimate "no terminal constraint" stays
    c1 = vpc_terminal_constraint(load(REC[1]))
    assert c1.verdict is Verdict.INCONCLUSIVE and "no terminal constraint" in c1.reason


def test_recorded_relax_cannot_widen_the_paper_bounds(short_run):
    meta, msgs = short_run
    step = [m for m in msgs if isinstance(m, ControllerStep)][0]
    U = step.decision["U"].copy()
    U[-1, 0] = 6.0  # a relaxed slot: v <= 10 x 0.4 = 4
    tampered = _replace(msgs, ControllerStep, 0, decision=dict(step.decision, U=U))
    assert vpc_online_feasibility(_rec(meta, tampered)).verdict is Verdict.VIOLATED
    # relax = 1e6 used to let this plan (and any other) pass
    c = vpc_online_feasibility(_rec(meta, _with_extra(tampered, controller__relax=1e6)))
    assert c.verdict is Verdict.VIOLATED and "controller.relax" in c.reason
    assert c.values["violations"] >= 1  # still checked against the 10x bounds
    # any factor above the paper's 10x is VIOLATED, even for an honest run
    c = vpc_online_feasibility(_rec(meta, _with_extra(msgs, controller__relax=11.0)))
    assert c.verdict is Verdict.VIOLATED and "exceeds the paper's 10x" in c.reason
    # below 1 (or not finite) the paper's 10x is used, and the reason says so
    for r in (0.5, -1.0, float("nan")):
        c = vpc_online_feasibility(_rec(meta, _with_extra(msgs, controller__relax=r)))
        assert c.verdict is Verdict.HOLDS and "10x used" in c.reason, (r, c.reason)
        c = vpc_online_feasibility(_rec(meta, _with_extra(tampered, controller__relax=r)))
        assert c.verdict is Verdict.VIOLATED, r


def test_recorded_stuck_knobs_cannot_switch_the_detector_off():
    from oatrace.analysis.certificates.vpc import STUCK_PROGRESS_MIN, STUCK_WINDOW_MAX_S

    assert STUCK_PROGRESS_MIN > 0 and STUCK_WINDOW_MAX_S > 0
    r1 = load(REC[1])
    msgs = _messages(REC[1])
    assert vpc_stuck(r1).verdict is Verdict.VIOLATED
    # rho <= 0 made "stalled" impossible: the stuck Omega_1 run read as still progressing
    for rho in (-1.0, 0.0, 1e-12, float("nan")):
        c = vpc_stuck(recording_from_messages(
            _with_extra(msgs, check__stuck_progress=rho), r1.meta, None))
        assert c.verdict is Verdict.VIOLATED, (rho, c.reason)
        assert c.values["class"] == STUCK_CLASSES["stuck"]
        assert "check.stuck_progress" in c.reason and "clamped" in c.reason
    # a window longer than the run made every run "shorter than the detector window"
    c = vpc_stuck(recording_from_messages(
        _with_extra(msgs, check__stuck_window_s=1e6), r1.meta, None))
    assert c.verdict is Verdict.VIOLATED and "check.stuck_window_s" in c.reason
