"""`oatrace` command line: list / run / sweep / scene / check / view / report / diff /
reproduce / offline.

Exit codes, one rule for every command:

- 0: everything asked for succeeded and every certificate holds (with --expect: every
  verdict matches the expected one);
- 1: the command ran, but a certificate is violated or inconclusive (with --expect: a
  verdict differs from the expected one), or the runs differ (diff, reproduce); the
  last line on stdout says which;
- 2: bad input: a bad config, an unknown experiment, an unreadable, truncated or
  corrupt recording, a missing extra, an unwritable path. Exactly one line on stderr,
  ``error: ...``, printed as plain text (never as rich markup), and no traceback.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console
from typer.core import TyperArgument, TyperCommand, TyperGroup

if TYPE_CHECKING:
    from oatrace.trace import Recorder

EXIT_CODES = (
    "Exit codes: 0 everything asked for succeeded and every certificate holds (or "
    "matches --expect); 1 the command ran but a certificate is violated or inconclusive "
    "(or differs from --expect), or the runs differ (diff, reproduce); 2 bad input "
    "(config, unknown experiment, unreadable / truncated / corrupt recording, missing "
    "extra, unwritable path): one line on stderr starting with 'error: '."
)


class _Help:
    """Help without type placeholders: NAME / PATH metavars, no <bool>, no {braces}.

    Every parameter without a metavar gets one (an argument its NAME, a flag none, a
    path PATH, a number N), so a command added with a plain ``@app.command()`` reads
    the same as the others.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        _tidy(self)

    def get_help_option(self, ctx: Any) -> Any:
        opt = super().get_help_option(ctx)  # type: ignore[misc]
        if opt is not None:
            opt.metavar = FLAG
        return opt

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        pieces = super().collect_usage_pieces(ctx)  # type: ignore[misc]
        return [p.replace("{", "").replace("}", "") for p in pieces]


def _tidy(cmd: Any) -> None:
    for p in getattr(cmd, "params", ()):
        if isinstance(p, TyperArgument):  # the metavar in the name column says it all
            p.display_type_rich = lambda ctx: None  # type: ignore[method-assign]
            if p.metavar is None:
                p.metavar = (p.name or "arg").upper()
        elif p.metavar is None:
            if getattr(p, "is_flag", False) or getattr(p, "is_bool_flag", False):
                p.metavar = FLAG
            else:
                try:
                    kind = p.bare_type()
                except Exception:
                    kind = ""
                p.metavar = {"int": "N", "float": "X", "Path": "PATH"}.get(kind, "TEXT")


class _Command(_Help, TyperCommand):
    pass


class _Group(_Help, TyperGroup):
    pass


class _App(typer.Typer):
    """A Typer whose ``@app.command()`` builds `_Command`s (the tidy help above)."""

    def command(self, *args: Any, cls: Any = None, **kwargs: Any) -> Any:
        return super().command(*args, cls=cls or _Command, **kwargs)


FLAG = ""
"""metavar of a boolean flag: nothing (not ``<bool>``)."""


