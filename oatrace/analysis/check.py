"""``oatrace check``: every certificate of every recording, as a table, JSON or JUnit XML.

Exit codes (`exit_code`): 2 when a recording could not be read completely (unreadable,
truncated, corrupt — its verdicts cover only what was read); otherwise, with an expect
file, 0 when every verdict matches it and 1 on any mismatch; without one, 0 only when
every certificate HOLDS and 1 else (VIOLATED or INCONCLUSIVE). INCONCLUSIVE never passes
silently: it shows in the table and the summary line, counts as a skip in JUnit, and
must be expected explicitly with --expect. With an expect file, a JUnit failure means a
mismatch with the expected verdict (the verdict itself is in the test case's properties).
"""

from __future__ import annotations

import json
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from oatrace.analysis.certificates import (
    DEFAULT_TOL,
    Certificate,
    CertificateFn,
    UnknownFamilyError,
    Verdict,
    suite_for,
)
from oatrace.core import ConfigError, OatraceError, RecordingError

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

__all__ = [
    "CheckResult",
    "check_paths",
    "check_recording",
    "compare_expect",
    "error_line",
    "exit_code",
    "load_expect",
    "render_table",
    "summary_line",
    "to_json",
    "to_junit",
]


@dataclass(frozen=True)
class CheckResult:
    """The certificates of one recording and what went wrong reading it.

    problems: one line each ("truncated at t=... s", "chunk #3 ... is corrupt", "cannot
    read ...", "certificate X could not be computed: ..."); empty for an intact file.
    """

    path: str
    certificates: tuple[Certificate, ...]
    problems: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        return Path(self.path).name

    @property
    def violated(self) -> bool:
        return any(c.verdict is Verdict.VIOLATED for c in self.certificates)


def check_recording(
    rec: Recording,
    *,
    path: str | None = None,
    certificates: Sequence[CertificateFn] | None = None,
) -> CheckResult:
    """Run every certificate on a `Recording` (read problems become CheckResult.problems).

    ``certificates`` defaults to the suite of the recorded controller family (`suite_for`);
    a recording whose family is missing or unknown gets no certificates and that problem
    (exit code 2), never another family's suite.
    A certificate that raises is reported INCONCLUSIVE and adds a problem line (so the
    exit code is 2): a checker failure is never a pass.
    """
    problems = [str(p) for p in getattr(rec, "problems", ())]
    trunc = getattr(rec, "truncated_at_s", None)
    if trunc is not None and not any("truncated" in p for p in problems):
        problems.insert(0, f"truncated at t={trunc:g} s")
    out: list[Certificate] = []
    if certificates is None:
        try:
            certificates = suite_for(rec)
        except UnknownFamilyError as e:
            return CheckResult(str(path or getattr(rec, "path", None) or "<memory>"), (),
                               (*problems, str(e)))
    for fn in certificates:
        name = getattr(fn, "__name__", str(fn))
        try:
            out.append(fn(rec))
        except Exception as e:
            msg = f"{type(e).__name__}: {e}".splitlines()[0]
            out.append(Certificate(name, Verdict.INCONCLUSIVE, math.nan, None,
                                   f"could not be computed ({msg})"))
            problems.append(f"certificate {name} could not be computed: {msg}")
    p = path if path is not None else (getattr(rec, "path", None) or "<memory>")
    return CheckResult(str(p), tuple(out), tuple(problems))


def _expand(paths: Sequence[str | os.PathLike[str]]) -> list[str]:
    out: list[str] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            out.extend(str(x) for x in sorted(p.glob("*.mcap")))
        else:
            out.append(str(p))
    return out


