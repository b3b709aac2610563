"""pytest plugin: the certificates of recordings as test items (``pytest --oatrace PATH``).

Registered through the ``pytest11`` entry point, so installing oatrace makes it available
to any project's pytest::

    pytest --oatrace recordings/                               # a violated or inconclusive
                                                               # certificate fails
    pytest --oatrace recordings/ --oatrace-expect recordings/expected.json

Each recording (a ``.mcap`` file, or every ``*.mcap`` directly in a folder — as
``oatrace check`` expands them) is one collector, and each of its certificates one item,
``<recording>::<certificate>``. Without ``--oatrace-expect`` an item passes iff its
certificate HOLDS; with it, iff the verdict equals the expected one. A recording that
cannot be read completely (unreadable, truncated, corrupt) is a single failing item
``<recording>::read`` carrying the reader's problem text, and one whose controller family
is missing or unknown a single failing item ``<recording>::family``, as ``oatrace check``
exits 2.

Given only ``--oatrace`` (no test paths), pytest collects just the recordings; with test
paths too (``pytest tests/ --oatrace=recordings/``) it runs both. ``--oatrace`` takes one
or more paths, so put test paths before it or use ``--oatrace=PATH``.

Without ``--oatrace`` the plugin does nothing: this module imports only pytest and the
standard library, and oatrace's reader and certificates are imported inside the hooks
when the option is given. Like ``oatrace check`` it needs no solver and no viewer.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:  # pytest does not export the types of its Node.repr_failure
    from _pytest._code.code import TerminalRepr, TracebackStyle

    from oatrace.record.reader import Recording

__all__ = [
    "CertificateFailure", "CertificateItem", "MissingItem", "ReadProblemItem", "RecordingFile",
]


@dataclass
class _State:
    paths: list[Path]
    explicit_args: bool
    expect_path: Path | None = None
    expected: dict[str, dict[str, Any]] | None = None
    files: set[Path] = field(default_factory=set)
    dirs: set[Path] = field(default_factory=set)


_STATE = pytest.StashKey[_State]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("oatrace", "oatrace certificates as tests")
    group.addoption(
        "--oatrace", dest="oatrace_paths", action="extend", nargs="+", default=None,
        metavar="PATH",
        help="Check the certificates of these recordings (.mcap files, or folders of "
             ".mcap): one test item per (recording, certificate).",
    )
    group.addoption(
        "--oatrace-expect", dest="oatrace_expect", default=None, metavar="FILE",
        help="Expected verdicts (JSON {recording: {certificate: verdict}}, as for "
             "`oatrace check --expect`): an item passes iff its verdict matches.",
    )


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "oatrace: a certificate of an oatrace recording")
    raw = config.getoption("oatrace_paths", None)
    expect = config.getoption("oatrace_expect", None)
    if not raw:
        if expect:
            raise pytest.UsageError("--oatrace-expect needs --oatrace PATH")
        return
    base = Path(config.invocation_params.dir)
    paths = [(base / p).resolve() for p in raw]
    for p in paths:
        if not p.exists():
            raise pytest.UsageError(f"--oatrace: no such file or directory: {p}")
    args_source = getattr(config, "args_source", None)
    explicit = args_source is not None and args_source == pytest.Config.ArgsSource.ARGS
    st = _State(paths=paths, explicit_args=explicit)
    st.files = {p for p in paths if not p.is_dir()}
    st.dirs = {p for p in paths if p.is_dir()}
    if expect:
        from oatrace.analysis.check import load_expect
        from oatrace.core import ConfigError

        st.expect_path = (base / expect).resolve()
        try:
            st.expected = load_expect(st.expect_path)
        except ConfigError as e:
            raise pytest.UsageError(str(e)) from None
    config.stash[_STATE] = st


def pytest_report_header(config: pytest.Config) -> str | None:
    st = config.stash.get(_STATE, None)
    if st is None:
        return None
    exp = f", expected verdicts from {st.expect_path}" if st.expect_path else ""
    return f"oatrace: certificates of {', '.join(map(str, st.paths))}{exp}"


@pytest.hookimpl(tryfirst=True)
def pytest_collection(session: pytest.Session) -> bool | None:
    """With --oatrace: collect the recordings too (only them when no test path was given)."""
    st = session.config.stash.get(_STATE, None)
    if st is None:
        return None
    args = list(session.config.args) if st.explicit_args else []
    session.perform_collect(args + [str(p) for p in st.paths])
    return True


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> pytest.Collector | None:
    st = parent.config.stash.get(_STATE, None)
    if st is None:
        return None
    p = file_path.resolve()
    if p in st.files or (p.suffix == ".mcap" and p.parent in st.dirs):
        try:
            file_path.relative_to(parent.config.rootpath)
        except ValueError:  # outside the rootdir pytest would give it an empty node id
            return RecordingFile.from_parent(parent, path=file_path, nodeid=p.as_posix())
        return RecordingFile.from_parent(parent, path=file_path)
    return None


class CertificateFailure(Exception):
    """A certificate that did not hold (or did not match its expected verdict)."""


class RecordingFile(pytest.File):
    """One recording: loaded at collection, one item per certificate of its suite."""

    rec: Recording | None = None

    def collect(self) -> Iterator[pytest.Item]:
        from oatrace.analysis.certificates import UnknownFamilyError, suite_for
        from oatrace.analysis.check import check_recording
        from oatrace.core import OatraceError
        from oatrace.record.reader import load

        try:
            rec = load(str(self.path))
        except (OatraceError, OSError) as e:  # as check_paths: one line, no traceback
            yield ReadProblemItem.from_parent(self, name="read",
                                              problems=(str(e) or type(e).__name__,))
            return
        # the read problems exactly as `oatrace check` states them (no certificate run)
        problems = check_recording(rec, path=str(self.path), certificates=()).problems
        if problems:
            yield ReadProblemItem.from_parent(self, name="read", problems=problems)
            return
        try:
            suite = suite_for(rec)
        except UnknownFamilyError as e:  # as `oatrace check`: exit 2, not another suite
            yield ReadProblemItem.from_parent(self, name="family", problems=(str(e),),
                                              headline="recording cannot be checked")
            return
        self.rec = rec
        names = []
        for fn in suite:
            names.append(getattr(fn, "__name__", str(fn)))
            item = CertificateItem.from_parent(self, name=names[-1], fn=fn)
            item.add_marker(pytest.mark.oatrace)
            yield item
        expected = self.config.stash[_STATE].expected
        for name, v in (expected or {}).get(self.path.name, {}).items():
            if name not in names:  # expected, but not in this recording's suite
                yield MissingItem.from_parent(
                    self, name=name, text=f"{name}: expected {v.value}, but it was not computed"
                )

    def recording(self) -> Recording:
        """The loaded recording (read again if a teardown let it go, e.g. on a rerun)."""
        if self.rec is None:
            from oatrace.record.reader import load

            self.rec = load(str(self.path))
        return self.rec

    def teardown(self) -> None:  # after its last item: let the recording go
        self.rec = None


class _OatraceItem(pytest.Item):
    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException],
                     style: TracebackStyle | None = None) -> str | TerminalRepr:
        if isinstance(excinfo.value, CertificateFailure):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self) -> tuple[os.PathLike[str] | str, int | None, str]:
        return self.path, None, self.name  # no dots: pytest -v shows them as "::"


class ReadProblemItem(_OatraceItem):
    """A recording that could not be read completely, or whose controller family has no
    suite: always fails (``oatrace check`` exits 2)."""

    def __init__(self, *, problems: tuple[str, ...],
                 headline: str = "recording could not be read completely", **kw: Any) -> None:
        super().__init__(**kw)
        self.problems = tuple(problems)
        self.headline = headline
        self.add_marker(pytest.mark.oatrace)

    def runtest(self) -> None:
        lines = [f"{self.path.name}: {self.headline}"]
        lines += [f"  {p}" for p in self.problems]
        raise CertificateFailure("\n".join(lines))


class MissingItem(_OatraceItem):
    """A certificate the expect file names that the recording's suite does not compute."""

    def __init__(self, *, text: str, **kw: Any) -> None:
        super().__init__(**kw)
        self.text = text
        self.add_marker(pytest.mark.oatrace)

    def runtest(self) -> None:
        raise CertificateFailure(self.text)


