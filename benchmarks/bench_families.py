"""Offline families of the switching scheme: serial vs process pool; online step per family kind.

Run: python benchmarks/bench_families.py [--experiment franze2015-lti] [--workers 2]
(designs the experiment's families twice: ~40 s serial + the parallel run on 2 cores).

Families of one stage of the Families Construction Procedure are independent (the two
scenario sequences, then the four rings, then the four switching families), so
`oatrace.sim.parallel.ProcessExecutor` (spawned workers, one BLAS thread each) designs them
side by side; the ratio is
bounded by the slowest family of each stage. Online: the time of one `SwitchingController`
step (Steps 1-15: membership in every family + the step of the candidate family) for states
of the reference run, grouped by the kind of family in use.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time
import warnings

import numpy as np


def main() -> None:
    from oatrace.sets.guide import path_length
    from oatrace.sim import ProcessExecutor, SerialExecutor, load_experiment, prepare, run
    from oatrace.trace import MemoryRecorder, ScenarioChange, State

    ap = argparse.ArgumentParser()
    ap.add_argument("--experiment", default="franze2015-lti")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    warnings.simplefilter("ignore", UserWarning)
    cfg = load_experiment(args.experiment)

    t = time.perf_counter()
    ser = prepare(cfg, executor=SerialExecutor())
    t_ser = time.perf_counter() - t
    t = time.perf_counter()
    par = prepare(cfg, executor=ProcessExecutor(args.workers))
    t_par = time.perf_counter() - t
    F = ser.design
    same = all(
        len(F.designs[f].sets) == len(par.design.designs[f].sets)
        and all(np.allclose(a.P, b.P, rtol=1e-8, atol=1e-12)
                for a, b in zip(F.designs[f].sets, par.design.designs[f].sets, strict=True))
        for f in F.designs
    )
    sizes = ", ".join(f"{f} {len(d.sets)}" for f, d in F.designs.items())
    print(f"families: {F.n_sets} sets ({sizes})")
    print("family          sets  guide [m]  sets/m  T_0 bound [m]  unnested  ended early")
    for f, dz in F.designs.items():
        length = path_length(dz.guide_path)
        bound = float(np.sqrt(np.linalg.eigvalsh(dz.sets[0].P[:2, :2])[-1]))
        print(f"{f:14s} {len(dz.sets):5d} {length:10.2f} {len(dz.sets) / length:7.2f} "
              f"{bound:14.3f} {len(dz.unnested):9d} {len(dz.ended_early):12d}")
    print(f"eps = {F.eps:.4g} m, d = {F.d:.4g} m, D = {F.D:.4g} m; (37) binding: {F.eps_binding}")
    st = {k: round(v, 2) for k, v in ser.design.timings.items()}
    sp = {k: round(v, 2) for k, v in par.design.timings.items()}
    print(f"stages (serial) [s]: {st}")
    print(f"stages (pool)   [s]: {sp}")
    print(f"design serial {t_ser:.1f} s, process pool x{args.workers} {t_par:.1f} s: "
          f"ratio {t_ser / t_par:.2f}x (identical sets: {same})")

    mem = MemoryRecorder()
    with mem:
        run(ser, mem)
    states = [m for m in mem.messages if isinstance(m, State)][:-1]
    sc = [1] * len(states)
    changes = [(m.t_ns, m.scenario) for m in mem.messages if isinstance(m, ScenarioChange)]
    for n, s in enumerate(states):
        for t_ns, scen in changes:
            if s.t_ns >= t_ns:
                sc[n] = scen
    ctrl = ser.family.controllers(ser, ("robot0",), fail_at_steps=frozenset())["robot0"]
    ctrl.reset(np.zeros(4))
    per: dict[str, list[float]] = {}
    choose: list[float] = []
    for s, scen in zip(states, sc, strict=True):
        t0 = time.perf_counter()
        ctrl.choose(s.z, scen)
        choose.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        ctrl.step(0.0, s.z, scen)
        dt = time.perf_counter() - t0
        kind = F.kind[ctrl.candidate].value if ctrl.candidate else "fallback"
        per.setdefault(kind, []).append(dt)
    print(f"Steps 1-9 (family choice over {F.n_sets} sets): median "
          f"{1e6 * np.median(choose):.0f} us")
    for kind, v in per.items():
        print(f"online step in a {kind} family: {len(v)} steps, median "
              f"{1e6 * np.median(v):.0f} us, max {1e6 * np.max(v):.0f} us")


if __name__ == "__main__":
    main()
