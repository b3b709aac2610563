"""Figures and the family-length table of a multi-family SOS run (experiment ``franze2015``,
the switching run O1 -> O2 -> O1 of seed 000 section 6), from the recording alone.

A multi-family recording names its families in the metadata ``sos.families`` (design
order), each with ``sos.sets.NAME`` = n (index of its last set), ``sos.kind.NAME`` =
"scenario" | "switch" (| "obstacle") and ``sos.scenario.NAME`` = its design scenario; the
sets are the PolynomialSets of ``/sets/NAME``; every ControllerStep names the family it
claims (``family``, ``k``). The figures (seed 000 Figs. 2-6):

- ``fig_sos_scenario.png`` (Fig. 2): the scenario signal sc(t) in force (the recorded
  ScenarioChange messages, right-continuous) and the requested one (a ``scenario_deferred``
  event marks a request the run could not admit at its time; the request is drawn from
  there to the change that admitted it);
- ``fig_sos_path.png`` (Fig. 3): every family's (x, y) projections of T_k (every n-th, one
  colour per family), every scenario's boxes (a box of a later scenario dashed, one shared
  by scenarios hatched), start, goal, the path, the times of the scenario and family
  changes;
- ``fig_sos_membership.png`` (Fig. 6): k(t) coloured by the family in use, the GREY ZONE
  (`switching_zone`: the samples on a family of kind "switch") and a light band where a
  later scenario (O2) is in force; below, the level of the state in its claimed set.

Speed (Fig. 4) and torques (Fig. 5) are `report_sos`'s, shared with the legacy run.
`family_table_markdown` compares the family lengths with the paper's (section 6, after
(66)) and gives each family's sets per metre of its guide.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from oatrace.analysis import _figstyle as fs
from oatrace.analysis.certificates._common import scenario_schedule
from oatrace.analysis.certificates.sos_loop import recorded_sets, sos_step_admissible
from oatrace.sets.geometry import ellipse_2d
from oatrace.trace import SOS_FAMILY
from oatrace.trace import palette as pal

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

PAPER_FAMILY_LENGTHS: tuple[tuple[str, str, str, int, int], ...] = (
    ("T1", "T^1", "scenario", 1, 167), ("T2", "T^2", "scenario", 2, 150),
    ("Ob11", "T^Ob1_1", "obstacle", 1, 114), ("Ob12", "T^Ob1_2", "obstacle", 1, 138),
    ("Ob21", "T^Ob2_1", "obstacle", 2, 137), ("Ob22", "T^Ob2_2", "obstacle", 2, 138),
    ("SW11", "T^SW1_1", "switch", 1, 47), ("SW12", "T^SW1_2", "switch", 1, 22),
    ("SW21", "T^SW2_1", "switch", 2, 36), ("SW22", "T^SW2_2", "switch", 2, 30),
)
"""(our name, the paper's family, kind, scenario, its number of sets n = the last index k)
of seed 000
section 6 (the list after (66)): the scenario sequences T^i, the obstacle families
T^{Ob^i_j} and the switching families T^{SW^i_j} into scenario i (the paper's z(56)
exclusion lists T^2, Ob2_1, Ob2_2, SW2_1, SW2_2 with 150, 137, 138, 36, 30 sets). Our
family ``SWij`` is matched with the paper's SW^i_j by name."""

EVERY_MAX = 60
"""At most this many sets of a family are drawn on the map (every n-th)."""

_STYLES: dict[str, tuple[tuple[str, ...], str]] = {
    "scenario": (("#1f77b4", "#17becf", "#393b79"), "-"),
    "switch": (("#2ca02c", "#8c6d31", "#98df8a"), ":"),
    "obstacle": (("#ff8c00", "#e377c2", "#ffbb78"), "--"),
}
"""Family kind -> (colours of its 1st, 2nd, ... family, line style): the kind's colour of
`palette.FAMILY_KIND_COLORS` first; scenario sequences solid, switching families dotted
(the paper's Fig. 3 draws the switching sequence dotted)."""

_KIND_NAME = {"scenario": "scenario sequence", "switch": "switching family",
              "obstacle": "obstacle family"}


# --------------------------------------------------------------------------- families


def is_multi_family(rec: Recording) -> bool:
    """The recording names its families in ``sos.families`` (else: one legacy chain)."""
    return bool(str(rec.meta.get("sos.families", "")).strip())


def family_names(rec: Recording) -> list[str]:
    """The families in design order: ``sos.families``, or the legacy ``sos.family``."""
    if is_multi_family(rec):
        return [n.strip() for n in str(rec.meta["sos.families"]).split(",") if n.strip()]
    return [str(rec.meta.get("sos.family") or SOS_FAMILY)]


def family_kinds(rec: Recording) -> dict[str, str]:
    """name -> kind (``sos.kind.NAME``; "scenario" when not recorded: a legacy chain)."""
    return {n: str(rec.meta.get(f"sos.kind.{n}", "scenario")) for n in family_names(rec)}


def _design_scenario(rec: Recording, name: str) -> int | None:
    """``sos.scenario.NAME``, else the scenario field its sets share (0 = not set: None)."""
    try:
        return int(str(rec.meta[f"sos.scenario.{name}"]))
    except (KeyError, ValueError):
        pass
    sc = {int(getattr(m, "scenario", 0)) for m in rec.sets.get(name, ())}
    return sc.pop() if len(sc) == 1 and 0 not in sc else None


@dataclass(frozen=True)
class _OneFamily:
    """A view of a recording with one family as ``sos.family`` (for `recorded_sets`)."""

    meta: dict[str, str]
    sets: Mapping[str, Any]


def family_sets(rec: Recording) -> dict[str, dict[int, tuple[np.ndarray, np.ndarray]]]:
    """name -> index -> (centre (6,), Q (6, 6)) of every usable recorded T_k of each family:
    T_k = {xi : (xi - c)^T Q (xi - c) <= 1} in the v-form (x, y, sin, cos, v, theta')
    (`sos_loop.recorded_sets`, read once per family)."""
    return {n: recorded_sets(cast("Recording", _OneFamily({"sos.family": n}, rec.sets)))
            for n in family_names(rec)}


def guide_length(sets: Mapping[int, tuple[np.ndarray, np.ndarray]]) -> float:
    """Length [m] of a family's guide: sum over k of |c_k - c_{k-1}| of the recorded
    centres' (x, y), in index order (0 when fewer than two sets)."""
    ks = sorted(sets)
    c = np.array([sets[k][0][:2] for k in ks], dtype=float).reshape(-1, 2)
    return float(np.sum(np.linalg.norm(np.diff(c, axis=0), axis=1))) if len(c) > 1 else 0.0


@dataclass(frozen=True)
class FamilyLength:
    """One row of the family-length table.

    name, kind, scenario: the family's (scenario: its design scenario, None if not
    recorded); n: its declared last index (``sos.sets.NAME``, None if not declared);
    recorded: how many of its sets the recording holds; length_m: its guide's length [m]
    (`guide_length`); sets_per_m: n / length_m [1/m]; paper, paper_n: the paper's family of
    the same role and its number of sets (None: the paper has none)."""

    name: str
    kind: str
    scenario: int | None
    n: int | None
    recorded: int
    length_m: float
    sets_per_m: float
    paper: str | None
    paper_n: int | None


def _declared(rec: Recording, name: str) -> int | None:
    raw = rec.meta.get(f"sos.sets.{name}" if is_multi_family(rec) else "sos.sets")
    try:
        return int(str(raw))
    except (TypeError, ValueError):
        return None


def family_lengths(rec: Recording) -> list[FamilyLength]:
    """Our families (design order), each with the paper's family of the same role: by name
    (`PAPER_FAMILY_LENGTHS`), else a scenario sequence of scenario i is the paper's T^i;
    then the paper's families no recorded family matches (n, recorded: None, 0)."""
    paper = {ours: (p, n) for ours, p, _kind, _sc, n in PAPER_FAMILY_LENGTHS}
    kinds, sets = family_kinds(rec), family_sets(rec)
    rows: list[FamilyLength] = []
    matched: set[str] = set()
    for name in family_names(rec):
        sc = _design_scenario(rec, name)
        key = name if name in paper else (f"T{sc}" if kinds[name] == "scenario" else "")
        p, pn = paper.get(key, (None, None))
        if p is not None:
            matched.add(key)
        n, s = _declared(rec, name), sets.get(name, {})
        length = guide_length(s)
        count = n if n is not None else max(s, default=0)
        rows.append(FamilyLength(name, kinds[name], sc, n, len(rec.sets.get(name, ())), length,
                                 count / length if length > 0 else math.nan, p, pn))
    for ours, p, kind, sc, pn in PAPER_FAMILY_LENGTHS:
        if ours not in matched:
            rows.append(FamilyLength("", kind, sc, None, 0, math.nan, math.nan, p, pn))
    return rows


def family_table_markdown(rec: Recording) -> list[str]:
    """Markdown lines: the family-length table (ours next to the paper's) with sets per
    metre of each family's guide."""
    def num(x: float | int | None, fmt: str = "{}") -> str:
        return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) \
            else fmt.format(x)

    lines = ["## SOS families: lengths against the paper's (seed 000 section 6)", "",
             "| family | kind | scenario | sets n (ours) | recorded | guide length [m] "
             "| sets per metre [1/m] | paper's family | paper's n |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in family_lengths(rec):
        lines.append(
            f"| {r.name or '—'} | {_KIND_NAME.get(r.kind, r.kind)} | {num(r.scenario, 'O{}')} "
            f"| {num(r.n)} | {r.recorded if r.name else '—'} | {num(r.length_m, '{:.2f}')} "
            f"| {num(r.sets_per_m, '{:.2f}')} | {r.paper or '—'} | {num(r.paper_n)} |")
    lines += ["", "n is the index of the family's last set (T_1..T_n after T_0, as the "
              "paper counts); the guide length is the sum of |c_k - c_(k-1)| over the "
              "recorded centres' (x, y). The paper gives no guide lengths.", ""]
    return lines


# --------------------------------------------------------------------------- zones


def switching_zone(families: Iterable[object], kinds: Mapping[str, str]) -> np.ndarray:
    """The GREY ZONE of Fig. 6: True (bool (N,)) at the steps whose claimed family
    (``families``, the steps' ``family`` column) is of kind "switch" in ``kinds``."""
    return np.array([kinds.get(str(f)) == "switch" for f in families], dtype=bool)


def zone_intervals(t: np.ndarray, mask: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """The maximal runs of consecutive True samples of ``mask`` as [t_first, t_last + dt)
    intervals [s] (sample i stands for its period [t_i, t_i + dt))."""
    t, m = np.asarray(t, dtype=float), np.asarray(mask, dtype=bool)
    edges = np.flatnonzero(np.diff(np.r_[0, m.astype(np.int8), 0]))
    return [(float(t[a]), float(t[b - 1]) + dt) for a, b in zip(edges[::2], edges[1::2],
                                                                strict=True)]


def _period(t: np.ndarray) -> float:
    d = np.diff(np.asarray(t, dtype=float))
    return float(np.median(d)) if d.size else 0.0


def _scenario_periods(rec: Recording, t_end: float) -> list[tuple[float, float, int]]:
    """(from [s], to [s], scenario in force) from `scenario_schedule`."""
    starts, scen = scenario_schedule(rec)
    ts = [0.0] + [max(float(s) * 1e-9, 0.0) for s in starts[1:]]
    out = [(a, ts[i + 1] if i + 1 < len(ts) else t_end, int(s))
           for i, (a, s) in enumerate(zip(ts, scen, strict=True))]
    return [p for p in out if p[1] > p[0]]


def _styles(rec: Recording) -> dict[str, tuple[str, str]]:
    """name -> (colour, line style), one colour per family (`_STYLES`)."""
    seen: dict[str, int] = {}
    out = {}
    for n, kind in family_kinds(rec).items():
        cols, ls = _STYLES.get(kind, ((pal.UNUSED_SET_COLOR,), "-"))
        j = seen[kind] = seen.get(kind, -1) + 1
        out[n] = (cols[j % len(cols)], ls)
    return out


# --------------------------------------------------------------------------- figures


def _event_times(rec: Recording, kind: str) -> list[float]:
    ev = rec.events()
    return sorted(float(t) for t, k in zip(ev["t"], ev["kind"], strict=True)
                  if k == kind) if len(ev) else []


def scenario_requests(rec: Recording, t_end: float) -> list[tuple[float, float, int | None]]:
    """(requested at [s], made at [s], scenario) of every recorded change after t = 0: a
    change is requested at the first ``scenario_deferred`` event since the previous change
    (else at the change itself); a deferral after the last change is a request still
    pending at ``t_end`` (scenario None: the events do not carry it as a number)."""
    periods = _scenario_periods(rec, t_end)
    deferred = _event_times(rec, "scenario_deferred")
    out: list[tuple[float, float, int | None]] = []
    for (a, _b, s), (prev_a, _, _) in zip(periods[1:], periods, strict=False):
        asked = [t for t in deferred if prev_a < t <= a]
        out.append((asked[0] if asked else a, a, s))
    last = periods[-1][0] if periods else -math.inf
    pending = [t for t in deferred if t > last]
    if pending:
        out.append((pending[0], t_end, None))
    return out


def scenario_figure(rec: Recording, name: str) -> Figure:
    """Seed 000 Fig. 2: sc(t) in force and requested, deferred requests marked."""
    st = rec.states(fs.first_robot(rec)[0])
    t_end = float(st["t"].max()) if len(st) else 0.0
    periods = _scenario_periods(rec, t_end)
    deferred, forced = (_event_times(rec, k) for k in ("scenario_deferred",
                                                        "scenario_inadmissible"))
    fig, ax = fs.new_figure(figsize=(7.6, 2.6))
    xs = [p[0] for p in periods] + [t_end]
    ys = [p[2] for p in periods]
    ax.step(xs, ys + ys[-1:], "k", where="post", lw=1.5, label="sc(t) in force")
    req = [(a, s) for a, _made, s in scenario_requests(rec, t_end) if s is not None]
    req_x, req_y = [xs[0], *[a for a, _ in req]], [ys[0], *[s for _, s in req]]
    ax.step(req_x + [t_end], req_y + req_y[-1:], color="tab:orange", ls="--", lw=1.1,
            where="post", label="sc(t) requested")
    for t in deferred:
        j = int(np.searchsorted(req_x, t, side="right")) - 1
        ax.plot(t, req_y[max(j, 0)], "v", color="tab:orange", ms=7, zorder=5,
                label="request deferred (not admissible yet)" if t == deferred[0]
                else "_nolegend_")
    for t in forced:
        ax.axvline(t, color="r", lw=1, label="change forced (inadmissible)"
                   if t == forced[0] else "_nolegend_")
    for a, _b, s in periods[1:]:
        ax.annotate(f"t={a:g} s", (a, s), xytext=(3, 4), textcoords="offset points",
                    fontsize=7)
    scen = sorted({int(s) for s in ys} | {int(s) for s in req_y}
                  | set(rec.world.scenarios if rec.world is not None else ()))
    ax.set_yticks(scen)
    ax.set_ylim(min(scen) - 0.5, max(scen) + 0.6)
    ax.set_xlim(0.0, max(t_end, 1e-9))
    ax.set_xlabel(fs.TIME)
    ax.set_ylabel("scenario sc(t) [-]")
    ax.set_title(f"{name}: obstacle scenario switchings", fontsize=10)
    fs.legend_outside(ax)
    return fig


def _ordinal(n: int) -> str:
    return {1: "every set", 2: "every 2nd", 3: "every 3rd"}.get(n, f"every {n}th")


def path_figure(rec: Recording, name: str) -> Figure:
    """Seed 000 Fig. 3: every family's T_k projected on (x, y) (every n-th set, one colour
    per family), every scenario's boxes, start, goal, the path and the change times."""
    from oatrace.analysis.report import _draw_world

    robot, _ = fs.first_robot(rec)
    st, steps = rec.states(robot), rec.steps(robot)
    kinds, styles, sets = family_kinds(rec), _styles(rec), family_sets(rec)
    drawn: dict[str, tuple[list[np.ndarray], list[int], int]] = {}
    for fam in family_names(rec):
        ks = sorted(sets.get(fam, {}))
        every = max(1, math.ceil(len(ks) / EVERY_MAX))
        pick = set(ks[::every]) | set(ks[-1:])
        outlines = [ellipse_2d(c, np.linalg.inv(Q), (0, 1), n=72)
                    for k, (c, Q) in sorted(sets.get(fam, {}).items()) if k in pick]
        drawn[fam] = ([b for b in outlines if b is not None], ks, every)
    p = st[["x", "y"]].to_numpy()
    pts = [p, *[b for bs, _, _ in drawn.values() for b in bs]]
    if rec.world is not None:
        pts.append(np.array([rec.world.lower[:2], rec.world.upper[:2]], dtype=float))
    lo, hi = fs.extent(pts)
    fig, ax = fs.new_figure(figsize=fs.map_figsize(lo, hi, width=5.4, legend=2.8))
    fs.fit_map(ax, lo, hi, margin=0.03)
    if rec.world is not None:
        _draw_world(ax, rec.world)
    for fam, (bs, ks, every) in drawn.items():
        if not bs:
            continue
        col, ls = styles[fam]
        ax.add_collection(LineCollection(
            bs, colors=col, linestyles=ls, lw=0.9 if ls == ":" else 0.6, alpha=0.8, zorder=2,
            label=f"{fam}: {_KIND_NAME.get(kinds[fam], kinds[fam])}, {len(ks)} sets "
                  f"T_{ks[0]}..T_{ks[-1]} ({_ordinal(every)} drawn)"))
    ax.plot(p[:, 0], p[:, 1], "k.-", ms=2, lw=1, label="trajectory (plant)", zorder=4)
    ax.set_xlabel(fs.quantity("x"))
    ax.set_ylabel(fs.quantity("y"))
    ax.set_title(f"{name}: path under time-varying obstacles, the families' T_k", fontsize=10)
    fs.legend_outside(ax)
    notes = _change_notes(rec, st, steps, p)
    for ann in fs.place_labels(fig, ax, notes, avoid=p, step=10.0):
        ann.remove()  # placed once so that the layout makes room; placed again in it
    fs.place_labels(fig, ax, notes, avoid=p, step=10.0)
    return fig


def _change_notes(rec: Recording, st: Any, steps: Any, p: np.ndarray
                  ) -> list[tuple[str, Sequence[float]]]:
    """Map labels at the robot's position: each scenario change ("t=56 s: O1→O2") and each
    change of the family in use ("t=69 s: → SW21"), one label per time."""
    if not len(st):
        return []
    ts = st["t"].to_numpy(dtype=float)
    notes: dict[float, list[str]] = {}
    sc = rec.scenarios()
    for t, s, prev in zip(sc["t"], sc["scenario"], sc["previous"], strict=True):
        if t > 0:
            notes.setdefault(float(t), []).append(f"O{prev}→O{s}")
    if len(steps):
        fam = steps["family"].astype(str).to_numpy()
        for i in np.flatnonzero(fam[1:] != fam[:-1]) + 1:
            notes.setdefault(float(steps["t"].iloc[i]), []).append(f"→ {fam[i]}")
    return [(f"t={t:g} s: " + ", ".join(txt), p[int(np.argmin(np.abs(ts - t)))])
            for t, txt in sorted(notes.items())]


def membership_figure(rec: Recording, name: str) -> Figure:
    """Seed 000 Fig. 6: k(t) by the family in use, the grey zone (`switching_zone`) and the
    periods of the later scenarios shaded; below, the levels of the state in T_k(t)."""
    robot, _ = fs.first_robot(rec)
    st, steps = rec.states(robot), rec.steps(robot)
    kinds, styles = family_kinds(rec), _styles(rec)
    t = steps["t"].to_numpy(dtype=float)
    t_end = float(st["t"].max()) if len(st) else (float(t[-1]) if len(t) else 0.0)
    fig, (a1, a2) = fs.new_figure(2, 1, figsize=(8.4, 5.2), sharex=True)
    _shade(rec, a1, t, steps["family"].astype(str).to_numpy(), kinds, t_end)
    a1.step(t, steps["k"], color="0.55", lw=0.6, where="post", label="k(t)", zorder=2)
    fams = steps["family"].astype(str).to_numpy()
    for fam in [f for f in family_names(rec) if f in set(fams)] + sorted(
            set(fams) - set(family_names(rec))):
        m = fams == fam
        col = styles.get(fam, (pal.UNUSED_SET_COLOR, "-"))[0]
        a1.plot(t[m], steps["k"].to_numpy()[m], "o" if kinds.get(fam) != "switch" else "s",
                ms=2.6, ls="none", color=col, zorder=3,
                label=f"{fam} ({_KIND_NAME.get(kinds.get(fam, ''), 'not recorded')})"
                if fam else "(no family)")
    a1.set_ylabel("set index k(t) [-]")
    a1.set_title(f"{name}: set-membership signal k(t) in the family in use", fontsize=10)
    fs.legend_outside(a1)
    _shade(rec, a2, t, fams, kinds, t_end, legend=False)
    a2.plot(t, steps["level"], "b.", ms=3, label="level of ξ(t) in T_k(t)")
    ev = sos_step_admissible(rec).evidence
    if ev is not None and len(ev):
        a2.plot(ev["t"], ev["plant_successor_level"], "m.", ms=3,
                label="level of the plant successor in T_k(t)-1")
    a2.axhline(1.0, color="r", ls="--", lw=0.8, label="level 1 (set boundary)")
    a2.set_ylabel("level [-]")
    a2.set_xlabel(fs.TIME)
    a2.set_xlim(0.0, max(t_end, 1e-9))
    fs.legend_outside(a2)
    return fig


def _shade(rec: Recording, ax: Axes, t: np.ndarray, fams: np.ndarray,
           kinds: Mapping[str, str], t_end: float, legend: bool = True) -> None:
    """The light band of every later scenario in force, a hatched band while a requested
    change waits (`scenario_requests`) and the grey zone (`switching_zone`)."""
    first = rec.world.scenarios[0] if rec.world is not None and rec.world.scenarios else None
    scen = list(rec.world.scenarios) if rec.world is not None else []
    seen: set[int] = set()
    for a, b, s in _scenario_periods(rec, t_end):
        if first is not None and s != first:
            c = pal.SCENARIO_COLORS[scen.index(s) % len(pal.SCENARIO_COLORS)] if s in scen \
                else "0.8"
            ax.axvspan(a, b, color=c, alpha=0.12, lw=0, zorder=0,
                       label=f"O{s} in force" if legend and s not in seen else "_nolegend_")
            seen.add(s)
    waits = [(a, b) for a, b, _s in scenario_requests(rec, t_end) if b > a]
    for j, (a, b) in enumerate(waits):
        ax.axvspan(a, b, fc="none", ec="0.7", hatch="//", lw=0, zorder=0,
                   label="a requested change waits (deferred)" if legend and j == 0
                   else "_nolegend_")
    for j, (a, b) in enumerate(zone_intervals(t, switching_zone(fams, kinds), _period(t))):
        ax.axvspan(a, b, color="0.45", alpha=0.3, lw=0, zorder=1,
                   label="grey zone: on a switching family" if legend and j == 0
                   else "_nolegend_")


__all__ = [
    "EVERY_MAX", "PAPER_FAMILY_LENGTHS", "FamilyLength", "family_kinds", "family_lengths",
    "family_names", "family_sets", "family_table_markdown", "guide_length", "is_multi_family",
    "membership_figure", "path_figure", "scenario_figure", "scenario_requests",
    "switching_zone", "zone_intervals",
]