class CertificateItem(_OatraceItem):
    """One certificate of one recording, recomputed when the item runs."""

    def __init__(self, *, fn: Any, **kw: Any) -> None:
        super().__init__(**kw)
        self.fn = fn

    def runtest(self) -> None:
        from oatrace.analysis.certificates import Verdict
        from oatrace.analysis.check import check_recording

        parent = self.parent
        assert isinstance(parent, RecordingFile)
        res = check_recording(parent.recording(), path=str(self.path), certificates=(self.fn,))
        (cert,) = res.certificates
        st = self.config.stash[_STATE]
        detail = _describe(cert)
        if res.problems:  # the certificate itself raised: never a pass
            raise CertificateFailure("\n".join([*detail, *(f"  {p}" for p in res.problems)]))
        if st.expected is None:
            if cert.verdict is not Verdict.HOLDS:
                raise CertificateFailure("\n".join(detail))
            return
        exp_rec = st.expected.get(self.path.name)
        if exp_rec is None:
            raise CertificateFailure("\n".join(
                [f"{self.path.name}: not in the expect file {st.expect_path}", *detail]))
        exp = exp_rec.get(cert.name)
        if exp is None:
            raise CertificateFailure("\n".join(
                [f"{cert.name}: not in the expect file (got {cert.verdict.value})", *detail]))
        if exp is not cert.verdict:
            raise CertificateFailure("\n".join(
                [f"{cert.name}: expected {exp.value}, got {cert.verdict.value}", *detail]))


def _describe(cert: Any) -> list[str]:
    m = cert.margin
    margin = "-" if m is None or (isinstance(m, float) and math.isnan(m)) else f"{m:.6g}"
    return [
        f"{cert.name}: {cert.verdict.value.upper()}",
        f"  worst margin: {margin}",
        f"  where:        {cert.where or '-'}",
        f"  reason:       {cert.reason}",
    ]
