"""Figures of a closed-loop SOS run (family ``sos``, experiment ``franze2015``), from the
recording alone. A multi-family recording (metadata ``sos.families``: the switching run
O1 -> O2 -> O1) gets seed 000 Figs. 2-6 from `oatrace.analysis.report_sos_switching`
(scenario signal, every family's sets, k(t) with the grey zone) with the speed and torques
below; a legacy single-chain recording (``sos.family``) gets Figs. 3-6 for scenario O1:

- ``fig_sos_path.png``: environment, boxes, the (x, y) projections of the recorded T_k
  (those the run claimed in blue, the others grey) and the path;
- ``fig_sos_speed.png``: speed sqrt(x'^2 + y'^2) against v_max (Fig. 4);
- ``fig_sos_inputs.png``: the torques against +-tau_max (Fig. 5);
- ``fig_sos_membership.png``: k(t) (Fig. 6, the set-membership signal) and, below, the level
  of the state in T_k(t) with the level of the plant's successor in T_k(t)-1.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from oatrace.analysis import _figstyle as fs
from oatrace.analysis import report_sos_switching as sw
from oatrace.analysis.certificates.sos_loop import recorded_sets, sos_step_admissible
from oatrace.sets.geometry import ellipse_2d
from oatrace.trace import palette as pal

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording


def path_figure(rec: Recording, name: str) -> Figure:
    """Path, boxes and the (x, y) projections of the sets T_k."""
    from oatrace.analysis.report import _draw_world

    robot, _model = fs.first_robot(rec)
    st, steps = rec.states(robot), rec.steps(robot)
    used = set(int(k) for k in steps["k"]) if len(steps) else set()
    used_b: list[np.ndarray] = []
    other_b: list[np.ndarray] = []
    for k, (c, Q) in sorted(recorded_sets(rec).items()):
        b = ellipse_2d(c, np.linalg.inv(Q), (0, 1), n=72)
        if b is not None:
            (used_b if k in used else other_b).append(b)
    p = st[["x", "y"]].to_numpy()
    pts = [p, *used_b, *other_b]
    if rec.world is not None:
        pts.append(np.array([rec.world.lower[:2], rec.world.upper[:2]], dtype=float))
    lo, hi = fs.extent(pts)
    fig, ax = fs.new_figure(figsize=fs.map_figsize(lo, hi, width=5.4))
    fs.fit_map(ax, lo, hi, margin=0.03)
    if rec.world is not None:
        _draw_world(ax, rec.world)
    if other_b:
        ax.add_collection(LineCollection(other_b, colors=pal.UNUSED_SET_COLOR, lw=0.4,
                                         alpha=0.45, label=f"sets not claimed ({len(other_b)})"))
    if used_b:
        ax.add_collection(LineCollection(used_b, colors=pal.SET_COLOR, lw=0.6, alpha=0.75,
                                         label=f"sets claimed ({len(used_b)})"))
    ax.plot(p[:, 0], p[:, 1], "k.-", ms=2, lw=1, label="trajectory (plant)", zorder=4)
    ax.set_xlabel(fs.quantity("x"))
    ax.set_ylabel(fs.quantity("y"))
    ax.set_title(f"{name}: path and the (x, y) projections of T_k", fontsize=10)
    fs.legend_outside(ax)
    return fig


def speed_figure(rec: Recording, name: str) -> Figure:
    """Seed 000 Fig. 4: speed against the bound v_max recorded with the sets (66)."""
    robot, _ = fs.first_robot(rec)
    st = rec.states(robot)
    sets = [s for f in sw.family_names(rec) for s in rec.sets.get(f, ())]
    vmax = next((float(np.ravel(c.data["v_max"])[0]) for s in sets
                 for c in getattr(s, "certificates", ())
                 if np.size(c.data.get("v_max", ())) == 1), None)
    fig, ax = fs.new_figure(figsize=(7.6, 2.9))
    ax.plot(st["t"], np.hypot(st["xdot"], st["ydot"]), "k", lw=1.2,
            label=r"speed $\sqrt{\dot x^2 + \dot y^2}$")
    if vmax is not None:
        ax.axhline(vmax, color="r", ls="--", lw=0.8, label=f"bound {vmax:g} m/s")
    ax.set_xlabel(fs.TIME)
    ax.set_ylabel("speed [m/s]")
    ax.set_title(f"{name}: speed against the bound (66)", fontsize=10)
    fs.legend_outside(ax)
    return fig


def membership_figure(rec: Recording, name: str) -> Figure:
    """k(t), and the levels of the state in T_k(t) and of the plant successor in T_k(t)-1."""
    robot, _ = fs.first_robot(rec)
    steps = rec.steps(robot)
    fig, (a1, a2) = fs.new_figure(2, 1, figsize=(7.6, 4.8), sharex=True)
    a1.step(steps["t"], steps["k"], "b", where="post", lw=1, label="k(t)")
    a1.set_ylabel("set index k(t) [-]")
    a1.set_title(f"{name}: set-membership index k(t) = min {{k : ξ(t) ∈ T_k}}", fontsize=10)
    fs.legend_outside(a1)
    a2.plot(steps["t"], steps["level"], "b.", ms=3, label="level of ξ(t) in T_k(t)")
    ev = sos_step_admissible(rec).evidence
    if ev is not None and len(ev):
        a2.plot(ev["t"], ev["plant_successor_level"], "m.", ms=3,
                label="level of the plant successor in T_k(t)-1")
        a2.plot(ev["t"], ev["design_successor_level"], "k+", ms=3,
                label="level of the design-model successor F(ξ, τ)")
    a2.axhline(1.0, color="r", ls="--", lw=0.8, label="level 1 (set boundary)")
    a2.set_ylabel("level [-]")
    a2.set_xlabel(fs.TIME)
    fs.legend_outside(a2)
    return fig


def sos_figures(rec: Recording, name: str | None = None) -> dict[str, Figure]:
    """The sos figures by PNG file name (seed 000 Figs. 2-6 for a multi-family recording,
    Figs. 3-6 for a legacy single chain)."""
    name = name or rec.meta.get("experiment", Path(str(rec.path or "")).stem)
    inputs = fs.inputs_figure(rec, f"{name}: torques against ±τ_max")
    if sw.is_multi_family(rec):
        return {
            "fig_sos_scenario.png": sw.scenario_figure(rec, name),
            "fig_sos_path.png": sw.path_figure(rec, name),
            "fig_sos_speed.png": speed_figure(rec, name),
            "fig_sos_inputs.png": inputs,
            "fig_sos_membership.png": sw.membership_figure(rec, name),
        }
    return {
        "fig_sos_path.png": path_figure(rec, name),
        "fig_sos_speed.png": speed_figure(rec, name),
        "fig_sos_inputs.png": inputs,
        "fig_sos_membership.png": membership_figure(rec, name),
    }


def sos_markdown(rec: Recording) -> list[str]:
    """The lines `oatrace report` adds to report.md for an SOS run: the family-length table
    against the paper's, with sets per metre (`report_sos_switching.family_table_markdown`)."""
    return sw.family_table_markdown(rec)
