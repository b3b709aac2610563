"""Seeded generated scenes of every family, end to end (issue 16): each one designs, runs and
certifies (every certificate holds), or is refused with one line naming the reason. Small
scenes (``SMALL`` knobs) keep this fast; the seeds are the first of each small preset (two
for LTI and VPC), not picked: benchmarks/bench_scenes.py runs >= 100 full-size scenes per family.
The second LTI scene (seed 1, these knobs) is the one tests/sim/test_scenes.py runs through
``oatrace run`` and ``oatrace check`` with the same outcome asserted; it is not designed twice."""

from __future__ import annotations

from pathlib import Path

import pytest

from oatrace.analysis.certificates import Verdict
from oatrace.analysis.check import check_paths
from oatrace.core import OatraceError
from oatrace.record import McapRecorder
from oatrace.sim import parse_experiment, prepare, run
from oatrace.sim.scenes import generate

SMALL: dict[str, dict[str, object]] = {
    "settheoretic-lti": {"env": (12.0, 12.0), "n_boxes": 1, "duration_s": 150.0,
                         "hold_s": 5.0},
    "vpc": {"duration_s": 45.0},
    "settheoretic-switching": {"env": (8.0, 8.0), "n_boxes": (1, 1), "radius": 0.2,
                               "ring_offset": 0.6, "saturation_tol": 0.1, "max_sets": 400,
                               "duration_s": 80.0, "hold_s": 5.0},
}
SOLVER_TEXT = ("Try another solver", "verbose=True", "Solver '", "Traceback", "CLARABEL'")

CASES = [("settheoretic-lti", 0), ("vpc", 0), ("vpc", 1), ("settheoretic-switching", 0)]
# vpc seed 0: every solve from the shifted plan was infeasible before the restarts (140 of 140)

@pytest.mark.parametrize(("family", "seed"), CASES)
def test_a_generated_scene_is_certified_or_refused_with_a_reason(family, seed, tmp_path: Path):
    pytest.importorskip("cvxpy" if family.startswith("settheoretic") else "casadi")
    cfg = parse_experiment(generate(family, seed, **SMALL[family]), origin=f"scene-{seed}")
    try:
        prep = prepare(cfg)
        out = tmp_path / "scene.mcap"
        with McapRecorder(str(out)) as rec:
            run(prep, rec)
    except OatraceError as e:  # a refusal: one line, the scene's terms, no solver text
        msg = str(e)
        assert msg and "\n" not in msg and not any(t in msg for t in SOLVER_TEXT), msg
        return
    (res,) = check_paths([out])
    bad = [f"{c.name}: {c.verdict.value} ({c.reason})" for c in res.certificates
           if c.verdict is not Verdict.HOLDS]
    assert res.certificates and not res.problems and not bad, bad or res.problems
