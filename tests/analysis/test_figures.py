"""The report figures of every committed recording follow the shared style.

Checked from the matplotlib artists, not from pixels: units on every axis label, legends
that name every labelled artist and sit outside the data, map labels that do not collide,
equal-aspect maps fitted to the data, bounds drawn.
"""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.collections import Collection
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from oatrace.analysis import _figstyle as fs
from oatrace.analysis.report import build_figures
from oatrace.record import load

ROOT = Path(__file__).resolve().parents[2]
RECORDINGS = ("lti-single", "franze2015-lti", "vpc2020-omega1", "vpc2020-omega2",
              "vpc2020-omega3")
MAPS = ("fig_path.png", "fig_vpc_map.png")
UNIT = re.compile(r"\[[^\[\]]+\]$")


@pytest.fixture(scope="module", params=RECORDINGS)
def report(request, tmp_path_factory):
    path = ROOT / "recordings" / f"{request.param}.mcap"
    rec = load(path)
    figs = build_figures(rec, str(path))
    out = tmp_path_factory.mktemp(request.param)
    for name, fig in figs.items():
        fs.save(fig, out / name)  # lays every figure out as the report does
    return request.param, rec, figs, out


def _axes(figs):
    for name, fig in figs.items():
        for ax in fig.axes:
            if ax.get_visible():
                yield name, fig, ax


def _labelled(ax) -> list:
    """Artists of ``ax`` that carry a legend label."""
    kids = [a for a in ax.get_children()
            if isinstance(a, Line2D | Patch | Collection) and a is not ax.patch
            and a not in ax.spines.values()]
    return [a for a in kids if a.get_label() and not a.get_label().startswith("_")]


def test_every_figure_is_written(report):
    _, _, figs, out = report
    assert len(figs) == 4
    for name in figs:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_axis_label_has_a_unit(report):
    _, _, figs, _ = report
    for name, _fig, ax in _axes(figs):
        y = ax.get_ylabel().strip()
        assert UNIT.search(y), f"{name}: y label {y!r} has no [unit]"
        # stacked panels share x: the label sits on the bottom panel of the column
        xs = [a.get_xlabel().strip() for a in ax.get_shared_x_axes().get_siblings(ax)]
        assert any(UNIT.search(x) for x in xs), f"{name}: x label {xs!r} has no [unit]"


def test_legends_name_every_artist_and_sit_outside_the_data(report):
    _, _, figs, _ = report
    for name, fig, ax in _axes(figs):
        labelled = _labelled(ax)
        leg = ax.get_legend()
        if not labelled:
            continue
        assert leg is not None, f"{name}: {[a.get_label() for a in labelled]} but no legend"
        entries = [t.get_text() for t in leg.get_texts()]
        assert all(e.strip() and not e.startswith("_") for e in entries), (name, entries)
        missing = {a.get_label() for a in labelled} - set(entries)
        assert not missing, f"{name}: labelled artists not in the legend: {missing}"
        r = fig.canvas.get_renderer()
        assert not leg.get_window_extent(r).overlaps(ax.get_window_extent(r)), (
            f"{name}: the legend covers the data")


def test_map_labels_do_not_collide_and_the_map_is_fitted(report):
    stem, rec, figs, _ = report
    (name,) = [n for n in figs if n in MAPS]
    fig = figs[name]
    (ax,) = fig.axes
    r = fig.canvas.get_renderer()
    texts = [t for t in ax.texts if t.get_visible() and t.get_text().strip()]
    boxes = [t.get_window_extent(r) for t in texts]
    for (a, ba), (b, bb) in itertools.combinations(zip(texts, boxes, strict=True), 2):
        assert not ba.overlaps(bb), f"{stem}: {a.get_text()!r} overlaps {b.get_text()!r}"
    axbox = ax.get_window_extent(r)
    for t, b in zip(texts, boxes, strict=True):
        assert axbox.x0 <= b.x0 and b.x1 <= axbox.x1 and axbox.y0 <= b.y0 and b.y1 <= axbox.y1, (
            f"{stem}: {t.get_text()!r} leaves the map")
    assert ax.get_aspect() == 1.0
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    st = rec.states()
    lo = np.array([st["x"].min(), st["y"].min()])
    hi = np.array([st["x"].max(), st["y"].max()])
    assert x0 <= lo[0] and hi[0] <= x1 and y0 <= lo[1] and hi[1] <= y1
    if rec.world is not None and not rec.world.discs:  # set-theoretic: the environment box
        w = rec.world.upper - rec.world.lower
        assert x1 - x0 <= 1.1 * w[0] and y1 - y0 <= 1.1 * w[1]
    else:  # VPC: path, obstacle and landmark with a small margin, not the whole world box
        lm = np.asarray(rec.models["robot0"].params.landmark).reshape(-1, 3)
        assert x1 - x0 <= 1.2 * (max(hi[0], lm[:, 0].max()) - min(lo[0], lm[:, 0].min()))


def test_a_shared_obstacle_is_labelled_once(report):
    stem, rec, figs, _ = report
    if stem != "franze2015-lti":  # no box shared by two scenarios: no merged label
        map_fig = figs.get("fig_path.png") or figs["fig_vpc_map.png"]
        assert not any(" = " in t.get_text() for t in map_fig.axes[0].texts)
        return
    texts = [t.get_text() for t in figs["fig_path.png"].axes[0].texts]
    assert "Ob1_2 = Ob2_2" in texts
    assert not {"Ob1_2", "Ob2_2"} & set(texts)
    t_sw = float(rec.scenarios()["t"].iloc[1])  # the recorded change (requested at 56 s)
    assert any(t.startswith(f"t={t_sw:g} s") for t in texts)


def test_bounds_are_drawn(report):
    stem, rec, figs, _ = report
    inputs = figs["fig_vpc_inputs.png" if stem.startswith("vpc") else "fig_inputs.png"]
    for ax in inputs.axes:
        assert any("bound" in a.get_label() for a in _labelled(ax)), ax.get_ylabel()
    if stem.startswith("vpc"):
        return
    (ax,) = figs["fig_speed.png"].axes
    assert any("bound" in a.get_label() for a in _labelled(ax))
    flat = {round(float(ln.get_ydata()[0]), 9) for ln in ax.lines
            if len(ln.get_ydata()) == 2 and np.ptp(ln.get_ydata()) == 0}  # axhline
    assert flat == {-0.4, 0.4}  # |v_x|, |v_y| <= v_max = 0.4 m/s


def test_vpc_signals_integer_axis_and_terminal_panel(report):
    stem, rec, figs, _ = report
    if not stem.startswith("vpc"):  # the VPC signal panels belong to VPC reports only
        assert "fig_vpc_signals.png" not in figs
        return
    axes = figs["fig_vpc_signals.png"].axes
    (nm,) = [a for a in axes if a.get_ylabel().startswith("$N_m$")]
    top = float(rec.steps()["N_m"].max())
    lo, hi = nm.get_ylim()
    assert lo <= 0 and hi >= top + 1 - 1e-9
    assert all(float(v).is_integer() for v in nm.get_yticks())
    terminal = [a for a in axes if "terminal" in a.get_title(loc="left")]
    imposed = bool(rec.models["robot0"].params.controller.terminal)
    assert len(terminal) == (1 if imposed else 0), stem
