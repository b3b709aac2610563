"""One figure style for every `oatrace report` experiment.

Every figure is a `matplotlib.figure.Figure` built without pyplot (no global state, nothing
to close), laid out by constrained layout and saved with ``bbox_inches="tight"``. The
rules every builder follows (and ``tests/analysis/test_figures.py`` checks):

- every axis label carries a unit in brackets (``[-]`` when dimensionless): `quantity`;
- every drawn artist that means something has a label, and the legend, placed outside
  the data (`legend_outside`), names them all;
- labels written on a map do not collide (`place_labels`);
- maps have an equal aspect and limits fitted to what is drawn (`fit_map`).

Imported only by the report modules (matplotlib is an optional dependency).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Annotation, Text
from matplotlib.ticker import MaxNLocator

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording
    from oatrace.trace import ModelInfo

DPI = 130
FONT_LEGEND = 7

UNITS = {
    "x": "m", "y": "m", "z": "m",
    "vx": "m/s", "vy": "m/s", "v": "m/s",
    "ax": "m/s²", "ay": "m/s²",
    "theta": "rad", "theta_r": "rad", "theta_p": "rad",
    "omega": "rad/s", "omega_r": "rad/s", "omega_p": "rad/s",
    "t": "s",
    # the dynamic unicycle (18) and its recast (sos, franze2015): rates, heading, torques
    "xdot": "m/s", "ydot": "m/s", "thetadot": "rad/s", "sin_theta": "-", "cos_theta": "-",
    "tau1": "N m", "tau2": "N m",
}
"""Unit of a recorded state or input, by name (the recording carries names, not units)."""

SYMBOLS = {
    "v": "$v$", "vx": "$v_x$", "vy": "$v_y$", "ax": "$a_x$", "ay": "$a_y$",
    "theta_r": r"$\theta_r$", "theta_p": r"$\theta_p$",
    "omega_r": r"$\omega_r$", "omega_p": r"$\omega_p$", "omega": r"$\omega$",
    "xdot": r"$\dot x$", "ydot": r"$\dot y$", "thetadot": r"$\dot\theta$",
    "tau1": r"$\tau_1$", "tau2": r"$\tau_2$",
}

TIME = "time [s]"


def symbol(name: str) -> str:
    """Typeset name of a state or input (``ax`` -> $a_x$)."""
    return SYMBOLS.get(name, name)


def quantity(name: str, unit: str | None = None) -> str:
    """Axis label ``symbol [unit]``; unknown names get ``[a.u.]`` (arbitrary units)."""
    return f"{symbol(name)} [{unit or UNITS.get(name, 'a.u.')}]"


def new_figure(
    nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float], sharex: bool = False
) -> tuple[Figure, Any]:
    """A Figure (Agg canvas, constrained layout) and its axes, as ``Figure.subplots``."""
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, sharex=sharex, squeeze=True)


def legend_outside(ax: Any, **kw: Any) -> Any:
    """The legend right of the axes, outside the data; None if nothing is labelled."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    opts = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0,
            "fontsize": FONT_LEGEND, "frameon": False}
    opts.update(kw)
    return ax.legend(handles, labels, **opts)


def save(fig: Figure, path: str | Path) -> None:
    """PNG at the report resolution, cropped to what is drawn."""
    fig.savefig(path, dpi=DPI, bbox_inches="tight")


def box_outline(lo: Sequence[float] | np.ndarray, hi: Sequence[float] | np.ndarray
                ) -> tuple[list[float], list[float]]:
    """x and y of the closed outline of the box lo <= p <= hi."""
    return [lo[0], hi[0], hi[0], lo[0], lo[0]], [lo[1], lo[1], hi[1], hi[1], lo[1]]


