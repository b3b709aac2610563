from pathlib import Path

import pytest
from typer.testing import CliRunner

from oatrace.cli import app

ROOT = Path(__file__).resolve().parents[2]


def test_report_writes_figures_and_certificate_table(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "rep"
    r = CliRunner().invoke(
        app, ["report", str(ROOT / "recordings/lti-single.mcap"), "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    md = (out / "report.md").read_text()
    for png in ("fig_path.png", "fig_inputs.png", "fig_membership.png", "fig_speed.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png in md
    assert "| obstacle_clearance | holds |" in md and "| uub | holds |" in md
