"""Per-step solve time and outcome of the VPC (seed 001) with NLopt's SLSQP (the paper's SQP
solver) vs IPOPT, for each configuration of Table I, measured in one run.

Run: python benchmarks/bench_vpc_solvers.py [--steps 105] [--slsqp-max-iter N]
(the closed loop of the vpc2020 scene from its start; each arm runs the same number of steps
in this process, one core, and follows its own solutions, fallbacks included). The IPOPT
arm runs experiments/vpc2020-omegaN.toml, the SLSQP arm vpc2020-omegaN-slsqp.toml (the same
controller with solver = "slsqp" and max_iter = 1000 evaluations). Reports per
arm: median / mean / p90 solve time per step, median iterations (SLSQP: evaluations),
statuses, fallbacks, steps where the improvement changed the first move (N_m > 1), the
final feature error; then the ratio SLSQP / IPOPT of the median solve time per step.

Measured here (2026-12-16, 105 steps, one core shared with other jobs): median solve time
per step IPOPT / SLSQP: Omega1 24.4 / 6.0 ms (ratio 0.25; both stuck at e = 0.233, no
failed solve); Omega2 65.8 / 270 ms (4.1; 4 / 5 failed solves, e = 0.0004 / 0.0011);
Omega3 68.3 / 305 ms (4.5; same outcomes as Omega2). SLSQP at its default max_iter = 300
evaluations (--slsqp-max-iter 300): every Omega2/3 solve stops short of feasible and the
robot never leaves the start.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import collections
import time
from pathlib import Path

import numpy as np

from oatrace.controllers.vpc import VpcConfig, VpcController
from oatrace.sim import load_experiment
from oatrace.sim._vpc import build_model_from

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = (("vpc2020-omega1", "Omega1"), ("vpc2020-omega2", "Omega2"),
           ("vpc2020-omega3", "Omega3"))
SOLVERS = ("ipopt", "slsqp")


def arm(name: str, solver: str, steps: int, max_iter: int | None) -> dict:
    cfg = load_experiment(name if solver == "ipopt" else f"{name}-slsqp",
                          search=ROOT / "experiments")
    params = dict(cfg.controller_params)
    assert params["solver"] == solver, (name, params["solver"])
    if max_iter is not None and solver == "slsqp":
        params["max_iter"] = max_iter
    ccfg = VpcConfig.from_dict(params)
    model, w = build_model_from(cfg.spec.model, cfg.spec.world), cfg.world
    desired = model.features_at_camera(w.goal_camera)
    ctrl = VpcController(model, ccfg, np.array([o.center for o in w.obstacles]), desired)
    z = np.array(w.start, float)
    t_solve, iters, statuses = [], [], collections.Counter()
    fails, merged = 0, 0
    t0 = time.perf_counter()
    for k in range(steps):
        r = ctrl.step(k * model.dt, z, 0)
        t_solve.append(r.stats.solve_time_s)
        iters.append(r.stats.iterations)
        statuses[r.stats.status.value] += 1
        fails += int(r.fallback)
        merged += int(r.decision["N_m"][0] > 1)
        z = model.step(z, r.u)
    ts = np.asarray(t_solve) * 1e3
    return {
        "median_ms": float(np.median(ts)), "mean_ms": float(ts.mean()),
        "p90_ms": float(np.percentile(ts, 90)), "iters": float(np.median(iters)),
        "statuses": dict(statuses), "fails": fails, "merged": merged,
        "wall_s": time.perf_counter() - t0,
        "final_error": float(np.linalg.norm(model.features(z)[0] - desired)),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=105,
                    help="closed-loop steps per arm (105 = 52.5 s, where the SLSQP runs of "
                         "Omega2/3 end)")
    ap.add_argument("--slsqp-max-iter", type=int, default=None,
                    help="override the SLSQP arm's evaluation limit (its TOML: 1000)")
    args = ap.parse_args()
    print(f"{args.steps} closed-loop steps per arm; solve time per step")
    print(f"{'config':7s} {'solver':6s} {'median':>8s} {'mean':>8s} {'p90':>8s} {'iters':>6s} "
          f"{'fails':>5s} {'N_m>1':>5s} {'final e':>8s} {'wall':>6s}  statuses")
    res: dict[tuple[str, str], dict] = {}
    for name, label in CONFIGS:
        for solver in SOLVERS:
            r = arm(name, solver, args.steps, args.slsqp_max_iter)
            res[(label, solver)] = r
            print(f"{label:7s} {solver:6s} {r['median_ms']:6.1f}ms {r['mean_ms']:6.1f}ms "
                  f"{r['p90_ms']:6.1f}ms {r['iters']:6.0f} {r['fails']:5d} {r['merged']:5d} "
                  f"{r['final_error']:8.4f} {r['wall_s']:5.1f}s  {r['statuses']}", flush=True)
    print("\nratio SLSQP / IPOPT (median solve time per step, same run)")
    for _, label in CONFIGS:
        a, b = res[(label, "slsqp")], res[(label, "ipopt")]
        print(f"  {label}: {a['median_ms'] / b['median_ms']:.2f} "
              f"(mean {a['mean_ms'] / b['mean_ms']:.2f}; "
              f"fallbacks SLSQP {a['fails']}, IPOPT {b['fails']})")


if __name__ == "__main__":
    main()
