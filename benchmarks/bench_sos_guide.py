"""One SOS moving chain along a franze2015 guide, goal to start, and the closed loop on the plant.

Run: python benchmarks/bench_sos_guide.py [--scenario 1|2] [--step-map trim_rotation|euler]
[--turn-radius 4] [--v0 0.25] [--dv 0.05] [--radii ...] [--keep-radial] [--every 20]
(~225 sets per guide, 0.5 s per set on a quiet machine, several under load).

Guides (experiments/franze2015-lti.toml's world): scenario 1 (20, 5) -> (18, 19) -> (5, 22),
scenario 2 (20, 5) -> (7, 10.5) -> (5, 22) [m] (round the lower-left of the shared box
[10, 14] x [12, 16]). Trims and chain: ``oatrace.controllers.sos.guide`` (``guide_chain``);
T_0 ``turned_terminal(--radii)`` about the goal's rest state; ChainOptions(w_extent=0)
(bench_sos_moving.py's moving default), plus with ``--keep-radial`` each set keeps the
point given along the centre's radial (s, c) direction (variant (c)); ``--reproject``
(euler): the first centre after each turn put back on the circle (variant (d)).

Measured per chain: sets, metres covered (the polyline through the centres), sets/m,
s/set (wall), Psi_k at the on-circle projection of every centre (max over k;
> 1: T_k holds no robot state at its centre), the worst clearance of the sets' (x, y)
projections from the scenario's boxes and from every box of both scenarios (sampled
ellipse boundary, 720 points; the robot radius 0.3 m must fit), and the closed loop on the
plant (``guide_loop``, both controllers: exact flow of (18)) from the start at rest heading
along leg 1: stopped how, steps, steps whose plant successor left the predicted T_{k-1},
the worst landed level, how often k(t) grew. Every chain is also recorded as the offline
artefact does and run through the recording checker's four SOS certificates (float).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import math
import sys
import time
from typing import Any

import numpy as np

GUIDES = {1: [(20.0, 5.0), (18.0, 19.0), (5.0, 22.0)],
          2: [(20.0, 5.0), (7.0, 10.5), (5.0, 22.0)]}
BOXES = {1: [("Ob1_1", (4.0, 8.0, 6.5, 9.0)), ("Ob1_2", (10.0, 14.0, 12.0, 16.0))],
         2: [("Ob2_1", (8.0, 12.0, 18.0, 20.5)), ("Ob2_2", (10.0, 14.0, 12.0, 16.0))]}
RADII = (0.1, 0.25, 0.1, 0.1, 0.1, 0.1)
ROBOT_RADIUS = 0.3


def box_distance(p: np.ndarray, box: tuple[float, ...]) -> np.ndarray:
    """Distance [m] of points p (N, 2) from the box (x_lo, x_hi, y_lo, y_hi); 0 inside."""
    dx = np.maximum(np.maximum(box[0] - p[:, 0], p[:, 0] - box[1]), 0.0)
    dy = np.maximum(np.maximum(box[2] - p[:, 1], p[:, 1] - box[3]), 0.0)
    return np.hypot(dx, dy)


def clearance(S: Any, boxes: list[tuple[str, tuple[float, ...]]]) -> tuple[float, str]:
    """Smallest distance [m] between T_k's (x, y) projection (boundary, 720 samples; the
    centre too) and the boxes, and the box's name."""
    W = np.linalg.inv(S.Q)[:2, :2]
    L = np.linalg.cholesky(0.5 * (W + W.T))
    t = np.linspace(0.0, 2 * math.pi, 720, endpoint=False)
    pts = S.centre[:2] + (L @ np.vstack([np.cos(t), np.sin(t)])).T
    pts = np.vstack([pts, S.centre[:2]])
    best = (math.inf, "")
    for name, b in boxes:
        d = float(box_distance(pts, b).min())
        best = min(best, (d, name))
    return best


def reprojected(model: Any, path: list[Any], yaw: np.ndarray) -> list[Any]:
    """Euler trims with the first centre after each turn (yaw rate back to 0) put back on
    s^2 + c^2 = 1 and the trims behind it recomputed from it (moving.trims' recursion):
    that one set's F(w_c) misses the previous centre by the radial offset, which its
    identity carries (Psi is about the previous centre)."""
    from oatrace.controllers.sos.moving import Trim

    T = model.dt
    out = [path[0]]
    for k in range(1, len(path)):
        p, v, w = out[-1].centre, float(path[k].centre[4]), float(yaw[k])
        a = T * w
        s = (p[2] - a * p[3]) / (1.0 + a * a)
        c = (p[3] + a * p[2]) / (1.0 + a * a)
        if w == 0.0 and yaw[k - 1] != 0.0:
            r = math.hypot(s, c)
            s, c = s / r, c / r
        out.append(Trim(np.array([p[0] - T * v * c, p[1] - T * v * s, s, c, v, w]),
                        path[k].tau))
    return out


