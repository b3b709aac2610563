"""VPC recordings: Features/Disc round trip, reader columns, rerun view and report figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from oatrace.record import load
from oatrace.trace import Disc, Features, World, decode, encode, schema_name

ROOT = Path(__file__).resolve().parents[2]
REC3 = ROOT / "recordings" / "vpc2020-omega3.mcap"


def test_features_and_discs_round_trip():
    f = Features(t_ns=5, robot="r", current=np.arange(8.0), desired=np.ones(8),
                 depth=np.arange(4.0), camera=np.array([1.0, 2.0, 0.3]),
                 predicted=np.arange(16.0).reshape(2, 8))
    g = decode(schema_name(f), encode(f).SerializeToString())
    for a in ("current", "desired", "depth", "camera", "predicted"):
        np.testing.assert_array_equal(getattr(g, a), getattr(f, a))
    w = World(lower=np.zeros(2), upper=np.ones(2), obstacles=(), scenarios=(0,),
              robot_radius=0.0, start=np.zeros(4), goal=np.zeros(3),
              discs=(Disc(scenario=0, name="o", center=np.array([1.0, 2.0]), radius=0.5,
                          safety_radius=0.9),))
    w2 = decode(schema_name(w), encode(w).SerializeToString())
    assert w2.discs[0].name == "o" and w2.discs[0].safety_radius == 0.9
    np.testing.assert_array_equal(w2.discs[0].center, [1.0, 2.0])


def test_reader_feature_columns():
    rec = load(REC3)
    f = rec.features()
    assert {"X1", "Y4", "X1_des", "depth4", "x_c", "theta_c"} <= set(f.columns)
    assert len(f) == len(rec.states())
    assert rec.world.discs[0].safety_radius == pytest.approx(1.4)
    steps = rec.steps()
    assert {"terminal_margin", "clearance_margin", "N_m"} <= set(steps.columns)
    plans = rec.plans()
    assert {"v", "omega_p", "v_hi", "omega_p_lo"} <= set(plans.columns)
    assert len(plans) == 15 * len(steps) and plans["move"].max() == 14
    assert len(rec.prediction_messages["robot0"]) == len(steps)


def test_view_writes_the_image_plane(tmp_path):
    pytest.importorskip("rerun")
    from oatrace.record.view import view

    out = view(str(REC3), rrd_out=str(tmp_path / "v.rrd"))
    assert Path(out).stat().st_size > 50_000


def test_report_draws_the_vpc_figures(tmp_path):
    pytest.importorskip("matplotlib")
    from oatrace.analysis.report import write_report

    md = Path(write_report(str(REC3), str(tmp_path)))
    text = md.read_text()
    for png in ("fig_vpc_map.png", "fig_vpc_features.png", "fig_vpc_signals.png",
                "fig_vpc_inputs.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG" and png in text
    assert "| vpc_stuck | holds |" in text
