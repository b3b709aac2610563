"""SOS online step (seed 000 (55)-(57)): fast exact solver vs the cvxpy/Clarabel LMI, and the
design-model/plant gap of the closed loop.

Run: python benchmarks/bench_sos_online.py  (designs a 15-set v-form chain and a 6-set braking
chain first, ~15 s). Timing: the same 200 seeded states inside the sets, each solved by both;
the ratio of the two per-step times is measured in this run (solve only, and the whole step
with Step 10's search over the family), on the rest chain (tau_c = 0) and on the braking
chain's sets with tau_c != 0 (the program about the trim, gamma_u on the applied torque).
Closed loops from 40 seeded states in T_n: on the Euler v-form
(the map the certificates prove) and on the exact flow of (18).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time
import warnings

import numpy as np

from oatrace.controllers.sos import SosSet, one_step_chain, terminal_set
from oatrace.controllers.sos.moving import moving_chain, ramp_speeds, trims
from oatrace.controllers.sos.online import (
    LEVEL_TOL,
    Model,
    SosOnline,
    closed_loop,
    set_trim_input,
    solve_fast,
)
from oatrace.models import DynamicUnicycle, plant_to_vform, vform_to_plant

N_SETS = 15


def _in_set(Q: np.ndarray, centre: np.ndarray, rng: np.random.Generator, level: float):
    v = rng.normal(size=6)
    v /= np.linalg.norm(v)
    return centre + np.sqrt(level) * np.linalg.solve(np.linalg.cholesky(Q).T, v)


def _timing(label: str, chain: list[SosSet], model: DynamicUnicycle, ks_allowed: list[int]
            ) -> None:
    """Fast vs reference on 200 seeded states located in the sets ks_allowed."""
    online = SosOnline(chain, model)
    rng = np.random.default_rng(0)
    states = []
    while len(states) < 200:
        k = int(rng.choice(ks_allowed))
        xi = _in_set(chain[k].Q, chain[k].centre, rng, float(rng.uniform(0.0, 1.0)))
        if online.locate(xi)[0] in ks_allowed:
            states.append(xi)
    ks = [online.locate(xi)[0] for xi in states]
    online.step_reference(states[0])  # compile the DPP problem once

    reps = 50
    fs = [online._fast[k] for k in ks]
    t0 = time.perf_counter()
    for _ in range(reps):
        for f, xi in zip(fs, states, strict=True):
            assert f is not None
            solve_fast(f, xi)
    t_fast_solve = (time.perf_counter() - t0) / (reps * len(states))
    t0 = time.perf_counter()
    for _ in range(reps):
        fast = [online.step(xi) for xi in states]
    t_fast_step = (time.perf_counter() - t0) / (reps * len(states))
    t0 = time.perf_counter()
    ref = [online.step_reference(xi) for xi in states]
    t_ref_step = (time.perf_counter() - t0) / len(states)
    t_ref_solve = float(np.mean([r.solve_s for r in ref]))
    err = max(float(np.max(np.abs(a.tau - b.tau))) for a, b in zip(fast, ref, strict=True))
    statuses = {s: sum(r.status.value == s for r in ref) for s in ("optimal", "inaccurate")}
    print(f"\n{label}")
    print(f"fast exact solve      : {t_fast_solve * 1e6:9.2f} us")
    print(f"reference LMI solve   : {t_ref_solve * 1e6:9.2f} us   ratio "
          f"{t_ref_solve / t_fast_solve:7.0f}x  (cvxpy parameter update + Clarabel)")
    print(f"fast whole step       : {t_fast_step * 1e6:9.2f} us   (Step 10 search + solve)")
    print(f"reference whole step  : {t_ref_step * 1e6:9.2f} us   ratio "
          f"{t_ref_step / t_fast_step:7.0f}x")
    print(f"max |tau_fast - tau_ref| = {err:.2e} N m over {len(states)} states; reference "
          f"statuses {statuses}")


def main() -> None:
    warnings.simplefilter("ignore", UserWarning)
    print(f"load average at start: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cores")
    model = DynamicUnicycle()
    t0 = time.perf_counter()
    chain = one_step_chain(model, terminal_set(), N_SETS)
    print(f"design: {len(chain)} sets (T_0..T_{N_SETS}), {time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    radii = (0.1, 0.25, 0.05, 0.03, 0.05, 0.05)
    braking = moving_chain(model, terminal_set(radii), trims(model, ramp_speeds(6, 0.25, 0.1)))
    trim_ks = [k for k in range(1, len(braking)) if np.any(set_trim_input(braking[k]) != 0)]
    print(f"design: braking chain of {len(braking) - 1} sets, tau_c != 0 in sets {trim_ks}, "
          f"{time.perf_counter() - t0:.1f} s")
    _timing(f"rest chain (tau_c = 0), sets 1..{N_SETS}", chain, model,
            list(range(1, N_SETS + 1)))
    _timing(f"braking chain, sets with tau_c != 0 {trim_ks}", braking, model, trim_ks)
    online = SosOnline(chain, model)

    S = chain[N_SETS]
    for model_kind in (Model.DESIGN, Model.PLANT):
        recs = []
        rng = np.random.default_rng(1)
        while len(recs) < 40:
            xi0 = _in_set(S.Q, S.centre, rng, float(rng.uniform(0.0, 1.0)))
            if model_kind is Model.PLANT:
                q0 = vform_to_plant(xi0)
                if online.locate(plant_to_vform(q0))[0] < 1:
                    continue
                recs.append(closed_loop(online, q0, model_kind, max_steps=4 * N_SETS))
            else:
                recs.append(closed_loop(online, xi0, model_kind, max_steps=4 * N_SETS))
        steps = sum(len(r.landed) for r in recs)
        left = sum(int(r.left_predicted.sum()) for r in recs)
        excess = np.concatenate([r.landed - 1.0 for r in recs])
        excess = excess[excess > LEVEL_TOL]
        gap = np.concatenate([np.abs(r.landed - r.predicted) for r in recs])
        stops = {s: sum(r.stopped == s for r in recs) for s in ("terminal", "outside", "max_steps")}
        ups = sum(r.index_increases for r in recs)
        print(f"\nclosed loop on the {model_kind.value} model: {len(recs)} runs, {steps} steps, "
              f"stops {stops}")
        print(f"  steps leaving the predicted T_(k-1): {left} of {steps} "
              f"({100.0 * left / steps:.1f} %)")
        if excess.size:
            print(f"  level excess over 1 when leaving: median {np.median(excess):.3g}, "
                  f"max {np.max(excess):.3g}")
        print(f"  |level(actual) - level(predicted)| in T_(k-1): median {np.median(gap):.3g}, "
              f"max {np.max(gap):.3g}")
        print(f"  index increases (k(t+1) > k(t)): {ups}")
        dev = np.concatenate([np.abs(r.xi[1:] - np.array([online.euler(x, t) for x, t in
                                                         zip(r.xi[:-1], r.tau, strict=True)]))
                              for r in recs if r.tau.size])
        print("  max |xi(t+1) - F(xi(t), tau(t))| per v-form state (x, y, s, c, v, theta'): "
              + ", ".join(f"{v:.3g}" for v in dev.max(axis=0)))
        if model_kind is Model.PLANT:
            rot = model.vform_rotation()
            dev_r = np.concatenate([
                np.abs(r.xi[1:] - rot(np.hstack([r.xi[:-1], r.tau]))) for r in recs if r.tau.size])
            print("  same with the degree-3 rotation step (vform_rotation) as the prediction:  "
                  + ", ".join(f"{v:.3g}" for v in dev_r.max(axis=0)))
        same = sum(int(np.sum(np.diff(r.ks) >= 0)) for r in recs)
        print(f"  steps where k did not drop (k(t+1) >= k(t)): {same}")
        pmax = max((float(r.predicted.max()) for r in recs if r.predicted.size),
                   default=float("nan"))
        print(f"  max predicted level in T_(k-1): {pmax:.12f}")
    print(f"\nload average at the end: {os.getloadavg()[0]:.2f} (1 min)")


if __name__ == "__main__":
    main()
