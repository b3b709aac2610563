"""The rerun view of the li2005 family: a 3-D scene of balls, cut-off spheres, arm,
platform, the platform's and the end effector's paths, as the main panel; the clearance
and sigma_min panels; the arm joints' units."""

from __future__ import annotations

from pathlib import Path

import pytest

rr = pytest.importorskip("rerun", reason="rerun-sdk (the `viewer` extra) is not installed")
pytest.importorskip("pinocchio")

from oatrace.record.rerun_sink import RerunRecorder  # noqa: E402
from oatrace.sim import parse_experiment  # noqa: E402
from oatrace.sim.loop import prepare, run  # noqa: E402
from tests.record.test_rerun_views import entities, layout, panels  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SMALL = ROOT / "tests" / "data" / "li2005_small.toml"


def test_the_li2005_view_draws_the_3d_scene(tmp_path):
    out = tmp_path / "li.rrd"
    cfg = parse_experiment(SMALL.read_text().replace("duration_s = 1.5", "duration_s = 0.1"),
                           origin="li2005_small")
    with RerunRecorder(str(out)) as sink:
        run(prepare(cfg), sink)
    ents = entities(out)
    for e in ("/world3d/obstacles", "/world3d/cutoff", "/world3d/desired",
              "/world3d/end_effector", "/world3d/arm", "/world3d/platform",
              "/world3d/base_trail",
              "/plots/li2005/clearance/floor_ball", "/plots/li2005/clearance/arm_ball",
              "/plots/li2005/sigma_min"):
        assert e in ents, e
    assert "Ellipsoids3D:half_sizes" in ents["/world3d/obstacles"]
    assert "LineStrips3D:strips" in ents["/world3d/arm"]
    ps = panels(out)
    assert "Arm, platform, paths and balls (3-D, z up) [m] @ /world3d" in ps
    assert "Clearance of the closest point to each ball [m] @ /plots/li2005/clearance" in ps
    assert "sigma_min(J), J = dx/dq [m/rad] @ /plots/li2005/sigma_min" in ps
    # the 3-D view is the main panel: the left column, twice as wide as the right one
    top = layout(out)
    assert top.startswith("Horizontal[2:1](Arm, platform, paths and balls (3-D, z up) [m], "
                          "Vertical(Map [m], "), top
    # revolute joints: q_i in rad with the platform angles, dq_i in rad/s with the wheel rates
    assert "States phi_m, phi_r, beta_r, phi_L, phi_R, q1, q2, q3, q4 [rad] @ /plots/state" in ps
    assert "States dphi_L, dphi_R, dq1, dq2, dq3, dq4 [rad/s] @ /plots/state" in ps
    assert not any("[-] @ /plots/state" in x for x in ps), ps


def test_the_arm_drawn_is_the_checkers_kinematics():
    """`arm_points` (the view, from the recorded states) == the checker's `frames`."""
    import numpy as np

    from oatrace.analysis.certificates.li2005 import frames
    from oatrace.record.reader import load
    from oatrace.record.rerun_views.li2005 import N_XI, arm_points

    rec = load(str(ROOT / "recordings" / "li2005-manipulator.mcap"))
    robot, model = next(iter(rec.models.items()))
    p = model.params
    Z = rec.states(robot)[list(model.state_names)].to_numpy(float)
    Z = Z[::97, : N_XI + len(p.geometry.dh)]
    assert len(Z) > 30 and np.ptp(Z[:, N_XI:], axis=0).min() > 0.05  # the joints move
    np.testing.assert_allclose(arm_points(p, Z), frames(p, Z), atol=1e-12)
    # and its tip is the recorded end effector x of the controller steps
    steps = rec.steps(robot)
    st = rec.states(robot)
    at = steps.set_index("t_ns")[["x[0]", "x[1]", "x[2]"]]
    common = st["t_ns"].isin(at.index).to_numpy()
    Zc = st[list(model.state_names)].to_numpy(float)[common][:, : N_XI + len(p.geometry.dh)]
    X = at.loc[st["t_ns"][common]].to_numpy()
    assert len(X) > 1000
    np.testing.assert_allclose(arm_points(p, Zc)[:, -1], X, atol=1e-6)


def test_a_prismatic_joint_would_be_in_metres(monkeypatch):
    """The units of q_i / dq_i follow the joint's kind, not the name."""
    from oatrace.record.reader import load
    from oatrace.record.rerun_views import li2005 as view

    rec = load(str(ROOT / "recordings" / "li2005-manipulator.mcap"))
    model = next(iter(rec.models.values()))
    canvas = view.Canvas(rr.RecordingStream("units"), models={"r": model})
    v = view.Li2005View(canvas)
    assert [v.unit_of(n) for n in ("q1", "dq4", "tau_2", "x_m", "q5")] == \
        ["rad", "rad/s", "N m", "m", "-"]
    monkeypatch.setattr(view, "joint_kinds", lambda p: ("revolute", "prismatic", "revolute",
                                                        "revolute"))
    assert [v.unit_of(n) for n in ("q1", "q2", "dq2", "tau_2", "tau_3", "tau_L")] == \
        ["rad", "m", "m/s", "N", "N m", "N m"]