app = _App(
    name="oatrace",
    cls=_Group,
    help="Run obstacle-avoidance controllers, record every run (MCAP + rerun), and "
    "re-certify recordings from the data alone.\n\n" + EXIT_CODES,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _width(stream: Any) -> int | None:
    """Terminal width; in logs and CI captures COLUMNS if set, else 160 (not rich's 80)."""
    if stream.isatty() or os.environ.get("COLUMNS", "").isdigit():
        return None
    return 160


console = Console(width=_width(sys.stdout))
err = Console(stderr=True, width=_width(sys.stderr))

# --------------------------------------------------------------------------- output


def _say(text: str, *, to: Console | None = None) -> None:
    """One plain-text line (no markup, no highlighting, never wrapped)."""
    (to or console).print(text, markup=False, highlight=False, soft_wrap=True)


def _fail(msg: str, code: int = 2) -> typer.Exit:
    """Print ``error: MSG`` as one plain-text line on stderr; return the Exit to raise.

    The message is never interpreted as rich markup (file names, TOML keys and
    ``pip install 'oatrace[viewer]'`` keep their square brackets) and never wrapped.
    """
    line = " ".join(str(msg).split()) or "failed"
    sys.stdout.flush()
    err.file.write(f"error: {line}\n")
    err.file.flush()
    return typer.Exit(code)


_EXTRAS = {
    "cvxpy": ("control", "cvxpy"),
    "clarabel": ("control", "clarabel"),
    "casadi": ("control", "casadi"),
    "nlopt": ("control", "nlopt"),
    "matplotlib": ("report", "matplotlib"),
    "rerun": ("viewer", "rerun-sdk"),
    "pinocchio": ("manipulator", "pin"),
}
"""Top-level module -> (extra that installs it, distribution name)."""


def _missing_extra(e: ImportError) -> tuple[str, str] | None:
    name = (getattr(e, "name", None) or "").split(".")[0]
    if name in _EXTRAS:
        return _EXTRAS[name]
    text = str(e)
    for mod, hit in _EXTRAS.items():
        if f"'{mod}'" in text or f"'{mod}." in text:
            return hit
    return None


@contextmanager
def _needs(cmd: str) -> Iterator[None]:
    """Turn the ImportError of an optional dependency into one ``error:`` line, exit 2."""
    try:
        yield
    except ImportError as e:
        hit = _missing_extra(e)
        if hit is None:
            raise
        extra, dist = hit
        raise _fail(
            f"{cmd} needs the '{extra}' extra: pip install 'oatrace[{extra}]' (missing: {dist})"
        ) from None


@contextmanager
def _one_blas_thread() -> Iterator[None]:
    """One BLAS thread while a command designs and runs controllers (their matrices are
    small: threads only cost time on 2 cores), restored afterwards; limited at run time
    with threadpoolctl (part of the 'control' extra those commands need), never by an
    environment write."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(limits=1):
        yield


def _need_file(path: Path) -> None:
    """Exit 2 unless ``path`` is an existing file (one wording for every command)."""
    if not path.exists():
        raise _fail(f"no such file or directory: {path}")
    if path.is_dir():
        raise _fail(f"is a directory, not a recording: {path}")


def _need_writable(path: Path, *, folder: bool = False) -> None:
    """Exit 2 unless ``path`` (a file, or a folder when ``folder``) can be written.

    Checked before any work is done, and without creating anything: the nearest
    existing ancestor must be a writable folder.
    """
    if path.exists():
        if folder and not path.is_dir():
            raise _fail(f"cannot write {path}: it is a file, not a folder")
        if not folder and path.is_dir():
            raise _fail(f"cannot write {path}: it is a folder")
        if not os.access(path, os.W_OK):
            raise _fail(f"cannot write {path}: permission denied")
        return
    anc = path.absolute().parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise _fail(f"cannot write {path}: {anc} is not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise _fail(f"cannot write {path}: permission denied in {anc}")


# --------------------------------------------------------------------------- list / run


@app.command("list")
def list_cmd(
    experiments: Annotated[
        Path | None,
        typer.Option(
            "--experiments", metavar="DIR",
            help="Folder of experiment TOML files (default: $OATRACE_EXPERIMENTS, else "
            "./experiments).",
        ),
    ] = None,
) -> None:
    """List the experiments and their descriptions.

    Exit 0, or 2 when the folder holds no experiment.

    Example: oatrace list --experiments ~/oatrace/experiments
    """
    from oatrace.sim.experiment import describe, experiments_dir, list_experiments

    folder = experiments_dir(experiments)
    names = list_experiments(experiments)
    if not names:
        why = "" if folder.is_dir() else " (no such folder)"
        raise _fail(
            f"no experiments in {folder.absolute()}{why}; pass --experiments DIR or set "
            "OATRACE_EXPERIMENTS"
        )
    for n in names:
        _say(f"{n:<24} {describe(folder / f'{n}.toml')}")


@app.command()
def run(
    name: Annotated[
        str,
        typer.Argument(
            metavar="NAME", help="Experiment name (DIR/NAME.toml) or a path to a TOML file."
        ),
    ],
    out: Annotated[
        Path | None,
        typer.Option(metavar="PATH", help="Output MCAP path (default: runs/NAME.mcap)."),
    ] = None,
    seed: Annotated[
        int | None, typer.Option(metavar="SEED", help="Random seed (default: the config's).")
    ] = None,
    experiments: Annotated[
        Path | None,
        typer.Option(
            "--experiments", metavar="DIR",
            help="Folder of named experiments (default: $OATRACE_EXPERIMENTS, else "
            "./experiments).",
        ),
    ] = None,
    no_rrd: Annotated[
        bool, typer.Option("--no-rrd", metavar=FLAG, help="Do not write the rerun .rrd view.")
    ] = False,
    check: Annotated[
        bool, typer.Option(metavar=FLAG, help="Check the recording after the run.")
    ] = True,
    families: Annotated[
        Path | None,
        typer.Option(metavar="PATH", help="SOS runs: reuse the families artefact PATH when "
                     "its hash matches the experiment's guides (else design them and write "
                     "it), as `oatrace offline franze2015 --families` writes it.")
    ] = None,
) -> None:
    """Run an experiment, record it and check it.

    Records the run to MCAP (+ the rerun .rrd) and prints the certificate verdicts.
    Exit 0 when every certificate holds, 1 when one is violated or inconclusive (the
    last line names them), 2 on bad input (config, unknown experiment, missing 'control'
    extra, unwritable --out).

    Example: oatrace run lti-single --seed 3 --out runs/lti-3.mcap
    """
    from oatrace.core import OatraceError

    with _needs("run"):
        from oatrace.sim import load_experiment

        try:
            cfg = load_experiment(name, search=experiments)
        except OatraceError as e:
            raise _fail(str(e)) from None
        out = out or Path("runs") / f"{cfg.name}.mcap"
        _need_writable(out)
        if families is not None and cfg.controller != "sos":
            raise _fail(f"--families is for SOS runs; {cfg.name} is a {cfg.controller} run")
        if families is not None:
            _need_writable(families)
        try:
            summary = _run_to(cfg, out, seed=seed, rrd=not no_rrd, families=families)
        except OatraceError as e:
            raise _fail(str(e)) from None
        except OSError as e:
            raise _fail(f"cannot write {out}: {e.strerror or e}") from None
    parts = [f"{summary.steps} steps", f"{summary.final_t:g} s simulated"]
    if summary.n_sets:
        parts.append(f"{summary.n_sets} sets designed in {summary.design_time_s:.1f} s")
    if summary.reached_terminal_at is not None:
        parts.append(f"target reached at t={summary.reached_terminal_at:g} s")
    parts.append(f"{summary.fallbacks} fallbacks")
    _say(f"{cfg.name}: {', '.join(parts)} -> {out}")
    if not check:
        return
    results, code = _check([out], None, None, None)
    if code:
        goal = "reached its goal" if summary.reached_terminal_at is not None else "finished"
        _say(f"{cfg.name}: the run {goal}, but {_not_holding(results)}")
        raise typer.Exit(code)


def _not_holding(results: list) -> str:
    """``1 certificate violated (uub), 1 inconclusive (family_sets)``."""
    from oatrace.analysis.certificates import Verdict

    parts: list[str] = []
    for v in (Verdict.VIOLATED, Verdict.INCONCLUSIVE):
        names = [c.name for r in results for c in r.certificates if c.verdict is v]
        if names:
            noun = ("certificate " if not parts else "") if len(names) == 1 else (
                "certificates " if not parts else "")
            parts.append(f"{len(names)} {noun}{v.value} ({', '.join(names)})")
    return ", ".join(parts) or "not every certificate holds"


class _Stages:
    """The progress(done, total, text) callback of a run, as rich progress tasks.

    The totals a stage reports are caps (``max_sets``, ``n_steps``): a run that reaches
    its goal early stops below them. When a stage ends (the next one starts, or
    `finish` is called) its total is set to what was done, so every bar ends full.
    """

    def __init__(self, bar: Any) -> None:
        self.bar = bar
        self.tasks: dict[str, Any] = {}
        self.done: dict[str, int] = {}
        self.current: str | None = None

    def __call__(self, done: int, total: int, text: str) -> None:
        key = "run" if text == "run" else "design"
        if key != self.current:
            self.finish()
            self.current = key
        label = "closed loop" if key == "run" else f"offline sets: {text}"
        if key not in self.tasks:
            self.tasks[key] = self.bar.add_task(label, total=max(total, done))
        self.done[key] = done
        self.bar.update(self.tasks[key], completed=done, total=max(total, done),
                        description=label)

    def finish(self) -> None:
        """End the current stage: its bar's total becomes what was done."""
        key, self.current = self.current, None
        if key is not None and self.done.get(key):
            self.bar.update(self.tasks[key], total=self.done[key], completed=self.done[key])


def _run_to(cfg, out: Path, *, seed: int | None, rrd: bool, cmd: str = "run",
            families: Path | None = None):
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with _needs(cmd), _one_blas_thread():
        from oatrace.sim import prepare
        from oatrace.sim import run as run_loop
        from oatrace.trace import FanoutRecorder

        with Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total}"),
            TimeElapsedColumn(),
            console=err,
            transient=True,
            disable=not err.is_terminal,
        ) as bar:
            stages = _Stages(bar)
            if families is not None:
                from oatrace.cli._offline import prepared_from_families

                prep = prepared_from_families(cfg, families, err)
            else:
                prep = prepare(cfg, progress=stages)  # DesignError here: nothing written yet
            stages.finish()
            with FanoutRecorder(_sinks(out, rrd)) as rec:
                summary = run_loop(prep, rec, seed=seed, progress=stages)
            stages.finish()
            return summary


