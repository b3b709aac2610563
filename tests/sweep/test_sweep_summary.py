"""The summary of many checks: pass rates and worst margins on a folder with a violating
recording, the Markdown / Parquet files, and the check command's two modes."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from oatrace.analysis.check import check_paths
from oatrace.sweep import SerialEngine, check_many, summary_tables, write_summary

ROOT = Path(__file__).resolve().parents[2]
REC = ROOT / "recordings"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("pair")
    for n in ("lti-single.mcap", "lti-single-tampered.mcap"):
        shutil.copy(REC / n, d / n)
    return d


@pytest.fixture(scope="module")
def results(folder):
    return check_many([folder], SerialEngine())


def test_pass_rates_and_worst_margins(folder, results):
    runs, certs = summary_tables(results)
    expected = json.loads((REC / "expected.json").read_text())
    e_ok, e_bad = expected["lti-single.mcap"], expected["lti-single-tampered.mcap"]
    assert set(certs["certificate"]) == set(e_ok) == set(e_bad)
    by = certs.set_index("certificate")
    for name in e_ok:
        verdicts = [e_ok[name], e_bad[name]]
        row = by.loc[name]
        assert row["holds"] == verdicts.count("holds"), name
        assert row["violated"] == verdicts.count("violated"), name
        assert row["inconclusive"] == verdicts.count("inconclusive"), name
        assert row["pass_rate"] == verdicts.count("holds") / 2
    # worst margin: the smaller of the two recordings' own margins, and which one
    direct = {Path(r.path).stem: {c.name: c.margin for c in r.certificates}
              for r in check_paths([str(folder / "lti-single.mcap")])}
    direct["lti-single-tampered"] = {c.name: c.margin for c in next(
        r for r in results if "tampered" in r.path).certificates}
    for name in e_ok:
        m = {k: v[name] for k, v in direct.items() if math.isfinite(v[name])}
        if not m:
            continue
        worst = min(m, key=m.get)
        assert by.loc[name, "worst_margin"] == m[worst]
        assert m[by.loc[name, "worst_run"]] == m[worst]  # (a tie may name either)
    assert by.loc["obstacle_clearance", "worst_run"] == "lti-single-tampered"
    assert by.loc["obstacle_clearance", "worst_margin"] < 0
    assert len(runs) == 2 * len(e_ok)


def test_summary_files(folder, results, tmp_path):
    _, certs, files = write_summary(results, tmp_path, folder=folder)
    names = sorted(f.name for f in files)
    assert names == ["summary-runs.parquet", "summary.md", "summary.parquet"]
    back = pd.read_parquet(tmp_path / "summary.parquet")
    assert back["violated"].sum() == certs["violated"].sum() > 0
    md = (tmp_path / "summary.md").read_text()
    assert "| obstacle_clearance | 1 | 1 | 0 | 50.0% |" in md


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-c", "from oatrace.cli import main; main()", *args],
                          capture_output=True, text=True, cwd=cwd, timeout=120)


def test_check_summary_mode_imports_no_plotting_until_figures(folder, tmp_path):
    """The check path of the summary mode (engine, checks, tables) imports no matplotlib:
    the figures are a separate module, imported after the summary is written."""
    code = (
        "import sys; from pathlib import Path\n"
        "from oatrace.sweep import check_many, SerialEngine, write_summary\n"
        f"r = check_many([Path({str(folder)!r})], SerialEngine())\n"
        f"write_summary(r, Path({str(tmp_path)!r}))\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in "
        "('matplotlib', 'cvxpy', 'clarabel', 'casadi', 'rerun')]\n"
        "assert not bad, bad\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr


def test_check_cli_summary_mode(folder, tmp_path):
    p = _cli("check", str(folder), "--engine", "serial", "--summary", str(tmp_path / "s"),
             cwd=ROOT)
    assert p.returncode == 1, p.stderr  # the tampered recording is violated
    assert "obstacle_clearance" in p.stdout and "lti-single-tampered" in p.stdout
    assert (tmp_path / "s" / "summary.md").is_file()
    assert not (folder / "summary.md").exists()  # --summary chose where it goes
