"""Damaged recordings through the CLI: verdicts on what is whole, one clear line, exit 2."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
from typer.testing import CliRunner

from oatrace.cli import app

ROOT = Path(__file__).resolve().parents[2]
REF = ROOT / "recordings" / "lti-single.mcap"
runner = CliRunner()


def test_file_cut_at_half_reports_truncation_and_verdicts(tmp_path):
    data = REF.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    r = runner.invoke(app, ["check", str(cut)])
    assert r.exit_code == 2, r.output
    assert "truncated at t=" in r.output and "Traceback" not in r.output
    assert "input_bounds" in r.output  # verdicts on the part that is whole


def test_flipped_byte_names_the_chunk_and_reads_the_rest(tmp_path):
    data = bytearray(REF.read_bytes())
    data[len(data) // 3] ^= 0xFF
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    r = runner.invoke(app, ["check", str(bad)])
    assert r.exit_code == 2, r.output
    assert "chunk" in r.output and "Traceback" not in r.output


def test_same_config_and_seed_give_identical_decoded_recordings(tmp_path, small_cfg):
    """Two MCAP runs of one config and seed decode to the same data (wall clock excluded)."""
    import oatrace
    from oatrace.record import McapRecorder
    from oatrace.sim import run_experiment

    paths = []
    for i in range(2):
        p = tmp_path / f"run{i}.mcap"
        with McapRecorder(str(p)) as rec:
            run_experiment(small_cfg, rec)
        paths.append(p)
    a, b = (oatrace.load(str(p)) for p in paths)
    assert set(a.topics) == set(b.topics)
    for topic in a.topics:
        fa, fb = a.topics[topic], b.topics[topic]
        wall = [c for c in fa.columns if c == "solve_time_s"]
        pd.testing.assert_frame_equal(fa.drop(columns=wall), fb.drop(columns=wall))
    assert [s.P.tolist() for s in a.sets["scenario0"]] == [
        s.P.tolist() for s in b.sets["scenario0"]
    ]
    assert a.config_toml == b.config_toml and a.meta["seed"] == b.meta["seed"]


def test_committed_reference_is_small():
    for p in (ROOT / "recordings").glob("*.mcap"):
        assert p.stat().st_size < 4_000_000, p  # "a few MB at most"


def test_view_replays_the_reference_into_runs(tmp_path, monkeypatch):
    """The default .rrd goes to runs/STEM.rrd (ignored by git), never beside the MCAP."""
    import pytest

    pytest.importorskip("rerun")
    src = tmp_path / "recordings" / "ref.mcap"
    src.parent.mkdir()
    shutil.copy(REF, src)
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["view", str(src)])
    assert r.exit_code == 0, r.output
    out = Path("runs") / "ref.rrd"
    assert (tmp_path / out).stat().st_size > 10_000
    assert f"wrote {out}" in r.stdout
    assert not (src.parent / "ref.rrd").exists()


def test_report_on_a_cut_file_is_one_line_exit_2(tmp_path):
    data = REF.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    r = runner.invoke(app, ["report", str(cut), "--out", str(tmp_path / "rep")])
    assert r.exit_code == 2 and "truncated at t=" in r.output and "Traceback" not in r.output
