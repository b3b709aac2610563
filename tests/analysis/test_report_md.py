"""report.md reads as prose: plurals, no raw dicts, no `nan`, tables that stay tables."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from oatrace.analysis.report import plural

ROOT = Path(__file__).resolve().parents[2]


def test_plural():
    assert plural(1, "family") == "1 family"
    assert plural(10, "family") == "10 families"
    assert plural(0, "set") == "0 sets"
    assert plural(2178, "set") == "2,178 sets"
    assert plural(1, "controller step") == "1 controller step"
    assert plural(3, "day") == "3 days"


def _table_rows(md: str) -> list[str]:
    return [ln for ln in md.splitlines() if ln.startswith("| ") and "---" not in ln]


@pytest.mark.parametrize("stem", ["lti-single", "vpc2020-omega1"])
def test_report_md_is_clean(tmp_path, stem):
    pytest.importorskip("matplotlib")
    from oatrace.analysis.report import write_report

    md = Path(write_report(str(ROOT / "recordings" / f"{stem}.mcap"), str(tmp_path))).read_text()
    assert not re.search(r"\bnan\b", md, re.IGNORECASE), md
    assert "{" not in md and "}" not in md, md
    assert not re.search(r"\b1 (families|sets|state samples|controller steps)\b", md)
    assert not re.search(r"\b0 sets\b|\b0 famil", md), md
    for row in _table_rows(md):  # 5 cells: a `|` inside a reason is escaped
        assert len(re.findall(r"(?<!\\)\|", row)) == 6, row
    import oatrace

    rec = oatrace.load(str(ROOT / "recordings" / f"{stem}.mcap"))
    n_st, n_steps = len(rec.states()), len(rec.steps())
    modes = rec.steps()["mode"].value_counts()
    mode_line = ", ".join(f"{m} {n}" for m, n in modes.items())
    if stem == "lti-single":
        n_sets = sum(len(v) for v in rec.sets.values())
        assert f"- {n_st} state samples, {n_steps} controller steps, {n_sets} sets in 1 family\n" \
            in md, md
        assert f"- modes: {mode_line}\n" in md, md
    else:
        assert f"- {n_st} state samples, {n_steps} controller steps\n" in md  # no sets
        assert f"- modes: {mode_line}\n" in md
        assert "| vpc_terminal_constraint | inconclusive | — |" in md
