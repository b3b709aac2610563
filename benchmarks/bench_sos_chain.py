"""SOS one-step chain on the unicycle's v-form: cost and coverage per set.

Run: python benchmarks/bench_sos_chain.py [--n 25 50] [--w-extent 0.5] [--target-v 0.3]
(~0.6 s per set on this machine: n = 25 and 50 together take about a minute).

Per set k: the pruned basis size N, cvxpy's compile time and Clarabel's solve time (both
phases: objective, then the Gram margin), the wall time of the whole step, the Gram margin,
the extent of rest states along the heading of T_k (`extent_along_heading`), its growth
over T_{k-1} against the physical floor v_max T = 0.2 m per step (SPEC 4.1), and the float
re-check (`oatrace.analysis.sos.check_gram`, tol 1e-8) of the identity the design solved,
m^T G m against the design's polynomial (the independent rebuild of the identity from the
model's map is in tests/controllers/sos/test_design.py). Then: sets per metre inside the
chain, n / (extent_n - extent_0), against the floor's 5 sets/m and the paper's ~8, and
whether T_{k-1} lies in T_k (the chain is not constrained to nest; see the module).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time

import numpy as np


def nested(Q_in: np.ndarray, Q_out: np.ndarray) -> float:
    """lambda_max of Q_out relative to Q_in: <= 1 iff {Q_in <= 1} is inside {Q_out <= 1}."""
    L = np.linalg.cholesky(np.linalg.inv(Q_in))
    return float(np.linalg.eigvalsh(L.T @ Q_out @ L).max())


def main() -> None:
    from oatrace.analysis.sos import Polynomial, check_gram
    from oatrace.controllers.sos import (
        ChainOptions,
        extent_along_heading,
        one_step_chain,
        terminal_set,
    )
    from oatrace.core import DesignError
    from oatrace.models import DynamicUnicycle

    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, nargs="+", default=[25, 50])
    ap.add_argument("--w-extent", type=float, default=0.5)
    ap.add_argument("--target-v", type=float, default=0.0,
                    help="speed [m/s] of the target point 1 m behind (0: the rest point)")
    args = ap.parse_args()
    model = DynamicUnicycle()
    floor = model.v_max * model.dt
    for n in args.n:
        t = time.perf_counter()
        try:
            target = ((-1.0, 0.0, 0.0, 0.0, args.target_v, 0.0, 0.0, 0.0),)
            opts = ChainOptions(w_extent=args.w_extent, targets=target)
            chain = one_step_chain(model, terminal_set(), n, opts)
        except DesignError as e:
            print(f"n = {n}: {e}")
            continue
        total = time.perf_counter() - t
        print(f"\nchain of {n} sets (+ T_0), w_extent {args.w_extent}, target speed "
              f"{args.target_v} m/s: {total:.1f} s")
        print(f"{'k':>3} {'N':>3} {'compile s':>9} {'solve s':>8} {'wall s':>7} {'margin':>8} "
              f"{'extent m':>8} {'growth m':>8} {'/floor':>6} {'recheck':>8} {'nested':>7}")
        ext = [extent_along_heading(S.Q) for S in chain]
        fails = 0
        for S, prev, e_prev, e in zip(chain[1:], chain[:-1], ext[:-1], ext[1:], strict=True):
            (c,) = S.certificates
            r = check_gram(Polynomial.from_arrays(c.poly.exponents, c.poly.coefficients),
                           c.basis, c.gram, 1e-8)
            fails += not r.holds
            lam = nested(prev.Q, S.Q)
            print(f"{S.k:>3} {S.basis_size:>3} {S.compile_s:>9.3f} {S.solve_s:>8.3f} "
                  f"{S.wall_s:>7.3f} {S.margin:>8.1e} {e:>8.3f} {e - e_prev:>8.3f} "
                  f"{(e - e_prev) / floor:>6.2f} {r.verdict.value:>8} {lam:>7.3f}")
        grown = ext[-1] - ext[0]
        print(f"extent {ext[0]:.3f} -> {ext[-1]:.3f} m over {n} sets: {grown / n:.3f} m/set "
              f"({grown / n / floor:.0%} of the floor {floor:.2f} m/step); "
              f"{n / grown:.1f} sets/m (floor {1 / floor:.0f}, paper ~8); "
              f"float re-check: {n - fails}/{n} hold; mean wall {total / n:.2f} s/set")


if __name__ == "__main__":
    main()
