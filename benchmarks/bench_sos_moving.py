"""SOS chain with moving (trim) centres against today's rest chain, in one run: coverage.

Run: python benchmarks/bench_sos_moving.py [--speeds 0.2 0.25 0.3] [--length 22]
[--rest-n 40] [--dv 0.2] [--every 10] (~0.6 s per set; the defaults design about 560 sets,
8-10 minutes on this machine).

Both chains start from the same T_0 (radii (0.1, 0.25, 0.1, 0.1, 0.1, 0.1) in
(x, y, s, c, v, theta') about the rest goal at the origin, heading 0, path along -x; with
bench_sos_family.py's c radius 0.03 the moving chain's c radius, which only shrinks (c is
neutral and fed by T d_s d_theta'), ran out after ~147 sets), with design.py's default options (caps
|d_s|, |d_c|, |d_theta'| <= 0.1, multiplier scale 10 on s, c); the moving chains with
``--w-extent`` 0 (the spread term only: the centres move, so the extent along the path is
not needed, and pushing it wore the yaw-rate and c radii down faster). The rest chain
(``one_step_chain``) has every set centred at the goal at rest, target the rest point 1 m
behind moving at 0.3 m/s (as ``bench_sos_family.py``). The moving chains
(``moving_chain``) have set k centred on the trim ``trims(model, ramp_speeds(n, v0, dv))``:
braking onto the goal at dv per set, then cruising at v0; n is the smallest number of sets
whose centres reach ``--length`` m back from the goal.

Per set k (every ``--every``-th printed): the centre's distance behind the goal d_k [m],
its speed, T_k's half-widths along and across the path and its heading radius
(``path_extents``: projections of T_k, all velocities), the trim slice extent e_k
(the largest |delta| with the centre moved by delta along the path inside T_k), the Gram
margin and the step's wall time. Coverage, as the reach r of the union of intervals
[d_k - e, d_k + e] contiguous from the goal (r = the largest r with [0, r] in the union):
by the slices e_k, by the projections, and by REST states (heading along the path,
v = theta' = 0: the interval of delta where the rest state at the goal moved back by delta
lies in T_k, a quadratic in delta). Sets per metre = n / reach. Float re-check of every
set: the cruise sets (tau_c = 0) with the recording checker's own assembly
(``oatrace.analysis.certificates.sos_chain.identity_target``), the braking sets
(tau_c != 0, which that assembly does not model) against the design's polynomial; the
independent test-local assembly of every set is in tests/controllers/sos/test_moving.py.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import math
import time
from typing import Any

import numpy as np

RADII = (0.1, 0.25, 0.1, 0.1, 0.1, 0.1)


def reach(intervals: list[tuple[float, float]]) -> float:
    """The largest r >= 0 with [0, r] inside the union of the intervals (0 if 0 is not)."""
    r, covered = 0.0, False
    for lo, hi in sorted(intervals):
        if lo > r + 1e-12:
            break
        if hi >= r:
            r, covered = hi, True
    return r if covered else 0.0


def rest_interval(S: Any) -> tuple[float, float] | None:
    """{delta : the rest state (-delta, 0, 0, 1, 0, 0) in T_k}, heading 0, or None."""
    a = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0]) - S.centre
    b = np.array([-1.0, 0, 0, 0, 0, 0])
    qa, qb, qc = float(b @ S.Q @ b), 2.0 * float(a @ S.Q @ b), float(a @ S.Q @ a) - 1.0
    disc = qb * qb - 4 * qa * qc
    if disc < 0:
        return None
    r = math.sqrt(disc)
    return ((-qb - r) / (2 * qa), (-qb + r) / (2 * qa))


def measure(name: str, chain: list[Any], model: Any, every: int, wall: float) -> dict[str, Any]:
    from oatrace.analysis.certificates.sos_chain import identity_target
    from oatrace.analysis.sos import Polynomial, check_gram
    from oatrace.controllers.sos import path_extents

    q = np.array([1.0, 0, 0, 0, 0, 0])
    rows, slices, projs, rests = [], [], [], []
    fails = checked_by_checker = 0
    for S in chain:
        d = -float(S.centre[0])
        along, across, head = path_extents(S)
        e = 1.0 / math.sqrt(float(q @ S.Q @ q))
        slices.append((d - e, d + e))
        projs.append((d - along, d + along))
        ri = rest_interval(S)
        if ri is not None:
            rests.append(ri)
        if S.k > 0:
            (c,) = S.certificates
            tau_c = getattr(S, "tau_c", np.zeros(2))
            if np.all(tau_c == 0):
                one = lambda x: np.array([float(x)])  # noqa: E731
                data = {"centre": S.centre, "P": S.P, "psi": S.psi_prev,
                        "psi_centre": S.centre if S.prev_centre is None else S.prev_centre,
                        "s": one(S.s), "R": S.R, "dt": one(model.dt), "mass": one(model.m),
                        "wheel_radius": one(model.r), "inertia": one(model.I),
                        "arm": one(model.R)}
                target = identity_target(data, exact=False)
                checked_by_checker += 1
            else:
                target = Polynomial.from_arrays(c.poly.exponents, c.poly.coefficients)
            fails += not check_gram(target, c.basis, c.gram, 1e-8).holds
        rows.append((S.k, d, float(S.centre[4]), along, across, head, e, S.margin, S.wall_s))
    n = len(chain) - 1
    print(f"\n{name}: {n} sets, {wall:.1f} s ({wall / max(n, 1):.2f} s/set)")
    print(f"{'k':>4} {'d_k m':>7} {'v_c':>5} {'along m':>8} {'across m':>8} {'heading':>7} "
          f"{'slice m':>7} {'margin':>8} {'wall s':>6}")
    for r in rows:
        if r[0] % every == 0 or r[0] == n:
            print(f"{r[0]:>4} {r[1]:>7.3f} {r[2]:>5.2f} {r[3]:>8.3f} {r[4]:>8.3f} {r[5]:>7.3f} "
                  f"{r[6]:>7.3f} {r[7]:>8.1e} {r[8]:>6.2f}")
    out = {"n": n, "slice": reach(slices), "proj": reach(projs), "rest": reach(rests),
           "across": [r[4] for r in rows], "wall": wall, "fails": fails}
    last = rest_interval(chain[-1])
    if last is not None and n > 0:
        print(f"rest states held by the last set (k = {n}, v_c = {chain[-1].centre[4]:.2f}): "
              f"{last[0]:.2f} .. {last[1]:.2f} m behind the goal")
    widths = out["across"]
    print(f"reach (slices) {out['slice']:.2f} m: {n / out['slice']:.1f} sets/m; projections "
          f"{out['proj']:.2f} m: {n / out['proj']:.1f} sets/m; rest states "
          f"{out['rest']:.2f} m; lateral half-width {widths[0]:.3f} -> min "
          f"{min(widths[1:]):.3f} / max {max(widths[1:]):.3f} -> {widths[-1]:.3f} m; "
          f"float re-check {n - fails}/{n} hold ({checked_by_checker} by the checker's "
          f"assembly)")
    return out


def turn(model: Any, T0: Any, angle: float, radius: float, dv: float, w_extent: float) -> None:
    """A chain braking onto the goal, 10 sets straight, a left turn of ``angle`` at constant
    yaw rate v0 / radius (v0 = 0.25 m/s; exact Euler trims, off the circle), 20 straight.
    Per set: heading, |(s, c)| of the centre and Psi(n) = e^T Q e for e the centre pushed
    back onto the circle (the robot's states are on it: > 1 means T_k holds no real state
    at its centre's position, speed and heading)."""
    from oatrace.controllers.sos import (
        ChainOptions,
        design_trim_step,
        path_extents,
        ramp_speeds,
        trims,
    )
    from oatrace.core import DesignError

    v0, n_in, n_out = 0.25, 10, 20
    w0 = v0 / radius
    n_turn = round(angle / (model.dt * w0))
    n = n_in + n_turn + n_out
    w = np.zeros(n + 1)
    w[n_in + 1: n_in + 1 + n_turn] = w0
    path = trims(model, ramp_speeds(n, v0, dv), w)
    print(f"\nturning chain: radius {radius} m, yaw rate {w0:.4f} rad/s, {n_turn} turning sets "
          f"({math.degrees(n_turn * model.dt * w0):.1f} deg), {n} sets")
    print(f"{'k':>4} {'heading':>8} {'|(s,c)|':>8} {'across m':>8} {'Psi(on circle)':>14} "
          f"{'wall s':>6}")
    chain, t, last_held = [T0], time.perf_counter(), 0
    try:
        for k, tr in enumerate(path[1:], start=1):
            S = design_trim_step(model, chain[-1], tr, ChainOptions(w_extent=w_extent), k)
            chain.append(S)
            r = math.hypot(S.centre[2], S.centre[3])
            e = np.zeros(6)
            e[2:4] = S.centre[2:4] / r - S.centre[2:4]
            val = float(e @ S.Q @ e)
            last_held = k if val <= 1 and last_held == k - 1 else last_held
            if k % 3 == 0 or k == n:
                head = math.degrees(math.atan2(S.centre[2], S.centre[3]))
                print(f"{k:>4} {head:>8.1f} {r:>8.4f} {path_extents(S)[1]:>8.3f} {val:>14.3f} "
                      f"{S.wall_s:>6.2f}")
    except DesignError as err:
        print(f"stopped: {err}")
    k_end = len(chain) - 1
    head = math.degrees(math.atan2(chain[last_held].centre[2], chain[last_held].centre[3]))
    print(f"designed {k_end} of {n} sets in {time.perf_counter() - t:.1f} s; real (on-circle) "
          f"states at the centres held up to set {last_held} (heading {head:.1f} deg)")


def guide(model: Any, radii: tuple[float, ...], w_extent: float, dv: float) -> None:
    """One moving chain along the franze2015 guide (20, 5) -> (18, 19) -> (5, 22) [m]
    (experiments/franze2015-lti.toml), backwards from the goal (5, 22): braking, leg 2, the
    1.202 rad corner as a radius-2 m arc (19 sets at 0.125 rad/s), leg 1, then down to rest
    at the start (``rest_at_start``); 0.25 m/s. T_0 is the benchmark's, turned to the
    goal's heading. Prints per set every 20 and where the chain ends against the start."""
    from oatrace.controllers.sos import (
        ChainOptions,
        SosSet,
        design_trim_step,
        path_extents,
        ramp_speeds,
        trims,
    )
    from oatrace.core import DesignError

    v0, radius = 0.25, 2.0
    start, corner, goal = np.array([20.0, 5.0]), np.array([18.0, 19.0]), np.array([5.0, 22.0])
    h2 = math.atan2(*(goal - corner)[::-1])
    h1 = math.atan2(*(corner - start)[::-1])
    turn_angle = h2 - h1
    cut = radius * math.tan(turn_angle / 2)
    leg2 = float(np.linalg.norm(goal - corner)) - cut
    total = float(np.linalg.norm(goal - corner) + np.linalg.norm(corner - start))
    w0 = v0 / radius
    n_turn = round(turn_angle / (model.dt * w0))
    n = int(total / (model.dt * v0)) + 8
    v = ramp_speeds(n, v0, dv, rest_at_start=True)
    d = np.cumsum(v) * model.dt
    k_turn = int(np.searchsorted(d, leg2))
    w = np.zeros(n + 1)
    w[k_turn + 1: k_turn + 1 + n_turn] = w0
    path = trims(model, v, w, goal=(float(goal[0]), float(goal[1])), heading=h2)
    c, s_ = math.cos(h2), math.sin(h2)
    M = np.eye(6)  # d' = M d: the rigid rotation by h2 of (x, y) and of (c, s) (family.py)
    M[0:2, 0:2] = [[c, -s_], [s_, c]]
    M[2:4, 2:4] = [[c, s_], [-s_, c]]
    Qr = M @ np.diag(1.0 / np.asarray(radii) ** 2) @ M.T
    T0 = SosSet(k=0, centre=path[0].centre, Q=Qr)
    print(f"\nguide chain: legs {np.linalg.norm(goal - corner):.2f} + "
          f"{np.linalg.norm(corner - start):.2f} m, corner {turn_angle:.3f} rad as a "
          f"{radius} m arc ({n_turn} sets from set {k_turn + 1}), {n} sets")
    print(f"{'k':>4} {'x m':>7} {'y m':>7} {'heading':>8} {'v_c':>5} {'across m':>8} "
          f"{'Psi(circle)':>11} {'wall s':>6}")
    chain, t, held = [T0], time.perf_counter(), True
    opts = ChainOptions(w_extent=w_extent)
    try:
        for k, tr in enumerate(path[1:], start=1):
            S = design_trim_step(model, chain[-1], tr, opts, k)
            chain.append(S)
            e = np.zeros(6)
            e[2:4] = S.centre[2:4] / math.hypot(S.centre[2], S.centre[3]) - S.centre[2:4]
            val = float(e @ S.Q @ e)
            held = held and val <= 1
            if k % 20 == 0 or k == n:
                print(f"{k:>4} {S.centre[0]:>7.2f} {S.centre[1]:>7.2f} "
                      f"{math.degrees(math.atan2(S.centre[2], S.centre[3])):>8.1f} "
                      f"{S.centre[4]:>5.2f} {path_extents(S)[1]:>8.3f} {val:>11.3f} "
                      f"{S.wall_s:>6.2f}")
    except DesignError as err:
        print(f"stopped: {err}")
    last = chain[-1]
    print(f"designed {len(chain) - 1} of {n} sets in {time.perf_counter() - t:.1f} s; last "
          f"centre ({last.centre[0]:.2f}, {last.centre[1]:.2f}) v {last.centre[4]:.2f}, "
          f"{np.linalg.norm(last.centre[:2] - start):.2f} m from the start; on-circle "
          f"centre states held by every set: {held}")


def main() -> None:
    from oatrace.controllers.sos import (
        ChainOptions,
        design_trim_step,
        one_step_chain,
        ramp_speeds,
        terminal_set,
        trims,
    )
    from oatrace.core import DesignError
    from oatrace.models import DynamicUnicycle

    ap = argparse.ArgumentParser()
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.2, 0.25, 0.3])
    ap.add_argument("--length", type=float, default=22.0, help="path length [m] to design")
    ap.add_argument("--rest-n", type=int, default=40)
    ap.add_argument("--dv", type=float, default=0.2, help="speed change per braking set")
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--rest-at-start", action="store_true",
                    help="moving chains also ramp down to rest at their far end")
    ap.add_argument("--radii", type=float, nargs=6, default=list(RADII),
                    help="T_0 radii (x, y, s, c, v, theta') of both chains")
    ap.add_argument("--w-extent", type=float, default=0.0,
                    help="objective weight of the extent target in the moving chains (the "
                         "rest chain keeps design.py's 0.5)")
    ap.add_argument("--turn", type=float, default=1.202, help="turn angle [rad] (the guide's)")
    ap.add_argument("--turn-radius", type=float, nargs="*", default=[2.0, 4.0],
                    help="radii [m] of the turning chains (none: skip)")
    ap.add_argument("--guide", action="store_true",
                    help="only the chain along the franze2015 guide (27.5 m, one corner)")
    args = ap.parse_args()
    model = DynamicUnicycle()
    if args.guide:
        guide(model, tuple(args.radii), args.w_extent, args.dv)
        return
    T0 = terminal_set(tuple(args.radii))
    opts = ChainOptions(w_extent=args.w_extent)
    summary = []

    def grow(name: str, build: Any) -> None:
        t = time.perf_counter()
        chain, why = build()
        out = measure(name, chain, model, args.every, time.perf_counter() - t)
        if why:
            print(f"stopped: {why}")
        summary.append((name, out, why))

    def rest() -> tuple[list[Any], str]:
        rest_opts = ChainOptions(targets=((-1.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0),))
        chain = [T0]
        try:
            chain = one_step_chain(model, T0, args.rest_n, rest_opts)
        except DesignError as e:
            return chain, str(e)
        return chain, ""

    grow(f"rest chain (today's design), {args.rest_n} sets", rest)
    for v0 in args.speeds:
        n = 1
        speeds = ramp_speeds(n, v0, args.dv, args.rest_at_start)
        while float(np.sum(speeds)) * model.dt < args.length:
            n += 1
            speeds = ramp_speeds(n, v0, args.dv, args.rest_at_start)
        path = trims(model, speeds)

        def moving(path: Any = path) -> tuple[list[Any], str]:
            chain: list[Any] = [T0]
            try:
                for k, tr in enumerate(path[1:], start=1):
                    chain.append(design_trim_step(model, chain[-1], tr, opts, k))
            except DesignError as e:
                return chain, str(e)
            return chain, ""

        grow(f"moving chain, cruise {v0} m/s, {n} sets planned", moving)
    for radius in args.turn_radius:
        turn(model, T0, args.turn, radius, args.dv, args.w_extent)
    print("\nsummary (reach from the goal, contiguous; sets/m = sets / reach)")
    print(f"{'chain':<44} {'sets':>4} {'slice m':>7} {'sets/m':>6} {'proj m':>6} "
          f"{'rest m':>6} {'lat k=1':>7} {'lat end':>7} {'s/set':>5} {'re-check':>8}")
    for name, o, why in summary:
        print(f"{name:<44} {o['n']:>4} {o['slice']:>7.2f} {o['n'] / o['slice']:>6.1f} "
              f"{o['proj']:>6.2f} {o['rest']:>6.2f} {o['across'][1]:>7.3f} "
              f"{o['across'][-1]:>7.3f} {o['wall'] / max(o['n'], 1):>5.2f} "
              f"{o['n'] - o['fails']:>4}/{o['n']:<3}" + (" (stopped)" if why else ""))


if __name__ == "__main__":
    main()
