"""check_recording / check_paths, JSON and JUnit output, expect files, exit codes."""

from __future__ import annotations

import io
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from rich.console import Console

from oatrace.analysis.certificates import ALL_CERTIFICATES, DEFAULT_TOL, Verdict
from oatrace.analysis.check import (
    CheckResult,
    check_paths,
    check_recording,
    compare_expect,
    exit_code,
    load_expect,
    render_table,
    to_json,
    to_junit,
)
from oatrace.core import ConfigError
from oatrace.trace import Input, RunMeta
from tests.analysis import _scene as S

NAMES = [f.__name__ for f in ALL_CERTIFICATES]


@pytest.fixture(scope="module")
def base():
    return S.run()


@pytest.fixture(scope="module")
def good(base):
    return check_recording(S.rec(base), path="runs/good.mcap", certificates=ALL_CERTIFICATES)


@pytest.fixture(scope="module")
def bad(base):
    msgs = S.replace_at(base, Input, 4, u=np.array([2.0, 0.0]))
    return check_recording(S.rec(msgs), path="runs/bad.mcap", certificates=ALL_CERTIFICATES)


def _write_mcap(path, msgs):
    from oatrace.record import McapRecorder

    meta = RunMeta(experiment="synthetic", seed=0, config_toml="", config_hash="0",
                   extra={"controller": "settheoretic-lti"})
    with McapRecorder(str(path)) as r:
        r.open(meta)
        for m in msgs:
            r.write(m)


def test_every_certificate_runs_and_good_run_holds(good):
    assert [c.name for c in good.certificates] == NAMES
    assert all(c.verdict is Verdict.HOLDS for c in good.certificates), [
        (c.name, c.reason) for c in good.certificates if c.verdict is not Verdict.HOLDS]
    assert good.problems == ()
    assert exit_code([good]) == 0


def test_violation_gives_exit_1(good, bad):
    assert bad.violated
    assert exit_code([good, bad]) == 1


def test_inconclusive_is_no_pass_without_expect(good):
    import dataclasses

    c0 = dataclasses.replace(good.certificates[0], verdict=Verdict.INCONCLUSIVE)
    unproven = CheckResult("u.mcap", (c0, *good.certificates[1:]), ())
    assert not unproven.violated
    assert exit_code([unproven]) == 1
    assert exit_code([unproven], []) == 0  # an expect file that matches decides


def test_problems_give_exit_2_always(good):
    truncated = CheckResult("x.mcap", good.certificates, ("truncated at t=3 s",))
    assert exit_code([good, truncated]) == 2
    assert exit_code([truncated], []) == 2


def test_json_round_trip(good, bad):
    doc = json.loads(to_json([good, bad]))
    assert doc["default_tolerance"] == DEFAULT_TOL
    recs = {r["name"]: r for r in doc["recordings"]}
    assert set(recs) == {"good.mcap", "bad.mcap"}
    v = {c["name"]: c["verdict"] for c in recs["bad.mcap"]["certificates"]}
    assert v["input_bounds"] == "violated"
    ib = next(c for c in recs["bad.mcap"]["certificates"] if c["name"] == "input_bounds")
    assert ib["margin"] == pytest.approx(0.5 - 2.0)
    assert ib["where"] and ib["reason"]
    uub = next(c for c in recs["good.mcap"]["certificates"] if c["name"] == "uub")
    assert uub["values"]["ultimate_bound_m"] > 0


def test_junit_parses(good, bad):
    unreadable = CheckResult("broken.mcap", (), ("broken.mcap is not an MCAP file",))
    root = ET.fromstring(to_junit([good, bad, unreadable]))
    suites = root.findall("testsuite")
    assert [s.get("name") for s in suites] == ["good.mcap", "bad.mcap", "broken.mcap"]
    assert len(suites[0].findall("testcase")) == len(NAMES)
    assert suites[0].get("failures") == "0"
    fails = [tc.get("name") for tc in suites[1].findall("testcase")
             if tc.find("failure") is not None]
    assert "input_bounds" in fails
    assert suites[2].find("testcase/error") is not None
    assert int(root.get("failures")) == len(fails)


def test_junit_skips_inconclusive(base):
    from oatrace.trace import EllipsoidSet

    res = check_recording(S.rec([m for m in base if not isinstance(m, EllipsoidSet)]),
                          certificates=ALL_CERTIFICATES)
    root = ET.fromstring(to_junit([res]))
    skipped = [tc.get("name") for tc in root.iter("testcase") if tc.find("skipped") is not None]
    assert {"membership_claims", "uub", "offline_sets"} <= set(skipped)


def test_expect_comparison(tmp_path, good, bad):
    exp = {"good.mcap": {c.name: c.verdict.value for c in good.certificates},
           "bad.mcap": {c.name: c.verdict.value for c in bad.certificates}}
    p = tmp_path / "expected.json"
    p.write_text(json.dumps(exp))
    loaded = load_expect(p)
    assert loaded["bad.mcap"]["input_bounds"] is Verdict.VIOLATED
    mm = compare_expect([good, bad], loaded)
    assert mm == []
    assert exit_code([good, bad], mm) == 0  # the violation was expected
    exp["bad.mcap"]["input_bounds"] = "holds"
    del exp["good.mcap"]["uub"]
    p.write_text(json.dumps({"recordings": exp}))
    mm = compare_expect([good, bad], load_expect(p))
    assert len(mm) == 2
    assert any("bad.mcap: input_bounds: expected holds, got violated" in m for m in mm)
    assert any("good.mcap: uub: not in the expect file" in m for m in mm)
    assert exit_code([good, bad], mm) == 1
    other = CheckResult("runs/other.mcap", good.certificates)
    assert compare_expect([other], load_expect(p)) == ["other.mcap: not in the expect file"]


