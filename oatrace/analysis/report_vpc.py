"""Figures of a visual-predictive-control recording (seed 001, Fig. 5), from the data only.

- ``fig_vpc_map.png``: the robot path, the predicted path at a few iterations (dashed,
  one legend entry each), the obstacle (plain circle) and its safety circle (dotted), the
  landmark (red points), the goal camera pose (red triangle) — Fig. 5a/c/e;
- ``fig_vpc_features.png``: feature trajectories in the image plane, initial (green),
  final (red) and desired (blue) features — Fig. 5b/d/f;
- ``fig_vpc_signals.png``: feature error, terminal margin (only when the recording says a
  terminal constraint was imposed), clearance margin, N_m, solve time;
- ``fig_vpc_inputs.png``: inputs against the tight bounds.

Each is built by a function returning a `matplotlib.figure.Figure`; `vpc_figures` returns
them by file name (`oatrace.analysis.report.write_report` saves them).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from oatrace.analysis import _figstyle as fs
from oatrace.trace import VpcParams
from oatrace.trace import palette as pal

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording
    from oatrace.trace import ModelInfo

_PRED_COLORS = ("tab:blue", "tab:purple", "tab:brown", "tab:cyan", "tab:pink", "tab:olive")


def _sampled(states: np.ndarray, inputs: np.ndarray, T: float, n: int = 12) -> np.ndarray:
    """The robot-centre path through the predicted states, each piece sampled as its arc."""
    pts = [states[0, :2]]
    for z, u in zip(states[:-1], inputs, strict=False):
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            eta = 0.5 * u[1] * T * s
            L = u[0] * T * s * (np.sinc(eta / np.pi))
            pts.append(z[:2] + L * np.array([np.cos(z[2] + eta), np.sin(z[2] + eta)]))
    return np.vstack(pts)


def _params(model: ModelInfo) -> VpcParams:
    """The recorded VPC parameters (a VPC report of another family's run is an error)."""
    if not isinstance(model.params, VpcParams):
        raise ValueError(f"robot {model.robot}: no VPC parameters recorded")
    return model.params


def map_figure(rec: Recording, name: str) -> Figure:
    """Fig. 5a/c/e: path, predicted paths, obstacle and safety circle, landmark, goal."""
    robot, model = fs.first_robot(rec)
    st = rec.states(robot)
    x = _params(model)
    world = rec.world
    t_circ = np.linspace(0, 2 * np.pi, 200)
    discs = list(world.discs) if world is not None else []
    lm = np.asarray(x.landmark).reshape(-1, 3)
    g = np.asarray(x.goal_camera).ravel()
    preds = rec.prediction_messages.get(robot, ())
    pick = sorted({0, min(20, len(preds) - 1), min(29, len(preds) - 1), len(preds) - 1}) \
        if preds else []
    paths = {i: _sampled(np.asarray(preds[i].states), np.asarray(preds[i].inputs), model.dt)
             for i in pick}
    circles = [np.c_[d.center[0] + r * np.cos(t_circ), d.center[1] + r * np.sin(t_circ)]
               for d in discs for r in (d.radius, d.safety_radius)]
    lo, hi = fs.extent([st[["x", "y"]].to_numpy(), lm[:, :2], g[None, :2], *circles,
                        *paths.values()])
    fig, ax = fs.new_figure(figsize=fs.map_figsize(lo, hi, width=6.0, legend=2.6))
    fs.fit_map(ax, lo, hi, margin=0.05)
    for j, d in enumerate(discs):
        c = np.asarray(d.center)
        ax.plot(c[0] + d.radius * np.cos(t_circ), c[1] + d.radius * np.sin(t_circ), "-",
                color=pal.DISC_COLOR, lw=1.5,
                label=f"obstacle (r = {d.radius:g} m)" if j == 0 else "_nolegend_")
        ax.plot(c[0] + d.safety_radius * np.cos(t_circ),
                c[1] + d.safety_radius * np.sin(t_circ), ":", color=pal.DISC_COLOR, lw=1.2,
                label=(rf"safety circle ($\delta_c$ = {d.safety_radius:g} m)" if j == 0
                       else "_nolegend_"))
    ax.plot(lm[:, 0], lm[:, 1], ".", color=pal.LANDMARK_COLOR, ms=8, label="landmark points")
    ax.plot(g[0], g[1], marker=(3, 0, np.degrees(g[2]) - 90), color="r", ms=12, ls="",
            label="goal camera pose")
    ax.plot(st["x"], st["y"], color="tab:orange", lw=1.8, label="robot path")
    for j, (i, P) in enumerate(paths.items()):
        col = _PRED_COLORS[j % len(_PRED_COLORS)]
        length = float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1)))
        ax.plot(P[:, 0], P[:, 1], "--", color=col, lw=1.0, alpha=0.9,
                label=f"predicted path, it {i} (t = {preds[i].t_ns / 1e9:g} s, "
                      + (f"{length:.2g} m long)" if length >= 1e-3 else "< 1 mm long)"))
        ax.plot(P[0, 0], P[0, 1], "o", color=col, ms=3.5, label="_nolegend_")
    ax.plot(st["x"].iloc[0], st["y"].iloc[0], "s", color="k", ms=5, label="robot (start)")
    ax.plot(st["x"].iloc[-1], st["y"].iloc[-1], "o", color="navy", ms=7, label="robot (end)")
    ax.set_xlabel(fs.quantity("x"))
    ax.set_ylabel(fs.quantity("y"))
    ax.set_title(f"{name}: path, predicted paths, obstacle and safety circle", fontsize=10)
    fs.legend_outside(ax)
    return fig