def perturbed(chain: list[Any], model: Any, q0: np.ndarray, n: int) -> None:
    """Closed loops on the plant (online controller) from n seeded starts at rest: q0 with
    (x, y, theta) moved along a random direction to level 0.9 (or less) in T_n."""
    from oatrace.controllers.sos.guide import guide_loop
    from oatrace.models import plant_to_vform

    if n <= 0:
        return
    rng = np.random.default_rng(11)
    S = chain[-1]
    out = []
    for _ in range(n):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        scale, q = 1.0, q0
        for _ in range(60):  # the largest 0.9^j-scaled step, capped at 0.3 m / 0.3 rad
            q = q0 + np.array([*(0.3 * scale * u), 0.0, 0.0, 0.0])
            e = plant_to_vform(q) - S.centre
            if float(e @ S.Q @ e) <= 0.9:
                break
            scale *= 0.9
        rec = guide_loop(chain, model, q)
        out.append((rec.stopped, len(rec.tau), int(rec.left_predicted.sum()),
                    float(rec.landed.max(initial=0)), float(np.linalg.norm(q[:3] - q0[:3])),
                    int(rec.ks[-1]) if len(rec.ks) else -1,
                    rec.plant[-1] if rec.plant is not None else q))
    reached = sum(o[0] == "terminal" for o in out)
    print(f"{n} seeded starts at rest in T_n (offsets |(dx, dy, dtheta)| "
          f"{min(o[4] for o in out):.3f} .. {max(o[4] for o in out):.3f}): {reached} reached "
          f"T_0; steps {min(o[1] for o in out)} .. {max(o[1] for o in out)}; steps outside the "
          f"predicted set {sum(o[2] for o in out)} of {sum(o[1] for o in out)}; worst landed "
          f"level {max(o[3] for o in out):.4g}; stops {sorted({o[0] for o in out})}")
    for o in out:
        if o[0] != "terminal":
            print(f"  start offset {o[4]:.3f}: '{o[0]}' after {o[1]} steps, last k {o[5]}, "
                  f"at ({o[6][0]:.2f}, {o[6][1]:.2f}), heading {math.degrees(o[6][2]):.1f} deg")


def recheck(chain: list[Any], model: Any, opts: Any) -> None:
    """Record the chain as the offline artefact does and run the recording checker's four
    SOS certificates on it (float)."""
    from oatrace.analysis.certificates.sos_chain import SOS_CHAIN_CERTIFICATES
    from oatrace.cli._offline import chain_artefact
    from oatrace.record.reader import recording_from_messages

    t = time.perf_counter()
    meta, msgs = chain_artefact(chain, model, opts, 0.25)
    rec = recording_from_messages(msgs, dict(meta.extra), meta.config_toml)
    out = [(c.name, c.verdict.value, c.reason) for c in (f(rec) for f in SOS_CHAIN_CERTIFICATES)]
    print(f"recording checker (float, {time.perf_counter() - t:.1f} s): "
          + "; ".join(f"{a} {b}" for a, b, _ in out))
    for a, b, r in out:
        if b != "holds":
            print(f"  {a}: {r}")


