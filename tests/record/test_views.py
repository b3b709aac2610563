"""The views designed for their readers (issue 15, item 1), on the committed recordings.

Each committed recording is replayed by ``oatrace view`` into an .rrd and read back: one
entity per set family with per-strip colours of the family's kind (the report's and
Foxglove's colour), obstacles that follow the scenario, a trail that grows, a y-up map
with rulers, collapsed side panels, time series over the whole run, units in every panel
name, and no set-index panel for a family that claims none. What these look like in a
browser is tests/browser.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun", reason="rerun-sdk (the `viewer` extra) is not installed")

from oatrace.record.reader import load  # noqa: E402
from oatrace.record.view import view  # noqa: E402
from oatrace.trace import FAMILY_KINDS, SetTheoreticParams  # noqa: E402
from oatrace.trace import palette as pal  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
NAMES = ("franze2015-lti", "lti-single", "vpc2020-omega1")


@pytest.fixture(scope="module")
def rrds(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("views")
    return {n: Path(view(str(ROOT / "recordings" / f"{n}.mcap"), rrd_out=str(out / f"{n}.rrd")))
            for n in NAMES}


def _chunks(path: Path, *, blueprint: bool = False) -> list:
    reader = rr.chunk.RrdReader(str(path))
    return list(reader.stream(store=reader.blueprints()[0] if blueprint else None))


def _column(path: Path, entity: str, name: str, *, static: bool = False) -> list:
    rows: list = []
    for c in _chunks(path):
        if c.entity_path == entity and c.is_static == static:
            b = c.to_record_batch()
            if name in b.schema.names:
                rows += b.column(name).to_pylist()
    return rows


def _rgb(packed: int) -> tuple[int, int, int]:
    """(r, g, b) of rerun's packed 0xRRGGBBAA colour."""
    return (packed >> 24) & 0xFF, (packed >> 16) & 0xFF, (packed >> 8) & 0xFF


def _views(path: Path) -> dict[str, dict[str, list]]:
    """Blueprint entity (view id, panel) -> {component: values}."""
    out: dict[str, dict[str, list]] = {}
    for c in _chunks(path, blueprint=True):
        b = c.to_record_batch()
        out.setdefault(c.entity_path, {}).update(
            {n: b.column(n).to_pylist()[0] for n in b.schema.names if ":" in n})
    return out


def _kinds(name: str) -> dict[str, str]:
    rec = load(str(ROOT / "recordings" / f"{name}.mcap"))
    p = next(iter(rec.models.values())).params
    assert isinstance(p, SetTheoreticParams) and p.switching is not None
    return {f.name: f.kind for f in p.switching.families}


def test_one_colour_per_family_kind_in_the_palette_and_the_report():
    from oatrace.analysis.report import _KIND_STYLE

    assert set(pal.FAMILY_KIND_COLORS) == set(FAMILY_KINDS)
    assert len(set(pal.FAMILY_KIND_COLORS.values())) == len(FAMILY_KINDS)
    assert {k: v[0] for k, v in _KIND_STYLE.items()} == pal.FAMILY_KIND_COLORS


def test_each_family_is_one_entity_in_its_kind_colour(rrds):
    path = rrds["franze2015-lti"]
    kinds = _kinds("franze2015-lti")
    rec = load(str(ROOT / "recordings" / "franze2015-lti.mcap"))
    ents = {c.entity_path for c in _chunks(path)}
    families = {e for e in ents if e.startswith("/map/sets/")}
    assert families == {f"/map/sets/{f}" for f in rec.sets} and len(families) == 10
    total = 0
    for fam, sets in rec.sets.items():
        [strips] = _column(path, f"/map/sets/{fam}", "LineStrips2D:strips", static=True)
        [colors] = _column(path, f"/map/sets/{fam}", "LineStrips2D:colors", static=True)
        [labels] = _column(path, f"/map/sets/{fam}", "LineStrips2D:labels", static=True)
        assert len(strips) == len(colors) == len(labels) == len(sets)
        assert labels == [f"{fam} k={s.index}" for s in sorted(sets, key=lambda s: s.index)]
        want = pal.rgba255(pal.FAMILY_KIND_COLORS[kinds[fam]])[:3]
        assert {_rgb(c) for c in colors} == {want}
        alphas = [c & 0xFF for c in colors]
        assert alphas == sorted(alphas, reverse=True) and alphas[0] > alphas[-1]
        total += len(strips)
    assert total == sum(len(v) for v in rec.sets.values()) > 2000  # every set, 10 entities


def test_the_active_set_is_drawn_in_its_family_kind_colour(rrds):
    path = rrds["franze2015-lti"]
    kinds = _kinds("franze2015-lti")
    labels = _column(path, "/map/active_set", "LineStrips2D:labels")
    colors = _column(path, "/map/active_set", "LineStrips2D:colors")
    assert len(labels) > 10
    seen = set()
    for lab, col in zip(labels, colors, strict=True):
        fam = lab[0].split(" k=")[0]
        seen.add(kinds[fam])
        assert _rgb(col[0]) == pal.rgba255(pal.FAMILY_KIND_COLORS[kinds[fam]])[:3]
        assert col[0] & 0xFF == 255  # opaque: only the active set is emphasised
    steps = load(str(ROOT / "recordings" / "franze2015-lti.mcap")).steps("robot0")
    assert seen == {kinds[f] for f in set(steps["family"])} and len(seen) >= 2


