"""Generated scenes end to end: design, run and check N seeded scenes of one family (issue 16).

    python benchmarks/bench_scenes.py --family settheoretic-lti --n 10 --engine process

Each scene (`oatrace.sim.scenes.generate(family, seed)`, seeds 0..N-1, or from --first) is
one job of an `oatrace.sim.parallel` executor (serial, or a process pool of --workers): the
offline design runs serially inside its job. Every outcome is counted as one of

- certified: designed, ran, every certificate holds;
- refused: a one-line `OatraceError` (DesignError / ConfigError / a run refusal), tallied
  by reason (numbers masked so that reasons of one kind group);
- not holding: ran, but some certificate is violated or inconclusive (named);
- crashed: any other exception (its traceback is printed).

``--tally RUN.txt ...`` (first argument) prints a markdown table of the per-scene lines of
earlier runs (also of runs stopped early), for ``benchmarks/results/scenes-*.md``.

It also counts the online solves that failed (status not optimal, or a fallback), the steps a
fallback solve rescued (``solver_recovered`` events), and refusals that quote a solver's own
message (must be 0). Results are printed per scene as they arrive (seed order).

No timing is asserted; the wall time per scene is printed for information.

Measured (shared 2-core machine, load 6-13, 1 process per run; benchmarks/results/scenes-*.md):
settheoretic-lti seeds 0-86: 87 certified (4 of them by the max_sets fallback), 0 refused,
0 crashed; vpc seeds 0-99: 100 certified, 0 fallback steps, 62 steps rescued by a restart in
52 scenes, 0 crashed; settheoretic-switching seeds 9-11: 1 with only family_sets
inconclusive, 2 refused (an obstacle family's one-step set), 0 crashed.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
import traceback
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from oatrace.sim.parallel import ProcessExecutor, SerialExecutor
from oatrace.sim.scenes import FAMILY_NAMES

SOLVER_TEXT = ("Try another solver", "verbose=True", "Solver '", "Traceback")
"""Fragments of a solver's own error text; a refusal must never contain them."""


@dataclass(frozen=True)
class Outcome:
    """What became of one scene: kind is certified / refused / not_holding / crashed."""

    seed: int
    kind: str
    detail: str
    seconds: float
    solves: int = 0
    """Controller steps that called a solver."""
    failed: int = 0
    """Steps whose solve failed (status neither optimal nor not_solved, or a fallback)."""
    rescued: int = 0
    """Steps whose first solve failed and a fallback solve (restart) was applied instead."""


def scene_job(job: tuple[str, int]) -> Outcome:
    """Generate, design, run (MCAP to a temporary folder) and check one scene."""
    from oatrace.analysis.certificates import Verdict
    from oatrace.analysis.check import check_paths
    from oatrace.core import OatraceError
    from oatrace.record import McapRecorder
    from oatrace.sim import parse_experiment, prepare, run
    from oatrace.sim.scenes import generate

    family, seed = job
    t0 = time.perf_counter()
    try:
        cfg = parse_experiment(generate(family, seed), origin=f"scene-{seed}")
        prep = prepare(cfg, executor=SerialExecutor())
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "scene.mcap"
            with McapRecorder(str(out)) as rec:
                run(prep, rec)
            results = check_paths([out])
            solves, failed, rescued = _solve_counts(out)
    except OatraceError as e:
        return Outcome(seed, "refused", " ".join(str(e).split()), time.perf_counter() - t0)
    except Exception:
        return Outcome(seed, "crashed", traceback.format_exc(), time.perf_counter() - t0)
    dt = time.perf_counter() - t0
    bad = [f"{c.name} {c.verdict.value}" for r in results for c in r.certificates
           if c.verdict is not Verdict.HOLDS]
    problems = [p for r in results for p in r.problems]
    if bad or problems or not any(r.certificates for r in results):
        return Outcome(seed, "not_holding", ", ".join(bad + problems) or "no certificates", dt,
                       solves, failed, rescued)
    return Outcome(seed, "certified", "", dt, solves, failed, rescued)


def _solve_counts(path: Path) -> tuple[int, int, int]:
    """(solver steps, failed steps, rescued steps) of a recording: a step failed if its
    status is not optimal / not_solved or it fell back; rescued: a ``solver_recovered`` event."""
    from oatrace.record.reader import load

    rec = load(path)
    steps = rec.steps()
    called = steps["status"] != "not_solved"
    bad = called & ((steps["status"] != "optimal") | steps["fallback"].astype(bool))
    ev = rec.events()
    rescued = int((ev["kind"] == "solver_recovered").sum()) if len(ev) else 0
    return int(called.sum()), int(bad.sum()), rescued


def _reason(msg: str) -> str:
    """The refusal with its numbers and coordinates masked (``#``)."""
    return re.sub(r"-?\d+(\.\d+)?(e-?\d+)?", "#", msg.removeprefix("scene-").strip())


_LINE = re.compile(r"^\s*(\d+) (certified|refused|not_holding|crashed)\s+([\d.]+)  ?(.*?)"
                   r"(?: \[(\d+)/(\d+) solves failed, (\d+) rescued\])?$")


