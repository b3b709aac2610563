"""SOS family along the franze2015 guide path: sets per metre, where chains grow, why they stop.

Run: nice -n 10 python benchmarks/bench_sos_family.py [--n 20] [--sigma 0.55]
(~3 minutes on this machine, one core). Prints, measured:

1. the straight base chain (T_0 radii of ``FamilyOptions``): per set k the extent of rest
   states along the heading, its growth, and the radii of T_k in y (lateral) and c;
2. the hand-off barrier: for every k, the largest shift D [m] back along the heading with the
   unscaled T_0 inside T_k (nan: none) and, for T_0 narrowed in y and c by sigma, D and the
   sets per metre k / D;
3. the lateral probe: a rest state wider sideways than T_{k-1} (``ChainOptions.keep``) is
   infeasible;
4. a re-centred continuation (OCSP's new equilibrium 0.7 of the extent back): the lateral
   width; 4b. the turning chain at rest: rest headings held, and how far a T_0 turns inside;
5. ``family_along_path`` on the guide of experiments/franze2015-lti.toml ((20, 5) -> (18, 19)
   -> (5, 22), 27.5 m; the straight line is 22.7 m), partial: per copy and per segment sets,
   metres, sets/m, time; the total against the paper (~22 m with 114-167 sets, ~8 sets/m).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import dataclasses
import math
import time

import numpy as np

GUIDE = np.array([[20.0, 5.0], [18.0, 19.0], [5.0, 22.0]])
GUIDE_TURN = math.atan2(3.0, -13.0) - math.atan2(14.0, -2.0)


def main() -> None:
    from oatrace.controllers.sos import extent_along_heading, one_step_chain, terminal_set
    from oatrace.controllers.sos.design import design_step
    from oatrace.controllers.sos.family import (
        FamilyOptions,
        family_along_path,
        shift_reach,
        turn_reach,
    )
    from oatrace.core import DesignError
    from oatrace.models import DynamicUnicycle

    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20, help="sets per straight base chain")
    ap.add_argument("--sigma", type=float, default=0.55, help="T_0 narrowing per hand-off")
    args = ap.parse_args()
    model = DynamicUnicycle()
    opts = FamilyOptions(n_straight=args.n, sigma=args.sigma, partial=True)
    t = time.perf_counter()
    chain = one_step_chain(model, terminal_set(opts.terminal), args.n, opts.straight)
    wall = time.perf_counter() - t
    print(f"1. straight base chain, T_0 radii {opts.terminal}, {args.n} sets, {wall:.1f} s "
          f"({wall / args.n:.2f} s/set)")
    print(f"{'k':>3} {'extent m':>8} {'growth':>7} {'y m':>6} {'c':>6} {'D(T_0) m':>8} "
          f"{'D(sigma) m':>10} {'sets/m':>7}")
    ext = [extent_along_heading(S.Q) for S in chain]
    best = (math.inf, 0)
    for k in range(1, args.n + 1):
        r = 1.0 / np.sqrt(np.diag(chain[k].Q))
        d1 = shift_reach(tuple(chain), k, 1.0, opts.handoff_margin)
        ds = shift_reach(tuple(chain), k, args.sigma, opts.handoff_margin)
        rate = k / ds if ds > 0 else math.inf
        best = min(best, (rate, k))
        print(f"{k:>3} {ext[k]:>8.3f} {ext[k] - ext[k - 1]:>7.3f} {r[1]:>6.3f} {r[3]:>6.3f} "
              f"{d1:>8.3f} {ds:>10.3f} {rate:>7.1f}")
    print(f"   fastest growth: {max(np.diff(ext)):.3f} m/set at set "
          f"{int(np.argmax(np.diff(ext))) + 1}; single chain {args.n / (ext[-1] - ext[0]):.1f} "
          f"sets/m; best hand-off with sigma {args.sigma}: {best[0]:.1f} sets/m at set {best[1]}")
    k = args.n // 2
    y = 1.0 / math.sqrt(float(chain[k].Q[1, 1]))
    for f in (0.95, 1.05):
        o = dataclasses.replace(opts.straight, keep=((0.0, f * y, 0, 0, 0, 0, 0, 0),))
        try:
            design_step(model, chain[k], o, k + 1)
            out = "feasible"
        except DesignError as e:
            out = f"refused: {e}"
        print(f"3. E_{k + 1} holding the rest state {f:.2f} x T_{k}'s lateral radius "
              f"({f * y:.3f} m) sideways: {out}")
    c = chain[-1].centre.copy()
    c[0] -= 0.7 * ext[-1]
    S, widths = chain[-1], []
    try:
        for i in range(10):
            S = design_step(model, S, opts.straight, args.n + i + 1,
                            centre=c if i == 0 else None)
            widths.append(1.0 / math.sqrt(float(S.Q[1, 1])))
        print(f"4. re-centred 0.7 x {ext[-1]:.2f} m back: lateral radius of the next 10 sets "
              f"{np.round(widths, 3).tolist()}; extent behind the new centre "
              f"{extent_along_heading(S.Q):.2f} m")
    except DesignError as e:
        print(f"4. re-centred: lateral radius {np.round(widths, 3).tolist()}, then {e}")
    t = time.perf_counter()
    turn = tuple(one_step_chain(model, terminal_set(opts.terminal), opts.n_turn,
                                opts.turn_options()))
    wall = time.perf_counter() - t

    def rest_heading(Q: np.ndarray) -> float:  # largest phi: rest at heading -phi inside
        best = 0.0
        for f in np.linspace(0.0, 1.5, 601):
            d = np.array([0.0, 0.0, -math.sin(f), math.cos(f) - 1.0, 0.0, 0.0])
            if float(d @ Q @ d) > 1.0:
                break
            best = float(f)
        return best

    print(f"4b. turning chain at rest (target heading -{opts.turn_target} rad, caps "
          f"{opts.turn_caps}), {opts.n_turn} sets, {wall:.1f} s: rest headings held "
          f"{[round(rest_heading(S.Q), 3) for S in turn[1:]]} rad; T_0 narrowed by "
          f"{args.sigma} and turned inside T_{opts.n_turn} up to "
          f"{turn_reach(turn, opts.n_turn, args.sigma, opts.handoff_margin):.3f} rad "
          f"(the guide turns {GUIDE_TURN:.3f} rad)")
    t = time.perf_counter()
    fam = family_along_path(model, GUIDE, opts)
    wall = time.perf_counter() - t
    L = float(np.sum(np.linalg.norm(np.diff(GUIDE, axis=0), axis=1)))
    print(f"\n5. family along the guide {GUIDE.tolist()} ({L:.1f} m), sigma {args.sigma}, "
          f"{args.n} sets per straight chain: {wall:.0f} s; "
          f"{'complete' if fam.complete else 'STOPPED: ' + fam.stopped}")
    print(f"{'copy':>4} {'kind':>8} {'leg':>3} {'lateral m':>9} {'sets':>4} {'metres':>6} "
          f"{'turned':>6} {'design s':>8}")
    for i, cp in enumerate(fam.copies):
        print(f"{i:>4} {cp.kind:>8} {cp.leg:>3} {cp.radii[1]:>9.3f} {cp.n_designed:>4} "
              f"{cp.metres:>6.2f} {cp.turned:>6.3f} {cp.design_s:>8.1f}")
    for h in fam.handoffs:
        print(f"   hand-off {h.chain} -> copy {h.into_chain} set {h.into_set}: lam "
              f"{h.lam:.4f}, margin {h.margin:.2e}")
    print(f"{'segment':>12} {'sets':>5} {'metres':>7} {'sets/m':>7} {'time s':>7}")
    for leg in sorted({cp.leg for cp in fam.copies}, reverse=True):
        for kind in ("straight", "turn"):
            cs = [cp for cp in fam.copies if cp.leg == leg and cp.kind == kind]
            if cs:
                n, m = sum(cp.n_designed for cp in cs), sum(cp.metres for cp in cs)
                rate = f"{n / m:.1f}" if m > 0 else "-"
                print(f"{kind + ' ' + str(leg):>12} {n:>5} {m:>7.2f} {rate:>7} "
                      f"{sum(cp.design_s for cp in cs):>7.1f}")
    m = fam.metres
    print(f"{'total':>12} {fam.n_sets:>5} {m:>7.2f} "
          f"{(fam.n_sets / m if m else math.inf):>7.1f}  of {L:.1f} m; paper: ~22 m with "
          f"114-167 sets, ~8 sets/m")


if __name__ == "__main__":
    main()
