"""SOS Gram problems: one sparse coefficient equation vs a Python loop of equations; pruned vs
full basis.

Run: python benchmarks/bench_sos.py [--n 6] [--degree 6] [--seed 0]
(~2.5 min on 2 shared cores at the defaults, most of it Clarabel on the two N = 84 SDPs).

1. Matching. p = m(x)^T (L L^T + I) m(x) over every monomial of degree <= d/2 in n
   variables (n = 6, d = 6: N = 84, 924 coefficients): `sets.sos.sos_constraint` (one
   `A @ vec(G) == b`, A scipy.sparse from `sets.poly.gram_map`) against one cvxpy equation
   per monomial, `sum of G_ij over {(i, j) : m_i m_j = x^k} == p_k`, the same problem
   written the naive way. Timed: building the constraints, cvxpy's compile, Clarabel's
   solve (same SDP both ways, so the solve is a control).
2. Pruning. p = m_B^T (L L^T + I) m_B with B the monomials of degree <= d/2 of degree <= 1
   in the last n/2 variables (the shape of the multipliers of seed 000's containment
   problems: high degree in few variables), solved over the full degree-d/2 basis
   (prune=False) and over its Newton-polytope + diagonal-consistency pruning.
Each line prints both times and their ratio, measured in the same run.

Measured (2026-12-16, 2 cores shared with other jobs, cvxpy 1.9.3, Clarabel): matching,
N = 84: loop build 2.29 s + compile 8.62 s vs sparse 0.071 s + 0.037 s (101x), solve 32.3 s
vs 29.0 s (same SDP); pruning 84 -> 50 monomials (Newton, 0.10 s): solve 59.2 s vs 1.49 s
(39.7x; the full basis has no interior, residual 1.6e-9 vs 4.1e-15).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time

import numpy as np


def _random_gram_poly(B, rng):
    from oatrace.sets.poly import gram_map

    L = rng.normal(size=(len(B), len(B)))
    return gram_map(B).poly(L @ L.T / len(B) + np.eye(len(B)))


def _loop_problem(p, B):
    """The naive formulation: one scalar cvxpy equation per monomial of m^T G m."""
    import cvxpy as cp

    from oatrace.sets.poly import gram_map

    gm = gram_map(B)
    G = cp.Variable((len(B), len(B)), symmetric=True)
    cons = [G >> 0]
    for k, mono in enumerate(gm.monomials):
        ii, jj = np.nonzero(gm.index == k)
        lhs = sum(G[i, j] for i, j in zip(ii, jj, strict=True))
        cons.append(lhs == p.coefficient(mono))
    return cp.Problem(cp.Minimize(0), cons), G


def _sparse_problem(p, B, prune):
    import cvxpy as cp

    from oatrace.sets.sos import sos_constraint

    sc = sos_constraint(p, B, name="p", prune=prune)
    return cp.Problem(cp.Minimize(0), sc.constraints), sc


def _timed(build):
    t0 = time.perf_counter()
    prob, extra = build()
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    prob.solve(solver="CLARABEL")
    t_total = time.perf_counter() - t0
    t_compile = prob.compilation_time or 0.0
    return prob, extra, t_build, t_compile, t_total - t_compile


def main() -> None:
    import cvxpy  # noqa: F401 (imported before any timing)

    from oatrace.sets.poly import gram_residual, monomials, newton_prune
    from oatrace.sets.sos import sos_constraint  # noqa: F401

    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=6)
    ap.add_argument("--degree", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    n, half = args.n, args.degree // 2

    B = monomials(n, half)
    p = _random_gram_poly(B, rng)
    print(f"1. matching: n = {n}, degree {2 * half}, N = {len(B)} basis monomials, "
          f"{p.n_terms} coefficients")
    pl, _, lb, lc, ls = _timed(lambda: _loop_problem(p, B))
    ps, sc, sb, scomp, ss = _timed(lambda: _sparse_problem(p, B, prune=False))
    res = gram_residual(p, sc.basis, sc.gram.value)
    print(f"   loop of {p.n_terms} equations: build {lb:.2f} s, compile {lc:.2f} s, "
          f"solve {ls:.2f} s ({pl.status})")
    print(f"   one sparse equation:      build {sb:.3f} s, compile {scomp:.3f} s, "
          f"solve {ss:.2f} s ({ps.status}, residual {res:.1e})")
    print(f"   ratio loop / sparse: build + compile {(lb + lc) / (sb + scomp):.0f}x, "
          f"solve {ls / ss:.2f}x")

    keep = np.array([b[n - n // 2:].sum() <= 1 for b in B])
    Bs = B[keep]
    q = _random_gram_poly(Bs, rng)
    t0 = time.perf_counter()
    pruned = newton_prune(q, B)
    t_prune = time.perf_counter() - t0
    print(f"2. pruning: p = m_B^T G m_B, |B| = {len(Bs)} (degree <= 1 in the last {n // 2} "
          f"variables), {q.n_terms} coefficients; Newton keeps {len(pruned)} of {len(B)} "
          f"({t_prune:.2f} s)")
    pf, scf, fb, fc, fs = _timed(lambda: _sparse_problem(q, B, prune=False))
    pp, scp, qb, qc, qs = _timed(lambda: _sparse_problem(q, B, prune=True))
    print(f"   full basis N = {len(scf.basis)}: build {fb:.2f} s, compile {fc:.2f} s, "
          f"solve {fs:.2f} s ({pf.status}, residual "
          f"{gram_residual(q, scf.basis, scf.gram.value):.1e})")
    print(f"   pruned     N = {len(scp.basis)}: build {qb:.2f} s (incl. pruning), compile "
          f"{qc:.2f} s, solve {qs:.2f} s ({pp.status}, residual "
          f"{gram_residual(q, scp.basis, scp.gram.value):.1e})")
    print(f"   ratio full / pruned: solve {fs / qs:.1f}x, total "
          f"{(fb + fc + fs) / (qb + qc + qs):.1f}x")


if __name__ == "__main__":
    main()
