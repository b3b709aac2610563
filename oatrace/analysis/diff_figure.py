"""``oatrace diff A B --figure PATH``: both runs overlaid, the first divergence marked.

One figure: the robot's path (x, y) of both runs on the map (left), and on the right,
over time, every input and — when the runs have it — the membership index k(t) of
``steps()`` (set-theoretic controllers) or else the image-feature error of
``features()`` (visual servoing). The first state/input sample that differs
(`oatrace.analysis.diff.first_divergence`) is a vertical line on every time axis and a
marker on both paths, labelled with its time; identical runs get no marker.

matplotlib (the ``report`` extra) is imported inside the functions; like the rest of
`oatrace.analysis` this module never imports the controllers or the simulation.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from oatrace.analysis.diff import first_divergence
from oatrace.core import RecordingError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from oatrace.record.reader import Recording

__all__ = ["DIVERGENCE_GID", "diff_figure", "write_diff_figure"]

DIVERGENCE_GID = "divergence"
"""``gid`` of every artist that marks the first divergence (tests look for it)."""

_UNITS = {
    "x": "m", "y": "m", "vx": "m/s", "vy": "m/s", "v": "m/s",
    "ax": "m/s²", "ay": "m/s²", "omega": "rad/s", "omega_r": "rad/s", "omega_p": "rad/s",
    "theta": "rad", "theta_r": "rad", "theta_p": "rad",
}
_STYLE: tuple[dict[str, Any], ...] = (
    {"color": "tab:blue", "ls": "-", "lw": 1.4},
    {"color": "tab:orange", "ls": "--", "lw": 1.4},
)


def _series(rec: Recording, method: str, robot: str | None) -> pd.DataFrame | None:
    try:
        return getattr(rec, method)(robot)
    except (RecordingError, LookupError):  # the recording has no such series
        return None


def _signal(rec: Recording, robot: str | None) -> tuple[str, pd.DataFrame, str] | None:
    """The key signal: ("k", frame with t, value) or ("feature error", ...), else None."""
    st = _series(rec, "steps", robot)
    if st is not None and "k" in st.columns:
        k = pd.to_numeric(st["k"], errors="coerce")
        if (k >= 0).any():
            return "membership index k(t) [-]", pd.DataFrame(
                {"t": st["t"], "v": k.where(k >= 0)}), "steps-post"
    ft = _series(rec, "features", robot)
    if ft is not None:
        cur = [c for c in ft.columns if c[:1] in "XY" and c[1:].isdigit()]
        pairs = [(c, f"{c}_des") for c in cur if f"{c}_des" in ft.columns]
        if pairs:
            err = np.sqrt(sum((ft[c] - ft[d]) ** 2 for c, d in pairs))
            return "feature error ‖s − s*‖ [-]", pd.DataFrame({"t": ft["t"], "v": err}), "default"
    return None


def _robot_of(a: Recording, b: Recording) -> str | None:
    ra, rb = tuple(getattr(a, "robots", ())), tuple(getattr(b, "robots", ()))
    common = [r for r in ra if r in rb]
    if "robot0" in common:
        return "robot0"
    return common[0] if common else None


def _draw_world(ax: Any, rec: Recording) -> None:
    from matplotlib.patches import Circle, Rectangle

    world = getattr(rec, "world", None)
    if world is None:
        return
    first = True
    for ob in getattr(world, "obstacles", ()):
        H, g = np.asarray(ob.H, float), np.asarray(ob.g, float)
        # axis-aligned boxes only (the recorded obstacles are); others are skipped
        lo, hi = np.full(2, np.nan), np.full(2, np.nan)
        for row, gi in zip(H, g, strict=False):
            for j in range(2):
                if np.allclose(row, np.eye(2)[j]):
                    hi[j] = gi
                elif np.allclose(row, -np.eye(2)[j]):
                    lo[j] = -gi
        if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
            ax.add_patch(Rectangle((float(lo[0]), float(lo[1])), *(hi - lo), fc="0.85", ec="0.5",
                                   lw=0.8, zorder=0, label="obstacle" if first else None))
            first = False
    for d in getattr(world, "discs", ()):
        ax.add_patch(Circle((float(d.center[0]), float(d.center[1])), float(d.radius),
                            fc="0.85", ec="0.5", lw=0.8, zorder=0,
                            label="obstacle" if first else None))
        first = False


def _at(df: pd.DataFrame, t: float) -> pd.Series | None:
    rows = df[np.isclose(df["t"].to_numpy(float), t)]
    return rows.iloc[0] if len(rows) else None


def diff_figure(
    a: Recording, b: Recording, *, names: tuple[str, str] = ("A", "B"),
    robot: str | None = None,
) -> tuple[Figure, float | None]:
    """(matplotlib Figure, first divergence time [s] or None) for two `Recording`s."""
    from matplotlib.figure import Figure

    robot = robot or _robot_of(a, b)
    t_div = first_divergence(a, b)
    recs = (a, b)
    states = [_series(r, "states", robot) for r in recs]
    inputs = [_series(r, "inputs", robot) for r in recs]
    signals = [_signal(r, robot) for r in recs]
    in_names: list[str] = []
    for df in inputs:
        if df is None:
            continue
        for c in df.columns:
            if c in ("t_ns", "t") or c.endswith(("_lo", "_hi")) or c in in_names:
                continue
            in_names.append(c)
    sig_label = next((s[0] for s in signals if s is not None), None)
    n_right = max(1, len(in_names) + (sig_label is not None))

    fig = Figure(figsize=(11, max(4.5, 2.0 * n_right)), layout="constrained")
    grid = fig.add_gridspec(n_right, 2, width_ratios=(1.1, 1.0))
    ax_map = fig.add_subplot(grid[:, 0])
    right = [fig.add_subplot(grid[i, 1]) for i in range(n_right)]
    for ax in right[1:]:
        ax.sharex(right[0])
    title = f"oatrace diff: {names[0]} vs {names[1]}"
    title += (f" — first divergence at t = {t_div:g} s" if t_div is not None
              else " — identical states and inputs")
    fig.suptitle(title, fontsize=10)

    # -- map
    _draw_world(ax_map, a)
    xs, ys = "x", "y"
    for i, df in enumerate(states):
        if df is None or len(df) == 0:
            continue
        cols = [c for c in df.columns if c not in ("t_ns", "t")]
        cx, cy = (xs, ys) if {xs, ys} <= set(df.columns) else (cols[0], cols[1])
        ax_map.plot(df[cx], df[cy], label=f"{names[i]} path", **_STYLE[i])
        if t_div is not None:
            row = _at(df, t_div)
            if row is None:  # the other run is longer: mark its last sample
                row = df.iloc[-1]
            ax_map.plot(row[cx], row[cy], marker="x" if i else "o", ms=9, mew=2, ls="none",
                        color=_STYLE[i]["color"], gid=DIVERGENCE_GID,
                        label=f"{names[i]} at first divergence")
            if i == 0:
                ax_map.annotate(f"t = {t_div:g} s", (row[cx], row[cy]), xytext=(8, 8),
                                textcoords="offset points", fontsize=8, gid=DIVERGENCE_GID)
    ax_map.set_xlabel("x [m]")
    ax_map.set_ylabel("y [m]")
    ax_map.set_aspect("equal", adjustable="datalim")
    ax_map.set_title(f"path of {robot or 'the robot'}", fontsize=9)
    ax_map.legend(fontsize=7, loc="best")

    # -- inputs and the key signal over time
    for j, name in enumerate(in_names):
        ax = right[j]
        for i, df in enumerate(inputs):
            if df is not None and name in df.columns:
                ax.step(df["t"], df[name], where="post", label=f"{names[i]}", **_STYLE[i])
        ax.set_ylabel(f"{name} [{_UNITS.get(name, '-')}]")
    if sig_label is not None:
        ax = right[len(in_names)]
        for i, s in enumerate(signals):
            if s is None:
                continue
            _, df, how = s
            if how == "steps-post":
                ax.step(df["t"], df["v"], where="post", label=names[i], **_STYLE[i])
            else:
                ax.plot(df["t"], df["v"], label=names[i], **_STYLE[i])
        ax.set_ylabel(sig_label)
    for ax in right:
        if t_div is not None:
            ax.axvline(t_div, color="tab:red", lw=1.0, ls=":", gid=DIVERGENCE_GID,
                       label=f"first divergence (t = {t_div:g} s)")
        ax.grid(True, lw=0.3)
    for ax in right[:-1]:
        ax.tick_params(labelbottom=False)
    right[-1].set_xlabel("time [s]")
    if right[0].lines:
        right[0].legend(fontsize=7, loc="best")
    return fig, t_div


def write_diff_figure(
    a: Recording, b: Recording, path: str | Path, *, names: tuple[str, str] = ("A", "B"),
    robot: str | None = None,
) -> float | None:
    """Draw `diff_figure` into ``path`` (format from the suffix, e.g. .png, .pdf, .svg).

    Returns the first divergence time [s], or None when states and inputs are identical.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig, t_div = diff_figure(a, b, names=names, robot=robot)
    FigureCanvasAgg(fig)
    p = Path(path)
    if p.parent and not p.parent.exists():
        p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=130)
    return t_div
