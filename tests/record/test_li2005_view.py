"""The rerun view of the li2005 family: a 3-D scene of balls, cut-off spheres, arm,
platform and end-effector path, and the clearance panel."""

from __future__ import annotations

from pathlib import Path

import pytest

rr = pytest.importorskip("rerun", reason="rerun-sdk (the `viewer` extra) is not installed")
pytest.importorskip("pinocchio")

from oatrace.record.rerun_sink import RerunRecorder  # noqa: E402
from oatrace.sim import parse_experiment  # noqa: E402
from oatrace.sim.loop import prepare, run  # noqa: E402
from tests.record.test_rerun_views import entities, panels  # noqa: E402

SMALL = Path(__file__).resolve().parents[1] / "data" / "li2005_small.toml"


def test_the_li2005_view_draws_the_3d_scene(tmp_path):
    out = tmp_path / "li.rrd"
    cfg = parse_experiment(SMALL.read_text().replace("duration_s = 1.5", "duration_s = 0.1"),
                           origin="li2005_small")
    with RerunRecorder(str(out)) as sink:
        run(prepare(cfg), sink)
    ents = entities(out)
    for e in ("/world3d/obstacles", "/world3d/cutoff", "/world3d/desired",
              "/world3d/end_effector",
              "/plots/li2005/clearance/floor_ball", "/plots/li2005/clearance/arm_ball",
              "/plots/li2005/sigma_min"):
        assert e in ents, e
    assert "Ellipsoids3D:half_sizes" in ents["/world3d/obstacles"]
    ps = panels(out)
    assert "Robot, balls and path (3-D, z up) [m] @ /world3d" in ps
    assert "Clearance of the closest point to each ball [m] @ /plots/li2005/clearance" in ps
    assert any(p.startswith("sigma_min(J) [-] @ /plots/li2005") for p in ps), ps


def test_arm_and_platform_are_drawn_when_recorded(tmp_path):
    """A recording whose steps carry ``frames`` and ``platform`` gets the arm and the box."""
    import dataclasses

    from oatrace.analysis.certificates.li2005 import frames
    from oatrace.trace import ControllerStep, MemoryRecorder, ModelInfo, State

    cfg = parse_experiment(SMALL.read_text().replace("duration_s = 1.5", "duration_s = 0.05"),
                           origin="li2005_small")
    mem = MemoryRecorder()
    with mem:
        run(prepare(cfg), mem)
    p = next(m for m in mem.messages if isinstance(m, ModelInfo)).params
    states = {m.t_ns: m.z for m in mem.messages if isinstance(m, State)}
    msgs = [dataclasses.replace(m, decision={
        **m.decision, "frames": frames(p, states[m.t_ns][None, :11])[0].ravel(),
        "platform": states[m.t_ns][:3]}) if isinstance(m, ControllerStep) else m
        for m in mem.messages]
    out = tmp_path / "arm.rrd"
    assert mem.meta is not None
    with RerunRecorder(str(out)) as sink:
        sink.open(mem.meta)
        for m in msgs:
            sink.write(m)
    ents = entities(out)
    assert "LineStrips3D:strips" in ents["/world3d/arm"]
    assert "LineStrips3D:strips" in ents["/world3d/platform"]
