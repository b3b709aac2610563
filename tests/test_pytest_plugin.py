"""The pytest plugin (``pytest --oatrace PATH``) and the documented CI workflow example."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from oatrace.analysis.certificates import Verdict
from oatrace.analysis.check import check_paths

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]
RECORDINGS = ROOT / "recordings"
GOOD = RECORDINGS / "lti-single.mcap"
TAMPERED = RECORDINGS / "lti-single-tampered.mcap"


def _plugin_args() -> list[str]:
    """``-p oatrace.pytest_plugin`` only when the pytest11 entry point is not installed.

    The in-process run marks the installed plugin's package for assertion rewriting,
    which warns that ``oatrace`` is already imported (by this process): expected here.
    """
    eps = [ep for ep in entry_points(group="pytest11") if ep.value == "oatrace.pytest_plugin"]
    quiet = ["-W", "ignore::pytest.PytestAssertRewriteWarning"]
    return quiet if eps else [*quiet, "-p", "oatrace.pytest_plugin"]


@pytest.fixture(scope="module")
def verdicts() -> dict[str, dict[str, object]]:
    """What `oatrace check` finds: {file name: {certificate: Certificate}}."""
    return {r.name: {c.name: c for c in r.certificates} for r in check_paths([GOOD, TAMPERED])}


def _copy(pytester: pytest.Pytester, *srcs: Path) -> None:
    for s in srcs:
        shutil.copyfile(s, pytester.path / s.name)


def _count(certs: dict[str, object]) -> tuple[int, int]:
    held = sum(c.verdict is Verdict.HOLDS for c in certs.values())
    return held, len(certs) - held


def test_entry_point_is_declared():
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert "[project.entry-points.pytest11]" in text
    assert 'oatrace = "oatrace.pytest_plugin"' in text


def test_inert_without_the_option(pytester: pytest.Pytester):
    _copy(pytester, GOOD)
    pytester.makepyfile("def test_one():\n    assert True\n")
    res = pytester.runpytest(*_plugin_args())
    res.assert_outcomes(passed=1)
    assert "oatrace:" not in res.stdout.str()


def test_import_is_light():
    """Loading the plugin (as every pytest run does once installed) imports no analysis."""
    code = (
        "import sys, oatrace.pytest_plugin\n"
        "bad = [m for m in ('oatrace.analysis', 'oatrace.record', 'pandas', 'matplotlib',"
        " 'cvxpy', 'rerun') if m in sys.modules]\n"
        "sys.exit(str(bad) if bad else 0)\n"
    )
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=ROOT)


def test_expect_without_paths_is_a_usage_error(pytester: pytest.Pytester):
    res = pytester.runpytest(*_plugin_args(), "--oatrace-expect", str(RECORDINGS / "expected.json"))
    assert res.ret == pytest.ExitCode.USAGE_ERROR
    assert "--oatrace-expect needs --oatrace" in res.stderr.str()


def test_a_holding_recording_gives_one_passed_item_per_certificate(pytester, verdicts):
    _copy(pytester, GOOD)
    held, other = _count(verdicts[GOOD.name])
    assert held >= 9  # the reference run: every set-theoretic certificate holds
    res = pytester.runpytest(*_plugin_args(), "-v", "--oatrace", GOOD.name)
    res.assert_outcomes(passed=held, failed=other)
    res.stdout.fnmatch_lines(["*lti-single.mcap::obstacle_clearance PASSED*"])


def test_a_tampered_recording_fails_with_verdict_margin_and_where(pytester, verdicts):
    _copy(pytester, TAMPERED)
    held, other = _count(verdicts[TAMPERED.name])
    res = pytester.runpytest(*_plugin_args(), "--oatrace", TAMPERED.name)
    res.assert_outcomes(passed=held, failed=other)
    out = res.stdout.str()
    c = verdicts[TAMPERED.name]["obstacle_clearance"]
    assert c.verdict is Verdict.VIOLATED
    assert "lti-single-tampered.mcap::obstacle_clearance" in out
    assert "obstacle_clearance: VIOLATED" in out
    assert f"worst margin: {c.margin:.6g}" in out
    assert c.where and c.where in out
    assert c.reason in out
    assert "Traceback" not in out


def test_expected_verdicts_make_the_tampered_items_pass(pytester, verdicts):
    _copy(pytester, GOOD, TAMPERED)
    exp = {name: {k: c.verdict.value for k, c in certs.items()} for name, certs in
           verdicts.items()}
    (pytester.path / "expected.json").write_text(json.dumps(exp), encoding="utf-8")
    res = pytester.runpytest(*_plugin_args(), "--oatrace", ".", "--oatrace-expect",
                             "expected.json")
    res.assert_outcomes(passed=sum(len(v) for v in exp.values()))

    # a wrong expectation fails, and says what was expected
    exp[TAMPERED.name]["obstacle_clearance"] = "holds"
    exp[TAMPERED.name]["no_such_certificate"] = "holds"
    (pytester.path / "expected.json").write_text(json.dumps(exp), encoding="utf-8")
    res = pytester.runpytest(*_plugin_args(), "--oatrace", ".", "--oatrace-expect",
                             "expected.json")
    res.assert_outcomes(passed=sum(len(v) for v in exp.values()) - 2, failed=2)
    res.stdout.fnmatch_lines([
        "*obstacle_clearance: expected holds, got violated*",
        "*no_such_certificate: expected holds, but it was not computed*",
    ])


def test_a_truncated_recording_is_one_failing_item(pytester):
    data = GOOD.read_bytes()
    (pytester.path / "cut.mcap").write_bytes(data[: len(data) // 2])
    res = pytester.runpytest(*_plugin_args(), "--oatrace", "cut.mcap")
    res.assert_outcomes(failed=1)
    out = res.stdout.str()
    assert "cut.mcap::read" in out
    assert "truncated" in out
    assert "Traceback" not in out


def test_a_folder_expands_to_its_recordings_and_test_paths_still_run(pytester, verdicts):
    (pytester.path / "recs").mkdir()
    for s in (GOOD, TAMPERED):
        shutil.copyfile(s, pytester.path / "recs" / s.name)
    pytester.makepyfile(test_other="def test_other():\n    assert True\n")
    # no test path: only the recordings are collected
    res = pytester.runpytest(*_plugin_args(), "--collect-only", "-q", "--oatrace", "recs")
    n = sum(len(v) for v in verdicts.values())
    assert f"{n} tests collected" in res.stdout.str()
    assert "test_other" not in res.stdout.str()
    # with a test path: both
    res = pytester.runpytest(*_plugin_args(), "--collect-only", "-q", "test_other.py",
                             "--oatrace=recs")
    assert f"{n + 1} tests collected" in res.stdout.str()


# ---------------------------------------------------------------- examples/ci


def test_the_ci_example_runs_the_check_and_the_plugin():
    wf = (ROOT / "examples" / "ci" / "github-actions.yml").read_text(encoding="utf-8")
    assert wf.lstrip().startswith(("#", "name:"))
    for key in ("on:", "jobs:", "runs-on:", "steps:", "actions/checkout", "actions/setup-python",
                "actions/upload-artifact"):
        assert key in wf, key
    assert "oatrace check recordings/ --expect recordings/expected.json --junit" in wf
    assert "--junit oatrace-junit.xml" in wf
    assert "pytest --oatrace recordings/" in wf
    assert "\t" not in wf  # YAML forbids tabs for indentation
    assert "[all" not in wf and "[control" not in wf  # the core install only: no solver
    readme = (ROOT / "examples" / "ci" / "README.md").read_text(encoding="utf-8")
    for key in ("oatrace check", "--junit", "pytest --oatrace", "--oatrace-expect", "exit",
                "solver"):
        assert key in readme, key
