"""``oatrace reproduce``: re-create a run from its recording and compare, honestly.

Default: the online loop is re-run against the offline design stored in the recording
(attached config, recorded seed) and the data must be identical, or within the stated
tolerance of `oatrace.analysis.compare` where another machine's arithmetic differs in the
last bits; the first divergence is named. ``--redesign``: the offline design is recomputed
too and compared as a design (every new set certified, set counts and covered path within
tolerance, every verdict unchanged), with the provenance lines that differ.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from oatrace.analysis.check import check_recording
from oatrace.analysis.compare import (
    COUNT_RTOL,
    DATA_ATOL,
    DATA_RTOL,
    PATH_RTOL,
    compare_data,
    compare_designs,
)
from oatrace.core import OatraceError
from oatrace.record import McapRecorder, Recording, load
from oatrace.sim import parse_experiment, prepare, prepare_from_recorded, run

Say = Callable[[str], None]
Progress = Callable[[int, int, str], None]


def reproduce_recording(
    path: Path, out: Path, *, redesign: bool, say: Say, progress: Progress | None = None
) -> int:
    """Re-run ``path`` into ``out`` and print the comparison; the exit code (0 same, 1 not).

    Raises OatraceError (exit 2) for a damaged recording or one without config and seed —
    before anything is re-run.
    """
    rec = load(str(path))
    if rec.problems:
        raise OatraceError(f"damaged recording {path}: {rec.problems[0]}")
    if not rec.config_toml or "seed" not in rec.meta:
        raise OatraceError(f"{path} carries no config.toml attachment or seed to reproduce from")
    cfg = parse_experiment(rec.config_toml, origin=f"{path.name}:config.toml")
    seed = int(rec.meta["seed"])
    if redesign:
        prep = prepare(cfg, progress=progress)
    else:
        prep = prepare_from_recorded(cfg, rec.sets, rec.models)
    out.parent.mkdir(parents=True, exist_ok=True)
    with McapRecorder(str(out)) as sink:
        run(prep, sink, seed=seed, progress=progress)
    new = load(str(out))
    what = "offline design recomputed" if redesign else "online loop on the recorded design"
    say(f"reproduce {path} (seed {seed}, {what}) -> {out}")
    return _redesign_report(rec, new, say) if redesign else _data_report(rec, new, say)


def _data_report(rec: Recording, new: Recording, say: Say) -> int:
    cmp = compare_data(rec, new)
    tol = f"atol {DATA_ATOL:g} + rtol {DATA_RTOL:g}"
    if cmp.identical:
        say("identical data (wall-clock solve times excluded)")
        return 0
    if cmp.within_tolerance:
        say(f"same data within {tol} (max |difference| {cmp.max_abs_diff:.3g}); first "
            f"difference: {cmp.first_difference}")
        return 0
    say(f"differs beyond {tol}; first divergence: {cmp.first_beyond_tolerance}")
    for d in [d for d in cmp.differences if d != cmp.first_beyond_tolerance][:5]:
        say(f"  also: {d}")
    return 1


def _redesign_report(rec: Recording, new: Recording, say: Say) -> int:
    ca, cb = check_recording(rec), check_recording(new)
    dc = compare_designs(rec, new, ca, cb)
    say(f"design (tolerance: set count ±{COUNT_RTOL:.0%}, covered path ±{PATH_RTOL:.0%})")
    say(f"  {'family':<14} {'sets':>6} {'now':>6} {'path m':>8} {'now':>8}  ok")
    for f in dc.families:
        ok = "yes" if f.count_ok and f.path_ok else "NO"
        say(f"  {f.family:<14} {f.sets_a:>6} {f.sets_b:>6} {f.path_a_m:>8.2f} "
            f"{f.path_b_m:>8.2f}  {ok}")
    changed = [(n, a, b) for n, a, b in dc.verdicts if a != b]
    say(f"verdicts: {len(dc.verdicts)} certificates, "
        + ("all unchanged" if not changed else f"{len(changed)} changed"))
    for n, a, b in changed:
        say(f"  {n}: {a} -> {b}")
    if dc.provenance:
        say("provenance that differs:")
        for k, a, b in dc.provenance:
            say(f"  {k}: {a} -> {b}")
    for n in dc.notes:
        say(f"  {n}")
    say("same design within tolerance" if dc.ok else "the redesign differs (see above)")
    return 0 if dc.ok else 1


__all__ = ["reproduce_recording"]