def check_paths(
    paths: Sequence[str | os.PathLike[str]],
    *,
    on_progress: Callable[[int, int, str], None] | None = None,
) -> list[CheckResult]:
    """Load and check each file (a directory expands to its ``*.mcap``, sorted).

    A file that cannot be read at all gives a CheckResult without certificates and with
    the reader's one-line error as its problem. on_progress(done, total, path) is called
    after each file (for a progress bar).
    """
    from oatrace.record.reader import load

    files = _expand(paths)
    results: list[CheckResult] = []
    for i, f in enumerate(files):
        if not Path(f).exists():
            results.append(CheckResult(f, (), (f"no such file or directory: {f}",)))
            continue
        try:
            rec = load(f)
        except (RecordingError, OSError) as e:
            results.append(CheckResult(f, (), (str(e) or type(e).__name__,)))
        except OatraceError as e:  # pragma: no cover - any other one-line error
            results.append(CheckResult(f, (), (str(e),)))
        else:
            results.append(check_recording(rec, path=f))
        if on_progress is not None:
            on_progress(i + 1, len(files), f)
    if not files:
        for p in paths:
            results.append(CheckResult(str(p), (), (f"{p}: no .mcap recording found",)))
    return results


# --------------------------------------------------------------------------- outputs


def to_json(results: Sequence[CheckResult]) -> str:
    """JSON document: {"default_tolerance", "recordings": [{path, problems, certificates}]}."""
    doc = {
        "default_tolerance": DEFAULT_TOL,
        "recordings": [
            {
                "path": r.path,
                "name": r.name,
                "problems": list(r.problems),
                "certificates": [c.to_dict() for c in r.certificates],
            }
            for r in results
        ],
    }
    return json.dumps(doc, indent=2, allow_nan=False)


def to_junit(
    results: Sequence[CheckResult], expected: dict[str, dict[str, Verdict]] | None = None
) -> str:
    """JUnit XML: one testsuite per recording, one testcase per certificate.

    Without ``expected``: VIOLATED -> <failure>, INCONCLUSIVE -> <skipped>. With it (the
    --expect file), a testcase fails iff its verdict differs from the expected one (or
    either side is missing); the verdict, expected verdict, margin and tolerance are the
    testcase's <properties> and its <system-out>. Read problems -> a testcase ``read``
    with an <error> (an unreadable file has only that testcase) in both modes.
    """
    root = ET.Element("testsuites", name="oatrace check")
    tot = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
    for r in results:
        suite = ET.SubElement(root, "testsuite", name=r.name)
        cnt = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
        cls = f"oatrace.{r.name}"
        if r.problems:
            tc = ET.SubElement(suite, "testcase", name="read", classname=cls)
            err = ET.SubElement(tc, "error", message=r.problems[0])
            err.text = "\n".join(r.problems)
            cnt["tests"] += 1
            cnt["errors"] += 1
        exp = None if expected is None else expected.get(r.name)
        if expected is not None and exp is None:
            tc = ET.SubElement(suite, "testcase", name="expect", classname=cls)
            ET.SubElement(tc, "failure", message=f"{r.name}: not in the expect file",
                          type="mismatch")
            cnt["tests"] += 1
            cnt["failures"] += 1
        for c in r.certificates:
            tc = ET.SubElement(suite, "testcase", name=c.name, classname=cls)
            cnt["tests"] += 1
            detail = f"margin {_fmt_margin(c.margin)}; where: {c.where or '-'}"
            if expected is not None:
                want = None if exp is None else exp.get(c.name)
                props = ET.SubElement(tc, "properties")
                for k, v in (("verdict", c.verdict.value),
                             ("expected", "-" if want is None else want.value),
                             ("margin", _fmt_margin(c.margin)),
                             ("tol", "-" if c.tol is None else f"{c.tol:g}")):
                    ET.SubElement(props, "property", name=k, value=v)
                out = ET.SubElement(tc, "system-out")
                out.text = f"{_verdict_text(c)}: {c.reason}; {detail}"
                if exp is not None and want is None:
                    ET.SubElement(tc, "failure", type="mismatch",
                                  message=f"not in the expect file (got {c.verdict.value})")
                    cnt["failures"] += 1
                elif want is not None and want is not c.verdict:
                    ET.SubElement(tc, "failure", type="mismatch",
                                  message=f"expected {want.value}, got {c.verdict.value}")
                    cnt["failures"] += 1
            elif c.verdict is Verdict.VIOLATED:
                f = ET.SubElement(tc, "failure", message=c.reason, type="violated")
                f.text = detail
                cnt["failures"] += 1
            elif c.verdict is Verdict.INCONCLUSIVE:
                ET.SubElement(tc, "skipped", message=c.reason)
                cnt["skipped"] += 1
            else:
                out = ET.SubElement(tc, "system-out")
                out.text = f"{_verdict_text(c)}: {c.reason}; {detail}"
        if exp is not None:
            got = {c.name for c in r.certificates}
            for name, want in exp.items():
                if name not in got:
                    tc = ET.SubElement(suite, "testcase", name=name, classname=cls)
                    ET.SubElement(tc, "failure", type="mismatch",
                                  message=f"expected {want.value}, but it was not computed")
                    cnt["tests"] += 1
                    cnt["failures"] += 1
        for k, n in cnt.items():
            suite.set(k, str(n))
            tot[k] += n
        suite.set("file", r.path)
    for k, n in tot.items():
        root.set(k, str(n))
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode")