def test_obstacles_appear_and_disappear_with_their_scenario(rrds):
    path = rrds["franze2015-lti"]
    rec = load(str(ROOT / "recordings" / "franze2015-lti.mcap"))
    t = [int(x.value) for x in _column(path, "/map/obstacles", "sim_time")]
    labels = _column(path, "/map/obstacles", "LineStrips2D:labels")
    sc = rec.scenarios()
    assert t == [int(x) for x in sc["t_ns"]]  # 0, 56 s, 150 s
    assert rec.world is not None
    for row, s in zip(labels, sc["scenario"], strict=True):
        assert row == [o.name for o in rec.world.obstacles if o.scenario == s]
    # nothing drawn static: a box shared by two scenarios is never drawn twice
    assert not _column(path, "/map/obstacles", "LineStrips2D:strips", static=True)


@pytest.mark.parametrize("name", NAMES)
def test_the_trail_grows_with_time(rrds, name):
    rows = _column(rrds[name], "/map/trail", "LineStrips2D:strips")
    n = len(load(str(ROOT / "recordings" / f"{name}.mcap")).states("robot0"))
    lengths = [len(r[0]) if r else 0 for r in rows]
    assert len(rows) == n and lengths == sorted(lengths) and lengths[-1] == n
    last = np.asarray(rows[-1][0])
    st = load(str(ROOT / "recordings" / f"{name}.mcap")).states("robot0")
    np.testing.assert_allclose(last, st[["x", "y"]].to_numpy())


@pytest.mark.parametrize("name", NAMES)
def test_maps_are_y_up_with_named_rulers_on_white(rrds, name):
    [xyz] = _column(rrds[name], "/map", "ViewCoordinates:xyz", static=True)
    assert xyz == rr.components.ViewCoordinates.RUB.as_arrow_array().to_pylist()
    views = _views(rrds[name])
    [m] = [v for k, v in views.items() if v.get("ViewBlueprint:display_name") == ["Map [m]"]]
    [mid] = [k for k, v in views.items() if v is m]
    assert views[f"{mid}/Rulers"] == {"Rulers:visible": [True], "Rulers:name_x": ["x [m]"],
                                      "Rulers:name_y": ["y [m]"]}
    assert views[f"{mid}/Background"]["Background:color"] == [0xFFFFFFFF]


@pytest.mark.parametrize("name", NAMES)
def test_panels_name_their_units_and_time_series_show_the_whole_run(rrds, name):
    views = _views(rrds[name])
    panels = {k: v for k, v in views.items() if "ViewBlueprint:display_name" in v}
    assert len(panels) >= 6
    for vid, v in panels.items():
        [title] = v["ViewBlueprint:display_name"]
        if v["ViewBlueprint:class_identifier"] != ["TextLog"]:
            assert re.search(r"\[[^\]]+\]", title), title
        if v["ViewBlueprint:class_identifier"] == ["TimeSeries"]:
            assert views[f"{vid}/TimeAxis"]["TimeAxis:view_range"] == [{"start": None,
                                                                         "end": None}]
            [rng] = views[f"{vid}/VisibleTimeRanges"]["VisibleTimeRanges:ranges"]
            assert rng["range"] == {"start": None, "end": None}, title
    # one panel never mixes units: the states are split by unit
    titles = [v["ViewBlueprint:display_name"][0] for v in panels.values()]
    assert not any(t.startswith("State ") or t == "State" for t in titles)


@pytest.mark.parametrize("name", NAMES)
def test_side_panels_start_collapsed(rrds, name):
    views = _views(rrds[name])
    collapsed = 2  # rerun's PanelState.Collapsed
    assert views["/blueprint_panel"]["PanelBlueprint:state"] == [collapsed]
    assert views["/selection_panel"]["PanelBlueprint:state"] == [collapsed]
    assert views["/time_panel"]["TimePanelBlueprint:state"] == [collapsed]


def test_no_panel_means_nothing_for_the_family(rrds):
    def titles(name: str) -> set[str]:
        return {v["ViewBlueprint:display_name"][0] for v in _views(rrds[name]).values()
                if "ViewBlueprint:display_name" in v}

    def ents(name: str) -> set[str]:
        return {c.entity_path for c in _chunks(rrds[name])}

    # the VPC claims no set index (k = -1): no k panel, no k data, no active set
    assert not any("Set index" in t for t in titles("vpc2020-omega1"))
    assert not {"/plots/membership/k", "/map/active_set"} & ents("vpc2020-omega1")
    assert any("Set index" in t for t in titles("lti-single"))
    # one scenario: no scenario panel; two: a scenario panel
    assert not any("Scenario" in t for t in titles("lti-single"))
    assert any("Scenario" in t for t in titles("franze2015-lti"))


def test_vpc_features_use_the_report_colours_and_do_not_overprint(rrds):
    path = rrds["vpc2020-omega1"]
    for kind in ("initial", "desired"):
        [colors] = _column(path, f"/image/{kind}", "Points2D:colors", static=True)
        assert {_rgb(c) for c in colors} == {pal.rgba255(pal.FEATURE_COLORS[kind])[:3]}
        assert _column(path, f"/image/{kind}", "Points2D:show_labels", static=True) == [[False]]
    assert _column(path, "/map/goal_camera", "Arrows2D:show_labels", static=True) == [[False]]
    [xyz] = _column(path, "/image", "ViewCoordinates:xyz", static=True)
    assert xyz == rr.components.ViewCoordinates.RUB.as_arrow_array().to_pylist()
    # the clearance margin's "no obstacle ahead" (1e9) is not plotted
    vals = np.concatenate(_column(path, "/plots/vpc/clearance_margin", "Scalars:scalars"))
    assert np.nanmax(vals) < 1e8