def features_figure(rec: Recording, name: str) -> Figure:
    """Fig. 5b/d/f: the image-plane feature trajectories (normalised coordinates)."""
    robot, model = fs.first_robot(rec)
    feat = rec.features(robot)
    nv = len(np.asarray(_params(model).landmark).reshape(-1, 3))
    fig, ax = fs.new_figure(figsize=(6.4, 4.8))
    for j in range(nv):
        X, Y = feat[f"X{j + 1}"].to_numpy(), feat[f"Y{j + 1}"].to_numpy()
        ax.plot(Y, X, "-", color="tab:gray", lw=0.8,
                label="feature trajectory" if j == 0 else "_nolegend_")
        ax.plot(Y[0], X[0], "o", color=pal.FEATURE_COLORS["initial"],
                label="initial" if j == 0 else "_nolegend_")
        ax.plot(Y[-1], X[-1], "o", color=pal.FEATURE_COLORS["current"],
                label="final" if j == 0 else "_nolegend_")
        ax.plot(feat[f"Y{j + 1}_des"].iloc[0], feat[f"X{j + 1}_des"].iloc[0], "o", mfc="none",
                color=pal.FEATURE_COLORS["desired"], ms=9,
                label="desired S*" if j == 0 else "_nolegend_")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("Y (image, right) [-]")
    ax.set_ylabel("X (image, up) [-]")
    ax.set_title(f"{name}: visual features (normalised image coordinates)", fontsize=10)
    fs.legend_outside(ax)
    return fig


def signals_figure(rec: Recording, name: str) -> Figure:
    """Feature error, terminal and clearance margins against 0, N_m, solve time."""
    robot, model = fs.first_robot(rec)
    steps = rec.steps(robot)
    terminal = _params(model).controller.terminal
    rows = [
        ("feature_error", "feature error", r"$\|S - S^*\|$ [-]"),
        ("terminal_margin", "terminal-constraint margin (8)",
         r"$\delta_{tc} - \|S_{k+N_p} - S^*\|$ [-]"),
        ("clearance_margin", "obstacle clearance margin", r"clearance $- \delta_c$ [m]"),
        ("N_m", "merged moves", r"$N_m$ [-]"),
        ("solve_time_s", "solver time", "solve time [s]"),
    ]
    rows = [r for r in rows if r[0] in steps.columns
            and not (r[0] == "terminal_margin" and terminal is False)]
    fig, axes = fs.new_figure(len(rows), 1, figsize=(7.6, 1.75 * len(rows) + 0.7), sharex=True)
    for a, (c, title, lbl) in zip(np.atleast_1d(axes), rows, strict=True):
        y = steps[c].to_numpy(dtype=float)
        if c == "N_m":
            a.step(steps["t"], y, where="post", lw=1)
            fs.integer_axis(a, y)
        else:
            a.plot(steps["t"], y, lw=1, label=title if c.endswith("margin") else "_nolegend_")
        if c.endswith("margin"):
            a.axhline(0, color="r", lw=0.7, label="limit (margin ≥ 0)")
            a.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3), useMathText=True)
            fs.legend_outside(a)
        a.set_title(title, fontsize=8, loc="left")
        a.set_ylabel(lbl, fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel(fs.TIME)
    sub = "" if terminal is not False else \
        "\n(no terminal constraint in this configuration: its margin is not drawn)"
    fig.suptitle(f"{name}: error, margins, merged moves, solver time{sub}", fontsize=10)
    return fig


def inputs_figure(rec: Recording, name: str) -> Figure:
    """Applied inputs against the per-step tight bounds."""
    return fs.inputs_figure(rec, f"{name}: applied inputs against the tight bounds",
                            bound_label="tight bounds", lw=0.7)


def vpc_figures(rec: Recording, name: str | None = None) -> dict[str, Figure]:
    """The four VPC figures by PNG file name."""
    name = name or rec.meta.get("experiment", Path(str(rec.path or "")).stem)
    return {
        "fig_vpc_map.png": map_figure(rec, name),
        "fig_vpc_features.png": features_figure(rec, name),
        "fig_vpc_signals.png": signals_figure(rec, name),
        "fig_vpc_inputs.png": inputs_figure(rec, name),
    }


__all__ = ["features_figure", "inputs_figure", "map_figure", "signals_figure", "vpc_figures"]
