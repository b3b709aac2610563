"""`oatrace report`: the paper's figures from a recording, and a Markdown summary.

Figures depend only on the recorded data (never on the controller): path with the
obstacles and the ellipsoids used (seed 000 Fig. 3), inputs against their bounds
(Fig. 5), the set-membership index over time (Fig. 6), speed (Fig. 4).

Each figure is built by a function returning a `matplotlib.figure.Figure`; `build_figures`
returns them by file name and `write_report` saves them. The shared style (units, legends
outside the data, labels that do not collide, fitted maps) is `oatrace.analysis._figstyle`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from oatrace.analysis import _figstyle as fs
from oatrace.analysis.certificates import family_of
from oatrace.analysis.check import check_recording
from oatrace.analysis.report_defoort import defoort_figures
from oatrace.analysis.report_li2005 import li2005_figures
from oatrace.analysis.report_sos import sos_figures, sos_markdown
from oatrace.analysis.report_vpc import vpc_figures
from oatrace.core import RecordingError
from oatrace.sets.geometry import ellipse_2d, polygon_2d
from oatrace.trace import FAMILY_KINDS, EllipsoidSet, SetTheoreticParams
from oatrace.trace import palette as pal

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording
    from oatrace.trace import ModelInfo, World

FIGURES: dict[str, Callable[..., dict[str, Figure]]] = {}
"""Controller family (metadata ``controller``) -> ``figures(rec, name) -> {png name: Figure}``;
a recording of a family not listed here is an error (`UnknownFamilyError`, exit 2). Filled
below, explicitly."""
MARKDOWN: dict[str, Callable[[Recording], list[str]]] = {}
"""Controller family -> the lines it adds to report.md after the certificate table."""

SCENARIO_COLORS = pal.SCENARIO_COLORS
"""The obstacles of the i-th scenario (shared with the rerun view and Foxglove)."""


def build_figures(rec: Recording, path: str = "") -> dict[str, Figure]:
    """The figures of the recorded controller, by PNG file name (nothing is saved)."""
    figures = FIGURES[family_of(rec, FIGURES)]
    return figures(rec, rec.meta.get("experiment", Path(path).stem or "recording"))


def write_report(path: str, out_dir: str) -> str:
    """Write the figures of the recorded controller (PNG) and report.md with the verdicts."""
    from oatrace.record.reader import load

    rec = load(path)
    family_of(rec, FIGURES)  # an unknown family is an error before anything is written
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        figs = build_figures(rec, path)
    except (KeyError, ValueError, IndexError) as e:
        why = str(rec.problems[0]) if rec.problems else f"{type(e).__name__}: {e}"
        raise RecordingError(f"{path}: cannot draw the figures ({why})") from None
    for fname, fig in figs.items():
        fs.save(fig, out / fname)
    return _summary(rec, out, path, list(figs))


# --------------------------------------------------------------------------- helpers


def _obstacle_groups(world: World) -> list[tuple[np.ndarray, list[str], list[int]]]:
    """Obstacles with the same geometry (a box shared by several scenarios) drawn once:
    (vertices (v, 2), names, scenarios)."""
    groups: dict[tuple[float, ...], tuple[np.ndarray, list[str], list[int]]] = {}
    for o in world.obstacles:
        v = polygon_2d(o.H, o.g, world.lower, world.upper)
        if v is None:
            continue
        key = tuple(np.round(v, 9).ravel())
        _, names, scs = groups.setdefault(key, (v, [], []))
        names.append(o.name)
        if o.scenario not in scs:
            scs.append(o.scenario)
    return list(groups.values())


def _draw_world(ax: Axes, world: World) -> None:
    """Environment box, obstacles (one legend entry per scenario, or shared), their names."""
    ax.plot(*fs.box_outline(world.lower, world.upper), "k-", lw=1, label="environment")
    scenarios = list(world.scenarios)
    seen: set[str] = set()
    for v, names, scs in _obstacle_groups(world):
        idx = [scenarios.index(s) if s in scenarios else 0 for s in scs]
        c = SCENARIO_COLORS[idx[0] % len(SCENARIO_COLORS)]
        if len(scenarios) <= 1:
            lab = "obstacle"
        elif len(scs) > 1:
            lab = "obstacle in " + " and ".join(f"O{s}" for s in scs)
        else:
            lab = f"obstacle in O{scs[0]}"
        shared = len(scs) > 1
        ax.add_patch(Polygon(v, closed=True, fc=to_rgba(c, 0.2), ec=c, lw=1.3,
                             ls="-" if idx[0] == 0 else "--", hatch="///" if shared else None,
                             label=lab if lab not in seen else "_nolegend_", zorder=1.5))
        seen.add(lab)
        cx, cy = v.mean(axis=0)
        ax.text(float(cx), float(cy), " = ".join(names), ha="center", va="center", fontsize=8,
                color="k" if shared else c, zorder=5,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})
    ax.plot(*world.start[:2], "ko", ms=6, label="start", zorder=6)
    ax.plot(*world.goal[:2], "k*", ms=12, label="goal", zorder=6)


def _ellipses(sets: Iterable[EllipsoidSet], pidx: tuple[int, ...]) -> list[np.ndarray]:
    out = [ellipse_2d(s.center, s.P, pidx, n=72) for s in sets]
    return [b for b in out if b is not None]


def _map_axes(rec: Recording, title: str, extra: list[np.ndarray]
              ) -> tuple[Figure, Axes, np.ndarray]:
    """Figure and axes of a map sized to the environment, the path and ``extra`` points."""
    robot, model = fs.first_robot(rec)
    st = rec.states(robot)
    px, py = (model.state_names[i] for i in model.position_index)
    pts = [st[[px, py]].to_numpy(), *extra]
    if rec.world is not None:
        pts.append(np.array([rec.world.lower[:2], rec.world.upper[:2]], dtype=float))
    lo, hi = fs.extent(pts)
    fig, ax = fs.new_figure(figsize=fs.map_figsize(lo, hi, width=5.4))
    fs.fit_map(ax, lo, hi, margin=0.03)
    ax.set_xlabel(fs.quantity(px))
    ax.set_ylabel(fs.quantity(py))
    ax.set_title(title, fontsize=10)
    return fig, ax, st[[px, py]].to_numpy()


def _component_bounds(model: ModelInfo) -> dict[str, tuple[float, float]]:
    """State bounds that act on one state alone: name -> (lower, upper)."""
    H = np.atleast_2d(np.asarray(model.state_H, dtype=float))
    g = np.ravel(np.asarray(model.state_g, dtype=float))
    out: dict[str, list[float]] = {}
    if H.size == 0:
        return {}
    for h, gi in zip(H, g, strict=True):
        nz = np.flatnonzero(np.abs(h) > 1e-12)
        if nz.size != 1:
            continue
        name, a = model.state_names[nz[0]], h[nz[0]]
        lo, hi = out.setdefault(name, [-math.inf, math.inf])
        out[name] = [lo, min(hi, gi / a)] if a > 0 else [max(lo, gi / a), hi]
    return {k: (v[0], v[1]) for k, v in out.items()}


# --------------------------------------------------------------------------- figures


def path_figure(rec: Recording, name: str) -> Figure:
    """Seed 000 Fig. 3: environment, obstacle, every ellipsoid (used in blue), the path.
    Sets of another kind (polytope, polynomial) are not drawn."""
    robot, model = fs.first_robot(rec)
    steps = rec.steps(robot)
    pidx = tuple(model.position_index)
    used = set(zip(steps["family"], steps["k"], strict=True)) if len(steps) else set()
    used_b: list[np.ndarray] = []
    other_b: list[np.ndarray] = []
    for fam, sets in rec.sets.items():
        for s in sets:
            if not isinstance(s, EllipsoidSet):
                continue
            b = ellipse_2d(s.center, s.P, pidx, n=72)
            if b is not None:
                (used_b if (fam, s.index) in used else other_b).append(b)
    fig, ax, p = _map_axes(rec, f"{name}: path, obstacle, ellipsoids T_k (used: blue)", used_b)
    if rec.world is not None:
        _draw_world(ax, rec.world)
    if other_b:
        ax.add_collection(LineCollection(other_b, colors=pal.UNUSED_SET_COLOR, lw=0.4,
                                         alpha=0.45, label=f"sets not used ({len(other_b)})"))
    if used_b:
        ax.add_collection(LineCollection(used_b, colors=pal.SET_COLOR, lw=0.6, alpha=0.75,
                                         label=f"sets used ({len(used_b)})"))
    ax.plot(p[:, 0], p[:, 1], "k.-", ms=2, lw=1, label="trajectory", zorder=4)
    fs.legend_outside(ax)
    return fig


# family kind -> (colour, line style, width, alpha); the colour is the viewer's and Foxglove's
_KIND_STYLE = {"scenario": (pal.FAMILY_KIND_COLORS["scenario"], "-", 0.5, 0.6),
               "obstacle": (pal.FAMILY_KIND_COLORS["obstacle"], "-", 1.3, 1.0),
               "switch": (pal.FAMILY_KIND_COLORS["switch"], "--", 0.8, 0.9)}
_KIND_NAME = {"scenario": "scenario sequence", "obstacle": "obstacle family",
              "switch": "switching family"}
_KIND_RANK = {k: i for i, k in enumerate(FAMILY_KINDS)}


def _family_kinds(model: ModelInfo) -> dict[str, str]:
    """family name -> kind (scenario / obstacle / switch) from the recorded switching scheme."""
    p = model.params
    sw = p.switching if isinstance(p, SetTheoreticParams) else None
    return {f.name: f.kind for f in sw.families} if sw is not None else {}


def _scenario_periods(rec: Recording, t_end: float) -> list[tuple[float, float, int]]:
    sc = rec.scenarios()
    first = int(rec.world.scenarios[0]) if rec.world is not None else 0
    ts = [0.0] + [float(t) for t in sc["t"]] if len(sc) else [0.0]
    ss = [first] + [int(x) for x in sc["scenario"]] if len(sc) else [first]
    out = []
    for i, (t, s_) in enumerate(zip(ts, ss, strict=True)):
        out.append((t, ts[i + 1] if i + 1 < len(ts) else t_end, s_))
    return [p for p in out if p[1] > p[0]]


def switching_path_figure(rec: Recording, name: str) -> Figure:
    """Seed 000 Fig. 3 with switching scenarios: every scenario's obstacles (a box shared
    by scenarios once), the ellipsoids used per family kind, the path coloured by the
    scenario in force and the time of each change. Only the ellipsoids used are drawn
    (sets of another kind are not)."""
    robot, model = fs.first_robot(rec)
    st, steps = rec.states(robot), rec.steps(robot)
    pidx = tuple(model.position_index)
    world = rec.world
    if world is None:
        raise ValueError("no world recorded")
    kinds = _family_kinds(model)
    t_end = float(st["t"].max()) if len(st) else 0.0
    used: dict[str, set[int]] = {}
    for f, k in zip(steps["family"], steps["k"], strict=True):
        used.setdefault(f, set()).add(int(k))
    by_kind: dict[str, list[np.ndarray]] = {}
    for fam, sets in rec.sets.items():
        chosen = [s for s in sets
                  if isinstance(s, EllipsoidSet) and s.index in used.get(fam, ())]
        by_kind.setdefault(kinds.get(fam, "scenario"), []).extend(_ellipses(chosen, pidx))
    fig, ax, p = _map_axes(rec, f"{name}: path under time-varying obstacles",
                           [b for v in by_kind.values() for b in v])
    _draw_world(ax, world)
    for kc in sorted(by_kind, key=lambda k: (k == "obstacle", k)):  # obstacle family drawn on top
        col, ls, lw, alpha = _KIND_STYLE.get(kc, (pal.UNUSED_SET_COLOR, "-", 0.5, 0.6))
        ax.add_collection(LineCollection(
            by_kind[kc], colors=col, linestyles=ls, lw=lw, alpha=alpha,
            zorder=2 + (kc == "obstacle"),
            label=f"{_KIND_NAME.get(kc, 'family')} sets used ({len(by_kind[kc])})"))
    sc_at = np.zeros(len(st), dtype=int)
    for a, b, s_ in _scenario_periods(rec, t_end + 1):
        sc_at[(st["t"] >= a) & (st["t"] < b)] = s_
    scen = list(world.scenarios)
    for s_ in sorted(set(sc_at)):
        m = sc_at == s_
        # each piece keeps the sample after it, so the path is drawn without gaps
        m = m | np.r_[False, m[:-1]]
        c = SCENARIO_COLORS[scen.index(s_) % 4] if s_ in scen else "k"
        ax.plot(np.where(m, p[:, 0], np.nan), np.where(m, p[:, 1], np.nan), ".-", ms=2,
                lw=1.2, color=c, label=f"path under O{s_}", zorder=4)
    sc = rec.scenarios()
    notes = []
    for t, s_, prev in zip(sc["t"], sc["scenario"], sc["previous"], strict=True) if len(sc) \
            else ():
        if t > 0 and len(st):
            j = int(np.argmin(np.abs(st["t"].to_numpy() - t)))
            notes.append((f"t={t:g} s: O{prev}→O{s_}", p[j]))
    fs.legend_outside(ax)
    fs.place_labels(fig, ax, notes, avoid=p, step=10.0)
    return fig


def inputs_figure(rec: Recording, name: str) -> Figure:
    """Seed 000 Fig. 5: each input against its recorded bounds."""
    return fs.inputs_figure(rec, f"{name}: inputs against their bounds")


def membership_figure(rec: Recording, name: str) -> Figure:
    """Seed 000 Fig. 6: the set-membership index k(t) per family."""
    robot, _ = fs.first_robot(rec)
    steps = rec.steps(robot)
    fig, ax = fs.new_figure(figsize=(7.6, 3))
    for fam in sorted(set(steps["family"])) if len(steps) else []:
        s = steps[steps["family"] == fam]
        ax.plot(s["t"], s["k"], ".", ms=3, label=f"family {fam}" if fam else "(none)")
    ax.set_xlabel(fs.TIME)
    ax.set_ylabel("set index k(t) [-]")
    ax.set_title(f"{name}: set-membership index k(t) = min {{k : z(t) ∈ T_k}}", fontsize=10)
    fs.legend_outside(ax)
    return fig


def switching_membership_figure(rec: Recording, name: str) -> Figure:
    """k(t) in the family in use, the periods of the later scenarios shaded."""
    robot, model = fs.first_robot(rec)
    st, steps = rec.states(robot), rec.steps(robot)
    world = rec.world
    if world is None:
        raise ValueError("no world recorded")
    kinds = _family_kinds(model)
    t_end = float(st["t"].max()) if len(st) else 0.0
    fig, ax = fs.new_figure(figsize=(8.4, 3.4))
    shades = ["0.85", "0.72", "0.6"]
    seen: set[int] = set()
    for a, b, s_ in _scenario_periods(rec, t_end):
        if s_ != world.scenarios[0]:
            ax.axvspan(a, b, color=shades[len(seen) % 3], zorder=0,
                       label=f"O{s_} in force" if s_ not in seen else "_nolegend_")
            seen.add(s_)
    # colour = family kind (as on the map), marker = the family within its kind
    markers = ("s", "D", "v", "P", "X")
    n_kind: dict[str, int] = {}
    def rank(f: str) -> tuple[int, str]:
        return _KIND_RANK.get(kinds.get(f, "scenario"), 3), f

    for fam in sorted(set(steps["family"]), key=rank):
        s_ = steps[steps["family"] == fam]
        kc = kinds.get(fam, "scenario")
        j = n_kind[kc] = n_kind.get(kc, -1) + 1
        ax.plot(s_["t"], s_["k"], markers[j % len(markers)], ms=3, ls="none",
                color=_KIND_STYLE.get(kc, (pal.UNUSED_SET_COLOR,))[0],
                label=f"{fam} ({_KIND_NAME.get(kc, '?')})" if fam else "(none)")
    ax.set_xlabel(fs.TIME)
    ax.set_ylabel("set index k(t) [-]")
    ax.set_title(f"{name}: set-membership signal k(t) in the family in use", fontsize=10)
    fs.legend_outside(ax)
    return fig


def speed_figure(rec: Recording, name: str) -> Figure:
    """Seed 000 Fig. 4: speed and velocity components against the state bounds."""
    robot, model = fs.first_robot(rec)
    st = rec.states(robot)
    fig, ax = fs.new_figure(figsize=(7.6, 2.9))
    vel = [n for n in model.state_names if n.startswith("v")]
    if vel:
        ax.plot(st["t"], np.sqrt(sum(st[n] ** 2 for n in vel)), "k", lw=1.2,
                label="speed " + r"$\|v\|$")
        for n in vel:
            ax.plot(st["t"], st[n], lw=0.7, label=fs.symbol(n))
    bounds = {n: b for n, b in _component_bounds(model).items() if n in vel}
    groups: dict[tuple[float, float], list[str]] = {}
    for n, b in bounds.items():
        groups.setdefault(b, []).append(n)
    for (lo, hi), ns in groups.items():
        syms = ", ".join(fs.symbol(n) for n in ns)
        lab = (f"bound on {syms}: ±{hi:g} m/s" if math.isclose(lo, -hi)
               else f"bounds on {syms}: [{lo:g}, {hi:g}] m/s")
        for j, y in enumerate(v for v in (lo, hi) if math.isfinite(v)):
            ax.axhline(y, color="r", ls="--", lw=0.8, label=lab if j == 0 else "_nolegend_")
    lims = [y for b in bounds.values() for y in b if math.isfinite(y)]
    if lims and vel:  # the bounds inside the frame, not on its edge
        data = st[vel].to_numpy(dtype=float)
        lo, hi = min(min(lims), np.nanmin(data)), max(max(lims), np.nanmax(data))
        ax.set_ylim(lo - 0.08 * (hi - lo), hi + 0.08 * (hi - lo))
    ax.set_xlabel(fs.TIME)
    ax.set_ylabel("speed, velocity [m/s]")
    ax.set_title(f"{name}: speed and velocity against the state bounds", fontsize=10)
    fs.legend_outside(ax)
    return fig


def settheoretic_figures(rec: Recording, name: str) -> dict[str, Figure]:
    """Seed 000 Figs. 3-6: path with obstacles and ellipsoids, inputs, k(t), speed."""
    return {
        "fig_path.png": path_figure(rec, name),
        "fig_inputs.png": inputs_figure(rec, name),
        "fig_membership.png": membership_figure(rec, name),
        "fig_speed.png": speed_figure(rec, name),
    }


def switching_figures(rec: Recording, name: str) -> dict[str, Figure]:
    """Seed 000 Figs. 3-6 for the switching scheme: path with the obstacles of every
    scenario and the ellipsoids used (coloured by family kind), inputs, k(t) per family with
    the later scenarios shaded, speed."""
    return {
        "fig_path.png": switching_path_figure(rec, name),
        "fig_inputs.png": inputs_figure(rec, name),
        "fig_membership.png": switching_membership_figure(rec, name),
        "fig_speed.png": speed_figure(rec, name),
    }


# --------------------------------------------------------------------------- report.md


def plural(n: int, word: str, many: str | None = None) -> str:
    """``1 family``, ``2 families``, ``0 sets``."""
    if n == 1:
        return f"{n} {word}"
    if many is None:
        many = word[:-1] + "ies" if word.endswith("y") and word[-2:-1] not in "aeiou" \
            else word + "s"
    return f"{n:,} {many}"


def _margin(m: float) -> str:
    return f"{m:.3g}" if m is not None and math.isfinite(m) else "—"


def _cell(s: object) -> str:
    return str(s or "").replace("|", "\\|").replace("\n", " ")


def _summary(rec: Recording, out: Path, path: str, figures: list[str]) -> str:
    robot, _model = fs.first_robot(rec)
    st, steps = rec.states(robot), rec.steps(robot)
    res = check_recording(rec)
    n_sets = sum(len(v) for v in rec.sets.values())
    counts = [plural(len(st), "state sample"), plural(len(steps), "controller step")]
    if n_sets:
        counts.append(f"{plural(n_sets, 'set')} in {plural(len(rec.sets), 'family')}")
    lines = [
        f"# Report: {Path(path).name}",
        "",
        f"- experiment: `{rec.meta.get('experiment', '?')}`, seed {rec.meta.get('seed', '?')}, "
        f"config hash `{rec.meta.get('config_hash', '?')}`",
        "- " + ", ".join(counts),
    ]
    if len(steps):
        modes = steps["mode"].value_counts()
        lines.append("- modes: " + ", ".join(f"{_cell(m) or '(none)'} {int(n)}"
                                             for m, n in modes.items()))
    lines += [
        "",
        "| certificate | verdict | margin | where | reason |",
        "|---|---|---|---|---|",
    ]
    for c in res.certificates:
        lines.append(f"| {c.name} | {c.verdict.value} | {_margin(c.margin)} | {_cell(c.where)} "
                     f"| {_cell(c.reason)} |")
    if res.problems:
        lines += ["", "Problems:", *[f"- {p}" for p in res.problems]]
    extra = MARKDOWN.get(family_of(rec, FIGURES))
    if extra is not None:
        lines += ["", *extra(rec)]
    lines += ["", *[f"![{Path(f).stem}]({f})" for f in figures], ""]
    md = out / "report.md"
    md.write_text("\n".join(lines))
    return str(md)


FIGURES["settheoretic-lti"] = settheoretic_figures
FIGURES["settheoretic-switching"] = switching_figures
FIGURES["vpc"] = vpc_figures
FIGURES["defoort"] = defoort_figures
FIGURES["li2005"] = li2005_figures
FIGURES["sos"] = sos_figures
MARKDOWN["sos"] = sos_markdown