def _sinks(out: Path, rrd: bool) -> list[Recorder]:
    from oatrace.record import McapRecorder

    out.parent.mkdir(parents=True, exist_ok=True)
    sinks: list[Recorder] = [McapRecorder(str(out))]
    if rrd:
        try:
            from oatrace.record.rerun_sink import RerunRecorder
        except ImportError:
            _say("warning: rerun-sdk is not installed, writing no .rrd "
                 "(pip install 'oatrace[viewer]')", to=err)
        else:
            sinks.append(RerunRecorder(str(out.with_suffix(".rrd"))))
    return sinks


# --------------------------------------------------------------------------- sweep


@app.command()
def sweep(
    name: Annotated[
        str,
        typer.Argument(
            metavar="NAME", help="Experiment name (DIR/NAME.toml) or a path to a TOML file."
        ),
    ],
    vary: Annotated[
        list[str] | None,
        typer.Option(
            metavar="KEY=START:STOP[:STEP]|KEY=A,B",
            help="Vary a config key (dotted path into the TOML; list elements by index: "
            "schedule.0.t; seed = experiment.seed); STOP excluded. Repeat for a grid.",
        ),
    ] = None,
    vary_start: Annotated[
        str | None,
        typer.Option(
            "--vary-start", metavar="inside:N|outside:N",
            help="N seeded initial states inside the union of the design's sets of the "
            "initial scenario (where the guarantee claims to hold), or outside it.",
        ),
    ] = None,
    samples: Annotated[
        int | None,
        typer.Option(metavar="N", help="N seeded random draws within the ranges instead of "
                     "the grid."),
    ] = None,
    sample_seed: Annotated[
        int, typer.Option(metavar="SEED", help="Seed of --samples and --vary-start draws.")
    ] = 0,
    engine: Annotated[
        str | None,
        typer.Option(metavar="serial|process|dask",
                     help="Where the runs execute (default: dask with --scheduler, process "
                     "with --workers > 1, else serial)."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(metavar="tcp://HOST:PORT", help="A running Dask scheduler (--engine dask; "
                     "default: an embedded LocalCluster of --workers processes)."),
    ] = None,
    workers: Annotated[
        int | None, typer.Option(metavar="K", help="Workers of --engine process or dask "
                                 "(default: the CPUs).")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(metavar="DIR", help="Output folder (default: runs/sweep-NAME/)."),
    ] = None,
    design_from: Annotated[
        Path | None,
        typer.Option("--design-from", metavar="RECORDING.mcap",
                     help="Reuse the offline design stored in this recording (as oatrace "
                     "reproduce does) instead of designing."),
    ] = None,
    retries: Annotated[
        int, typer.Option(metavar="N", help="Re-runs of a run whose worker died.")
    ] = 1,
    experiments: Annotated[
        Path | None,
        typer.Option("--experiments", metavar="DIR",
                     help="Folder of named experiments (default: $OATRACE_EXPERIMENTS, else "
                     "./experiments)."),
    ] = None,
) -> None:
    """Run an experiment over many parameters: one design, one MCAP recording per run.

    Designs once (or loads the design of --design-from), then runs every combination of
    the --vary values (or --samples draws), each recorded as DIR/PARAMS.mcap (no .rrd)
    with its outcome in DIR/PARAMS.run.json and the plan in DIR/sweep.json. A run that
    raises is recorded as failed and the sweep goes on; re-running the same command
    resumes (whole recordings are skipped, truncated ones redone). Check the folder with
    oatrace check DIR --engine .... Exit 0 every run ran, 1 a run failed (the last line
    names it), 2 bad input (config, --vary key, unknown experiment, missing extra).

    Example: oatrace sweep lti-single --vary seed=0:4 --vary-start inside:5 --workers 2

    Example: oatrace sweep franze2015-lti --vary schedule.0.t=50:100:0.5
    --design-from recordings/franze2015-lti.mcap
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from oatrace.core import OatraceError

    if out is not None:
        _need_writable(out, folder=True)
    if design_from is not None:
        _need_file(design_from)
    with _needs("sweep"), _one_blas_thread(), Progress(
        TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(), console=err, transient=True, disable=not err.is_terminal,
    ) as bar:
        from oatrace.cli._sweep import sweep_command

        try:
            code = sweep_command(
                name, vary=vary or [], vary_start=vary_start, samples=samples,
                sample_seed=sample_seed, engine=engine, scheduler=scheduler, workers=workers,
                out=out, design_from=design_from, experiments=experiments, retries=retries,
                say=_say, bar=bar, stages=_Stages(bar),
            )  # fmt: skip
        except OatraceError as e:
            raise _fail(str(e)) from None
        except OSError as e:
            raise _fail(f"cannot write {out or 'runs/'}: {e.strerror or e}") from None
    if code:
        raise typer.Exit(code)


# --------------------------------------------------------------------------- check


def _check(
    paths: list[Path], json_out: Path | None, junit_out: Path | None, expect: Path | None,
    *, summary: Any = None,
) -> tuple[list, int]:
    """Check ``paths``, print the tables and the closing lines; (results, exit code 0/1).

    Bad input (a missing path, an unreadable expect file, an unwritable output, a
    damaged recording) raises the one-line exit 2; when no recording could be read at
    all, no table is printed. ``summary``: (engine, summary path) of the summary mode:
    the recordings are checked on the engine and the summary replaces the per-recording
    tables.
    """
    from oatrace.analysis.check import (
        check_paths,
        compare_expect,
        error_line,
        exit_code,
        load_expect,
        render_table,
        summary_line,
        to_json,
        to_junit,
    )
    from oatrace.core import OatraceError

    for p in paths:
        if not p.exists():
            raise _fail(f"no such file or directory: {p}")
    to_stdout = json_out is not None and str(json_out) == "-"
    for o in (None if to_stdout else json_out, junit_out):
        if o is not None:
            _need_writable(o)
    expected = None
    if expect is not None:
        try:
            expected = load_expect(str(expect))
        except (OSError, ValueError, OatraceError) as e:
            msg = str(e) if str(expect) in str(e) else f"{expect}: {e}"
            raise _fail(f"cannot read the expected verdicts: {msg}") from None
    human = err if to_stdout else console
    if summary is None:
        results = check_paths([str(p) for p in paths])
        if any(r.certificates for r in results):
            render_table(results, human)
    else:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        from oatrace.cli._sweep import summary_command
        from oatrace.sweep import check_many

        engine, summary_path = summary
        try:
            with Progress(TextColumn("checks"), BarColumn(),
                          TextColumn("{task.completed}/{task.total}"), TimeElapsedColumn(),
                          console=err, transient=True, disable=not err.is_terminal) as bar:
                task = bar.add_task("checks", total=None)
                results = check_many(
                    paths, engine,
                    on_progress=lambda done, total: bar.update(task, completed=done,
                                                               total=total))
        finally:
            engine.close()
        if any(r.certificates for r in results):
            try:
                summary_command(paths, results, summary_path,
                                lambda line: _say(line, to=human))
            except OSError as e:
                raise _fail(f"cannot write the summary: {e.strerror or e}") from None
    try:
        if to_stdout:
            sys.stdout.write(to_json(results) + "\n")
        elif json_out is not None:
            json_out.write_text(to_json(results))
        if junit_out:
            junit_out.write_text(to_junit(results, expected))
    except OSError as e:
        raise _fail(f"cannot write {e.filename or json_out or junit_out}: "
                    f"{e.strerror or e}") from None
    mismatches = compare_expect(results, expected) if expected is not None else None
    bad = error_line(results)
    if bad is not None:
        raise _fail(bad)
    _say(summary_line(results), to=human)
    if mismatches:
        for line in mismatches:
            _say(f"expect: {line}", to=human)
        n = sum(len(r.certificates) for r in results)
        _say(f"{len(mismatches)} of {n} verdicts differ from {expect}", to=human)
    elif expected is not None:
        _say(f"all verdicts match {expect}", to=human)
    return results, exit_code(results, mismatches)


@app.command()
def check(
    paths: Annotated[
        list[Path],
        typer.Argument(metavar="PATH", help="Recordings (.mcap) or folders of them."),
    ],
    json_out: Annotated[
        Path | None,
        typer.Option("--json", metavar="PATH", help="Write verdicts as JSON (- for stdout)."),
    ] = None,
    junit: Annotated[
        Path | None, typer.Option("--junit", metavar="PATH", help="Write JUnit XML for CI.")
    ] = None,
    expect: Annotated[
        Path | None,
        typer.Option(
            metavar="PATH",
            help="Expected verdicts (JSON): exit 0 iff they match; a JUnit failure is then "
            "a mismatch.",
        ),
    ] = None,
    engine: Annotated[
        str | None,
        typer.Option(metavar="serial|process|dask",
                     help="Check the recordings in parallel on this engine and write one "
                     "summary instead of the per-recording tables."),
    ] = None,
    workers: Annotated[
        int | None, typer.Option(metavar="K", help="Workers of --engine (default: the CPUs).")
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(metavar="tcp://HOST:PORT", help="A running Dask scheduler (--engine dask)."),
    ] = None,
    summary: Annotated[
        Path | None,
        typer.Option(metavar="PATH",
                     help="Where the summary goes (default: the one folder checked): "
                     "summary.md, summary.parquet (per certificate), summary-runs.parquet "
                     "(per recording), margins-vs-PARAM.png (with matplotlib)."),
    ] = None,
    exact: Annotated[
        bool,
        typer.Option("--exact", metavar=FLAG,
                     help="Prove the SOS certificates in rational arithmetic (exact Gram "
                     "projection and LDL^T; python-flint when installed) and print the time."),
    ] = False,
) -> None:
    """Re-certify recordings from the data alone.

    Recomputes every certificate from the recorded numbers; needs no solver and no
    viewer. Exit 0 when every certificate holds, 1 when one is
    violated or inconclusive (not proven), 2 when a recording is missing, unreadable,
    truncated or corrupt (the tables show the verdicts on the part that is whole). With
    --expect, exit 0 iff every verdict matches the expected one, 1 on a mismatch.
    With --engine or --summary: checked in parallel, one summary (per certificate: holds /
    violated / inconclusive, pass rate, worst margin and its recording; margins against
    each parameter of a sweep folder's manifest).

    Example: oatrace check recordings/ --expect recordings/expected.json --junit check.xml
    Example: oatrace check runs/sweep-lti-single/ --engine dask --workers 2
    """
    mode = None
    if engine is not None or summary is not None or scheduler is not None:
        from oatrace.core import OatraceError
        from oatrace.sweep import make_engine

        if summary is not None:
            _need_writable(summary, folder=summary.suffix not in (".md", ".parquet"))
        elif len(paths) != 1 or not paths[0].is_dir():
            raise _fail("--engine writes its summary into the one folder checked: give one "
                        "folder, or --summary PATH")
        try:
            mode = (make_engine(engine, workers=workers, scheduler=scheduler), summary)
        except OatraceError as e:
            raise _fail(str(e)) from None
    if exact and mode is not None:
        raise _fail("--exact checks in this process: not with --engine or --summary")
    if exact:
        import time

        from oatrace.analysis.certificates import exact_mode

        t0 = time.perf_counter()
        with exact_mode():
            _, code = _check(paths, json_out, junit, expect)
        _say(f"exact re-check: {time.perf_counter() - t0:.1f} s", to=err)
    else:
        _, code = _check(paths, json_out, junit, expect, summary=mode)
    if code:
        raise typer.Exit(code)


@app.command()
def offline(
    experiment: Annotated[str, typer.Argument(metavar="EXPERIMENT", help="franze2015.")],
    sets: Annotated[int | None, typer.Option(
        metavar="N", help="Sets of the chain after T_0 (default 40; with --families: each "
                          "family's, default its guide's length).")] = None,
    out: Annotated[
        Path | None,
        typer.Option(metavar="PATH",
                     help="Output MCAP (default: runs/franze2015-sos-chain.mcap, with "
                          "--moving runs/franze2015-sos-moving.mcap)."),
    ] = None,
    moving: Annotated[
        bool, typer.Option(metavar=FLAG, help="Moving centres: the chain of a straight line "
                           "braking onto the goal (each set on a trim state).")
    ] = False,
    v0: Annotated[float, typer.Option(metavar="M/S", help="With --moving: the cruise speed "
                                      "(0 < v0 < v_max = 0.4 m/s).")] = 0.25,
    families: Annotated[
        bool, typer.Option(metavar=FLAG, help="All the experiment's families (one per "
                           "scenario guide) in one artefact; an --out whose hash matches "
                           "is reused.")
    ] = False,
    workers: Annotated[int, typer.Option(metavar="N", help="With --families: Dask worker "
                                         "processes (1: serial).")] = 2,
    redesign: Annotated[bool, typer.Option(metavar=FLAG, help="With --families: design "
                                           "again even when --out matches.")] = False,
) -> None:
    """Design the offline SOS sets of an experiment and write them as an MCAP artefact.

    franze2015: the one-step chain of seed 000 (Proposition 2 with an SOS multiplier) on
    the unicycle's v-form, set by set (serial: each set needs the previous one), with
    every Gram certificate, multiplier and tolerance; ``oatrace check FILE`` (or
    ``--exact``) re-certifies it.

    --moving: the chain with moving centres (set k on a trim state one Euler step behind
    set k - 1) along a straight line at --v0 m/s; each set records its trim input.

    --families: every family of the experiment (the guide chain of each scenario guide,
    0.25 m/s, trim-rotation map), designed in parallel on --workers Dask processes, in one
    artefact with the hash of its inputs (an existing --out is reused when the hash matches).

    Example: oatrace offline franze2015 --sets 40 --out recordings/franze2015-sos-chain.mcap
    """
    if experiment != "franze2015":
        raise _fail(f"no offline design for {experiment!r}: known: franze2015")
    if sets is not None and sets < 1:
        raise _fail(f"--sets must be >= 1, got {sets}")
    if moving and not (math.isfinite(v0) and v0 > 0):
        raise _fail(f"--v0 must be a speed > 0 m/s, got {v0}")
    if families and moving:
        raise _fail("--families and --moving exclude each other (every family moves)")
    if workers < 1:
        raise _fail(f"--workers must be >= 1, got {workers}")
    name = ("franze2015-sos-families.mcap" if families else
            "franze2015-sos-moving.mcap" if moving else "franze2015-sos-chain.mcap")
    target = out if out is not None else Path("runs") / name
    _need_writable(target)
    from oatrace.core import DesignError, OatraceError

    if families:
        with _needs("offline"), _one_blas_thread():
            from oatrace.cli._offline import offline_families

            try:
                fams, reused = offline_families(target, err, workers=workers, n_sets=sets,
                                                redesign=redesign)
            except (DesignError, OatraceError) as e:
                raise _fail(str(e)) from None
        sizes = ", ".join(f"{f.name} {f.n_sets}" for f in fams)
        _say(f"{'reused' if reused else 'wrote'} {target}: {len(fams)} families, T_0 and "
             f"{sizes} SOS sets (check it: oatrace check {target})")
        return
    sets = 40 if sets is None else sets
    with _needs("offline"), _one_blas_thread():
        from oatrace.cli._offline import offline_franze2015

        try:
            n = offline_franze2015(target, sets, err, v0 if moving else None)
        except DesignError as e:
            raise _fail(str(e)) from None
    _say(f"wrote {target}: T_0 and {n} SOS sets (check it: oatrace check {target})")


# --------------------------------------------------------------------------- view / report


@app.command()
def view(
    path: Annotated[Path, typer.Argument(metavar="PATH", help="An MCAP recording.")],
    rrd_out: Annotated[
        Path | None,
        typer.Option(metavar="PATH", help="Where to write the .rrd (default: runs/STEM.rrd)."),
    ] = None,
    spawn: Annotated[
        bool, typer.Option(metavar=FLAG, help="Open the native rerun viewer.")
    ] = False,
    web: Annotated[
        bool, typer.Option(metavar=FLAG, help="Serve the web viewer (blocks; Ctrl-C to stop).")
    ] = False,
    host: Annotated[
        str,
        typer.Option(metavar="ADDR", help="With --web: the address to listen on (0.0.0.0: "
                     "every interface)."),
    ] = "127.0.0.1",
    port: Annotated[
        int | None,
        typer.Option(metavar="N", help="With --web: the port (default 9090, or a free one "
                     "when it is taken; 0: a free one).", min=0, max=65535),
    ] = None,
) -> None:
    """Replay a recording in the rerun viewer.

    Writes the .rrd view (default runs/STEM.rrd), or opens (--spawn) or serves (--web)
    it, through the same rerun sink as a run. --web listens on the loopback only unless
    --host says otherwise, prints the URL (and the ssh port-forward for a remote machine)
    and serves until Ctrl-C. Exit 0 when the view is written or served, 2 on a missing,
    truncated or corrupt recording (the line oatrace check gives), a missing 'viewer'
    extra, an unwritable --rrd-out or a port that is taken.

    Example: oatrace view recordings/lti-single.mcap --web
    """
    from oatrace.core import OatraceError

    _need_file(path)
    with _needs("view"):
        from oatrace.record.view import view as _view
    if (host != "127.0.0.1" or port is not None) and not web:
        raise _fail("--host and --port go with --web")
    if rrd_out is None and not (spawn or web):
        rrd_out = Path("runs") / f"{path.stem}.rrd"
    if rrd_out is not None:
        _need_writable(rrd_out)
    try:
        out = _view(
            str(path), rrd_out=None if rrd_out is None else str(rrd_out), spawn=spawn, web=web,
            host=host, port=port, damaged=False, say=_say,
        )
    except OatraceError as e:
        raise _fail(str(e)) from None
    except OSError as e:
        raise _fail(f"cannot write {rrd_out}: {e.strerror or e}") from None
    if out and not web:
        _say(f"wrote {out} (open with: rerun {out})")


@app.command()
def report(
    path: Annotated[Path, typer.Argument(metavar="PATH", help="An MCAP recording.")],
    out: Annotated[
        Path | None,
        typer.Option(metavar="DIR", help="Output folder (default: reports/STEM/)."),
    ] = None,
) -> None:
    """Write the figures and a Markdown summary.

    The figures (PNG) of the recorded controller and report.md with the certificate
    table. Exit 0 when the report is written, 2 on a missing, truncated or corrupt recording,
    a missing 'report' extra or an unwritable --out.

    Example: oatrace report recordings/lti-single.mcap --out reports/lti
    """
    from oatrace.core import OatraceError

    _need_file(path)
    out = out or Path("reports") / path.stem
    _need_writable(out, folder=True)
    with _needs("report"):
        from oatrace.analysis.report import write_report

        try:
            md = write_report(str(path), str(out))
        except OatraceError as e:
            raise _fail(str(e)) from None
        except OSError as e:
            raise _fail(f"cannot write {out}: {e.strerror or e}") from None
    problems = [
        ln
        for ln in Path(md).read_text().splitlines()
        if ln.startswith("- ") and ("truncated" in ln or "corrupt" in ln or "chunk" in ln)
    ]
    _say(f"wrote {md}")
    if problems:
        raise _fail(f"damaged recording, figures show the part that is whole: {problems[0][2:]}")


@app.command()
def diff(
    a: Annotated[Path, typer.Argument(help="First recording (.mcap).")],
    b: Annotated[Path, typer.Argument(help="Second recording (.mcap).")],
    figure: Annotated[
        Path | None,
        typer.Option(help="Also draw both runs overlaid (path, inputs, k(t) or feature "
                     "error) with the first divergence marked, into this image (.png/.pdf/.svg)."),
    ] = None,
) -> None:
    """Compare the recorded data of two runs exactly (wall-clock solve times excluded).

    Exit 0 identical, 1 different, 2 unreadable.

    Example: oatrace diff recordings/lti-single.mcap runs/lti-single.mcap --figure diff.png
    """
    _diff(a, b, figure=figure)


def _diff(a: Path, b: Path, *, figure: Path | None = None) -> None:
    from oatrace.analysis.diff import diff_recordings
    from oatrace.core import OatraceError
    from oatrace.record.reader import load

    try:
        ra, rb = load(str(a)), load(str(b))
    except OatraceError as e:
        raise _fail(str(e)) from None
    if ra.problems or rb.problems:
        raise _fail(f"damaged recording: {(ra.problems or rb.problems)[0]}")
    diffs = diff_recordings(ra, rb)
    for d in diffs:
        console.print(f"[red]differs[/] {d}", highlight=False)
    if figure is not None:
        from oatrace.analysis.diff_figure import write_diff_figure

        try:
            t_div = write_diff_figure(ra, rb, figure, names=(a.name, b.name))
        except ModuleNotFoundError as e:
            raise _fail(f"--figure needs matplotlib (pip install 'oatrace[report]'): {e}") from None
        if t_div is not None:
            console.print(f"first divergence (states/inputs) at t={t_div:g} s", highlight=False)
        console.print(f"wrote {figure}", highlight=False)
    if diffs:
        raise typer.Exit(1)
    console.print(f"identical data: {a} and {b} (wall-clock solve times excluded)", highlight=False)


@app.command()
def reproduce(
    path: Annotated[Path, typer.Argument(help="A recording (.mcap) to re-create.",
                                         metavar="RUN.mcap")],
    out: Annotated[Path | None, typer.Option(
        help="Where to write the new run (default: runs/STEM-reproduced.mcap).",
        metavar="PATH")] = None,
    redesign: Annotated[bool, typer.Option(
        "--redesign", help="Also recompute the offline design and compare it as a design."
    )] = False,
) -> None:
    """Re-run a recording (attached config, recorded seed) and compare with the original.

    Default: the online loop against the design stored in the recording; the data must be
    identical, or agree within atol 1e-9 + rtol 1e-9 where another machine's arithmetic
    differs in the last bits (the first divergence is named). --redesign: the offline
    design is recomputed and compared as a design — every new set certified, set counts
    within 25 % and covered path within 10 %, every verdict unchanged — with the
    provenance lines that differ. Exit 0 same, 1 different, 2 bad input.

    Example: oatrace reproduce recordings/lti-single.mcap --redesign
    """
    from oatrace.cli._reproduce import reproduce_recording
    from oatrace.core import OatraceError

    if not path.exists():
        raise _fail(f"no such file or directory: {path}")
    out = out or Path("runs") / f"{path.stem}-reproduced.mcap"
    try:
        with _one_blas_thread():
            code = reproduce_recording(
                path, out, redesign=redesign,
                say=lambda line: console.print(line, highlight=False, markup=False),
            )
    except OatraceError as e:
        raise _fail(str(e)) from None
    if code:
        raise typer.Exit(code)


@app.command()
def scene(
    family: Annotated[
        str,
        typer.Argument(metavar="FAMILY", help="settheoretic-lti, settheoretic-switching or vpc."),
    ],
    seed: Annotated[int, typer.Option(metavar="SEED", help="Seed of the scene's draws.")],
    out: Annotated[
        Path | None,
        typer.Option(metavar="PATH", help="Write the TOML here (default: print it)."),
    ] = None,
) -> None:
    """Generate a random scene of a controller family as an experiment TOML.

    Obstacles, start and goal (and the schedule, the landmark) are drawn from the seed
    alone: the same seed gives the same file, which `oatrace run` accepts. Exit 0, or 2
    for an unknown family, a negative seed or an unwritable --out.

    Example: oatrace scene settheoretic-lti --seed 3 --out my-scene.toml
    """
    from oatrace.core import OatraceError
    from oatrace.sim.scenes import generate

    if out is not None:
        _need_writable(out)
    try:
        text = generate(family, seed)
    except OatraceError as e:
        raise _fail(str(e)) from None
    if out is None:
        sys.stdout.write(text)
        return
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    except OSError as e:
        raise _fail(f"cannot write {out}: {e.strerror or e}") from None
    _say(f"wrote {out}")


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:  # pragma: no cover
        sys.exit(130)
