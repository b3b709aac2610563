"""Figures of the mobile modular manipulator (seed 003), from the recording alone.

- ``fig_li2005_path.png``: desired and controlled end-effector locus in 3-D with the ball
  obstacles, and the platform's path on the floor (Fig. 3);
- ``fig_li2005_errors.png``: tracking position and velocity errors e_x, e_y, e_z (Fig. 4),
  and the closest clearance of the robot's bodies to each ball;
- ``fig_li2005_inputs.png``: the torques against the actuator limits.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from oatrace.analysis import _figstyle as fs
from oatrace.analysis.certificates.li2005 import N_XI, clearances
from oatrace.trace._params import Li2005Params

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording


def _params(rec: Recording) -> tuple[str, Li2005Params]:
    robot, model = fs.first_robot(rec)
    if not isinstance(model.params, Li2005Params):
        raise ValueError("no li2005 parameters recorded")
    return robot, model.params


def path_figure(rec: Recording, name: str) -> Figure:
    """Desired vs controlled end-effector locus (3-D), balls, platform path."""
    robot, p = _params(rec)
    st, s = rec.steps(robot), rec.states(robot)
    fig = Figure(figsize=(10.0, 4.6), dpi=fs.DPI, layout="constrained")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    xd = st[[f"x_d[{k}]" for k in range(3)]].to_numpy(float)
    x = st[[f"x[{k}]" for k in range(3)]].to_numpy(float)
    ax.plot(*xd.T, "k--", lw=1, label="desired")
    ax.plot(*x.T, "b", lw=1, label="controlled")
    u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
    for b in p.obstacles:
        c = np.asarray(b.center, float)
        ax.plot_wireframe(c[0] + b.radius * np.cos(u) * np.sin(v),
                          c[1] + b.radius * np.sin(u) * np.sin(v),
                          c[2] + b.radius * np.cos(v), color="r", lw=0.3, label=f"ball {b.name}")
    ax.set_xlabel("$p_x$ [m]")
    ax.set_ylabel("$p_y$ [m]")
    ax.set_zlabel("$p_z$ [m]")
    ax.set_title("end-effector locus", fontsize=8, loc="left")
    ax.legend(fontsize=fs.FONT_LEGEND, loc="upper left")
    a2 = fig.add_subplot(1, 2, 2)
    a2.plot(s["x_m"], s["y_m"], "g", lw=1, label="platform $O_m$")
    a2.plot(xd[:, 0], xd[:, 1], "k--", lw=0.8, label="desired end effector (plan view)")
    a2.plot(x[:, 0], x[:, 1], "b", lw=0.8, label="controlled end effector (plan view)")
    from matplotlib.patches import Circle

    for b in p.obstacles:
        c = np.asarray(b.center, float)
        a2.add_patch(Circle((c[0], c[1]), b.radius, color="r", alpha=0.3,
                            label=f"ball {b.name} (z = {c[2]:.2g} m)"))
    a2.set_aspect("equal")
    a2.set_xlabel(fs.quantity("x"))
    a2.set_ylabel(fs.quantity("y"))
    a2.set_title("plan view", fontsize=8, loc="left")
    fs.legend_outside(a2)
    fig.suptitle(f"{name}: desired and controlled locus", fontsize=10)
    return fig


def errors_figure(rec: Recording, name: str) -> Figure:
    """Tracking position and velocity errors (Fig. 4) and the clearance to each ball."""
    robot, p = _params(rec)
    st, s = rec.steps(robot), rec.states(robot)
    model = rec.models[robot]
    t = st["t"].to_numpy(float)
    fig, axes = fs.new_figure(3, 1, figsize=(7.6, 7.0), sharex=True)
    for k, lab in enumerate("xyz"):
        axes[0].plot(t, st[f"x[{k}]"] - st[f"x_d[{k}]"], lw=0.9, label=f"$e_{lab}$")
        axes[1].plot(t, st[f"x_dot[{k}]"] - st[f"x_d_dot[{k}]"], lw=0.9,
                     label=rf"$\dot e_{lab}$")
    axes[0].set_ylabel("position error [m]")
    axes[1].set_ylabel("velocity error [m/s]")
    Z = s[list(model.state_names)].to_numpy(float)[:, : N_XI + len(p.geometry.dh)]
    C, labels = clearances(p, Z)
    for b in p.obstacles:
        cols = [i for i, lb in enumerate(labels) if lb.endswith(f"|{b.name}")]
        if cols:
            axes[2].plot(s["t"], C[:, cols].min(axis=1), lw=0.9, label=f"closest body to {b.name}")
    axes[2].axhline(0, color="r", lw=0.7, label="contact")
    axes[2].axhline(p.controller.d_c, color="gray", ls=":", lw=0.7, label="cut-off $d_c$")
    axes[2].set_ylabel("clearance [m]")
    axes[2].set_xlabel(fs.TIME)
    for a in axes:
        fs.legend_outside(a)
    fig.suptitle(f"{name}: tracking errors and clearance", fontsize=10)
    return fig


def li2005_figures(rec: Recording, name: str | None = None) -> dict[str, Figure]:
    """The li2005 figures by PNG file name."""
    name = name or rec.meta.get("experiment", Path(str(rec.path or "")).stem)
    return {
        "fig_li2005_path.png": path_figure(rec, name),
        "fig_li2005_errors.png": errors_figure(rec, name),
        "fig_li2005_inputs.png": fs.inputs_figure(rec, f"{name}: torques against the limits",
                                                  bound_label="actuator limits", lw=0.6),
    }
