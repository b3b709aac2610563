"""The rerun view per controller family: chosen by ``RunMeta.extra["controller"]``.

``rerun_entities.json`` holds, for each committed recording replayed by ``oatrace view``,
its entity paths with their component columns, and its blueprint panels ("name @
origin"). Regenerated when the views were redesigned for their readers (one entity per
set family, time-varying obstacles, y-up map, units in the panel names): a change of it
is a change of what a reader sees, to be looked at in the browser (tests/browser).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

rr = pytest.importorskip("rerun", reason="rerun-sdk (the `viewer` extra) is not installed")

from oatrace.record.reader import iter_messages  # noqa: E402
from oatrace.record.rerun_sink import RerunRecorder  # noqa: E402
from oatrace.record.rerun_views import FAMILY_VIEWS, FamilyView, Panels  # noqa: E402
from oatrace.record.view import view  # noqa: E402
from oatrace.trace import Message, RunMeta, World  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = json.loads((Path(__file__).with_name("rerun_entities.json")).read_text())
TIMELINES = {"sim_time", "log_time"}
SET_THEORETIC_PANEL = "Set index k and target k [-] (Fig. 6) @ /plots/membership"
VPC_PANELS = {"Image plane: features (Y, X) [normalised, -] @ /image",
              "Clearance margin [m] @ /plots/vpc"}


def entities(path: Path) -> dict[str, str]:
    """Entity path -> its component columns, space-separated, sorted."""
    out: dict[str, set[str]] = {}
    for c in rr.chunk.RrdReader(str(path)).stream():
        ent = c.entity_path
        names = c.to_record_batch().schema.names
        out.setdefault(ent, set()).update(
            n for n in names if n != "rerun.controls.RowId" and n not in TIMELINES
        )
    return {k: " ".join(sorted(v)) for k, v in sorted(out.items())}


def panels(path: Path) -> list[str]:
    """The blueprint's views as "display name @ origin", sorted."""
    reader = rr.chunk.RrdReader(str(path))
    out = []
    for c in reader.stream(store=reader.blueprints()[0]):
        b = c.to_record_batch()
        if "ViewBlueprint:display_name" in b.schema.names:
            name = b.column("ViewBlueprint:display_name").to_pylist()[0][0]
            origin = b.column("ViewBlueprint:space_origin").to_pylist()[0][0]
            out.append(f"{name} @ {origin}")
    return sorted(out)


_KINDS = {1: "Tabs", 2: "Horizontal", 3: "Vertical", 4: "Grid"}


def layout(path: Path) -> str:
    """The blueprint's tree of containers and views, e.g. ``Horizontal[3:2](Map [m], ...)``:
    container kind, its column or row shares, its contents in order (views by name)."""
    reader = rr.chunk.RrdReader(str(path))
    views: dict[str, str] = {}
    containers: dict[str, tuple[str, list[float], list[str]]] = {}

    def first(b: Any, col: str) -> list:
        return b.column(col).to_pylist()[0] if col in b.schema.names else []

    for c in reader.stream(store=reader.blueprints()[0]):
        b = c.to_record_batch()
        cols = set(b.schema.names)
        ent = c.entity_path.lstrip("/")
        if "ViewBlueprint:display_name" in cols:
            views[ent] = first(b, "ViewBlueprint:display_name")[0]
        if "ContainerBlueprint:container_kind" in cols:
            shares = first(b, "ContainerBlueprint:col_shares") or first(
                b, "ContainerBlueprint:row_shares")
            containers[ent] = (_KINDS[first(b, "ContainerBlueprint:container_kind")[0]],
                               shares, first(b, "ContainerBlueprint:contents"))
    inner = {x for _, _, contents in containers.values() for x in contents}

    def show(ent: str) -> str:
        if ent in views:
            return views[ent]
        kind, shares, contents = containers[ent]
        ratio = f"[{':'.join(f'{x:g}' for x in shares)}]" if shares else ""
        return f"{kind}{ratio}({', '.join(show(x) for x in contents)})"

    (root,) = [e for e in containers if e not in inner]
    return show(root)


def events(path: Path) -> list[str]:
    return [
        x
        for c in rr.chunk.RrdReader(str(path)).stream()
        if c.entity_path == "/events"
        for row in c.to_record_batch().column("TextLog:text").to_pylist()
        for x in row
    ]


