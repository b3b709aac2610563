"""The paper's comparison (seed 002), measured: computation time per update of the
centralized RHC against the decentralized scheme, on the same scene in one run, and how both
scale with the number of robots (5, 10, 20 on a generated scene); the local problems of one
update through the executor seam (serial against a process pool).

Each arm runs the planning updates only (the coordinator's `update(k)`, the robots on their
plans: the tracking law costs microseconds), --updates updates from the same start, in this
process (the pool: spawned workers, one BLAS thread each). Per update: the centralized
problem's wall time; the decentralized update's wall time run serially (the sum of the local
solves, retries included), and the largest local solve of the update (what each robot would
wait for when it solves its own problem onboard, as in the paper). A scheme stops growing
once one of its updates exceeds --budget seconds.

Generated scene: N robots on a grid of 0.75 m (rows of 5), targets 8 m to the right, two
disc obstacles beside the lanes, communication edges between grid neighbours (a star is
impossible for 20 robots with d_safe = 0.3 m and d_com = 1.2 m).

Measured here (2 cores shared with other jobs; s per update; --updates 5, the experiment
row --updates 20): centralized / decentralized-serial / persistent pool (2) / largest local
solve: experiment scene 1.18 / 0.83 / 0.73 / 0.31 (centralized / largest local 3.9x);
generated N = 5: 0.38 / 0.59 / 0.59 / 0.20 (1.9x); N = 10: 3.05 / 1.81 / 1.68 / 0.34 (9.0x);
N = 20: 24.6 / 6.9 / 6.2 / 0.89 (27.6x; 4 decentralized fallbacks). A pool per update
(ProcessExecutor) costs 11-22 s per update. The paper: 10 s vs 0.3 s (33x) at 5 robots.

Run: python benchmarks/bench_defoort_scaling.py [--updates 8] [--sizes 5 10 20]
     [--budget 60] [--workers 2]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import dataclasses
import time

import numpy as np

from oatrace.controllers.defoort import Coordinator, DefoortConfig, Scene
from oatrace.models import Unicycle
from oatrace.sim.parallel import ProcessExecutor, SerialExecutor

MODEL = Unicycle(dt=0.1, v_max=0.5, w_max=1.5, eps_v=0.04, eps_w=0.25)
CFG = DefoortConfig(horizon_s=2.4, update_s=0.4, n_samples=12, d_safe=0.3, d_com=1.2,
                    rho=0.06, delta=0.1)


class PersistentPool:
    """An `Executor` over one long-lived pool of spawned workers (one BLAS thread each):
    `oatrace.sim.parallel.ProcessExecutor` starts a pool per `map` call, which costs seconds
    per update (measured in the "pool (per map)" column)."""

    def __init__(self, workers: int) -> None:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        from oatrace.sim.parallel import _one_blas_thread

        self.n = workers
        self.ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                      initializer=_one_blas_thread)

    @property
    def workers(self) -> int:
        return self.n

    def map(self, fn, items):  # type: ignore[no-untyped-def]
        return self.ex.map(fn, list(items))

    def close(self) -> None:
        self.ex.shutdown()


def scene(n: int) -> Scene:
    cols = 5
    rows = int(np.ceil(n / cols))
    ids, starts, edges = [], [], []
    for i in range(n):
        r, c = divmod(i, cols)
        ids.append(f"r{i + 1}")
        starts.append([1.0 + 0.75 * r, 1.0 + 0.75 * c, 0.0])
        if c and i - 1 >= 0:
            edges.append((i - 1, i))
        if r:
            edges.append((i - cols, i))
    S = np.array(starts)
    y_mid = 1.0 + 0.75 * (min(n, cols) - 1) / 2
    obs = np.array([[5.0, y_mid + 0.75 * cols / 2 + 1.0, 0.4],
                    [6.5, y_mid - 0.75 * cols / 2 - 1.0, 0.4]])
    del rows
    return Scene(tuple(ids), S, S[:, :2] + [8.0, 0.0], obs, 0.1, tuple(sorted(edges)))


def experiment_scene() -> Scene:
    """The scene of experiments/defoort-five-robots.toml (star graph, six discs)."""
    from pathlib import Path

    from oatrace.sim import load_experiment

    spec = load_experiment("defoort-five-robots",
                           search=Path(__file__).resolve().parents[1] / "experiments").spec
    return Scene(spec.robots, spec.starts, spec.goals, spec.obstacles, spec.radius,
                 spec.edges)


def arm(sc: Scene, scheme: str, updates: int, executor: object | None) -> dict[str, float]:
    cfg = dataclasses.replace(CFG, scheme=scheme)
    co = Coordinator(cfg, MODEL, sc, executor)  # type: ignore[arg-type]
    walls, worst_local, fails = [], [], 0
    for k in range(updates):
        t0 = time.perf_counter()
        upd = co.update(k, k * cfg.shift * 2)
        walls.append(time.perf_counter() - t0)
        worst_local.append(max(s.solve_time_s for s in upd.stats.values()))
        fails += sum(upd.fallback.values())
    return {"wall": float(np.mean(walls)), "wall_max": float(np.max(walls)),
            "local_max": float(np.mean(worst_local)), "fallbacks": float(fails)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=8)
    ap.add_argument("--sizes", type=int, nargs="+", default=[5, 10, 20])
    ap.add_argument("--budget", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--experiment", action="store_true",
                    help="first row (N = 0 printed as 'exp'): the scene of defoort-five-robots")
    a = ap.parse_args()
    print(f"{a.updates} updates per arm; T_u = {CFG.update_s} s; times are per update [s]")
    print(f"{'N':>3s} {'central':>9s} {'decentr.':>9s} {'pool/map':>9s} {'pool':>9s} "
          f"{'max local':>10s} {'C/D':>6s} {'C/local':>8s} {'serial/pool':>11s} "
          f"{'fallbacks C, D':>15s}")
    central_ok = True
    pool = PersistentPool(a.workers)
    arm(scene(5), "decentralized", 1, pool)  # start the workers (imports) before timing
    for n in (0, *a.sizes):
        if n == 0 and not a.experiment:
            continue
        sc = experiment_scene() if n == 0 else scene(n)
        d = arm(sc, "decentralized", a.updates, SerialExecutor())
        pm = arm(sc, "decentralized", min(a.updates, 2), ProcessExecutor(a.workers))
        p = arm(sc, "decentralized", a.updates, pool)
        c = arm(sc, "centralized", a.updates, None) if central_ok else None
        if c is not None and c["wall_max"] > a.budget:
            central_ok = False
        cw = f"{c['wall']:9.3f}" if c else f"{'> budget':>9s}"
        ratio = f"{c['wall'] / d['wall']:6.1f}" if c else f"{'-':>6s}"
        ratio_l = f"{c['wall'] / d['local_max']:8.1f}" if c else f"{'-':>8s}"
        fb = f"{int(c['fallbacks']) if c else '-'}, {int(d['fallbacks'])}"
        print(f"{n if n else 'exp':>3} {cw} {d['wall']:9.3f} {pm['wall']:9.3f} {p['wall']:9.3f} "
              f"{d['local_max']:10.3f} {ratio} {ratio_l} {d['wall'] / p['wall']:11.2f} "
              f"{fb:>15s}", flush=True)
    pool.close()


if __name__ == "__main__":
    main()