def _fmt_margin(m: float) -> str:
    if m is None or (isinstance(m, float) and math.isnan(m)):
        return "-"
    return f"{m:.3g}"


_STYLE = {Verdict.HOLDS: "green", Verdict.VIOLATED: "bold red", Verdict.INCONCLUSIVE: "yellow"}


def _verdict_text(c: Certificate) -> str:
    """The verdict word; a HOLDS with a negative margin says it is within the tolerance."""
    if c.verdict is Verdict.HOLDS and isinstance(c.margin, float) and -math.inf < c.margin < 0:
        return "holds (within tolerance)" if c.tol is None else f"holds (within tol {c.tol:g})"
    return c.verdict.value


def render_table(results: Sequence[CheckResult], console: Any) -> None:
    """Print one table of certificates per recording, then each recording's problems.

    Certificate names and margins never wrap; where and reason wrap at word boundaries
    (folding only what is longer than the column). Below 120 columns where goes under
    the reason in one column, so the table reads at 80 columns.
    A recording that could not be read at all has no table, only its problem line.
    """
    from rich import box
    from rich.table import Table
    from rich.text import Text

    names = [c.name for r in results for c in r.certificates]
    name_w = max([len("certificate"), *map(len, names)])
    narrow = getattr(console, "width", 200) < 120
    console.print(
        Text(f"oatrace check (default tolerance {DEFAULT_TOL:g}; recorded tolerances "
             "apply where given)", style="bold"),
        soft_wrap=False,
    )
    for r in results:
        if not r.certificates:
            continue
        table = Table(title=Text(r.name, style="bold"), title_justify="left",
                      box=box.SIMPLE_HEAD, pad_edge=False, show_edge=False)
        table.add_column("certificate", no_wrap=True, min_width=name_w)
        table.add_column("verdict", min_width=len("inconclusive"),
                         max_width=len("holds (within") if narrow else None)
        table.add_column("margin", no_wrap=True, justify="right")
        if narrow:  # one wide text column reads better than two slivers
            table.add_column("reason (where)", overflow="fold")
        else:
            table.add_column("where", overflow="fold", ratio=2)
            table.add_column("reason", overflow="fold", ratio=3)
        for c in r.certificates:
            cells: list[str | Text] = [c.name, Text(_verdict_text(c), style=_STYLE[c.verdict]),
                                       _fmt_margin(c.margin)]
            if narrow:
                text = Text(c.reason)
                if c.where:
                    text.append(f"\nat {c.where}", style="dim")
                cells.append(text)
            else:
                cells += [Text(c.where or "-"), Text(c.reason)]
            table.add_row(*cells)
        console.print(table)
    for r in results:
        for p in r.problems:
            console.print(Text(_problem(r, p), style="bold yellow"), soft_wrap=True)


def _problem(r: CheckResult, p: str) -> str:
    return p if (r.path in p or r.name in p) else f"{r.name}: {p}"


