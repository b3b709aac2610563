"""``oatrace sweep`` and the summary mode of ``oatrace check`` (``--engine`` / ``--summary``)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

Say = Callable[[str], None]


def sweep_command(
    name: str,
    *,
    vary: list[str],
    vary_start: str | None,
    samples: int | None,
    sample_seed: int,
    engine: str | None,
    scheduler: str | None,
    workers: int | None,
    out: Path | None,
    design_from: Path | None,
    experiments: Path | None,
    retries: int,
    say: Say,
    bar: Any,
    stages: Any,
) -> int:
    """Plan, design once, run; the exit code (0 every run ran, 1 a run failed).

    Raises OatraceError (exit 2) for bad input, before any run.
    """
    from oatrace.sim import load_experiment
    from oatrace.sweep import (
        check_varies,
        make_engine,
        parse_starts,
        parse_vary,
        plan_sweep,
        prepare_design,
        run_sweep,
    )

    base = load_experiment(name, search=experiments)
    varies = [parse_vary(v) for v in vary]
    starts = parse_starts(vary_start) if vary_start else None
    if samples is not None and samples < 1:
        from oatrace.core import ConfigError

        raise ConfigError(f"--samples must be >= 1, got {samples}")
    check_varies(base, varies)
    out = out or Path("runs") / f"sweep-{base.name}"
    eng = make_engine(engine, workers=workers, scheduler=scheduler, retries=retries)
    try:
        prep, design = prepare_design(base, eng, design_from=design_from, progress=stages)
        stages.finish()
        plan = plan_sweep(base, varies, vary, prep=prep, design=design, samples=samples,
                          sample_seed=sample_seed, starts=starts)
        what = " x ".join(f"{v.key} {len(v.values)} values" for v in varies)
        if samples is not None:
            what = f"{samples} seeded draws of {', '.join(v.key for v in varies)}"
        if starts is not None:
            what = (what + " x " if what else "") + f"{starts.count} starts {starts.mode}"
        n_sets, _ = prep.family.design_summary(prep)
        kind = type(eng).__name__.removesuffix("Engine").lower()
        say(f"sweep {base.name}: {len(plan.jobs)} runs ({what or 'the experiment as is'}); "
            f"design {design}, {n_sets} sets; engine {kind} x{eng.workers}")
        task = bar.add_task("runs", total=len(plan.jobs))

        def progress(done: int, total: int, failed: int) -> None:
            bar.update(task, completed=done, total=total,
                       description=f"runs ({failed} failed)" if failed else "runs")

        res = run_sweep(plan, prep, out, eng, on_progress=progress, retries=retries)
    finally:
        eng.close()
    rate = res.ran / res.wall_s * 60 if res.wall_s > 0 and res.ran else 0.0
    say(f"{len(plan.jobs)} runs: {res.ran - len(res.failed)} ran, {len(res.skipped)} skipped "
        f"(whole recordings), {len(res.failed)} failed in {res.wall_s:.1f} s "
        f"({rate:.1f} runs/min) -> {out}/")
    if res.failed:
        first = res.outcomes[res.failed[0]]
        say(f"{len(res.failed)} runs failed (NAME.run.json); first: {res.failed[0]}: "
            f"{first.get('error')}")
        return 1
    return 0


def summary_command(paths: list[Path], results: list, summary: Path | None, say: Say) -> None:
    """Write the summary (Parquet + Markdown, figures when matplotlib is installed) of
    ``results`` and print its certificate table."""
    import math

    from oatrace.sweep import write_summary

    folder = paths[0] if len(paths) == 1 and paths[0].is_dir() else None
    target = summary or folder or Path(".")
    runs, certs, files = write_summary(results, target, folder=folder)
    say(f"{'certificate':<26} {'holds':>6} {'violated':>9} {'inconcl.':>9} {'pass':>7} "
        f"{'worst margin':>13}  worst run")
    for r in certs.itertuples():
        m = f"{r.worst_margin:.4g}" if math.isfinite(r.worst_margin) else "-"
        say(f"{r.certificate:<26} {r.holds:>6} {r.violated:>9} {r.inconclusive:>9} "
            f"{r.pass_rate:>7.1%} {m:>13}  {r.worst_run}")
    try:
        from oatrace.sweep._figures import write_figures
    except ImportError:  # pragma: no cover - matplotlib is imported inside write_figures
        figs: list[Path] = []
    else:
        try:
            figs = write_figures(runs, files[0].parent)
        except ImportError:
            say("note: matplotlib is not installed: no figures (pip install 'oatrace[report]')")
            figs = []
    say(f"wrote {', '.join(str(f) for f in [*files, *figs])}")


__all__ = ["summary_command", "sweep_command"]