def write(path: Path, meta: RunMeta, msgs: list[Message]) -> Path:
    with RerunRecorder(str(path)) as sink:
        sink.open(meta)
        for m in msgs:
            sink.write(m)
    return path


def with_family(meta: RunMeta, family: str) -> RunMeta:
    return replace(meta, extra={**meta.extra, "controller": family})


def test_every_view_is_a_family_view():
    assert set(FAMILY_VIEWS) == {"settheoretic-lti", "settheoretic-switching", "vpc", "defoort",
                                 "li2005"}
    assert all(issubclass(cls, FamilyView) for cls in FAMILY_VIEWS.values())


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_committed_recordings_keep_their_entities_and_panels(name, tmp_path):
    out = Path(view(str(ROOT / "recordings" / f"{name}.mcap"), rrd_out=str(tmp_path / "v.rrd")))
    assert entities(out) == GOLDEN[name]["entities"]
    assert panels(out) == GOLDEN[name]["panels"]
    assert layout(out) == GOLDEN[name]["layout"]
    assert not any("no rerun view" in e for e in events(out))


def test_small_run_draws_its_sets_and_an_unknown_family_only_the_generic_view(
    small_run, tmp_path
):
    meta, msgs, _ = small_run
    assert meta.extra["controller"] == "settheoretic-lti"
    own = write(tmp_path / "own.rrd", meta, msgs)
    ents = set(entities(own))
    assert "/map/sets/scenario0" in ents and "/map/active_set" in ents
    assert SET_THEORETIC_PANEL in panels(own)

    other = write(tmp_path / "other.rrd", with_family(meta, "mystery"), msgs)
    generic = set(entities(other))
    assert not any(e.startswith("/map/sets/") for e in generic)
    # the generic part is all there: everything but the family's entities
    assert generic == {e for e in ents if not e.startswith("/map/sets/")}
    assert SET_THEORETIC_PANEL not in panels(other)
    assert any("no rerun view for controller family 'mystery'" in e for e in events(other))


def test_the_view_follows_the_family_not_the_message_content(tmp_path):
    """VPC messages (landmark, features, margins) under another family get no VPC view."""
    contents = iter_messages(str(ROOT / "recordings" / "vpc2020-omega1.mcap"))
    msgs = list(contents.messages)
    meta = RunMeta(experiment="vpc", seed=0, config_toml="", config_hash="",
                   extra={"controller": "settheoretic-lti"})
    out = write(tmp_path / "vpc-as-lti.rrd", meta, msgs)
    ents = set(entities(out))
    vpc_only = {e for e in GOLDEN["vpc2020-omega1"]["entities"]
                if e.startswith(("/image", "/plots/vpc")) or e in ("/map/landmark",
                                                                    "/map/goal_camera")}
    assert vpc_only and not vpc_only & ents
    assert "/plots/state/x" in ents and "/map/obstacles" in ents and "/map/safety" in ents
    assert not VPC_PANELS & set(panels(out))


class _MarkerView(FamilyView):
    """A family view of a test family: marks the world's centre, adds one panel."""

    def static(self, msg: Message) -> None:
        if isinstance(msg, World):
            centre = 0.5 * (np.asarray(msg.lower) + np.asarray(msg.upper))
            self.canvas.static("map/marker", rr.Points2D([centre[:2]]))

    def panels(self) -> Panels:
        return Panels(top=(rr.blueprint.TextLogView(name="Marker log", origin="/events"),))


def test_a_new_family_is_one_view_and_one_table_entry(small_run, tmp_path, monkeypatch):
    monkeypatch.setitem(FAMILY_VIEWS, "marker", _MarkerView)
    meta, msgs, _ = small_run
    out = write(tmp_path / "marker.rrd", with_family(meta, "marker"), msgs)
    ents = set(entities(out))
    assert "/map/marker" in ents and not any(e.startswith("/map/sets/") for e in ents)
    assert "Marker log @ /events" in panels(out)
    assert not any("no rerun view" in e for e in events(out))


@pytest.mark.parametrize("name", ["defoort-five-robots", "li2005-manipulator"])
def test_multi_robot_and_manipulator_views_name_units_and_have_no_k_panel(name):
    titles = [p.split(" @ ")[0] for p in GOLDEN[name]["panels"]]
    assert all("[" in t and t.rstrip().endswith("]") for t in titles if t != "Events"), titles
    assert SET_THEORETIC_PANEL not in GOLDEN[name]["panels"]
    assert not any(e.startswith("/plots/membership") for e in GOLDEN[name]["entities"])