def extent(points: Iterable[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of the finite points of all (n, 2) arrays."""
    P = np.vstack([np.asarray(p, dtype=float).reshape(-1, 2) for p in points])
    P = P[np.all(np.isfinite(P), axis=1)]
    return P.min(axis=0), P.max(axis=0)


def fit_map(ax: Any, lo: np.ndarray, hi: np.ndarray, margin: float = 0.04) -> None:
    """Equal aspect, limits = the extent lo..hi plus ``margin`` of its larger side."""
    pad = margin * float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-9))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")


def map_figsize(lo: np.ndarray, hi: np.ndarray, width: float = 5.6,
                legend: float = 2.2, max_height: float = 7.5) -> tuple[float, float]:
    """Figure size whose axes have the data's aspect: ``width`` inches of axes (less if
    that would be taller than ``max_height``), plus room for the legend and labels."""
    ratio = float(hi[1] - lo[1]) / max(float(hi[0] - lo[0]), 1e-9)
    w = min(width, max_height / max(ratio, 1e-9))
    return w + legend + 0.9, w * ratio + 1.0


def integer_axis(ax: Any, values: Iterable[float]) -> None:
    """An integer-valued signal on integer ticks from 0 to max + 1."""
    v = np.asarray(list(values), dtype=float)
    top = float(np.nanmax(v)) if v.size and np.isfinite(v).any() else 0.0
    ax.set_ylim(min(0.0, float(np.nanmin(v)) if v.size else 0.0) - 0.1, top + 1.0)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True, nbins=5))


_OFFSETS = [(dx * r, dy * r) for r in (1.0, 2.2, 3.6)
            for dx, dy in ((1, 1), (1, -1), (-1, 1), (-1, -1), (1.4, 0), (-1.4, 0),
                           (0, 1.4), (0, -1.4))]


def place_labels(fig: Figure, ax: Any, labels: Sequence[tuple[str, Sequence[float]]],
                 avoid: np.ndarray | None = None, step: float = 9.0, **text_kw: Any
                 ) -> list[Annotation]:
    """Write each (text, anchor) next to its anchor point where it overlaps neither a text
    already on the axes nor a point of ``avoid`` ((n, 2) data coordinates, e.g. the path)
    and stays inside the axes; tries 24 offsets of growing size. Returns the annotations.

    Call it after the limits are final; it lays the figure out once to measure.
    """
    fig.draw_without_rendering()
    # the Agg canvas of `new_figure`; matplotlib's stubs declare get_renderer on Agg only
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    taken = [t.get_window_extent(renderer) for t in ax.texts if t.get_text()]
    pts = (ax.transData.transform(np.asarray(avoid, dtype=float).reshape(-1, 2))
           if avoid is not None and len(avoid) else np.zeros((0, 2)))
    box = ax.get_window_extent(renderer)
    kw = {"fontsize": 7, "bbox": {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                                  "alpha": 0.85}}
    kw.update(text_kw)
    out = []
    for text, xy in labels:
        best = None
        for dx, dy in _OFFSETS:
            ann = ax.annotate(text, xy, xytext=(dx * step, dy * step),
                              textcoords="offset points",
                              ha="left" if dx > 0 else "right" if dx < 0 else "center",
                              va="bottom" if dy > 0 else "top" if dy < 0 else "center",
                              arrowprops={"arrowstyle": "-", "lw": 0.5, "color": "0.3"},
                              **kw)
            e = ann.get_window_extent(renderer)
            t = Text.get_window_extent(ann).padded(2.0)  # the text alone, not its arrow
            hits = sum(e.overlaps(o) for o in taken) * 1000
            hits += int(np.sum((pts[:, 0] >= t.x0) & (pts[:, 0] <= t.x1)
                               & (pts[:, 1] >= t.y0) & (pts[:, 1] <= t.y1)))
            hits += 1000 * (not (box.x0 <= e.x0 and e.x1 <= box.x1
                                 and box.y0 <= e.y0 and e.y1 <= box.y1))
            if best is None or hits < best[0]:
                if best is not None:
                    best[1].remove()
                best = (hits, ann, e)
            else:
                ann.remove()
            if hits == 0:
                break
        assert best is not None  # _OFFSETS is not empty
        taken.append(best[2])
        out.append(best[1])
    return out


__all__ = [
    "DPI", "TIME", "UNITS", "box_outline", "extent", "fit_map", "integer_axis",
    "legend_outside", "map_figsize", "new_figure", "place_labels", "quantity", "save",
    "symbol",
]


def first_robot(rec: Recording) -> tuple[str, ModelInfo]:
    """(robot id, ModelInfo) of the recording's first robot."""
    ((robot, model),) = list(rec.models.items())[:1]
    return robot, model


def inputs_figure(rec: Recording, title: str, *, bound_label: str = "bounds",
                  lw: float = 0.8) -> Figure:
    """One panel per input: the applied input (steps) against its recorded bounds."""
    robot, model = first_robot(rec)
    inp = rec.inputs(robot)
    names = model.input_names
    fig, axes = new_figure(len(names), 1, figsize=(7.6, 1.9 * len(names) + 0.6), sharex=True)
    for a, nm in zip(np.atleast_1d(axes), names, strict=True):
        a.step(inp["t"], inp[nm], where="post", lw=1, label=symbol(nm), zorder=3)
        a.step(inp["t"], inp[f"{nm}_lo"], "r--", where="post", lw=lw, label=bound_label)
        a.step(inp["t"], inp[f"{nm}_hi"], "r--", where="post", lw=lw, label="_nolegend_")
        a.set_ylabel(quantity(nm))
        legend_outside(a)
    np.atleast_1d(axes)[-1].set_xlabel(TIME)
    fig.suptitle(title, fontsize=10)
    return fig

