"""Figures of a defoort recording (seed 002, Fig. 3 and Fig. 4), from the data only.

- ``fig_defoort_paths.png``: every robot's path, start (circle) and target (cross), the
  disc obstacles with the robot radius added (dotted) — Fig. 3;
- ``fig_defoort_distances.png``: the distance of every communication edge and the smallest
  distance between any two robots against d_com and d_safe — Fig. 4;
- ``fig_defoort_tracking.png``: the tracking error ||(e1, e2)|| of every robot against rho,
  and the time per update (wall clock, the largest local solve and the update's total).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from oatrace.analysis import _figstyle as fs
from oatrace.trace._params import DefoortParams

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording


def _params(rec: Recording) -> DefoortParams:
    for m in rec.models.values():
        if isinstance(m.params, DefoortParams):
            return m.params
    raise ValueError("no DefoortParams in the recording")


def _xy(rec: Recording, r: str) -> np.ndarray:
    return np.asarray(rec.states(r)[["x", "y"]].to_numpy(float), dtype=np.float64)


def paths_figure(rec: Recording, name: str) -> Figure:
    p = _params(rec)
    fig, ax = fs.new_figure(figsize=(6.4, 4.0))
    radius = next(iter(rec.models.values())).radius or 0.0
    for d in (rec.world.discs if rec.world is not None else ()):
        t = np.linspace(0, 2 * np.pi, 80)
        ax.fill(d.center[0] + d.radius * np.cos(t), d.center[1] + d.radius * np.sin(t),
                color="0.6")
        ax.plot(d.center[0] + (d.radius + radius) * np.cos(t),
                d.center[1] + (d.radius + radius) * np.sin(t), ":", color="0.4", lw=0.8)
    goals = np.asarray(p.goals, float).reshape(-1, 2)
    for n, r in enumerate(p.robots):
        P = _xy(rec, r)
        line, = ax.plot(P[:, 0], P[:, 1], lw=1.2, label=r)
        ax.plot(*P[0], "o", color=line.get_color(), ms=4)
        ax.plot(*goals[n], "x", color=line.get_color(), ms=6)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{name}: paths ({p.scheme})")
    fs.legend_outside(ax)
    return fig


def distances_figure(rec: Recording, name: str) -> Figure:
    p = _params(rec)
    ids = list(p.robots)
    fig, ax = fs.new_figure(figsize=(6.4, 3.4))
    t = rec.states(ids[0])["t"].to_numpy(float)
    P = {r: _xy(rec, r) for r in ids}
    n = min(len(v) for v in P.values())
    for a, b in np.asarray(p.edges, dtype=np.int64).reshape(-1, 2):
        ra, rb = ids[int(a)], ids[int(b)]
        ax.plot(t[:n], np.hypot(*(P[ra][:n] - P[rb][:n]).T), lw=1.0, label=f"d({ra},{rb})")
    closest = np.min([np.hypot(*(P[a][:n] - P[b][:n]).T) for i, a in enumerate(ids)
                      for b in ids[i + 1:]], axis=0)
    ax.plot(t[:n], closest, "k", lw=1.4, label="closest pair")
    ax.axhline(p.d_com, color="tab:red", ls="--", lw=1.0, label="d_com")
    ax.axhline(p.d_safe, color="tab:purple", ls="--", lw=1.0, label="d_safe")
    ax.set_xlabel(fs.TIME)
    ax.set_ylabel("distance [m]")
    ax.set_title(f"{name}: inter-robot distances")
    fs.legend_outside(ax)
    return fig


def tracking_figure(rec: Recording, name: str) -> Figure:
    p = _params(rec)
    fig, (ax, bx) = fs.new_figure(2, 1, figsize=(6.4, 5.0), sharex=True)
    walls, local = None, []
    for r in p.robots:
        s = rec.steps(r)
        ax.plot(s["t"], np.hypot(s["e[0]"], s["e[1]"]), lw=0.9, label=r)
        u = s[s["update"].notna()]
        local.append(u["solve_time_s"].to_numpy(float))
        walls = u
    ax.axhline(p.rho, color="tab:red", ls="--", lw=1.0, label="rho")
    ax.set_ylabel("||(e1, e2)|| [m]")
    ax.set_title(f"{name}: tracking error and time per update")
    fs.legend_outside(ax)
    if walls is not None and len(walls):
        tu = walls["t"].to_numpy(float)
        bx.plot(tu, walls["update_wall_s"], lw=1.0, label="update (all problems)")
        m = min(len(x) for x in local)
        bx.plot(tu[:m], np.max([x[:m] for x in local], axis=0), lw=1.0,
                label="largest single solve")
        bx.axhline(p.update_s, color="tab:red", ls="--", lw=1.0, label="T_u")
    bx.set_xlabel(fs.TIME)
    bx.set_ylabel("wall time [s]")
    fs.legend_outside(bx)
    return fig


def defoort_figures(rec: Recording, name: str | None = None) -> dict[str, Figure]:
    """The three defoort figures by PNG file name."""
    name = name or rec.meta.get("experiment", Path(str(rec.path or "")).stem)
    return {
        "fig_defoort_paths.png": paths_figure(rec, name),
        "fig_defoort_distances.png": distances_figure(rec, name),
        "fig_defoort_tracking.png": tracking_figure(rec, name),
    }


__all__ = ["defoort_figures", "distances_figure", "paths_figure", "tracking_figure"]
