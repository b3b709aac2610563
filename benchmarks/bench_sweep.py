"""Sweep throughput with 1 vs 2 workers (issue 14, item 7: target >= 1.8x on 2 cores).

Designs tests/data/small.toml once (133 sets), then, for each worker count, on one engine
(Dask LocalCluster by default, ``--engine process`` for the process pool):

1. runs/minute: a sweep over N disturbance seeds (one MCAP each, `run_sweep`), the
   engine already started and warmed up by one run per worker (start-up printed apart);
2. checks/minute: `check_many` of the N recordings on the same engine;

then prints the ratios 2 workers / 1 worker, and what bounds the scaling:

* the scheduler overhead per task: M no-op tasks through the engine, wall time / M;
* the design broadcast size: the bytes the engine ships to each worker once (the pickled
  `Shared` of the in-memory transport; nothing is stored), for this scene and for the
  committed franze2015-lti reference loaded with ``Family.from_recorded``.

    python benchmarks/bench_sweep.py [--runs 16] [--engine dask|process]
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def noop(shared: object, job: int) -> int:
    del shared
    return job


def make(kind: str, workers: int):
    from oatrace.sweep import DaskEngine, ProcessEngine

    return DaskEngine(workers) if kind == "dask" else ProcessEngine(workers)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--engine", choices=("dask", "process"), default="dask")
    ap.add_argument("--noop-tasks", type=int, default=200)
    a = ap.parse_args()

    from oatrace.sim import load_experiment, prepare, prepare_from_recorded
    from oatrace.sweep import check_many, parse_vary, plan_sweep, run_sweep
    from oatrace.sweep._sweep import Shared

    cfg = load_experiment(str(ROOT / "tests" / "data" / "small.toml"))
    t0 = time.perf_counter()
    prep = prepare(cfg)
    print(f"design of tests/data/small.toml: {len(prep.design.sets)} sets in "
          f"{time.perf_counter() - t0:.1f} s (once, serial)")
    spec = f"seed=0:{a.runs}"
    plan = plan_sweep(cfg, [parse_vary(spec)], [spec], prep=prep, design="designed")
    warm = {w: plan_sweep(cfg, [parse_vary(f"seed=1000:{1000 + w}")], [], prep=prep,
                          design="designed") for w in (1, 2)}
    size = len(pickle.dumps(Shared(prep.design, prep.family, "/tmp"), protocol=5))
    print(f"design broadcast (once per worker): {size:,} bytes; one job (name, params, "
          f"config TOML): {len(pickle.dumps(plan.jobs[0], protocol=5)):,} bytes")
    ref = ROOT / "recordings" / "franze2015-lti.mcap"
    if ref.is_file():
        from oatrace.record import load
        from oatrace.sim import parse_experiment

        rec = load(str(ref))
        fprep = prepare_from_recorded(parse_experiment(rec.config_toml), rec.sets, rec.models)
        fsize = len(pickle.dumps(Shared(fprep.design, fprep.family, "/tmp"), protocol=5))
        print(f"franze2015-lti design from its recording ({fprep.family.design_summary(fprep)[0]}"
              f" sets): {fsize:,} bytes per worker")

    rates: dict[int, tuple[float, float, float, float]] = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        eng = make(a.engine, workers)
        start = time.perf_counter() - t0
        try:
            t0 = time.perf_counter()
            list(eng.map_unordered(noop, None, list(range(a.noop_tasks))))
            per_task = (time.perf_counter() - t0) / a.noop_tasks
            with tempfile.TemporaryDirectory() as d:
                # warm-up: one run per worker (imports, the design unpickled), not timed
                run_sweep(warm[workers], prep, Path(d) / "warm", eng)
                res = run_sweep(plan, prep, Path(d), eng)
                assert not res.failed, res.failed
                run_rate = res.ran / res.wall_s * 60
                cpu = sum(o["cpu_s"] for o in res.outcomes.values())
                t0 = time.perf_counter()
                checked = check_many([Path(d)], eng)
                check_s = time.perf_counter() - t0
                assert len(checked) == a.runs
                check_rate = a.runs / check_s * 60
        finally:
            eng.close()
        rates[workers] = (run_rate, check_rate, per_task, start)
        print(f"{a.engine} x{workers}: start-up {start:.1f} s; {a.runs} runs in "
              f"{res.wall_s:.1f} s = {run_rate:.1f} runs/min; {a.runs} checks in {check_s:.1f} s "
              f"= {check_rate:.1f} checks/min; no-op task overhead {per_task * 1e3:.2f} ms; "
              f"worker CPU {cpu / a.runs * 1e3:.0f} ms per run, cores obtained "
              f"{cpu / res.wall_s:.2f} (worker CPU s / wall s)")
    r1, r2 = rates[1], rates[2]
    print(f"ratio 2 workers / 1 worker: runs {r2[0] / r1[0]:.2f}x, checks {r2[1] / r1[1]:.2f}x "
          f"(target >= 1.8x); os.cpu_count() = {os.cpu_count()}, load average "
          f"{os.getloadavg()[0]:.1f} (other processes share the cores)")


if __name__ == "__main__":
    main()