def test_bad_expect_file_is_one_line_error(tmp_path):
    p = tmp_path / "e.json"
    p.write_text("{not json")
    with pytest.raises(ConfigError):
        load_expect(p)
    p.write_text(json.dumps({"a.mcap": {"uub": "passes"}}))
    with pytest.raises(ConfigError, match="unknown verdict"):
        load_expect(p)


def test_render_table(good, bad):
    buf = io.StringIO()
    trunc = CheckResult("t.mcap", good.certificates, ("truncated at t=3 s (last whole chunk #2)",))
    render_table([good, bad, trunc], Console(file=buf, width=200, color_system=None))
    out = buf.getvalue()
    assert "input_bounds" in out and "violated" in out and "holds" in out
    assert "truncated at t=3 s" in out


def test_failing_certificate_becomes_a_problem(base):
    def broken(rec):
        raise RuntimeError("boom")

    res = check_recording(S.rec(base), certificates=(broken,))
    assert res.certificates[0].verdict is Verdict.INCONCLUSIVE
    assert any("boom" in p for p in res.problems)
    assert exit_code([res]) == 2


def test_check_paths_files_directories_and_unreadable(tmp_path, base):
    d = tmp_path / "recs"
    d.mkdir()
    _write_mcap(d / "a.mcap", base)
    (d / "junk.mcap").write_bytes(b"this is not mcap at all")
    (d / "empty.mcap").write_bytes(b"")
    (d / "notes.txt").write_text("ignored")
    results = check_paths([str(d)])
    by = {r.name: r for r in results}
    assert set(by) == {"a.mcap", "junk.mcap", "empty.mcap"}
    assert by["a.mcap"].problems == ()
    # the synthetic scene declares no sample grid: completeness cannot decide, all else holds
    cs = {c.name: c.verdict for c in by["a.mcap"].certificates}
    assert cs.pop("completeness") is Verdict.INCONCLUSIVE
    assert list(cs) == NAMES and set(cs.values()) == {Verdict.HOLDS}
    for name in ("junk.mcap", "empty.mcap"):
        assert by[name].certificates == () and len(by[name].problems) == 1
    assert exit_code(results) == 2
    missing = check_paths([str(tmp_path / "nope.mcap")])
    assert missing[0].problems and exit_code(missing) == 2


def test_truncated_file_reports_problem_and_verdicts(tmp_path, base):
    p = tmp_path / "t.mcap"
    _write_mcap(p, S.run(steps=400))
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    # cut inside the data section: the summary section (schemas, indexes) follows it and
    # grows with the schema, so a cut at 2/3 can land past the data
    cut.write_bytes(data[: len(data) // 2])
    (res,) = check_paths([str(cut)])
    assert any("truncated at t=" in x for x in res.problems)
    assert [c.name for c in res.certificates] == ["completeness", *NAMES]
    assert exit_code([res]) == 2


def test_check_path_imports_no_solver_controller_or_viewer():
    import subprocess
    import sys

    code = (
        "import sys, oatrace.analysis.check, oatrace.analysis.certificates\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in "
        "('cvxpy', 'clarabel', 'casadi', 'rerun', 'matplotlib') or "
        "m.startswith(('oatrace.controllers', 'oatrace.sim', 'oatrace.sets'))]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_summary_and_error_lines(good, bad):
    from oatrace.analysis.check import error_line, summary_line

    n = len(good.certificates) + len(bad.certificates)
    line = summary_line([good, bad])
    assert line.startswith(f"{n} certificates on 2 recordings: ") and " 0 violated" not in line
    assert error_line([good, bad]) is None
    trunc = CheckResult("t.mcap", good.certificates, ("truncated at t=3 s", "chunk #2 bad"))
    assert error_line([trunc]) == "t.mcap: truncated at t=3 s (+1 more problem above)"
    assert summary_line([trunc]).endswith("1 recording damaged")


def test_junit_with_expect_marks_only_mismatches(good, bad):
    expected = {r.name: {c.name: c.verdict for c in r.certificates} for r in (good, bad)}
    root = ET.fromstring(to_junit([good, bad], expected))
    assert root.get("failures") == "0"  # the violation was expected
    [case] = [tc for tc in root.iter("testcase")
              if tc.get("classname") == "oatrace.bad.mcap" and tc.get("name") == "input_bounds"]
    props = {p.get("name"): p.get("value") for p in case.iter("property")}
    assert props["verdict"] == props["expected"] == "violated"
    expected["bad.mcap"]["input_bounds"] = Verdict.HOLDS
    del expected["good.mcap"]
    root = ET.fromstring(to_junit([good, bad], expected))
    assert root.get("failures") == "2"  # one mismatch, one recording not in the file
    assert {f.get("type") for f in root.iter("failure")} == {"mismatch"}
