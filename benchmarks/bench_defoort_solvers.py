"""Solver choice of the defoort planner (seed 002), measured: the same local problems
(collected from the closed loop of defoort-five-robots, the first --updates updates, every
robot's problem and the retry problems) solved by scipy SLSQP, CasADi IPOPT and CasADi
sqpmethod (qpOASES), each from the same initial guess, in this process, one core.

Reports per solver: median / mean / p90 time per solve, success rate (a plan that satisfies
every constraint: optimal, or stopped but feasible), optimal rate, and the median cost
excess over the best cost any solver found for that problem. The CasADi NLP is built once
per problem structure and cached (its first build counts in the first solve of that
structure; --warm excludes it by solving each structure once before timing).

Measured here (2 shared cores; --updates 20: 102 problems, cold CasADi builds):
scipy SLSQP median 63.6 ms (mean 79.8, p90 134), success 98.0 %, optimal 98.0 %;
CasADi IPOPT median 240 ms (3.8x SLSQP), success 94.1 %, optimal 48.0 % (the rest stopped
feasible at its iteration limit), the best cost where it succeeds (SLSQP's excess 1e-4);
CasADi sqpmethod (qpOASES, exact Hessian, default globalisation) median 44 ms, success 0 %
(diverges from these guesses). The winner, scipy-slsqp, is the default.

Run: python benchmarks/bench_defoort_solvers.py [--updates 30] [--warm]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time
from pathlib import Path

import numpy as np

import oatrace.controllers.defoort.online as online
from oatrace.controllers.defoort.problem import FEAS_TOL, Problem, solve
from oatrace.core import SolveStatus
from oatrace.sim import load_experiment
from oatrace.sim._defoort import DEFOORT
from oatrace.sim.family import Prepared

ROOT = Path(__file__).resolve().parents[1]
SOLVERS = ("scipy-slsqp", "casadi-ipopt", "casadi-sqpmethod")


def collect(updates: int) -> list[Problem]:
    """The local problems the coordinator solved in the first `updates` updates."""
    cfg = load_experiment("defoort-five-robots", search=ROOT / "experiments")
    prep = Prepared(cfg=cfg, design=None, family=DEFOORT)
    ctrls = DEFOORT.controllers(prep, cfg.spec.robots, fail_at_steps=frozenset())
    plants = {r: DEFOORT.plant(prep, r) for r in cfg.spec.robots}
    z = {r: plants[r].z0.copy() for r in ctrls}
    for r, c in ctrls.items():
        c.reset(z[r])
    seen: list[Problem] = []
    real = online.solve_job

    def spy(job: tuple[Problem, str, int]) -> online.Solution:
        seen.append(job[0])
        return real(job)

    online.solve_job = spy
    rng = np.random.default_rng(0)
    try:
        steps = int(round(updates * ctrls[cfg.spec.robots[0]].coordinator.cfg.update_s
                          / plants[cfg.spec.robots[0]].dt))
        for i in range(steps):
            t = i * plants[cfg.spec.robots[0]].dt
            res = {r: c.step(t, z[r], 0) for r, c in ctrls.items()}
            for r in ctrls:
                z[r] = plants[r].step(z[r], res[r].u, rng)
    finally:
        online.solve_job = real
    return seen


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=30)
    ap.add_argument("--warm", action="store_true")
    a = ap.parse_args()
    probs = collect(a.updates)
    print(f"{len(probs)} local problems from {a.updates} updates of defoort-five-robots")
    if a.warm:
        for p in probs:
            for s in SOLVERS[1:]:
                solve(p, s)
    res: dict[str, list[tuple[float, bool, bool, float]]] = {s: [] for s in SOLVERS}
    for p in probs:
        for s in SOLVERS:
            t0 = time.perf_counter()
            sol = solve(p, s)
            dt = time.perf_counter() - t0
            ok = sol.violation <= FEAS_TOL and sol.stats.status in (SolveStatus.OPTIMAL,
                                                                    SolveStatus.INACCURATE)
            f = p.cost(np.concatenate([c.ravel() for c in sol.C]))[0]
            res[s].append((dt, ok, sol.stats.status is SolveStatus.OPTIMAL, f))
    best = np.array([min(res[s][i][3] for s in SOLVERS if res[s][i][1]) if any(
        res[s][i][1] for s in SOLVERS) else np.nan for i in range(len(probs))])
    print(f"{'solver':18s} {'median ms':>9s} {'mean ms':>8s} {'p90 ms':>7s} {'success':>8s} "
          f"{'optimal':>8s} {'cost excess (median, successes)':>32s}")
    med = {}
    for s in SOLVERS:
        t = np.array([x[0] for x in res[s]]) * 1e3
        ok = np.array([x[1] for x in res[s]])
        opt = np.array([x[2] for x in res[s]])
        f = np.array([x[3] for x in res[s]])
        exc = (f - best)[ok] / np.maximum(1e-9, np.abs(best[ok]))
        med[s] = float(np.median(t))
        print(f"{s:18s} {np.median(t):9.1f} {t.mean():8.1f} {np.percentile(t, 90):7.1f} "
              f"{ok.mean():8.1%} {opt.mean():8.1%} {np.median(exc) if exc.size else np.nan:32.2e}")
    for s in SOLVERS[1:]:
        print(f"time ratio {s} / scipy-slsqp (median): {med[s] / med['scipy-slsqp']:.2f}")


if __name__ == "__main__":
    main()
