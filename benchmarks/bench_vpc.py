"""Per-step solve time of the VPC (seed 001): each configuration of Table I, IPOPT vs CasADi's
SQP (sqpmethod + qrqp, L-BFGS), with and without the trajectory improvement.

Measured here (40 IPOPT steps, 40 SQP steps with --sqp-steps 40): Omega1 IPOPT 26.7 ms/step,
SQP 321 ms (12x, every SQP solve hit its iteration limit); Omega2 IPOPT 88.4 ms, SQP 12.8 s
(144x, every solve failed); Omega3 (improvement) IPOPT 91.7 ms solve + 14.3 ms improvement.

Run: python benchmarks/bench_vpc.py [--steps 40] [--sqp-max-iter 100] [--sqp-steps 8]
(the closed loop of
the vpc2020 scene; every arm runs the same number of steps from the same start, in this
process, one core; the SQP arm follows its own, possibly failed, solutions' fallbacks).
Reports per-step solve time (median, mean, p90), iterations, failed solves, the improvement
step's own time, the final feature error, and the ratios SQP / IPOPT and with / without
the improvement.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time
from pathlib import Path

import numpy as np

from oatrace.controllers.vpc import VpcConfig, VpcController
from oatrace.sim import load_experiment
from oatrace.sim._vpc import build_model_from

ROOT = Path(__file__).resolve().parents[1]


def arm(name: str, solver: str, improve: bool | None, steps: int, sqp_max_iter: int) -> dict:
    cfg = load_experiment(name, search=ROOT / "experiments")
    params = dict(cfg.controller_params, solver=solver)
    if solver == "sqp":
        params["max_iter"] = sqp_max_iter
    if improve is not None:
        params["improve"] = improve
    ccfg = VpcConfig.from_dict(params)
    model, w = build_model_from(cfg.spec.model, cfg.spec.world), cfg.world
    desired = model.features_at_camera(w.goal_camera)
    ctrl = VpcController(model, ccfg, np.array([o.center for o in w.obstacles]), desired)
    z = np.array(w.start, float)
    t_solve, t_imp, iters, fails = [], [], [], 0
    t0 = time.perf_counter()
    for k in range(steps):
        r = ctrl.step(k * model.dt, z, 0)
        t_solve.append(r.stats.solve_time_s)
        t_imp.append(ctrl.improve_time_s)
        iters.append(r.stats.iterations)
        fails += int(r.fallback)
        z = model.step(z, r.u)
    wall = time.perf_counter() - t0
    ts = np.asarray(t_solve) * 1e3
    return {
        "median_ms": float(np.median(ts)), "mean_ms": float(ts.mean()),
        "p90_ms": float(np.percentile(ts, 90)), "iters": float(np.mean(iters)),
        "fails": fails, "improve_ms": 1e3 * float(np.mean(t_imp)),
        "step_ms": 1e3 * wall / steps,
        "final_error": float(np.linalg.norm(model.features(z)[0] - desired)),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--sqp-max-iter", type=int, default=100,
                    help="iteration limit of the SQP arm (it rarely converges)")
    ap.add_argument("--sqp-steps", type=int, default=8,
                    help="closed-loop steps of the SQP arms (~13 s per step with (8))")
    args = ap.parse_args()
    steps = args.steps
    arms = [
        ("vpc2020-omega1", None, "Omega1"),
        ("vpc2020-omega2", False, "Omega2 (no improvement)"),
        ("vpc2020-omega2", True, "Omega2 + improvement (= Omega3)"),
    ]
    res: dict[tuple[str, str], dict] = {}
    print(f"{steps} closed-loop steps per IPOPT arm, {min(steps, args.sqp_steps)} per SQP arm; "
          "times per step")
    print(f"{'configuration':34s} {'solver':6s} {'median':>8s} {'mean':>8s} {'p90':>8s} "
          f"{'iters':>6s} {'fails':>5s} {'impr.':>7s} {'step':>8s} {'final e':>8s}")
    for name, improve, label in arms:
        for solver in ("ipopt", "sqp"):
            n = steps if solver == "ipopt" else min(steps, args.sqp_steps)
            r = arm(name, solver, improve, n, args.sqp_max_iter)
            res[(label, solver)] = r
            print(f"{label:34s} {solver:6s} {r['median_ms']:7.1f}ms {r['mean_ms']:7.1f}ms "
                  f"{r['p90_ms']:7.1f}ms {r['iters']:6.1f} {r['fails']:5d} "
                  f"{r['improve_ms']:6.2f}ms {r['step_ms']:7.1f}ms {r['final_error']:8.4f}",
                  flush=True)
    print("\nratios (mean solve time per step)")
    for _, _, label in arms:
        a, b = res[(label, "sqp")], res[(label, "ipopt")]
        print(f"  {label:34s} SQP / IPOPT = {a['mean_ms'] / b['mean_ms']:.2f}  "
              f"(SQP failed {a['fails']} steps, IPOPT {b['fails']})")
    for solver in ("ipopt", "sqp"):
        w, wo = res[(arms[2][2], solver)], res[(arms[1][2], solver)]
        print(f"  {solver}: with / without improvement: solve {w['mean_ms'] / wo['mean_ms']:.2f}, "
              f"whole step {w['step_ms'] / wo['step_ms']:.2f} (improvement alone "
              f"{w['improve_ms']:.2f} ms/step)")


if __name__ == "__main__":
    main()
