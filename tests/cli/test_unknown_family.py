"""`oatrace check` / `oatrace report` / `pytest --oatrace` on a recording of an unknown
controller family: one clear line and exit 2 (never the LTI suite or figures)."""

from __future__ import annotations

import importlib.util
from importlib.metadata import entry_points
from pathlib import Path

import pytest
from typer.testing import CliRunner

from oatrace.cli import app
from oatrace.record import McapRecorder
from oatrace.trace import RunMeta
from tests.analysis import _scene as S

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[2]
runner = CliRunner()


def _write(path: Path, extra: dict[str, str]) -> Path:
    meta = RunMeta(experiment="synthetic", seed=0, config_toml="", config_hash="0",
                   extra=extra)
    with McapRecorder(str(path)) as r:
        r.open(meta)
        for m in S.run(steps=20):
            r.write(m)
    return path


@pytest.fixture(scope="module")
def nope(tmp_path_factory) -> Path:
    return _write(tmp_path_factory.mktemp("fam") / "nope.mcap", {"controller": "nope"})


def _one_error(r, needle: str) -> str:
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.exit_code == 2, (r.exit_code, r.stderr)
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert needle in lines[0] and "Traceback" not in r.stderr
    return lines[0]


def test_check_unknown_family_exits_2(nope):
    r = runner.invoke(app, ["check", str(nope)])
    line = _one_error(r, "unknown controller family 'nope'")
    assert "nope.mcap" in line and "settheoretic-lti" in line
    assert "input_bounds" not in r.stdout  # no suite was run


def test_check_missing_family_exits_2_and_still_checks_the_others(tmp_path):
    bare = _write(tmp_path / "bare.mcap", {})
    ref = ROOT / "recordings" / "lti-single.mcap"
    r = runner.invoke(app, ["check", str(ref), str(bare)])
    _one_error(r, "metadata 'controller' missing")
    assert "lti-single.mcap" in r.stdout and "membership_claims" in r.stdout


def test_report_unknown_family_exits_2(nope, tmp_path):
    if importlib.util.find_spec("matplotlib") is None:
        pytest.skip("the 'report' extra (matplotlib) is not installed")
    r = runner.invoke(app, ["report", str(nope), "--out", str(tmp_path / "rep")])
    _one_error(r, "unknown controller family 'nope'")


def test_pytest_plugin_unknown_family_is_one_failing_item(pytester, nope):
    (pytester.path / "nope.mcap").write_bytes(nope.read_bytes())
    args = ["-W", "ignore::pytest.PytestAssertRewriteWarning"]
    if not [ep for ep in entry_points(group="pytest11") if ep.value == "oatrace.pytest_plugin"]:
        args += ["-p", "oatrace.pytest_plugin"]
    res = pytester.runpytest(*args, "--oatrace", "nope.mcap")
    res.assert_outcomes(failed=1)
    out = res.stdout.str()
    assert "nope.mcap::family" in out and "unknown controller family 'nope'" in out
