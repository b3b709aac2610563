"""Exact vs float re-check of one SOS Gram certificate (issue 11 item 7/8).

For Gram sizes n (default 10, 30, 60, 100): a basis of the first n monomials in 4
variables (graded order), ``G = L L^T / n + 0.1 I`` with L standard normal (full 53-bit
mantissas, as a solver's output), the target ``m^T G m`` and G then perturbed by 1e-12 (so
the exact projection has work to do). Timed side by side, best of ``--repeat``:

1. ``check_gram`` (float: residuals + eigvalsh);
2. ``check_gram_exact`` with python-flint, default (the PD proof by exact congruence,
   ``pd_by_congruence``) and ``method="ldl"`` (the dense rational LDL^T, its PD case in C,
   ``fmpz_mat.fflu``);
3. ``check_gram_exact`` with `fractions` (the pure-Python fallback: the congruence in
   Python integers);
4. the PD proof alone on the projected G': congruence (flint, Python ints), flint's fflu,
   the dense rational LDL^T in Python on ``fmpq`` and on `fractions.Fraction`;

and prints the ratios; then the same sizes with a Gram matrix that is not PSD (the
refutation: float-guided witness vs the LDL^T's). ``--max-fractions N`` skips the
Fraction LDL^T above size N.

Then the committed SOS chain artefact (``--artefact``, default
``recordings/franze2015-sos-chain.mcap``): each certificate of its suite float vs exact
(``exact_mode``, what ``oatrace check --exact`` runs), best of ``--repeat``, and per set the
identity rebuilt (float vs Fraction) and its Gram check (``check_gram`` vs
``check_gram_exact``). ``--artefact-only`` skips the synthetic sizes.

    python benchmarks/bench_sos_check.py [--sizes 10 30 60 100] [--repeat 3]
    python benchmarks/bench_sos_check.py --artefact-only
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import TypeVar

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


T = TypeVar("T")


def best(fn: Callable[[], T], repeat: int) -> tuple[float, T]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 60, 100])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-fractions", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--artefact", type=Path,
                    default=ROOT / "recordings" / "franze2015-sos-chain.mcap")
    ap.add_argument("--artefact-only", action="store_true")
    args = ap.parse_args()
    if not args.artefact_only:
        synthetic(args)
    artefact(args.artefact, args.repeat)


def artefact(path: Path, repeat: int) -> None:
    """Float vs exact re-check of the committed SOS chain (module docstring)."""
    from oatrace.analysis.certificates import SOS_CHAIN_CERTIFICATES, exact_mode
    from oatrace.analysis.certificates.sos_chain import identity_target
    from oatrace.analysis.sos import backend, check_gram, check_gram_exact
    from oatrace.record import load
    from oatrace.trace import ONE_STEP_KIND

    t_load, rec = best(lambda: load(str(path)), repeat)
    sets = [s for v in rec.sets.values() for s in v if s.index > 0]
    print(f"\n{path.name}: {len(sets)} one-step sets, Gram {sets[0].sos[0].gram.shape[0]}, "
          f"read in {t_load:.3f} s; rational backend {backend().name}")
    print(f"{'certificate':>20} | {'float s':>8} {'exact s':>8} | exact/float | verdicts")
    tot_f = tot_e = 0.0
    for fn in SOS_CHAIN_CERTIFICATES:
        t_f, c_f = best(lambda: fn(rec), repeat)  # noqa: B023
        with exact_mode():
            t_e, c_e = best(lambda: fn(rec), repeat)  # noqa: B023
        tot_f, tot_e = tot_f + t_f, tot_e + t_e
        print(f"{fn.__name__:>20} | {t_f:8.3f} {t_e:8.3f} | {t_e / max(t_f, 1e-9):11.1f} | "
              f"{c_f.verdict.value} / {c_e.verdict.value}", flush=True)
    print(f"{'all four':>20} | {tot_f:8.3f} {tot_e:8.3f} | {tot_e / tot_f:11.1f} |")
    build_f = build_e = gram_f = gram_e = 0.0
    for s in sets:
        (cd,) = [c for c in s.certificates if c.kind == ONE_STEP_KIND]
        data = {k: v for k, v in cd.data.items()}
        (g,) = s.sos
        tf, pf = best(lambda: identity_target(data, exact=False), repeat)  # noqa: B023
        te, pe = best(lambda: identity_target(data, exact=True), repeat)  # noqa: B023
        cf, _ = best(lambda: check_gram(pf, g.basis, g.gram, cd.tolerance), repeat)  # noqa: B023
        ce, _ = best(lambda: check_gram_exact(pe, g.basis, g.gram), repeat)  # noqa: B023
        build_f, build_e, gram_f, gram_e = build_f + tf, build_e + te, gram_f + cf, gram_e + ce
    n = len(sets)
    print(f"per set (mean of {n}): identity rebuilt float {1e3 * build_f / n:.2f} ms, exact "
          f"{1e3 * build_e / n:.2f} ms; Gram check float {1e3 * gram_f / n:.2f} ms, exact "
          f"{1e3 * gram_e / n:.2f} ms (exact/float {gram_e / gram_f:.1f})")


def synthetic(args: argparse.Namespace) -> None:
    """The synthetic Gram sizes (module docstring, items 1-4)."""
    import flint

    from oatrace.analysis.sos import (
        GramStatus,
        check_gram,
        check_gram_exact,
        gram_form,
        ldl_pd_flint,
        ldl_psd,
        pd_by_congruence,
        project_gram,
    )

    rows = [a for a in itertools.product(range(8), repeat=4) if sum(a) <= 7]
    monos = np.array(sorted(rows, key=lambda a: (sum(a), a)), dtype=np.int64)
    rng = np.random.default_rng(args.seed)
    print(f"{'n':>4} | check_gram: {'float':>8} {'flint':>8} {'flint-ldl':>9} {'fractions':>9} "
          f"| PD proof of G': {'cg flint':>8} {'cg int':>7} {'fflu C':>7} {'fmpq py':>8} "
          f"{'Fraction':>8} "
          "| flint/float ldl/flint fractions/flint")
    for n in args.sizes:
        B = monos[:n]
        L = rng.normal(size=(n, n))
        G = L @ L.T / n + 0.1 * np.eye(n)
        target = gram_form(B, G)
        G = G + 1e-12 * rng.normal(size=G.shape)
        r = args.repeat if n <= 60 else 1
        t_float, f = best(lambda: check_gram(target, B, G, 1e-9), args.repeat)  # noqa: B023
        t_flint, e = best(lambda: check_gram_exact(target, B, G), r)  # noqa: B023
        t_ldl, e1 = best(lambda: check_gram_exact(target, B, G, method="ldl"), r)  # noqa: B023
        assert f.status is e.status is e1.status is GramStatus.PD
        Gp = project_gram(target, B, G)
        A_q = [[flint.fmpq(x.numerator, x.denominator) for x in row] for row in Gp]
        t_cg, _ = best(lambda: pd_by_congruence(A_q), r)  # noqa: B023
        t_cgi, _ = best(lambda: pd_by_congruence(Gp), r)  # noqa: B023
        t_c, _ = best(lambda: ldl_pd_flint(A_q), r)  # noqa: B023
        t_py, _ = best(lambda: ldl_psd(A_q), 1)  # noqa: B023
        if n <= args.max_fractions:
            t_frac, e2 = best(
                lambda: check_gram_exact(target, B, G, rational="fractions"), 1)  # noqa: B023
            assert e2.status is GramStatus.PD
            A_f: list[list[Fraction]] = Gp
            t_fl, _ = best(lambda: ldl_psd(A_f), 1)  # noqa: B023
            frac, ldl_f = f"{t_frac:9.3f}", f"{t_fl:8.3f}"
            ratio_f = f"{t_frac / t_flint:15.0f}"
        else:
            frac, ldl_f, ratio_f = f"{'skipped':>9}", f"{'skipped':>8}", f"{'-':>15}"
        print(f"{n:4d} |             {t_float:8.4f} {t_flint:8.3f} {t_ldl:9.3f} {frac} "
              f"|                 {t_cg:8.3f} {t_cgi:7.3f} {t_c:7.3f} {t_py:8.3f} {ldl_f} "
              f"| {t_flint / t_float:11.1f} {t_ldl / t_flint:10.1f} {ratio_f}", flush=True)
    print("seconds; best of --repeat at n <= 60, one run above. flint, fractions = "
          "check_gram_exact's default (congruence proof, LDL^T fallback); flint-ldl = "
          "method='ldl' (fflu in C). PD proof alone: cg = congruence (fmpz_mat / Python "
          "ints), fflu, dense LDL^T in Python on fmpq / Fraction")
    print("\nnot PSD (smallest eigenvalue of G set to -0.05): the refutation with its witness")
    print(f"{'n':>4} | {'float':>8} {'flint':>8} {'flint-ldl':>9} {'fractions':>9} "
          "| ldl/flint fractions/flint")
    for n in args.sizes:
        B = monos[:n]
        L = rng.normal(size=(n, n))
        G = L @ L.T / n + 0.1 * np.eye(n)
        w, V = np.linalg.eigh(G)
        G = G - (w[0] + 0.05) * np.outer(V[:, 0], V[:, 0])
        G = 0.5 * (G + G.T)
        target = gram_form(B, G)
        r = args.repeat if n <= 60 else 1
        t_float, f = best(lambda: check_gram(target, B, G, 1e-9), args.repeat)  # noqa: B023
        t_flint, e = best(lambda: check_gram_exact(target, B, G), r)  # noqa: B023
        t_ldl, e1 = best(lambda: check_gram_exact(target, B, G, method="ldl"), 1)  # noqa: B023
        t_frac, e2 = best(
            lambda: check_gram_exact(target, B, G, rational="fractions"), 1)  # noqa: B023
        assert f.status is e.status is e1.status is e2.status is GramStatus.NOT_PSD
        print(f"{n:4d} | {t_float:8.4f} {t_flint:8.3f} {t_ldl:9.3f} {t_frac:9.3f} "
              f"| {t_ldl / t_flint:9.1f} {t_frac / t_flint:15.1f}", flush=True)


if __name__ == "__main__":
    main()
