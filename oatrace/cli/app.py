"""`oatrace` command line: run / check / view / report / list.

Exit codes: 0 every certificate holds (or matches --expect), 1 a certificate is
violated (or differs from --expect), 2 bad input (config, unreadable recording).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy loads: small BLAS on 2 cores

app = typer.Typer(
    name="oatrace",
    help="Run obstacle-avoidance controllers, record every run (MCAP + rerun), and "
    "re-certify recordings from the data alone.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
# Logs and CI captures are read as text: give them room instead of rich's 80-column default.
console = Console(width=None if sys.stdout.isatty() else 160)
err = Console(stderr=True, width=None if sys.stderr.isatty() else 160)


def _fail(msg: str, code: int = 2) -> typer.Exit:
    err.print(f"[bold red]error:[/] {msg}", highlight=False, soft_wrap=True)
    return typer.Exit(code)


@app.command("list")
def list_cmd(
    experiments: Annotated[Path, typer.Option(help="Folder of experiment TOML files.")] = Path(
        "experiments"
    ),
) -> None:
    """List the experiments with their one-line descriptions.

    Example: oatrace list
    """
    from oatrace.sim.experiment import describe

    files = sorted(experiments.glob("*.toml")) if experiments.is_dir() else []
    if not files:
        raise _fail(f"no experiments in {experiments}/")
    for f in files:
        console.print(f"[bold]{f.stem:<24}[/] {describe(f)}", highlight=False)


@app.command()
def run(
    name: Annotated[
        str, typer.Argument(help="Experiment name (experiments/NAME.toml) or a TOML path.")
    ],
    out: Annotated[
        Path | None, typer.Option(help="Output MCAP path (default: runs/NAME.mcap).")
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Random seed (default: the config's).")] = None,
    no_rrd: Annotated[
        bool, typer.Option("--no-rrd", help="Do not write the rerun .rrd view.")
    ] = False,
    check: Annotated[bool, typer.Option(help="Check the recording after the run.")] = True,
) -> None:
    """Run an experiment, record it to MCAP (+ .rrd), and print the certificate verdicts.

    Example: oatrace run lti-single --seed 3 --out runs/lti-3.mcap
    """
    from oatrace.core import OatraceError
    from oatrace.sim import load_experiment

    try:
        cfg = load_experiment(name)
    except OatraceError as e:
        raise _fail(str(e)) from None
    out = out or Path("runs") / f"{cfg.name}.mcap"
    try:
        summary = _run_to(cfg, out, seed=seed, rrd=not no_rrd)
    except OatraceError as e:
        raise _fail(str(e)) from None
    parts = [f"{summary.steps} steps", f"{summary.final_t:g} s simulated"]
    if summary.n_sets:
        parts.append(f"{summary.n_sets} sets designed in {summary.design_time_s:.1f} s")
    if summary.reached_terminal_at is not None:
        parts.append(f"target reached at t={summary.reached_terminal_at:g} s")
    parts.append(f"{summary.fallbacks} fallbacks")
    console.print(f"[bold]{cfg.name}[/]: {', '.join(parts)} -> {out}", highlight=False)
    if check:
        _check([out], None, None, None)


def _run_to(cfg, out: Path, *, seed: int | None, rrd: bool):  # noqa: ANN001, ANN202
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from oatrace.sim import prepare, run_prepared
    from oatrace.trace import FanoutRecorder

    tasks: dict[str, int] = {}
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        console=err,
        transient=True,
        disable=not err.is_terminal,
    ) as bar:

        def progress(done: int, total: int, text: str) -> None:
            key = "run" if text == "run" else "design"
            if key not in tasks:
                tasks[key] = bar.add_task(
                    "closed loop" if key == "run" else "offline sets", total=total
                )
            bar.update(
                tasks[key],
                completed=done,
                total=max(total, done),
                description="closed loop" if key == "run" else f"offline sets: {text}",
            )

        prep = prepare(cfg, progress=progress)  # DesignError here: nothing written yet
        with FanoutRecorder(_sinks(out, rrd)) as rec:
            return run_prepared(prep, rec, seed=seed, progress=progress)


def _sinks(out: Path, rrd: bool) -> list:
    from oatrace.record import McapRecorder

    out.parent.mkdir(parents=True, exist_ok=True)
    sinks = [McapRecorder(str(out))]
    if rrd:
        try:
            from oatrace.record import RerunRecorder
        except ImportError:
            err.print("rerun-sdk is not installed (extra 'viewer'): writing no .rrd")
        else:
            sinks.append(RerunRecorder(str(out.with_suffix(".rrd"))))
    return sinks


def _check(
    paths: list[Path], json_out: Path | None, junit_out: Path | None, expect: Path | None
) -> None:
    from oatrace.analysis.check import (
        check_paths,
        compare_expect,
        exit_code,
        load_expect,
        render_table,
        to_json,
        to_junit,
    )
    from oatrace.core import OatraceError

    missing = [p for p in paths if not p.exists()]
    if missing:
        raise _fail(f"no such file or directory: {missing[0]}")
    expected = None
    if expect is not None:
        try:
            expected = load_expect(str(expect))
        except (OSError, ValueError, OatraceError) as e:
            raise _fail(f"cannot read expected verdicts {expect}: {e}") from None
    results = check_paths([str(p) for p in paths])
    to_stdout = json_out is not None and str(json_out) == "-"
    render_table(results, err if to_stdout else console)
    if to_stdout:
        sys.stdout.write(to_json(results) + "\n")
    elif json_out is not None:
        json_out.write_text(to_json(results))
    if junit_out:
        junit_out.write_text(to_junit(results))
    mismatches = compare_expect(results, expected) if expected is not None else None
    if mismatches:
        for line in mismatches:
            err.print(f"[red]expect:[/] {line}", highlight=False)
    elif expected is not None:
        console.print(f"all verdicts match {expect}", highlight=False)
    code = exit_code(results, mismatches)
    if code:
        raise typer.Exit(code)


@app.command()
def check(
    paths: Annotated[list[Path], typer.Argument(help="Recordings (.mcap) or folders of them.")],
    json_out: Annotated[
        Path | None, typer.Option("--json", help="Write verdicts as JSON (- for stdout).")
    ] = None,
    junit: Annotated[Path | None, typer.Option("--junit", help="Write JUnit XML for CI.")] = None,
    expect: Annotated[
        Path | None, typer.Option(help="Expected verdicts (JSON); exit 0 iff they match.")
    ] = None,
) -> None:
    """Recompute every certificate of recordings from the recorded numbers alone.

    Needs no solver and no viewer. Exit 0 every certificate holds, 1 one is violated or
    not proven (inconclusive), 2 a recording is unreadable, truncated or corrupt. With
    --expect, exit 0 iff the verdicts match the expected ones.

    Example: oatrace check recordings/ --expect recordings/expected.json --junit check.xml
    """
    _check(paths, json_out, junit, expect)


@app.command()
def view(
    path: Annotated[Path, typer.Argument(help="An MCAP recording.")],
    rrd_out: Annotated[
        Path | None, typer.Option(help="Where to write the .rrd (default: beside the MCAP).")
    ] = None,
    spawn: Annotated[bool, typer.Option(help="Open the native rerun viewer.")] = False,
    web: Annotated[
        bool, typer.Option(help="Serve the web viewer (blocks; Ctrl-C to stop).")
    ] = False,
) -> None:
    """Replay an MCAP recording through the rerun sink: write (or open, or serve) the view.

    Example: oatrace view recordings/lti-single.mcap --rrd-out /tmp/lti.rrd && rerun /tmp/lti.rrd
    """
    from oatrace.core import OatraceError

    if not path.exists():
        raise _fail(f"no such file: {path}")
    try:
        from oatrace.record.view import view as _view
    except ImportError:
        raise _fail("rerun-sdk is not installed: pip install 'oatrace[viewer]'") from None
    try:
        out = _view(
            str(path), rrd_out=None if rrd_out is None else str(rrd_out), spawn=spawn, web=web
        )
    except OatraceError as e:
        raise _fail(str(e)) from None
    if out:
        console.print(f"wrote {out} (open with: rerun {out})", highlight=False)


@app.command()
def report(
    path: Annotated[Path, typer.Argument(help="An MCAP recording.")],
    out: Annotated[
        Path | None, typer.Option(help="Output folder (default: reports/STEM/).")
    ] = None,
) -> None:
    """Write the figures (PNG) and a Markdown summary with the certificate table.

    Example: oatrace report recordings/lti-single.mcap --out reports/lti
    """
    from oatrace.core import OatraceError

    if not path.exists():
        raise _fail(f"no such file: {path}")
    try:
        from oatrace.analysis.report import write_report
    except ImportError:
        raise _fail("matplotlib is not installed: pip install 'oatrace[report]'") from None
    out = out or Path("reports") / path.stem
    try:
        md = write_report(str(path), str(out))
    except OatraceError as e:
        raise _fail(str(e)) from None
    console.print(f"wrote {md}", highlight=False)
    problems = [
        ln
        for ln in Path(md).read_text().splitlines()
        if ln.startswith("- ") and ("truncated" in ln or "corrupt" in ln or "chunk" in ln)
    ]
    if problems:
        raise _fail(f"damaged recording, figures show the part that is whole: {problems[0][2:]}")


@app.command()
def diff(
    a: Annotated[Path, typer.Argument(help="First recording (.mcap).")],
    b: Annotated[Path, typer.Argument(help="Second recording (.mcap).")],
) -> None:
    """Compare the recorded data of two runs exactly (wall-clock solve times excluded).

    Exit 0 identical, 1 different, 2 unreadable.

    Example: oatrace diff recordings/lti-single.mcap runs/lti-single.mcap
    """
    _diff(a, b)


def _diff(a: Path, b: Path) -> None:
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
    if diffs:
        raise typer.Exit(1)
    console.print(f"identical data: {a} and {b} (wall-clock solve times excluded)", highlight=False)


@app.command()
def reproduce(
    path: Annotated[Path, typer.Argument(help="A recording (.mcap) to re-create.")],
    out: Annotated[Path | None, typer.Option(help="Where to write the new run.")] = None,
) -> None:
    """Re-run an experiment from its recording (attached config, recorded seed) and diff.

    Exit 0 when the new run's data are identical, 1 when they differ.

    Example: oatrace reproduce recordings/lti-single.mcap --out runs/repro.mcap
    """
    from oatrace.core import OatraceError
    from oatrace.record.reader import load
    from oatrace.sim import parse_experiment

    if not path.exists():
        raise _fail(f"no such file: {path}")
    try:
        rec = load(str(path))
        if not rec.config_toml or "seed" not in rec.meta:
            raise _fail(f"{path} carries no config.toml attachment or seed to reproduce from")
        cfg = parse_experiment(rec.config_toml, origin=f"{path.name}:config.toml")
        out = out or Path("runs") / f"{path.stem}-reproduced.mcap"
        _run_to(cfg, out, seed=int(rec.meta["seed"]), rrd=False)
    except OatraceError as e:
        raise _fail(str(e)) from None
    _diff(path, out)


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:  # pragma: no cover
        sys.exit(130)