def main() -> None:
    from oatrace.controllers.sos import ChainOptions
    from oatrace.controllers.sos.guide import (
        centre_offsets,
        guide_loop,
        guide_profile,
        guide_trims,
        on_circle_levels,
        turned_terminal,
    )
    from oatrace.controllers.sos.moving import design_trim_step, path_extents
    from oatrace.core import DesignError
    from oatrace.models import DynamicUnicycle

    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", type=int, choices=(1, 2), default=1)
    ap.add_argument("--step-map", choices=("trim_rotation", "euler"), default="trim_rotation")
    ap.add_argument("--turn-radius", type=float, default=4.0)
    ap.add_argument("--v0", type=float, default=0.25)
    ap.add_argument("--dv", type=float, default=0.05)
    ap.add_argument("--radii", type=float, nargs=6, default=list(RADII))
    ap.add_argument("--w-extent", type=float, default=0.0)
    ap.add_argument("--keep-radial", type=float, default=0.0,
                    help="each E_k keeps the point this far along the centre's radial (s, c)")
    ap.add_argument("--reproject", action="store_true",
                    help="euler map: put the first centre after each turn back on the circle "
                         "(one set with an offset), the trims after it from there (variant d)")
    ap.add_argument("--starts", type=int, default=8,
                    help="also this many seeded starts at rest inside T_n (position and "
                         "heading perturbed, level <= 0.9), online controller")
    ap.add_argument("--every", type=int, default=20)
    ap.add_argument("--max-sets", type=int, default=0, help="stop after this many (0: all)")
    args = ap.parse_args()
    model = DynamicUnicycle()
    W = GUIDES[args.scenario]
    boxes = BOXES[args.scenario]
    prof = guide_profile(model, W, args.v0, args.dv, args.turn_radius)
    path = guide_trims(model, W, args.v0, args.dv, args.turn_radius, args.step_map)
    if args.reproject:
        if args.step_map != "euler":
            ap.error("--reproject is a variant of the euler map")
        path = reprojected(model, path, prof.yaw_rates)
    T0 = turned_terminal(args.radii, path[0].centre)
    keep = ((0.0, 0.0, 0.0, args.keep_radial, 0, 0, 0, 0),) if args.keep_radial else ()
    opts = ChainOptions(w_extent=args.w_extent, keep=keep)
    n = len(path) - 1
    print(f"scenario {args.scenario} guide {W}, map {args.step_map}, v0 {args.v0} m/s, dv "
          f"{args.dv} m/s/set, turn radius {args.turn_radius} m; corners (turn rad, sets, "
          f"R_eff m): {[(round(a, 4), k, round(r, 3)) for a, k, r in prof.turns]}; T_0 radii "
          f"{args.radii}; keep radial {args.keep_radial}; {n} sets planned")
    print(f"{'k':>4} {'x m':>7} {'y m':>7} {'heading':>8} {'v_c':>5} {'along m':>7} "
          f"{'across m':>8} {'Psi(circle)':>11} {'clear m':>7} {'wall s':>6}")
    chain: list[Any] = [T0]
    t = time.perf_counter()
    why = ""
    try:
        for k, tr in enumerate(path[1:], start=1):
            if args.max_sets and k > args.max_sets:
                break
            S = design_trim_step(model, chain[-1], tr, opts, k, args.step_map)
            chain.append(S)
            if k % args.every == 0 or k == n:
                psi = on_circle_levels([S])[0]
                cl, _ = clearance(S, boxes)
                along, across, _ = path_extents(S)
                print(f"{k:>4} {S.centre[0]:>7.2f} {S.centre[1]:>7.2f} "
                      f"{math.degrees(math.atan2(S.centre[2], S.centre[3])):>8.1f} "
                      f"{S.centre[4]:>5.2f} {along:>7.3f} {across:>8.3f} {psi:>11.3g} "
                      f"{cl:>7.3f} {S.wall_s:>6.2f}", flush=True)
    except DesignError as e:
        why = str(e)
        print(f"stopped: {why}")
    wall = time.perf_counter() - t
    m = len(chain) - 1
    P = centre_offsets(chain)
    metres = float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1)))
    psi = on_circle_levels(chain)
    cls = [clearance(S, boxes) for S in chain]
    worst = min(cls)
    k_worst = cls.index(worst)
    every_box = [b for sc in sorted(BOXES) for b in BOXES[sc] if b[0] != "Ob2_2"]
    cl_all = [clearance(S, every_box) for S in chain]
    worst_all = min(cl_all)
    print(f"designed {m} of {n} sets in {wall:.1f} s ({wall / max(m, 1):.2f} s/set); "
          f"{metres:.2f} m covered ({m / max(metres, 1e-9):.2f} sets/m); max Psi at the "
          f"on-circle centre {psi.max():.3g} (set {int(psi.argmax())}); worst clearance of "
          f"the (x, y) projections {worst[0]:.3f} m from {worst[1]} at set {k_worst} "
          f"(robot radius {ROBOT_RADIUS} m: "
          f"{'clear' if worst[0] >= ROBOT_RADIUS else 'NOT clear'}); against every box of "
          f"both scenarios {worst_all[0]:.3f} m from {worst_all[1]} at set "
          f"{cl_all.index(worst_all)}")
    recheck(chain, model, opts)
    h1 = math.atan2(W[1][1] - W[0][1], W[1][0] - W[0][0])
    q0 = np.array([W[0][0], W[0][1], h1, 0.0, 0.0, 0.0])
    if m == n:
        from oatrace.models import plant_to_vform

        e0 = plant_to_vform(q0) - chain[-1].centre
        start_level = float(e0 @ chain[-1].Q @ e0)
        for ctl in ("online", "slice"):
            rec = guide_loop(chain, model, q0, controller=ctl)
            left = int(rec.left_predicted.sum())
            pos = rec.plant[-1, :2] if rec.plant is not None else np.full(2, math.nan)
            print(f"closed loop on the plant ({ctl}) from ({W[0][0]}, {W[0][1]}) at rest, "
                  f"heading {math.degrees(h1):.1f} deg: stopped '{rec.stopped}' after "
                  f"{len(rec.tau)} steps at ({pos[0]:.2f}, {pos[1]:.2f}); {left} of "
                  f"{len(rec.tau)} steps left the predicted T_(k-1); worst landed level "
                  f"{rec.landed.max(initial=0):.4g}, worst predicted "
                  f"{rec.predicted.max(initial=0):.4g}; k(t) grew {rec.index_increases} times; "
                  f"start level in T_n {start_level:.3g}; max |tau| "
                  f"{np.abs(rec.tau).max(initial=0):.3f} N m; k(t) {rec.ks[:3].tolist()} .. "
                  f"{rec.ks[-3:].tolist()}")
        perturbed(chain, model, q0, args.starts)
    else:
        print("closed loop not run: the chain is incomplete")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
