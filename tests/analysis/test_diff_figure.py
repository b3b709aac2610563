"""``oatrace diff A B --figure``: both runs overlaid, the first divergence marked."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

from oatrace.analysis.diff import first_divergence
from oatrace.analysis.diff_figure import DIVERGENCE_GID, diff_figure, write_diff_figure
from oatrace.record.reader import load

ROOT = Path(__file__).resolve().parents[2]
GOOD = ROOT / "recordings" / "lti-single.mcap"
TAMPERED = ROOT / "recordings" / "lti-single-tampered.mcap"
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def runs():
    return load(str(GOOD)), load(str(TAMPERED))


def _first_tampered_time(a, b) -> float:
    """The first state sample the tampering moved (make_tampered.py: t = 40..41 s)."""
    sa, sb = a.states(), b.states()
    cols = [c for c in sa.columns if c not in ("t_ns", "t")]
    moved = (sa[cols] != sb[cols]).any(axis=1)
    return float(sa["t"][moved].iloc[0])


def _marks(fig) -> list:
    return fig.findobj(lambda art: art.get_gid() == DIVERGENCE_GID)


def test_first_divergence_is_the_first_tampered_sample(runs):
    a, b = runs
    t0 = _first_tampered_time(a, b)
    assert t0 == pytest.approx(40.0)
    assert first_divergence(a, b) == t0
    assert first_divergence(b, a) == t0
    assert first_divergence(a, a) is None


def test_different_runs_give_a_png_with_the_divergence_marked(runs, tmp_path):
    a, b = runs
    out = tmp_path / "sub" / "diff.png"
    t_div = write_diff_figure(a, b, out, names=("lti-single", "tampered"))
    assert t_div == _first_tampered_time(a, b)
    assert out.read_bytes()[:8] == PNG

    fig, t = diff_figure(a, b)
    assert t == t_div
    marks = _marks(fig)
    vlines = [m for m in marks if hasattr(m, "get_xdata") and len(m.get_xdata()) == 2
              and m.get_xdata()[0] == m.get_xdata()[1]]
    assert vlines and all(v.get_xdata()[0] == t_div for v in vlines)  # on every time axis
    texts = [m for m in marks if hasattr(m, "get_text")]
    assert any(f"t = {t_div:g} s" in m.get_text() for m in texts)  # labelled with its time
    labels = {ax.get_xlabel() for ax in fig.axes} | {ax.get_ylabel() for ax in fig.axes}
    assert {"x [m]", "y [m]", "time [s]"} <= labels
    assert any(lbl.startswith("membership index k(t)") for lbl in labels)
    assert all("[" in lbl for lbl in labels if lbl)  # every axis label has a unit


def test_identical_runs_have_no_divergence_marker(runs, tmp_path):
    a, _ = runs
    fig, t = diff_figure(a, a)
    assert t is None
    assert _marks(fig) == []
    assert write_diff_figure(a, a, tmp_path / "same.png") is None
    assert (tmp_path / "same.png").read_bytes()[:8] == PNG


def test_the_cli_option_writes_the_figure(tmp_path):
    from typer.testing import CliRunner

    from oatrace.cli.app import app

    out = tmp_path / "d.png"
    res = CliRunner().invoke(app, ["diff", str(GOOD), str(TAMPERED), "--figure", str(out)])
    assert res.exit_code == 1, res.output  # the runs differ
    assert f"wrote {out}" in res.output.replace("\n", "")
    assert "t=40 s" in res.output
    assert out.read_bytes()[:8] == PNG
