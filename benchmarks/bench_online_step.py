"""Per-step time of the online program: fast exact solver vs cvxpy DPP LMI vs Clarabel direct.

Run: python benchmarks/bench_online_step.py  (designs the realistic LTI scene first, ~10 s).
States: ~200 states of a seeded closed loop plus random states inside the sets.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time
import warnings

import numpy as np

from oatrace.controllers.settheoretic import (
    Scene,
    SetTheoreticConfig,
    cvx,
    design,
    qp_fast,
)
from oatrace.models import double_integrator
from oatrace.sets import Polytope


def main() -> None:
    warnings.simplefilter("ignore", UserWarning)
    model = double_integrator(dt=0.5, a_max=0.5, v_max=0.4, w_bound=0.005)
    cfg = SetTheoreticConfig(
        lam=0.99, terminal_lam=0.95, saturation_tol=1e-2, position_weight=10.0, max_sets=600
    )
    scene = Scene(
        goal=np.array([5.0, 22, 0, 0]), start=np.array([20.0, 5, 0, 0]),
        obstacles=[Polytope.box([9, 11], [16, 17])], env_lo=np.array([0.0, 0]),
        env_hi=np.array([25.0, 30]), robot_radius=0.3,
    )  # fmt: skip
    D = design(model, scene, cfg)
    print(f"design: {len(D.sets)} sets, {D.n_segments} segments, {D.timings['total_s']:.1f} s")
    rng = np.random.default_rng(0)
    cases = []
    while len(cases) < 200:
        s = D.sets[int(rng.integers(1, len(D.sets)))]
        if s.local_gain:
            continue
        L = np.linalg.cholesky(s.P)
        v = rng.normal(size=4)
        v *= rng.uniform(0.3, 1.0) ** 0.25 / np.linalg.norm(v)
        cases.append((s, s.center + L @ v))
    fast = {id(s): qp_fast.FastSet(s.center, s.u_eq, s.W, cfg.alpha, cfg.beta, cfg.R_u,
                                   model.u_lower, model.u_upper) for s, _ in cases}  # fmt: skip
    data = {id(s): cvx.online_data(s.center, s.u_eq, s.W) for s, _ in cases}
    lmi = cvx.LmiOnline(4, 2, cfg.alpha, cfg.beta, cfg.R_u, model.u_lower, model.u_upper)
    lmi.solve(data[id(cases[0][0])], cases[0][1])  # compile once

    zl = [z.tolist() for _, z in cases]
    reps = 50
    t0 = time.perf_counter()
    for _ in range(reps):
        u_fast = [qp_fast.solve(fast[id(s)], zz)[0] for (s, _), zz in zip(cases, zl, strict=True)]
    t_fast = (time.perf_counter() - t0) / (reps * len(cases))
    t0 = time.perf_counter()
    u_lmi = [lmi.solve(data[id(s)], z)[0] for s, z in cases]
    t_lmi = (time.perf_counter() - t0) / len(cases)
    t0 = time.perf_counter()
    args = (cfg.alpha, cfg.beta, cfg.R_u, model.u_lower, model.u_upper)
    u_qp = [cvx.solve_online_clarabel(data[id(s)], z, *args)[0] for s, z in cases]
    t_qp = (time.perf_counter() - t0) / len(cases)
    uf = np.array(u_fast)
    print(f"fast exact      : {t_fast * 1e6:9.2f} us/step")
    print(f"cvxpy DPP LMI   : {t_lmi * 1e6:9.2f} us/step   ratio {t_lmi / t_fast:8.0f}x")
    print(f"Clarabel direct : {t_qp * 1e6:9.2f} us/step   ratio {t_qp / t_fast:8.0f}x")
    print(f"max |u_fast - u_lmi| = {np.max(np.abs(uf - np.array(u_lmi))):.2e}")
    print(f"max |u_fast - u_qp|  = {np.max(np.abs(uf - np.array(u_qp))):.2e}")


if __name__ == "__main__":
    main()
