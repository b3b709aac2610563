"""The switching family SW21 of franze2015 (O1 -> O2 at 56 s): its guide, designed and measured.

Run: python benchmarks/bench_sos_switching_guide.py [--cache DIR] [--only NAME ...]
[--every 2] [--png benchmarks/results/sos-switching-guide.png]
(designs T2 and every SW21 candidate, ~230 sets each, ~0.4 s per set on a quiet machine;
``--cache DIR`` keeps each designed chain as a families artefact and reuses it).

What it measures (issue 11; the admission rule of the multi-family run: a claim (F, k) is
admissible under scenario i when the (x, y) projections of F's sets 0..k, inflated by the
robot radius, clear every box of scenario i):

1. per chain: sets, path length (polyline through the centres) [m], sets/m, design wall time
   [s], and the clearance [m] (distance minus the robot radius) of every set's (x, y)
   projection to every box of O1 and of O2 (``experiments/franze2015-lti.toml``'s boxes);
2. K_F(O_i): the largest K with F's sets 0..K all clear of O_i (-1: T_0 itself is not);
3. the switching zone of the committed reference run (``recordings/franze2015.mcap``: T1,
   its chain ``sos_chain``, under O1): for each of its 240 step samples, is the change
   O1 -> O2 admissible there, i.e. is the recorded state (v-form, ``recast_to_vform``) at
   level <= 1 in an O2-admissible set of SW21, of T1 (k <= K_T1(O2)) or of T2?
4. counter-example hunt: from the recorded state at every ``--every``-th admissible sample,
   SW21's closed loop on the plant (``guide.guide_loop``: Step 10 over SW21, the fast exact
   (55)-(57) about the trims, the exact flow of (18), v-form by ``plant_to_vform`` =
   ``recast_to_vform(plant_to_recast(q))`` as the sim's controller sees it): stopped how,
   every plant state's level in SW21 (worst), clearance of the positions to O2's boxes minus
   the radius (worst), speed (worst);
5. a figure of guides 1, 2, SW21 with every 5th set's (x, y) ellipse and both scenarios'
   boxes.

T1 is the committed recording's chain (its sets as recorded); T2 and the SW21 candidates
are designed here with the experiment's seam, ``design_family(model, FamilySpec(waypoints))``
(v0 0.25 m/s, dv 0.05 m/s per set, turn radius 4 m, T_0 radii, trim-rotation map), every
set checked with the run's back-off rule (``backoff_problem``). Deterministic: no random
numbers (Clarabel single-threaded; the same machine gives the same chains).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import math
import sys
import time
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RECORDING = ROOT / "recordings" / "franze2015.mcap"
WORLD_TOML = ROOT / "experiments" / "franze2015-lti.toml"
GUIDE1 = [(20.0, 5.0), (18.0, 19.0), (5.0, 22.0)]
GUIDE2 = [(20.0, 5.0), (7.0, 10.5), (5.0, 22.0)]
# SW21 (chosen): guide 1 to its corner and 0.33 of the way along leg 2 ((18, 19) + 0.33 (-13, 3),
# exactly on the leg), then north-west round Ob2_1's top, then to the goal. D's place makes
# the straight between the two arcs a whole cruise set (no speed dip, see the results note).
# The alternatives tried: a (the early candidate) and b-d have a one-set speed dip between
# the arcs (v_c 0.073-0.156 m/s); f is dip-free like SW21, further north.
CANDIDATES: dict[str, list[tuple[float, float]]] = {
    "SW21": [(20.0, 5.0), (18.0, 19.0), (13.71, 19.99), (9.5, 25.75), (5.0, 22.0)],
    "SW21-a": [(20.0, 5.0), (18.0, 19.0), (13.84, 19.96), (11.0, 23.5), (5.0, 22.0)],
    "SW21-b": [(20.0, 5.0), (18.0, 19.0), (13.71, 19.99), (11.0, 24.0), (5.0, 22.0)],
    "SW21-c": [(20.0, 5.0), (18.0, 19.0), (13.58, 20.02), (10.0, 26.0), (5.0, 22.0)],
    "SW21-d": [(20.0, 5.0), (18.0, 19.0), (13.32, 20.08), (9.5, 28.0), (5.0, 22.0)],
    "SW21-f": [(20.0, 5.0), (18.0, 19.0), (13.58, 20.02), (9.0, 27.25), (5.0, 22.0)],
    "SW21-g": [(20.0, 5.0), (18.0, 19.0), (13.424, 20.056), (9.0, 28.0), (5.0, 22.0)],
    "SW21-h": [(20.0, 5.0), (18.0, 19.0), (13.424, 20.056), (9.5, 27.0), (5.0, 22.0)],
}
SWITCH_T = 56.0
N_BOUNDARY = 2048


def boxes_of(path: Path = WORLD_TOML) -> tuple[dict[int, list[tuple[str, tuple[float, ...]]]],
                                                float]:
    """Scenario -> [(name, (x_lo, x_hi, y_lo, y_hi))] [m] and the robot radius [m]."""
    raw = tomllib.loads(path.read_text())
    out: dict[int, list[tuple[str, tuple[float, ...]]]] = {}
    for o in raw["world"]["obstacles"]:
        out.setdefault(int(o["scenario"]), []).append((o["name"], tuple(map(float, o["box"]))))
    return out, float(raw["world"]["robot_radius"])


def shape(S: Any) -> np.ndarray:
    """Q_k (6, 6) of T_k: T_0's Q; for k >= 1 the Schur complement of P_k (8, 8) on its
    (z, z) block (the projection of E_k onto z, as the run's admission rule takes it)."""
    if S.k == 0 or S.P is None:
        return np.asarray(0.5 * (S.Q + S.Q.T))
    P = 0.5 * (S.P + S.P.T)
    Q = P[:6, :6] - P[:6, 6:] @ np.linalg.solve(P[6:, 6:], P[6:, :6])
    return np.asarray(0.5 * (Q + Q.T))


def projections(chain: Sequence[Any]) -> tuple[np.ndarray, np.ndarray]:
    """Centres (n + 1, 2) [m] and (x, y) shapes W_k = ((Q_k^{-1})_pp) (n + 1, 2, 2) [m^2]:
    the projection is {p : (p - c)^T W^{-1} (p - c) <= 1}."""
    c = np.array([S.centre[:2] for S in chain])
    W = np.array([np.linalg.inv(shape(S))[:2, :2] for S in chain])
    return c, 0.5 * (W + np.transpose(W, (0, 2, 1)))


def box_distance(p: np.ndarray, box: tuple[float, ...]) -> np.ndarray:
    """Distance [m] of points p (N, 2) from the box (x_lo, x_hi, y_lo, y_hi); 0 inside."""
    dx = np.maximum(np.maximum(box[0] - p[:, 0], p[:, 0] - box[1]), 0.0)
    dy = np.maximum(np.maximum(box[2] - p[:, 1], p[:, 1] - box[3]), 0.0)
    return np.asarray(np.hypot(dx, dy))


def ellipse_box_distance(c: np.ndarray, W: np.ndarray, box: tuple[float, ...]) -> float:
    """Distance [m] between the ellipse {c + L u : |u| <= 1} (W = L L^T) and the box; 0
    when they meet (boundary sampled at N_BOUNDARY points, error < 2e-6 m for axes < 2 m;
    a box corner inside the ellipse or the centre inside the box counts as meeting)."""
    L = np.linalg.cholesky(W)
    t = np.linspace(0.0, 2 * math.pi, N_BOUNDARY, endpoint=False)
    pts = c + (L @ np.vstack([np.cos(t), np.sin(t)])).T
    corners = np.array([[box[0], box[2]], [box[0], box[3]], [box[1], box[2]], [box[1], box[3]]])
    e = np.linalg.solve(L, (corners - c).T)
    if np.any(np.sum(e * e, axis=0) <= 1.0) or box_distance(c[None, :], box)[0] == 0.0:
        return 0.0
    return float(box_distance(pts, box).min())


def clearances(chain: Sequence[Any], boxes: list[tuple[str, tuple[float, ...]]],
               radius: float) -> tuple[np.ndarray, list[str]]:
    """(n + 1,) per set: min over the boxes of (projection-to-box distance - radius) [m], and
    the nearest box's name."""
    c, W = projections(chain)
    out, names = [], []
    for k in range(len(chain)):
        d = [(ellipse_box_distance(c[k], W[k], b), nm) for nm, b in boxes]
        best = min(d)
        out.append(best[0] - radius)
        names.append(best[1])
    return np.array(out), names


def k_max(clear: np.ndarray) -> int:
    """The largest K with clear[0..K] all > 0 (-1 if clear[0] <= 0)."""
    bad = np.flatnonzero(clear <= 0.0)
    return int(bad[0]) - 1 if bad.size else len(clear) - 1


def levels(chain: Sequence[Any], xi: np.ndarray) -> np.ndarray:
    """(N, n + 1) levels e^T Q_k e of v-form states xi (N, 6) in every T_k."""
    C = np.array([S.centre for S in chain])
    Q = np.array([shape(S) for S in chain])
    E = xi[:, None, :] - C[None, :, :]
    return np.asarray(np.einsum("tki,kij,tkj->tk", E, Q, E))


def intervals(t: np.ndarray, ok: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """Maximal runs [t_a, t_b] of samples with ok (sample times t [s], spacing dt)."""
    out: list[tuple[float, float]] = []
    for ti, o in zip(t, ok, strict=True):
        if not o:
            continue
        if out and abs(ti - out[-1][1] - dt) < 1e-9:
            out[-1] = (out[-1][0], float(ti))
        else:
            out.append((float(ti), float(ti)))
    return out


def path_length(chain: Sequence[Any]) -> float:
    """Length [m] of the polyline through the centres."""
    c = np.array([S.centre[:2] for S in chain])
    return float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum())


def design(name: str, waypoints: Sequence[tuple[float, float]], model: Any,
           cache: Path | None) -> tuple[list[Any], float]:
    """(chain, design wall time [s]) by the experiment's seam; with ``cache`` the chain is
    kept as a families artefact ``cache/<name>.mcap`` and reused when its waypoints match
    (the wall time is then the recorded one)."""
    from oatrace.controllers.sos.experiment import FamilySpec, design_family
    from oatrace.sweep.sos_families import (
        FAMILY_OPTIONS,
        Family,
        load_families,
        write_families,
    )
    from oatrace.trace import backoff_problem

    key = repr([tuple(map(float, w)) for w in waypoints])
    if cache is not None:
        path, kpath, wpath = (cache / f"{name}.{x}" for x in ("mcap", "key", "wall"))
        if path.exists() and kpath.exists() and kpath.read_text() == key:
            return list(load_families(path)[1][0].sets), float(wpath.read_text())
    t = time.perf_counter()
    chain = design_family(model, FamilySpec(waypoints=np.asarray(waypoints, np.float64)))
    wall = time.perf_counter() - t
    bad = [w for w in map(backoff_problem, chain) if w]
    if bad:
        print(f"{name}: {len(bad)} sets fail the back-off rule, first: {bad[0]}")
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
        write_families(path, [Family(name, tuple(chain), FAMILY_OPTIONS, wall)], key, model)
        kpath.write_text(key)
        wpath.write_text(repr(wall))
    return list(chain), wall


def hunt(chain: Sequence[Any], model: Any, starts: np.ndarray, times: np.ndarray,
         boxes: list[tuple[str, tuple[float, ...]]], radius: float) -> None:
    """SW21's closed loop on the plant from each start (plant states (N, 6)); prints the
    counts and worst values, and every failure."""
    from oatrace.controllers.sos.guide import guide_loop

    rows = []
    t0 = time.perf_counter()
    for q, ts in zip(starts, times, strict=True):
        rec = guide_loop(chain, model, q)
        assert rec.plant is not None
        lv = levels(chain, rec.xi).min(axis=1)
        p = rec.plant[:, :2]
        clr = min(float(box_distance(p, b).min()) for _, b in boxes) - radius
        speed = float(np.hypot(rec.plant[:, 3], rec.plant[:, 4]).max())
        rows.append((ts, rec.stopped, len(rec.tau), float(lv.max()), clr, speed,
                     int(rec.ks[0]) if len(rec.ks) else -1, rec.plant[-1]))
    ok = [r for r in rows if r[1] == "terminal" and r[3] <= 1.0 + 1e-9]
    print(f"  {len(rows)} closed loops on the plant ({time.perf_counter() - t0:.1f} s): "
          f"{len(ok)} reach SW21's T_0 with every plant state in an SW21 set; worst level "
          f"{max(r[3] for r in rows):.4f}; steps {min(r[2] for r in rows)}..."
          f"{max(r[2] for r in rows)}; min clearance of the positions to O2's boxes minus "
          f"the radius {min(r[4] for r in rows):.3f} m; worst speed "
          f"{max(r[5] for r in rows):.4f} m/s (bound {model.v_max})")
    for r in rows:
        if not (r[1] == "terminal" and r[3] <= 1.0 + 1e-9):
            print(f"  FAIL from t = {r[0]:g} s (first k {r[6]}): '{r[1]}' after {r[2]} steps, "
                  f"worst level {r[3]:.4f}, at ({r[7][0]:.2f}, {r[7][1]:.2f})")


def figure(out: Path, chains: dict[str, list[Any]], guides: dict[str, Sequence[Any]],
           boxes: dict[int, list[tuple[str, tuple[float, ...]]]], run_xy: np.ndarray,
           loop_xy: np.ndarray, radius: float) -> None:
    """Left: guides, every 5th set's (x, y) ellipse, both scenarios' boxes, the reference run
    and SW21's plant loop from the robot's state at 56 s. Right: the divergence near Ob2_1,
    every set of SW21, the box inflated by the robot radius."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch, Rectangle

    fig, axes = plt.subplots(1, 2, figsize=(14, 7.6), width_ratios=[1.0, 1.1],
                             layout="constrained")
    colours = {"T1": "tab:blue", "T2": "tab:green"}
    t = np.linspace(0.0, 2 * math.pi, 100)
    i56 = int(round(SWITCH_T / 0.5))
    for ax, every, zoom in ((axes[0], 5, False), (axes[1], 1, True)):
        for name, chain in chains.items():
            if zoom and name == "T2":
                continue
            col = colours.get(name, "tab:red")
            c, W = projections(chain)
            for k in range(0, len(chain), every):
                L = np.linalg.cholesky(W[k])
                e = c[k] + (L @ np.vstack([np.cos(t), np.sin(t)])).T
                ax.plot(e[:, 0], e[:, 1], color=col, lw=0.4 if zoom else 0.5, alpha=0.5)
            ax.plot(c[:, 0], c[:, 1], color=col, lw=1.2,
                    label=f"{name} centres ({len(chain) - 1} sets)")
            g = np.asarray(guides[name])
            ax.plot(g[:, 0], g[:, 1], "--", color=col, lw=0.8, marker="o", ms=3)
        styles: dict[int, dict[str, Any]] = {1: dict(fc="0.55", ec="k", hatch="//"),
                                              2: dict(fc="none", ec="tab:red", hatch="\\\\")}
        for sc, style in styles.items():
            for name, b in boxes[sc]:
                ax.add_patch(Rectangle((b[0], b[2]), b[1] - b[0], b[3] - b[2], alpha=0.5,
                                       **style))
                ax.text(b[0] + 0.1, b[2] + 0.15 + (0.6 if sc == 2 else 0), name, fontsize=7,
                        clip_on=True)
                if zoom and sc == 2:
                    ax.add_patch(FancyBboxPatch(
                        (b[0], b[2]), b[1] - b[0], b[3] - b[2],
                        boxstyle=f"round,pad={radius}", fc="none", ec="tab:red", ls=":"))
        ax.plot(run_xy[:, 0], run_xy[:, 1], color="k", lw=0.8,
                label="reference run (T1 under O1)")
        ax.plot(loop_xy[:, 0], loop_xy[:, 1], color="tab:purple", lw=1.2, ls="-.",
                label=f"SW21's plant loop from the state at {SWITCH_T:g} s")
        ax.plot(*run_xy[i56], "k*", ms=10, label=f"robot at {SWITCH_T:g} s")
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    axes[0].set_xlim(0, 25)
    axes[0].set_ylim(0, 30)
    axes[0].set_title("guides 1 (T1), 2 (T2) and the switching family SW21: every 5th set's "
                      "(x, y) projection;\ngrey O1, red-hatched O2 boxes", fontsize=9)
    axes[0].legend(loc="lower left", fontsize=7)
    axes[1].set_xlim(10.5, 17.0)
    axes[1].set_ylim(17.5, 24.5)
    axes[1].set_title("SW21 leaves guide 1 before Ob2_1: every set; dotted: Ob2_1 inflated by "
                      f"the robot radius {radius:g} m", fontsize=9)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)


def main() -> None:
    from oatrace.models import DynamicUnicycle, recast_to_vform
    from oatrace.record import load
    from oatrace.sim._sos import recorded_family

    ap = argparse.ArgumentParser()
    ap.add_argument("--cache", type=Path, default=None)
    ap.add_argument("--only", nargs="*", default=None, help="SW21 candidates to run")
    ap.add_argument("--every", type=int, default=1, help="closed loops from every n-th "
                    "admissible sample")
    ap.add_argument("--png", type=Path, default=ROOT / "benchmarks" / "results"
                    / "sos-switching-guide.png")
    args = ap.parse_args()
    model = DynamicUnicycle()
    boxes, radius = boxes_of()
    rec = load(str(RECORDING))
    T1 = recorded_family(rec.sets["sos_chain"])
    st = rec.states()
    cols = ["x", "y", "theta", "xdot", "ydot", "thetadot", "sin_theta", "cos_theta"]
    Z = st[cols].to_numpy()[:-1]  # the 240 step samples (the last state is the end)
    times = st["t"].to_numpy()[:-1]
    XI = recast_to_vform(Z)
    print(f"reference run {RECORDING.name}: {len(times)} step samples, T1 = its chain "
          f"({len(T1) - 1} sets); boxes from {WORLD_TOML.name}, robot radius {radius} m")
    for S in T1[1:]:
        assert np.allclose(shape(S), S.Q, rtol=0, atol=1e-6 * np.abs(S.Q).max())
    T2, t2_wall = design("T2", GUIDE2, model, args.cache)
    chains: dict[str, list[Any]] = {"T1": T1, "T2": T2}
    walls = {"T1": float("nan"), "T2": t2_wall}
    guides: dict[str, Sequence[Any]] = {"T1": GUIDE1, "T2": GUIDE2}
    names = list(CANDIDATES) if args.only is None else args.only
    for nm in names:
        chains[nm], walls[nm] = design(nm, CANDIDATES[nm], model, args.cache)
        guides[nm] = CANDIDATES[nm]
    clear: dict[tuple[str, int], np.ndarray] = {}
    print("\n1. chains (clearance = distance of the (x, y) projection to the box - radius)")
    for nm, ch in chains.items():
        n, m = len(ch) - 1, path_length(ch)
        wall = "recorded" if math.isnan(walls[nm]) else f"{walls[nm]:.1f} s " \
            f"({walls[nm] / n:.2f} s/set)"
        v = np.array([S.centre[4] for S in ch])
        print(f"{nm}: waypoints {guides[nm]}; {n} sets, {m:.2f} m, {n / m:.2f} sets/m, "
              f"design {wall}; centre speeds: largest step between neighbours "
              f"{np.abs(np.diff(v)).max():.3f} m/s, least off the end ramps "
              f"{v[5:-5].min():.3f} m/s (set {5 + int(v[5:-5].argmin())})")
        for sc in (1, 2):
            cl, near = clearances(ch, boxes[sc], radius)
            clear[(nm, sc)] = cl
            k = int(cl.argmin())
            per_box = []
            for bn, b in boxes[sc]:
                cb, _ = clearances(ch, [(bn, b)], radius)
                per_box.append(f"{bn} {cb.min():.3f} m (set {int(cb.argmin())})")
            print(f"  O{sc}: worst {cl[k]:.3f} m (set {k}, {near[k]}); per box: "
                  + ", ".join(per_box) + f"; sets clear {int((cl > 0).sum())} of {n + 1}; "
                  f"K(O{sc}) = {k_max(cl)}")
    print("\n2. K_T1(O2) = {}, K_T2(O1) = {}, K_T2(O2) = {}".format(
        k_max(clear[("T1", 2)]), k_max(clear[("T2", 1)]), k_max(clear[("T2", 2)])))
    print(f"\n3. switching zone O1 -> O2 over the reference run ({len(times)} samples)")
    lev = {nm: levels(ch, XI) for nm, ch in chains.items()}
    k2 = {nm: k_max(clear[(nm, 2)]) for nm in chains}
    by: dict[str, np.ndarray] = {}
    for nm in chains:
        adm = lev[nm][:, :k2[nm] + 1] <= 1.0 if k2[nm] >= 0 else np.zeros((len(times), 1), bool)
        by[nm] = np.asarray(adm.any(axis=1))
    dt = float(times[1] - times[0])
    i56 = int(round(SWITCH_T / dt))
    for nm in names:
        ok = by[nm] | by["T1"] | by["T2"]
        ivs = intervals(times, ok, dt)
        alone = intervals(times, by[nm], dt)
        inside = [iv for iv in ivs if iv[0] <= SWITCH_T <= iv[1]]
        where = (f"56 s inside [{inside[0][0]:g}, {inside[0][1]:g}] s, "
                 f"{inside[0][1] - SWITCH_T:g} s before its end" if inside
                 else "56 s in NO admissible interval")
        lv56 = lev[nm][i56, :k2[nm] + 1]
        print(f"{nm}: admissible at {int(ok.sum())} of {len(times)} samples, intervals "
              f"{[(a, b) for a, b in ivs]}; by {nm} alone {alone}; by T1 (k <= "
              f"{k2['T1']}) {intervals(times, by['T1'], dt)}; by T2 "
              f"{intervals(times, by['T2'], dt)}; {where}; at 56 s the least level in "
              f"{nm} is {lv56.min():.3f} (set {int(lv56.argmin())}), the robot in T1's set "
              f"{int(np.argmax(lev['T1'][i56] <= 1))}; least level in {nm} at "
              + ", ".join(f"{times[i]:g} s {lev[nm][i, :k2[nm] + 1].min():.3f}"
                          for i in range(i56 - 4, i56 + 9, 2)))
        which = "each" if args.every == 1 else f"every {args.every}-th"
        print(f"\n4. counter-example hunt, {nm}: from {which} of {nm}'s own admissible "
              "samples")
        idx = np.flatnonzero(by[nm])[::args.every]
        hunt(chains[nm], model, Z[idx, :6], times[idx], boxes[2], radius)
    if names:
        from oatrace.controllers.sos.guide import guide_loop

        loop = guide_loop(chains[names[0]], model, Z[i56, :6])
        assert loop.plant is not None
        figure(args.png, {k: chains[k] for k in ("T1", "T2", names[0])}, guides, boxes,
               Z[:, :2], loop.plant[:, :2], radius)
        print(f"\n5. wrote {args.png}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
