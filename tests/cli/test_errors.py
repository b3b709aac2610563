"""The error catalogue of the command line: one plain `error:` line on stderr, exit 2.

Every subcommand meets bad input here (malformed TOML, unknown experiment, markup-like
names, missing extras, unwritable outputs, truncated and missing recordings) and must
answer with exactly one non-empty stderr line, no traceback, and nothing half-written.
Plus the closing lines of a good check (summary, --expect), the JUnit-with-expect
semantics, the tolerance wording, the 80-column table, progress totals and help text.
"""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from rich.console import Console
from typer.testing import CliRunner

from oatrace.cli import app

ROOT = Path(__file__).resolve().parents[2]
REF = ROOT / "recordings" / "lti-single.mcap"
TAMPERED = ROOT / "recordings" / "lti-single-tampered.mcap"
SMALL = ROOT / "tests" / "data" / "small.toml"
runner = CliRunner()


def _one_error(r, needle: str | None = None) -> str:
    """Assert exit 2 with exactly one non-empty `error: ` line on stderr; return it."""
    stderr = r.stderr
    code = r.exit_code if hasattr(r, "exit_code") else r.returncode  # CliRunner / subprocess
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert code == 2, (code, stderr)
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: "), lines
    assert "Traceback" not in stderr
    if needle is not None:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def cut(tmp_path_factory):
    """The committed reference recording cut to half: a crashed run."""
    p = tmp_path_factory.mktemp("cut") / "cut.mcap"
    data = REF.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    return p


@pytest.fixture()
def a_file(tmp_path):
    """A regular file: any path under it cannot be written."""
    f = tmp_path / "file"
    f.write_text("not a folder")
    return f


# --------------------------------------------------------------------------- run / list


