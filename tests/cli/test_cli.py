"""The command line as a user meets it: exit codes, one-line errors, nothing written."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from oatrace.cli import app

ROOT = Path(__file__).resolve().parents[2]
runner = CliRunner()


def test_help_of_every_command_has_an_example():
    for cmd in ("run", "sweep", "check", "view", "report", "list", "diff", "reproduce"):
        r = runner.invoke(app, [cmd, "--help"])
        assert r.exit_code == 0, r.output
        assert "Example: oatrace" in r.output


def test_list_shows_descriptions(monkeypatch):
    monkeypatch.chdir(ROOT)
    r = runner.invoke(app, ["list"])
    assert r.exit_code == 0 and "lti-single" in r.output and "double integrator" in r.output


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[experiment\nname='x'", "malformed TOML"),
        (
            (ROOT / "tests/data/small.toml")
            .read_text()
            .replace("start = [6.5, 1.5", "start = [4.0, 4.0"),
            "inside obstacle",
        ),
    ],
)
def test_run_bad_config_exit_2_nothing_written(tmp_path, monkeypatch, text, needle):
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    r = runner.invoke(app, ["run", str(cfg), "--out", str(tmp_path / "out.mcap")])
    assert r.exit_code == 2
    assert needle in r.output and "Traceback" not in r.output
    assert not (tmp_path / "out.mcap").exists() and not (tmp_path / "runs").exists()


def test_run_unknown_experiment(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    r = runner.invoke(app, ["run", "no-such-experiment", "--out", str(tmp_path / "x.mcap")])
    assert r.exit_code == 2 and "unknown experiment" in r.output
    assert not (tmp_path / "x.mcap").exists()


def test_check_missing_file_exit_2(tmp_path):
    r = runner.invoke(app, ["check", str(tmp_path / "nope.mcap")])
    assert r.exit_code == 2 and "no such file" in r.output


def test_check_garbage_file_exit_2_no_traceback(tmp_path):
    p = tmp_path / "garbage.mcap"
    p.write_bytes(b"this is not an mcap file at all" * 10)
    r = runner.invoke(app, ["check", str(p)])
    assert r.exit_code == 2 and "Traceback" not in r.output


def test_check_imports_no_solver_or_viewer(small_mcap, tmp_path):
    """`oatrace check` must not lean on the code that produced the run (SPEC §2)."""
    code = (
        "import sys\n"
        "from oatrace.cli.app import app\n"
        "try:\n"
        f"    app([ 'check', {str(small_mcap)!r}, '--json', {str(tmp_path / 'v.json')!r}])\n"
        "except SystemExit as e:\n"
        "    code = e.code\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('cvxpy', 'clarabel', 'casadi', 'nlopt', 'rerun', 'matplotlib'))\n"
        "print('IMPORTED', bad)\n"
        "sys.exit(code)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert "IMPORTED []" in r.stdout, r.stdout + r.stderr
    assert r.returncode == 0, r.stdout + r.stderr
    verdicts = json.loads((tmp_path / "v.json").read_text())
    assert verdicts  # the JSON holds the verdicts of the run


def test_run_small_end_to_end(tmp_path, monkeypatch, small_cfg):
    pytest.importorskip("cvxpy")
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "small.mcap"
    r = runner.invoke(
        app, ["run", str(ROOT / "tests/data/small.toml"), "--out", str(out), "--no-rrd"]
    )
    assert r.exit_code == 0, r.output
    assert out.exists() and "holds" in r.output


@pytest.mark.parametrize("name", ["franze2015", "lti-single", "franze2015-lti", "vpc2020-omega1",
                                  "vpc2020-omega2", "vpc2020-omega3"])
def test_reproduce_re_runs_the_recorded_design(tmp_path, name):
    """Default reproduce: the online loop on the design stored in the file — the same data
    on any machine (identical, or within the stated tolerance), never a redesign. These are
    CI's reproduction of the references (.ci/run runs no reproduce of its own)."""
    pytest.importorskip("cvxpy")
    out = tmp_path / "repro.mcap"
    r = runner.invoke(app, ["reproduce", str(ROOT / f"recordings/{name}.mcap"), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "online loop on the recorded design" in r.output
    assert "identical data" in r.output or "same data within atol" in r.output


def test_reproduce_names_the_first_divergence(tmp_path):
    """A recording whose states were moved cannot be reproduced: exit 1, divergence named."""
    pytest.importorskip("cvxpy")
    r = runner.invoke(app, ["reproduce", str(ROOT / "recordings/lti-single-tampered.mcap"),
                            "--out", str(tmp_path / "r.mcap")])
    assert r.exit_code == 1, r.output
    assert "first divergence: /robot/robot0/state" in r.output and "t=40" in r.output


def test_reproduce_refuses_a_damaged_file_before_re_running(tmp_path):
    cut = tmp_path / "cut.mcap"
    data = (ROOT / "recordings/lti-single.mcap").read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    r = runner.invoke(app, ["reproduce", str(cut), "--out", str(tmp_path / "r.mcap")])
    assert r.exit_code == 2
    assert not (tmp_path / "r.mcap").exists()


def test_reproduce_redesign_compares_as_a_design(tmp_path):
    pytest.importorskip("cvxpy")
    r = runner.invoke(app, ["reproduce", str(ROOT / "recordings/lti-single.mcap"), "--redesign",
                            "--out", str(tmp_path / "r.mcap")])
    assert r.exit_code == 0, r.output
    assert "offline design recomputed" in r.output
    assert "verdicts: " in r.output and "all unchanged" in r.output
    assert "same design within tolerance" in r.output


def test_diff_finds_the_tampered_states():
    r = runner.invoke(
        app,
        [
            "diff",
            str(ROOT / "recordings/lti-single.mcap"),
            str(ROOT / "recordings/lti-single-tampered.mcap"),
        ],
    )
    assert r.exit_code == 1
    assert "/robot/robot0/state: 3 rows differ in 'y', first at t=40" in r.output
