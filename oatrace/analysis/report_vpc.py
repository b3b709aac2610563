"""Figures of a visual-predictive-control recording (seed 001, Fig. 5), from the data only.

- ``fig_vpc_map.png``: the robot path (plain), the predicted path at a few iterations
  (dashed), the obstacle (plain circle) and its safety circle (dotted), the landmark (red
  points), the goal camera pose (red triangle) — Fig. 5a/c/e;
- ``fig_vpc_features.png``: feature trajectories in the image plane, initial (green),
  final (red) and desired (blue) features — Fig. 5b/d/f;
- ``fig_vpc_signals.png``: feature error, terminal and clearance margins, N_m, solve time;
- ``fig_vpc_inputs.png``: inputs against the tight bounds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _sampled(states: np.ndarray, inputs: np.ndarray, T: float, n: int = 12) -> np.ndarray:
    """The robot-centre path through the predicted states, each piece sampled as its arc."""
    pts = [states[0, :2]]
    for z, u in zip(states[:-1], inputs, strict=False):
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            eta = 0.5 * u[1] * T * s
            L = u[0] * T * s * (np.sinc(eta / np.pi))
            pts.append(z[:2] + L * np.array([np.cos(z[2] + eta), np.sin(z[2] + eta)]))
    return np.vstack(pts)


def vpc_figures(rec, out: Path, path: str) -> list[str]:  # noqa: ANN001
    import matplotlib.pyplot as plt

    ((robot, model),) = list(rec.models.items())[:1]
    st, inp, steps = rec.states(robot), rec.inputs(robot), rec.steps(robot)
    x = model.extra
    name = rec.meta.get("experiment", Path(path).stem)
    t_circ = np.linspace(0, 2 * np.pi, 200)

    fig, ax = plt.subplots(figsize=(8, 4.8))
    world = rec.world
    for d in world.discs if world is not None else ():
        c = np.asarray(d.center)
        ax.plot(c[0] + d.radius * np.cos(t_circ), c[1] + d.radius * np.sin(t_circ), "g-", lw=1.5)
        ax.plot(c[0] + d.safety_radius * np.cos(t_circ), c[1] + d.safety_radius * np.sin(t_circ),
                "g:", lw=1.2)
    lm = np.asarray(x["landmark"]).reshape(-1, 3)
    ax.plot(lm[:, 0], lm[:, 1], "r.", ms=8, label="landmark")
    g = np.asarray(x["goal.camera"]).ravel()
    ax.plot(g[0], g[1], marker=(3, 0, np.degrees(g[2]) - 90), color="r", ms=12, ls="",
            label="goal camera")
    ax.plot(st["x"], st["y"], color="tab:orange", lw=1.8, label="robot path")
    preds = rec.predictions.get(robot, ())
    if preds:
        pick = sorted({0, min(20, len(preds) - 1), min(29, len(preds) - 1), len(preds) - 1})
        for i in pick:
            P = _sampled(np.asarray(preds[i].states), np.asarray(preds[i].inputs), model.dt)
            ax.plot(P[:, 0], P[:, 1], "--", color="tab:orange", lw=0.9, alpha=0.8)
            ax.text(P[-1, 0], P[-1, 1], f"it {i}", fontsize=7)
    ax.plot(st["x"].iloc[-1], st["y"].iloc[-1], "o", color="navy", ms=7, label="robot (end)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{name}: path, predicted paths (dashed), obstacle and safety circle")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "fig_vpc_map.png", dpi=130)
    plt.close(fig)

    feat = rec.features(robot)
    nv = len(lm)
    fig, ax = plt.subplots(figsize=(5.2, 5))
    for j in range(nv):
        X, Y = feat[f"X{j + 1}"].to_numpy(), feat[f"Y{j + 1}"].to_numpy()
        ax.plot(Y, X, "-", color="tab:gray", lw=0.8)
        ax.plot(Y[0], X[0], "o", color="tab:green", label="initial" if j == 0 else None)
        ax.plot(Y[-1], X[-1], "o", color="tab:red", label="final" if j == 0 else None)
        ax.plot(feat[f"Y{j + 1}_des"].iloc[0], feat[f"X{j + 1}_des"].iloc[0], "o", mfc="none",
                color="tab:blue", ms=9, label="desired" if j == 0 else None)
    ax.set_xlabel("Y (image, right)")
    ax.set_ylabel("X (image, up)")
    ax.set_title("visual features")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig_vpc_features.png", dpi=130)
    plt.close(fig)

    rows = [(c, lbl) for c, lbl in (("feature_error", "||S - S*||"),
                                    ("terminal_margin", "delta_tc - ||S^(k+N_p) - S*||"),
                                    ("clearance_margin", "clearance - delta_c [m]"),
                                    ("N_m", "N_m"), ("solve_time_s", "solve time [s]"))
            if c in steps.columns]
    fig, axes = plt.subplots(len(rows), 1, figsize=(7, 1.9 * len(rows)), sharex=True)
    for a, (c, lbl) in zip(np.atleast_1d(axes), rows, strict=True):
        a.plot(steps["t"], steps[c], lw=1)
        a.set_ylabel(lbl, fontsize=7)
        if c.endswith("margin"):
            a.axhline(0, color="r", lw=0.6)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    fig.suptitle(f"{name}: error, margins, merged moves, solver time")
    fig.tight_layout()
    fig.savefig(out / "fig_vpc_signals.png", dpi=130)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for a, nm in zip(axes, model.input_names, strict=True):
        a.step(inp["t"], inp[nm], where="post", lw=1)
        a.plot(inp["t"], inp[f"{nm}_lo"], "r--", lw=0.7)
        a.plot(inp["t"], inp[f"{nm}_hi"], "r--", lw=0.7)
        a.set_ylabel(nm)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("applied inputs against the tight bounds")
    fig.tight_layout()
    fig.savefig(out / "fig_vpc_inputs.png", dpi=130)
    plt.close(fig)
    return ["fig_vpc_map.png", "fig_vpc_features.png", "fig_vpc_signals.png", "fig_vpc_inputs.png"]


__all__ = ["vpc_figures"]
