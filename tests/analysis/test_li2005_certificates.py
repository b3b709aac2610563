"""The li2005 certificates on a short simulated run, and a violating recording for each."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from oatrace.analysis.certificates import SUITES, Verdict
from oatrace.analysis.certificates.li2005 import (
    clearances,
    frames,
    jacobian_sigma_min,
    li2005_clearance,
    li2005_nonholonomic,
    li2005_singularity,
    li2005_torques,
    li2005_tracking,
)
from oatrace.record import recording_from_messages
from oatrace.sim import parse_experiment
from oatrace.sim.loop import prepare, run
from oatrace.trace import ControllerStep, Input, MemoryRecorder, ModelInfo, State

SMALL = Path(__file__).resolve().parents[1] / "data" / "li2005_small.toml"


def _run(**replace: str) -> MemoryRecorder:
    src = SMALL.read_text()
    for old, new in replace.items():
        assert old in src, old
        src = src.replace(old, new)
    mem = MemoryRecorder()
    with mem:
        run(prepare(parse_experiment(src, origin="li2005_small")), mem)
    return mem


def _rec(msgs, meta):
    return recording_from_messages(list(msgs), dict(meta), None, ())


@pytest.fixture(scope="module")
def small() -> MemoryRecorder:
    return _run()


def _meta(mem: MemoryRecorder) -> dict[str, str]:
    assert mem.meta is not None
    return {"controller": "li2005", **mem.meta.extra}


def test_the_small_run_certifies(small):
    rec = _rec(small.messages, _meta(small))
    verdicts = {fn.__name__: fn(rec) for fn in SUITES["li2005"]}
    for name in ("completeness", "input_bounds", "li2005_clearance", "li2005_nonholonomic",
                 "li2005_tracking", "li2005_singularity", "li2005_torques",
                 "li2005_solver_status"):
        assert verdicts[name].verdict is Verdict.HOLDS, (name, verdicts[name].reason)
    tr = verdicts["li2005_tracking"]
    assert 0 < tr.values["ultimate_bound_m"] <= 0.05
    assert verdicts["li2005_clearance"].values["min_clearance_m"] > 0.3


def test_recomputed_kinematics_match_the_model(small):
    """The checker's own FK and Jacobian agree with Pinocchio's through the recorded values."""
    model = next(m for m in small.messages if isinstance(m, ModelInfo))
    p = model.params
    states = [m for m in small.messages if isinstance(m, State)]
    steps = [m for m in small.messages if isinstance(m, ControllerStep)]
    Z = np.array([s.z for s in states[: len(steps)]])
    X = frames(p, Z[:, :11])[:, -1]
    np.testing.assert_allclose(X, np.array([s.decision["x"] for s in steps]), atol=1e-12)
    sig = jacobian_sigma_min(p, Z[:, :11])
    np.testing.assert_allclose(sig, [s.decision["sigma_min"][0] for s in steps], atol=1e-7)
    # the planner's closest point is never closer than the checker's closest body
    C, _ = clearances(p, Z[:, :11])
    d = np.array([s.decision["distance"] for s in steps])
    assert np.all(C.min(axis=1) <= d.min(axis=1) + 1e-9)


def test_a_ball_on_the_robot_violates_clearance():
    mem = _run(**{"center = [1.13, 0.93, 0.2]": "center = [0.3, 0.5, 0.9]"})
    c = li2005_clearance(_rec(mem.messages, _meta(mem)))
    assert c.verdict is Verdict.VIOLATED and c.margin < 0 and "arm_ball" not in (c.where or "")


def test_a_slipping_platform_violates_the_nonholonomic_constraint(small):
    out, k = [], 0
    for m in small.messages:
        if isinstance(m, State):
            z = m.z.copy()
            z[0] += 0.002 * k * np.sin(z[2]) * -1  # a lateral drift of 0.4 m/s
            z[1] += 0.002 * k * np.cos(z[2])
            k += 1
            m = dataclasses.replace(m, z=z)
        out.append(m)
    c = li2005_nonholonomic(_rec(out, _meta(small)))
    assert c.verdict is Verdict.VIOLATED and "axle lateral" in (c.where or "")
    assert li2005_nonholonomic(_rec(small.messages, _meta(small))).verdict is Verdict.HOLDS


def test_a_path_the_robot_does_not_follow_violates_tracking(small):
    out = [dataclasses.replace(m, decision={**m.decision, "x_d": m.decision["x_d"] + 0.1})
           if isinstance(m, ControllerStep) else m for m in small.messages]
    c = li2005_tracking(_rec(out, _meta(small)))
    assert c.verdict is Verdict.VIOLATED and c.values["ultimate_bound_m"] > 0.1
    # a logged end effector that is not the one of the logged configuration
    bad = [dataclasses.replace(m, decision={**m.decision, "x": m.decision["x"] + 1e-3})
           if isinstance(m, ControllerStep) else m for m in small.messages]
    c = li2005_tracking(_rec(bad, _meta(small)))
    assert c.verdict is Verdict.VIOLATED and "recomputed" in c.reason


def test_an_arm_pointing_up_violates_the_singularity_margin():
    """q2 = pi/2 - 0.01, q3 = q4 = 0: the arm almost straight up can hardly move the end
    effector vertically (exactly up is refused when the experiment is parsed)."""
    mem = _run(**{"0.0, 0.0, 0.0, 0.6, -1.2, 0.3,": "0.0, 0.0, 0.0, 1.5607963267948966, 0.0, 0.0,"})
    c = li2005_singularity(_rec(mem.messages, _meta(mem)))
    assert c.verdict is Verdict.VIOLATED and c.values["sigma_min"] < 0.02
    from oatrace.core import ConfigError

    with pytest.raises(ConfigError, match="singular configuration"):
        _run(**{"0.0, 0.0, 0.0, 0.6, -1.2, 0.3,": "0.0, 0.0, 0.0, 1.5707963267948966, 0.0, 0.0,"})


def test_torques_beyond_the_limits_violate(small):
    out = [dataclasses.replace(m, u=m.u * 0 + 1e3) if isinstance(m, Input) else m
           for m in small.messages]
    c = li2005_torques(_rec(out, _meta(small)))
    assert c.verdict is Verdict.VIOLATED and c.values["peak_tau_L_Nm"] == 1e3
    ok = li2005_torques(_rec(small.messages, _meta(small)))
    assert ok.verdict is Verdict.HOLDS and 0 < ok.values["peak_tau_2_Nm"] <= 150


def test_no_li2005_params_is_inconclusive(small):
    out = [m for m in small.messages if not isinstance(m, ModelInfo)]
    for fn in (li2005_clearance, li2005_nonholonomic, li2005_tracking, li2005_singularity,
               li2005_torques):
        assert fn(_rec(out, _meta(small))).verdict is Verdict.INCONCLUSIVE