def summary_line(results: Sequence[CheckResult]) -> str:
    """``58 certificates on 7 recordings: 52 hold, 4 violated, 2 inconclusive`` (+ problems)."""
    certs = [c for r in results for c in r.certificates]
    n = {v: sum(c.verdict is v for c in certs) for v in Verdict}
    parts = [f"{n[Verdict.HOLDS]} {'holds' if n[Verdict.HOLDS] == 1 else 'hold'}",
             f"{n[Verdict.VIOLATED]} violated", f"{n[Verdict.INCONCLUSIVE]} inconclusive"]
    unread = sum(1 for r in results if not r.certificates)
    damaged = sum(1 for r in results if r.problems and r.certificates)
    if damaged:
        parts.append(f"{damaged} {'recording' if damaged == 1 else 'recordings'} damaged")
    if unread:
        parts.append(f"{unread} unreadable")
    return (f"{len(certs)} {'certificate' if len(certs) == 1 else 'certificates'} on "
            f"{len(results)} {'recording' if len(results) == 1 else 'recordings'}: "
            + ", ".join(parts))


def error_line(results: Sequence[CheckResult]) -> str | None:
    """The one line for exit code 2 (the first read problem), or None when there is none."""
    problems = [_problem(r, p) for r in results for p in r.problems]
    if not problems:
        return None
    more = len(problems) - 1
    return problems[0] + (f" (+{more} more {'problem' if more == 1 else 'problems'} above)"
                          if more else "")


# --------------------------------------------------------------------------- expect


def load_expect(path: str | os.PathLike[str]) -> dict[str, dict[str, Verdict]]:
    """Expected verdicts: JSON {recording file name: {certificate: "holds"|"violated"|...}}.

    A top-level "recordings" key holding that mapping is accepted too. Raises ConfigError
    (one line) on a malformed file.
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{p}: expect file not found") from None
    except (OSError, json.JSONDecodeError) as e:
        raise ConfigError(f"{p}: not a JSON expect file ({e})") from None
    if isinstance(doc, dict) and isinstance(doc.get("recordings"), dict):
        doc = doc["recordings"]
    if not isinstance(doc, dict):
        raise ConfigError(f"{p}: expected an object {{recording: {{certificate: verdict}}}}")
    out: dict[str, dict[str, Verdict]] = {}
    for rec_name, certs in doc.items():
        if not isinstance(certs, dict):
            raise ConfigError(f"{p}: entry {rec_name!r} must map certificate names to verdicts")
        row: dict[str, Verdict] = {}
        for cert, v in certs.items():
            try:
                row[str(cert)] = Verdict(str(v).lower())
            except ValueError:
                raise ConfigError(
                    f"{p}: {rec_name}/{cert}: unknown verdict {v!r} (holds, violated, "
                    "inconclusive)"
                ) from None
        out[str(rec_name)] = row
    return out


def compare_expect(
    results: Sequence[CheckResult], expected: dict[str, dict[str, Verdict]]
) -> list[str]:
    """Mismatch lines; a checked recording or certificate missing from the file is one too."""
    lines: list[str] = []
    for r in results:
        exp = expected.get(r.name)
        if exp is None:
            lines.append(f"{r.name}: not in the expect file")
            continue
        got = {c.name: c for c in r.certificates}
        for name, c in got.items():
            if name not in exp:
                lines.append(f"{r.name}: {name}: not in the expect file (got {c.verdict.value})")
            elif exp[name] is not c.verdict:
                lines.append(f"{r.name}: {name}: expected {exp[name].value}, got "
                             f"{c.verdict.value} ({c.reason})")
        for name, v in exp.items():
            if name not in got:
                lines.append(f"{r.name}: {name}: expected {v.value}, but it was not computed")
    return lines


def exit_code(results: Sequence[CheckResult], mismatches: list[str] | None = None) -> int:
    """2 on any read problem; else with an expect file 0/1 by mismatches; else 0 only if
    every certificate HOLDS (INCONCLUSIVE is not a proof: a recording whose checks do not
    apply, e.g. one labelled with the wrong controller, must not pass)."""
    if any(r.problems for r in results):
        return 2
    if mismatches is not None:
        return 1 if mismatches else 0
    return 0 if all(c.verdict is Verdict.HOLDS for r in results for c in r.certificates) else 1