def test_run_malformed_toml(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[experiment\nname='x'")
    _one_error(runner.invoke(app, ["run", str(cfg)]), "malformed TOML")
    assert not (tmp_path / "runs").exists()


def test_run_unknown_key_keeps_its_brackets(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "typo.toml"
    cfg.write_text(SMALL.read_text().replace("[model]\n", "[model]\na_maxx = 1\n", 1))
    line = _one_error(runner.invoke(app, ["run", str(cfg)]), "a_maxx")
    assert "[model]" in line  # rich markup would have eaten it


def test_run_unknown_experiment_names_the_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    d = tmp_path / "exps"
    d.mkdir()
    line = _one_error(
        runner.invoke(app, ["run", "nope", "--experiments", str(d)]), "unknown experiment"
    )
    assert "exps" in line


def test_run_name_that_looks_like_markup(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _one_error(runner.invoke(app, ["run", "my[/x]exp"]), "my[/x]exp")


def test_run_unwritable_out_fails_before_the_design(tmp_path, monkeypatch, a_file):
    monkeypatch.chdir(tmp_path)
    out = a_file / "sub" / "x.mcap"
    _one_error(runner.invoke(app, ["run", str(SMALL), "--out", str(out)]), "cannot write")
    assert not (tmp_path / "runs").exists()


def test_list_with_an_experiments_folder(tmp_path):
    d = tmp_path / "exps"
    d.mkdir()
    _one_error(runner.invoke(app, ["list", "--experiments", str(d)]), str(d.absolute()))
    (d / "mine.toml").write_text(SMALL.read_text())
    r = runner.invoke(app, ["list", "--experiments", str(d)])
    assert r.exit_code == 0 and r.stdout.startswith("mine "), r.output


# --------------------------------------------------------------------------- recordings


@pytest.mark.parametrize("cmd", ["check", "view", "report", "diff", "reproduce"])
def test_missing_recording(tmp_path, cmd):
    p = tmp_path / "nope.mcap"
    args = [cmd, str(p)] + ([str(REF)] if cmd == "diff" else [])
    line = _one_error(runner.invoke(app, args), "nope.mcap")
    if cmd in ("check", "view", "report", "reproduce"):
        assert line == f"error: no such file or directory: {p}"


@pytest.mark.parametrize("cmd", ["check", "view", "report", "diff", "reproduce"])
def test_truncated_recording(tmp_path, monkeypatch, cut, cmd):
    if cmd == "view":
        pytest.importorskip("rerun")
    monkeypatch.chdir(tmp_path)
    args = {
        "check": ["check", str(cut)],
        "view": ["view", str(cut)],
        "report": ["report", str(cut), "--out", str(tmp_path / "rep")],
        "diff": ["diff", str(cut), str(REF)],
        "reproduce": ["reproduce", str(cut), "--out", str(tmp_path / "re.mcap")],
    }[cmd]
    r = runner.invoke(app, args)
    if cmd == "report" and r.exit_code == 2 and "report needs" in r.stderr:
        pytest.skip("matplotlib not installed")
    _one_error(r, "truncated" if cmd != "reproduce" else None)
    if cmd == "check":
        assert "input_bounds" in r.stdout  # the verdicts on the part that is whole


def test_view_refuses_a_truncated_recording_with_the_line_check_gives(tmp_path, monkeypatch,
                                                                      cut):
    pytest.importorskip("rerun")
    monkeypatch.chdir(tmp_path)
    checked = _one_error(runner.invoke(app, ["check", str(cut)]))
    viewed = _one_error(runner.invoke(app, ["view", str(cut)]))
    assert viewed == checked
    assert not (tmp_path / "runs").exists()  # nothing half-written


def test_check_garbage_has_no_table(tmp_path):
    p = tmp_path / "garbage.mcap"
    p.write_bytes(b"this is not an mcap file at all" * 10)
    r = runner.invoke(app, ["check", str(p)])
    _one_error(r, "garbage.mcap")
    assert r.stdout == ""


def test_check_bad_expect_file_has_no_table(tmp_path):
    bad = tmp_path / "expect.json"
    bad.write_text("{not json")
    r = runner.invoke(app, ["check", str(REF), "--expect", str(bad)])
    _one_error(r, "expect.json")
    assert r.stdout == ""


@pytest.mark.parametrize("opt", ["--json", "--junit"])
def test_check_unwritable_outputs(a_file, opt):
    r = runner.invoke(app, ["check", str(REF), opt, str(a_file / "x.out")])
    _one_error(r, "cannot write")
    assert r.stdout == ""


def test_report_unwritable_out(a_file):
    _one_error(runner.invoke(app, ["report", str(REF), "--out", str(a_file / "rep")]),
               "cannot write")


def test_view_unwritable_rrd_out(a_file):
    pytest.importorskip("rerun")
    _one_error(runner.invoke(app, ["view", str(REF), "--rrd-out", str(a_file / "x.rrd")]),
               "cannot write")


# --------------------------------------------------------------------------- missing extras

_BLOCKED = """
import sys
BLOCK = set(sys.argv[1].split(","))
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCK:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
for m in [m for m in sys.modules if m.split(".")[0] in BLOCK]:
    del sys.modules[m]
sys.meta_path.insert(0, _Block())
sys.argv = ["oatrace", *sys.argv[2:]]
from oatrace.cli import main
main()
"""


def _run_without(blocked: str, args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "COLUMNS": "80"}
    return subprocess.run(
        [sys.executable, "-c", _BLOCKED, blocked, *args],
        capture_output=True, text=True, cwd=cwd, env=env, timeout=120,
    )


def test_run_without_the_control_extra(tmp_path):
    r = _run_without("cvxpy,clarabel,casadi", ["run", str(SMALL), "--no-rrd"], tmp_path)
    line = _one_error(r, "run needs the 'control' extra: pip install 'oatrace[control]'")
    assert re.search(r"\(missing: (cvxpy|clarabel|casadi)\)$", line), line
    assert not (tmp_path / "runs").exists()


def test_report_without_matplotlib(tmp_path):
    r = _run_without("matplotlib", ["report", str(REF), "--out", "rep"], tmp_path)
    _one_error(r, "report needs the 'report' extra: pip install 'oatrace[report]' "
                  "(missing: matplotlib)")


def test_view_without_rerun(tmp_path):
    r = _run_without("rerun", ["view", str(REF)], tmp_path)
    _one_error(r, "view needs the 'viewer' extra: pip install 'oatrace[viewer]' "
                  "(missing: rerun-sdk)")
    assert not (tmp_path / "runs").exists()


# --------------------------------------------------------------------------- good output


def test_check_ends_with_a_summary_line():
    r = runner.invoke(app, ["check", str(REF), str(TAMPERED)])
    assert r.exit_code == 1, r.output
    last = r.stdout.strip().splitlines()[-1]
    m = re.fullmatch(r"(\d+) certificates on 2 recordings: (\d+) hold, (\d+) violated, "
                     r"(\d+) inconclusive", last)
    assert m, last
    n, h, v, i = map(int, m.groups())
    assert n == h + v + i and v > 0
    assert r.stderr == ""  # exit 1 is no error


def test_junit_with_expect_fails_only_on_mismatch(tmp_path):
    j = tmp_path / "v.json"
    r = runner.invoke(app, ["check", str(TAMPERED), "--json", str(j)])
    assert r.exit_code == 1
    doc = json.loads(j.read_text())
    expect = {rec["name"]: {c["name"]: c["verdict"] for c in rec["certificates"]}
              for rec in doc["recordings"]}
    assert "violated" in expect[TAMPERED.name].values()
    e = tmp_path / "expect.json"
    e.write_text(json.dumps(expect))
    x = tmp_path / "check.xml"
    r = runner.invoke(app, ["check", str(TAMPERED), "--expect", str(e), "--junit", str(x)])
    assert r.exit_code == 0, r.output
    assert r.stdout.strip().splitlines()[-1] == f"all verdicts match {e}"
    root = ET.parse(x).getroot()
    assert root.get("failures") == "0" and root.get("errors") == "0"
    props = {tc.get("name"): {p.get("name"): p.get("value") for p in tc.iter("property")}
             for tc in root.iter("testcase")}
    violated = [n for n, v in expect[TAMPERED.name].items() if v == "violated"]
    assert all(props[n]["verdict"] == "violated" == props[n]["expected"] for n in violated)
    # one wrong expectation: exit 1 and exactly one JUnit failure, of type mismatch
    expect[TAMPERED.name][violated[0]] = "holds"
    e.write_text(json.dumps(expect))
    r = runner.invoke(app, ["check", str(TAMPERED), "--expect", str(e), "--junit", str(x)])
    assert r.exit_code == 1
    assert r.stdout.strip().splitlines()[-1].startswith("1 of ")
    root = ET.parse(x).getroot()
    assert root.get("failures") == "1"
    assert [f.get("type") for f in root.iter("failure")] == ["mismatch"]


def test_negative_margin_within_tolerance_says_so():
    from oatrace.analysis.certificates import Certificate, Verdict
    from oatrace.analysis.certificates._common import make
    from oatrace.analysis.check import CheckResult, render_table

    c = make("tight", -4.44e-16, 1e-7, None, "ok", "bad")
    assert c.verdict is Verdict.HOLDS and c.tol == 1e-7
    free = Certificate("untold", Verdict.HOLDS, -5.9e-8, None, "ok")
    plain = Certificate("plain", Verdict.HOLDS, 0.5, None, "ok", tol=1e-7)
    buf = io.StringIO()
    render_table([CheckResult("a.mcap", (c, free, plain))],
                 Console(file=buf, width=200, color_system=None))
    rows = {ln.split()[0]: ln for ln in buf.getvalue().splitlines() if ln.strip()}
    assert "holds (within tol 1e-07)" in rows["tight"]
    assert "holds (within tolerance)" in rows["untold"]
    assert "within" not in rows["plain"]
    assert c.to_dict()["tol"] == 1e-7 and free.to_dict()["tol"] is None


def test_table_at_80_columns_never_breaks_a_name():
    from oatrace.analysis.check import check_paths, render_table

    results = check_paths([str(REF), str(ROOT / "recordings" / "vpc2020-omega1.mcap")])
    buf = io.StringIO()
    render_table(results, Console(file=buf, width=80, color_system=None))
    lines = buf.getvalue().splitlines()
    assert max(len(ln.rstrip()) for ln in lines) <= 80
    starts = {ln.split()[0] for ln in lines if ln.strip() and not ln.startswith(" ")}
    for r in results:
        assert r.name in starts
        for c in r.certificates:
            assert c.name in starts, c.name  # whole, at the start of its row


def test_progress_bars_end_full():
    from oatrace.cli.app import _Stages

    class Bar:
        def __init__(self):
            self.tasks = {}

        def add_task(self, description, total):
            self.tasks[len(self.tasks)] = {"description": description, "total": total,
                                          "completed": 0}
            return len(self.tasks) - 1

        def update(self, task, **kw):
            self.tasks[task].update(kw)

    bar = Bar()
    s = _Stages(bar)
    for k in range(1, 303):
        s(k, 800, f"scenario0: {k} sets")  # design stops at 302 of a cap of 800
    for k in range(1, 464):
        s(k, 600, "run")  # the target is reached at step 463 of 600
    s.finish()
    design, run = bar.tasks[0], bar.tasks[1]
    assert (design["completed"], design["total"]) == (302, 302)
    assert (run["completed"], run["total"]) == (463, 463)
    assert run["description"] == "closed loop"


def test_not_holding_names_the_certificates():
    from oatrace.analysis.certificates import Certificate, Verdict
    from oatrace.analysis.check import CheckResult
    from oatrace.cli.app import _not_holding

    res = CheckResult("a.mcap", (
        Certificate("uub", Verdict.VIOLATED, -1.0, None, "r"),
        Certificate("input_bounds", Verdict.HOLDS, 1.0, None, "r"),
        Certificate("family_sets", Verdict.INCONCLUSIVE, float("nan"), None, "r"),
    ))
    assert _not_holding([res]) == "1 certificate violated (uub), 1 inconclusive (family_sets)"


@pytest.mark.parametrize(
    "cmd", [None, "list", "run", "sweep", "check", "view", "report", "diff", "reproduce"]
)
def test_help_at_80_columns_has_no_type_placeholders(cmd):
    r = runner.invoke(app, [*([cmd] if cmd else []), "--help"], env={"COLUMNS": "80"})
    assert r.exit_code == 0, r.output
    for bad in ("<bool>", "<path>", "<str>", "<int>", "<list", "{", "}"):
        assert bad not in r.output, (bad, r.output)
    assert max(len(ln) for ln in r.output.splitlines()) <= 80
    if cmd is None:
        assert "Exit codes: 0" in r.output
    else:
        assert "Exit 0" in r.output or "exit 0" in r.output.lower()
