"""A sweep: one design, many runs, one MCAP recording each, resumable.

Files in the output folder DIR:

* ``sweep.json``: the manifest: the experiment, where the design came from, the ``--vary``
  options, and every planned run (name, parameters, config hash). ``oatrace check DIR``
  reads it to plot margins against the parameters. A folder holding another sweep's
  manifest is refused (one line), so a resume never mixes two sweeps.
* ``NAME.mcap``: the recording of run NAME (`oatrace.sweep._plan.run_name`), written as
  ``NAME.mcap.part`` and renamed when the run has ended, so a whole file is a finished run;
* ``NAME.run.json``: the outcome of run NAME: ``ok`` (steps, simulated and wall time,
  fallbacks) or ``failed`` with its error line (a run that raises does not stop the sweep;
  a worker that died under it is retried, then reported).

Resume: a run whose recording exists, is whole (the reader finds no problem, no
truncation) and carries the run's config hash is skipped; any other is (re)done.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from oatrace.core import ConfigError, OatraceError
from oatrace.sim import ExperimentConfig, Prepared, parse_experiment, prepare
from oatrace.sim import run as run_loop
from oatrace.sim.family import Family
from oatrace.sweep._engines import Engine
from oatrace.sweep._plan import RunJob, Vary, combinations, make_job
from oatrace.sweep._starts import StartDraws, draw_starts, region, start_overrides

MANIFEST = "sweep.json"
MANIFEST_VERSION = 1


@dataclass(frozen=True)
class Faults:
    """Fault injection for tests (as ``fail_at_steps`` of the loop): runs that raise, runs
    whose worker process exits at once (``os._exit``), always or on the first attempt."""

    raise_in: frozenset[str] = frozenset()
    exit_in: frozenset[str] = frozenset()
    exit_once_in: frozenset[str] = frozenset()


@dataclass(frozen=True)
class Shared:
    """What every worker gets once: the design, the family that runs it, the output folder."""

    design: Any
    family: Family[Any, Any, Any]
    out_dir: str
    faults: Faults = field(default_factory=Faults)


def run_job(shared: Shared, job: RunJob) -> dict[str, Any]:
    """Run ``job`` on the shared design into ``out_dir/NAME.mcap``; its outcome (a JSON-ready
    dict: ``status`` ok / failed, ``error``, ``steps``, ``final_t``, ``reached_at``,
    ``fallbacks``, ``wall_s``, ``cpu_s``: this process's CPU time). A run that raises gives
    ``failed`` and leaves no recording."""
    from oatrace.record import McapRecorder

    t0, c0 = time.perf_counter(), time.process_time()
    out = Path(shared.out_dir) / f"{job.name}.mcap"
    part = out.with_name(out.name + ".part")
    faults = shared.faults
    if job.name in faults.exit_in:
        os._exit(3)
    if job.name in faults.exit_once_in:
        marker = out.with_name(f".{job.name}.killed")
        if not marker.exists():
            marker.touch()
            os._exit(3)
    try:
        cfg = parse_experiment(job.config_toml, origin=f"run {job.name}")
        prep = Prepared(cfg=cfg, design=shared.design, family=shared.family)
        if job.name in faults.raise_in:
            raise RuntimeError("injected failure (Faults.raise_in)")
        with McapRecorder(str(part)) as rec:
            s = run_loop(prep, rec)
        os.replace(part, out)
    except Exception as e:
        part.unlink(missing_ok=True)
        return {"status": "failed", "error": f"{type(e).__name__}: {e}".splitlines()[0],
                "wall_s": round(time.perf_counter() - t0, 3),
                "cpu_s": round(time.process_time() - c0, 3)}
    return {"status": "ok", "error": None, "steps": s.steps, "final_t": s.final_t,
            "reached_at": s.reached_terminal_at, "fallbacks": s.fallbacks,
            "wall_s": round(time.perf_counter() - t0, 3),
            "cpu_s": round(time.process_time() - c0, 3)}


# --------------------------------------------------------------------------- plan


@dataclass(frozen=True)
class SweepPlan:
    """The runs of a sweep and what made them (recorded in the manifest)."""

    base: ExperimentConfig[Any]
    varies: tuple[Vary, ...]
    specs: tuple[str, ...]
    samples: int | None
    sample_seed: int
    starts: StartDraws | None
    design: str
    jobs: tuple[RunJob, ...]

    def manifest(self) -> dict[str, Any]:
        return {
            "oatrace_sweep": MANIFEST_VERSION,
            "experiment": self.base.name,
            "controller": self.base.controller,
            "config_hash": self.base.config_hash,
            "design": self.design,
            "vary": list(self.specs),
            "samples": self.samples,
            "sample_seed": self.sample_seed,
            "starts": None if self.starts is None else f"{self.starts.mode}:{self.starts.count}",
            "runs": [{"name": j.name, "params": j.params, "config_hash": j.config_hash}
                     for j in self.jobs],
        }


def check_varies(base: ExperimentConfig[Any], varies: Sequence[Vary]) -> None:
    """Each ``--vary`` key alone, at its first value, through the loader: a bad key or value
    is one ConfigError line naming the option (before any design is made)."""
    for v in varies:
        try:
            make_job(base, {v.key: v.values[0]}, {v.path: (v.key, v.values[0])})
        except ConfigError as e:
            msg = str(e)
            if msg.startswith("--vary"):
                raise
            shown = f"{v.key}={v.values[0]!r}"
            msg = msg.split(": ", 1)[1] if msg.startswith("run ") and ": " in msg else msg
            raise ConfigError(f"--vary {shown}: {msg}") from None


def plan_sweep(
    base: ExperimentConfig[Any],
    varies: Sequence[Vary],
    specs: Sequence[str],
    *,
    prep: Prepared[Any, Any, Any],
    design: str,
    samples: int | None = None,
    sample_seed: int = 0,
    starts: StartDraws | None = None,
) -> SweepPlan:
    """Every run (`combinations` x the start draws), each config validated.

    Start draws that the loader refuses (e.g. a VPC start inside a safety circle) are
    replaced by further seeded draws; a ``--vary`` value it refuses is a ConfigError.
    """
    import tomllib

    combos = combinations(varies, samples, sample_seed)
    if not varies and starts is None:
        combos = [{}]
    jobs: list[RunJob] = []
    if starts is None:
        for c in combos:
            jobs.append(make_job(base, c, {v.path: (v.key, c[v.key]) for v in varies}))
    else:
        guides = tomllib.loads(base.source).get("families", {}).get("guides")
        reg = region(prep)
        pool = draw_starts(reg, StartDraws(starts.mode, starts.count * 4), sample_seed)
        chosen: list[tuple[int, np.ndarray]] = []
        for z in pool:
            if len(chosen) == starts.count:
                break
            try:
                make_job(base, {"start": "probe"}, start_overrides(guides, z))
            except ConfigError:
                continue
            chosen.append((len(chosen), z))
        if len(chosen) < starts.count:
            raise ConfigError(f"--vary-start {starts.mode}:{starts.count}: only {len(chosen)} "
                              f"of {len(pool)} drawn starts pass the config loader")
        for c in combos:
            for k, z in chosen:
                params: dict[str, Any] = {**c, "start": f"{starts.mode}.{k}",
                                          "start.z": [float(x) for x in z]}
                ov = {v.path: (v.key, c[v.key]) for v in varies}
                ov.update(start_overrides(guides, z))
                jobs.append(make_job(base, params, ov))
    names = [j.name for j in jobs]
    if len(set(names)) != len(names):
        raise ConfigError("two runs of the sweep have the same parameters (a repeated value "
                          "in --vary?)")
    return SweepPlan(base, tuple(varies), tuple(specs), samples, sample_seed, starts,
                     design, tuple(jobs))


# --------------------------------------------------------------------------- design


def prepare_design(
    base: ExperimentConfig[Any],
    engine: Engine,
    *,
    design_from: Path | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> tuple[Prepared[Any, Any, Any], str]:
    """The one design of a sweep, and where it came from: the family's ``prepare`` through
    the engine's executor, or ``Family.from_recorded`` of ``design_from`` (nothing
    recomputed). Raises OatraceError for a damaged recording or one of another family."""
    from oatrace.record import load
    from oatrace.sim import prepare_from_recorded

    if design_from is None:
        t0 = time.perf_counter()
        prep = prepare(base, progress=progress, executor=engine.executor)
        return prep, f"designed ({time.perf_counter() - t0:.1f} s)"
    rec = load(str(design_from))
    if rec.problems:
        raise OatraceError(f"damaged recording {design_from}: {rec.problems[0]}")
    ctrl = rec.meta.get("controller", "")
    if ctrl != base.controller:
        raise OatraceError(f"--design-from {design_from}: a {ctrl or 'unknown'} recording, but "
                           f"{base.name} runs {base.controller}")
    prep = prepare_from_recorded(base, rec.sets, rec.models)
    same = rec.meta.get("config_hash") == base.config_hash
    return prep, (f"from {design_from} (config hash {rec.meta.get('config_hash', '?')}"
                  f"{', same as the experiment' if same else ', differs from the experiment'})")


# --------------------------------------------------------------------------- run


@dataclass(frozen=True)
class SweepResult:
    """Outcomes by run name (the ``NAME.run.json`` contents) and the counts."""

    outcomes: dict[str, dict[str, Any]]
    skipped: tuple[str, ...]
    wall_s: float

    @property
    def ran(self) -> int:
        return len(self.outcomes) - len(self.skipped)

    @property
    def failed(self) -> list[str]:
        return [n for n, o in self.outcomes.items() if o["status"] == "failed"]


def _whole(path: Path, config_hash: str) -> bool:
    from oatrace.core import RecordingError
    from oatrace.record import load

    try:
        rec = load(str(path))
    except (RecordingError, OSError):
        return False
    return (not rec.problems and rec.truncated_at_s is None
            and rec.meta.get("config_hash") == config_hash)


def _write_json(path: Path, doc: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def run_sweep(
    plan: SweepPlan,
    prep: Prepared[Any, Any, Any],
    out_dir: Path,
    engine: Engine,
    *,
    on_progress: Callable[[int, int, int], None] | None = None,
    faults: Faults = Faults(),
    retries: int = 1,
) -> SweepResult:
    """Run every job of ``plan`` not already whole in ``out_dir`` on ``engine``.

    on_progress(done, total, failed) after each run. Raises OatraceError when ``out_dir``
    holds another sweep's manifest.
    """
    t0 = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    mpath = out_dir / MANIFEST
    doc = plan.manifest()
    if mpath.exists():
        try:
            old = json.loads(mpath.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise OatraceError(f"cannot read {mpath}: {e}") from None
        if old.get("runs") != doc["runs"]:
            raise OatraceError(f"{out_dir} holds another sweep ({old.get('experiment')}, "
                               f"{len(old.get('runs', []))} runs); pass another --out")
    _write_json(mpath, doc)
    outcomes: dict[str, dict[str, Any]] = {}
    skipped: list[str] = []
    todo: list[RunJob] = []
    for j in plan.jobs:
        side = out_dir / f"{j.name}.run.json"
        if (out_dir / f"{j.name}.mcap").exists() and _whole(out_dir / f"{j.name}.mcap",
                                                             j.config_hash):
            try:
                outcomes[j.name] = json.loads(side.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                outcomes[j.name] = {"name": j.name, "params": j.params, "status": "ok",
                                    "error": None}
            skipped.append(j.name)
        else:
            (out_dir / f"{j.name}.mcap").unlink(missing_ok=True)
            todo.append(j)
    total, failed = len(plan.jobs), 0
    if on_progress is not None:
        on_progress(len(skipped), total, 0)
    shared = Shared(prep.design, prep.family, str(out_dir), faults)
    for r in engine.map_unordered(run_job, shared, todo, retries=retries):
        j = todo[r.index]
        o = r.value if r.value is not None else {"status": "failed", "error": r.error}
        o = {"name": j.name, "params": j.params, **o, "attempts": r.attempts}
        failed += o["status"] == "failed"
        _write_json(out_dir / f"{j.name}.run.json", o)
        outcomes[j.name] = o
        if on_progress is not None:
            on_progress(len(outcomes), total, failed)
    ordered = {j.name: outcomes[j.name] for j in plan.jobs}
    return SweepResult(ordered, tuple(skipped), time.perf_counter() - t0)


__all__ = ["MANIFEST", "Faults", "Shared", "SweepPlan", "SweepResult", "check_varies",
           "plan_sweep", "prepare_design", "run_job", "run_sweep"]