def tally(paths: list[str]) -> str:
    """A markdown table of the per-scene lines printed by runs of this script (also of runs
    stopped before their end): the outcome counts and shares, the failed online solves, the
    refusal reasons and the certificates not holding. The last line of a seed wins."""
    rows: dict[int, Outcome] = {}
    for p in paths:
        for line in Path(p).read_text().splitlines():
            m = _LINE.match(line)
            if m:
                seed, kind, secs, detail, failed, solves, rescued = m.groups()
                rows[int(seed)] = Outcome(int(seed), kind, detail.strip(), float(secs),
                                          int(solves or 0), int(failed or 0), int(rescued or 0))
    out = list(rows.values())
    n = len(out)
    counts = Counter(o.kind for o in out)
    lines = [f"{n} scenes (seeds {', '.join(_ranges(sorted(rows)))})", "",
             "| outcome | scenes | share |", "|---|---|---|"]
    lines += [f"| {k} | {counts[k]} | {counts[k] / max(n, 1):.0%} |"
              for k in ("certified", "refused", "not_holding", "crashed")]
    failed = sum(o.failed for o in out)
    lines += ["", f"steps whose every solve failed (fallback): {failed} in "
              f"{sum(1 for o in out if o.failed)} scenes; steps rescued by a restart: "
              f"{sum(o.rescued for o in out)} in {sum(1 for o in out if o.rescued)} scenes; "
              f"median {sorted(o.seconds for o in out)[n // 2] if n else 0:.0f} s per scene"]
    for title, kind in (("refused", "refused"), ("not holding", "not_holding"),
                        ("crashed", "crashed")):
        sel = [o for o in out if o.kind == kind]
        if sel:
            lines += ["", f"{title}:"] + [f"- seed {o.seed}: {o.detail}" for o in sel]
    return "\n".join(lines) + "\n"


def _ranges(seeds: list[int]) -> list[str]:
    """[0, 1, 2, 5] -> ["0-2", "5"]."""
    out: list[str] = []
    for s in seeds:
        if out and int(out[-1].split("-")[-1]) == s - 1:
            out[-1] = f"{out[-1].split('-')[0]}-{s}"
        else:
            out.append(str(s))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    if len(sys.argv) > 1 and sys.argv[1] == "--tally":  # tally printed runs, run nothing
        print(tally(sys.argv[2:]), end="")
        return
    ap.add_argument("--family", choices=FAMILY_NAMES, required=True)
    ap.add_argument("--n", type=int, default=10, help="number of scenes (seeds)")
    ap.add_argument("--first", type=int, default=0, help="first seed")
    ap.add_argument("--seeds", default="",
                    help="comma-separated seeds instead of --first/--n (re-runs)")
    ap.add_argument("--engine", choices=("serial", "process"), default="serial")
    ap.add_argument("--workers", type=int, default=2, help="process pool size")
    a = ap.parse_args()
    ex = SerialExecutor() if a.engine == "serial" else ProcessExecutor(a.workers)
    seeds = ([int(s) for s in a.seeds.split(",")] if a.seeds
             else list(range(a.first, a.first + a.n)))
    a.n = len(seeds)
    jobs = [(a.family, s) for s in seeds]
    t0 = time.perf_counter()
    print(f"{a.family}: {a.n} scenes (seeds {a.seeds or f'{a.first}..{a.first + a.n - 1}'}), "
          f"engine {a.engine}")
    print(f"{'seed':>5} {'outcome':<12} {'s':>6}  detail", flush=True)
    outcomes = []
    for o in ex.map(scene_job, jobs):  # in seed order, printed as they arrive
        outcomes.append(o)
        first = o.detail.strip().splitlines()[-1] if o.kind == "crashed" else o.detail
        fails = (f" [{o.failed}/{o.solves} solves failed, {o.rescued} rescued]"
                 if o.failed or o.rescued else "")
        print(f"{o.seed:>5} {o.kind:<12} {o.seconds:>6.1f}  {first}{fails}", flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s wall")
    counts = Counter(o.kind for o in outcomes)
    print()
    print(f"{'outcome':<12} {'scenes':>6} {'share':>6}")
    for kind in ("certified", "refused", "not_holding", "crashed"):
        print(f"{kind:<12} {counts[kind]:>6} {counts[kind] / max(a.n, 1):>6.0%}")
    solves = sum(o.solves for o in outcomes)
    failed = sum(o.failed for o in outcomes)
    rescued = sum(o.rescued for o in outcomes)
    with_fail = sum(1 for o in outcomes if o.failed)
    print(f"\nonline solves {solves}: {failed} failed ({failed / max(solves, 1):.2%}) in "
          f"{with_fail} scenes; {rescued} rescued by a fallback solve")
    passed = [o.seed for o in outcomes if o.kind == "refused"
              and any(t in o.detail for t in SOLVER_TEXT)]
    print(f"refusals quoting a solver's own message: {len(passed)} {passed or ''}")
    reasons = Counter(_reason(o.detail) for o in outcomes if o.kind == "refused")
    if reasons:
        print("\nrefusal reasons:")
        for r, k in reasons.most_common():
            print(f"  {k} x {r}")
    names = Counter(n.split()[0] for o in outcomes if o.kind == "not_holding"
                    for n in o.detail.split(", "))
    if names:
        print("\ncertificates not holding:")
        for r, k in names.most_common():
            print(f"  {k} x {r}")
    for o in outcomes:
        if o.kind == "crashed":
            print(f"\ncrash, seed {o.seed}:\n{o.detail}")


if __name__ == "__main__":
    main()
