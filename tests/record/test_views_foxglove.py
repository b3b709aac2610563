"""Foxglove scene topics of new recordings (issue 15, item 3), decoded with
``foxglove-schemas-protobuf``.

The messages of committed recordings are recorded again through `McapRecorder` (what a
new run writes; the committed files keep their older scene topics), and every scene
topic is decoded and compared with the recorded numbers, per family: every obstacle kind
(polytopes of the scenario in force, discs with their safety circles), landmarks and the
goal, the sets of each family in its kind's colour, the active set, the growing trail,
the prediction, and poses whose heading is the model's heading state.
"""

from __future__ import annotations

import math
import subprocess
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader

from oatrace.record.mcap_sink import TRAIL_PERIOD_NS, McapRecorder
from oatrace.record.reader import iter_messages, load
from oatrace.trace import ControllerStep, RunMeta, VpcParams
from oatrace.trace import palette as pal

ROOT = Path(__file__).resolve().parents[2]


def _rerecord(name: str, out: Path) -> Path:
    contents = iter_messages(str(ROOT / "recordings" / f"{name}.mcap"))
    info = contents.meta
    meta = RunMeta(experiment=info.get("experiment", name), seed=int(info.get("seed", "0")),
                   config_toml=contents.config_toml or "",
                   config_hash=info.get("config_hash", ""),
                   extra={"controller": info["controller"]})
    with McapRecorder(str(out)) as rec:
        rec.open(meta)
        for m in contents.messages:
            rec.write(m)
    return out


def _scene(path: Path) -> dict[str, list[tuple[int, object]]]:
    """Topic -> [(log time [ns], decoded message)] of the Foxglove topics."""
    out: dict[str, list[tuple[int, object]]] = defaultdict(list)
    with open(path, "rb") as f:
        for schema, channel, m in make_reader(f).iter_messages():
            if schema.name == "foxglove.SceneUpdate":
                out[channel.topic].append((m.log_time, SceneUpdate.FromString(m.data)))
            elif schema.name == "foxglove.PoseInFrame":
                out[channel.topic].append((m.log_time, PoseInFrame.FromString(m.data)))
    return out


def _rgb(c) -> tuple[float, float, float]:
    return (round(c.r, 4), round(c.g, 4), round(c.b, 4))


def _want(hex_color: str) -> tuple[float, float, float]:
    r, g, b, _ = pal.rgba01(hex_color)
    return (round(r, 4), round(g, 4), round(b, 4))


def _meta(entity) -> dict[str, str]:
    return {kv.key: kv.value for kv in entity.metadata}


@pytest.fixture(scope="module")
def franze(tmp_path_factory):
    path = _rerecord("franze2015-lti", tmp_path_factory.mktemp("fox") / "franze.mcap")
    return path, _scene(path), load(str(ROOT / "recordings" / "franze2015-lti.mcap"))


@pytest.fixture(scope="module")
def vpc(tmp_path_factory):
    path = _rerecord("vpc2020-omega1", tmp_path_factory.mktemp("fox") / "vpc.mcap")
    return path, _scene(path), load(str(ROOT / "recordings" / "vpc2020-omega1.mcap"))


def test_the_oatrace_topics_and_their_encoding_are_unchanged(franze):
    path, _, old = franze
    new = load(str(path))
    assert set(new.topics) == set(old.topics)
    for t in old.topics:
        assert new.topics[t].equals(old.topics[t]), t
    assert {k: len(v) for k, v in new.sets.items()} == {k: len(v) for k, v in old.sets.items()}


def test_each_family_is_a_topic_in_its_kind_colour(franze):
    _, scene, rec = franze
    model = next(iter(rec.models.values()))
    kinds = {f.name: f.kind for f in model.params.switching.families}
    assert {t for t in scene if t.startswith("/scene/sets/")} == {f"/scene/sets/{f}"
                                                                   for f in rec.sets}
    for fam, sets in rec.sets.items():
        [(t, update)] = scene[f"/scene/sets/{fam}"]
        [e] = update.entities
        assert t == 0 and e.id == f"sets/{fam}" and len(e.lines) == len(sets)
        assert _meta(e)["family_kind"] == kinds[fam]
        want = _want(pal.FAMILY_KIND_COLORS[kinds[fam]])
        assert {_rgb(line.color) for line in e.lines} == {want}
        alphas = [line.color.a for line in e.lines]
        assert alphas == sorted(alphas, reverse=True)  # small k more opaque


def test_obstacles_follow_the_scenario(franze):
    _, scene, rec = franze
    updates = scene["/scene/obstacles"]
    sc = rec.scenarios()
    # t = 0 (the first scenario), then each change: 0, 56 s, 150 s
    assert sorted({t for t, _ in updates}) == sorted({0, *map(int, sc["t_ns"])})
    order = list(rec.world.scenarios)
    last = {}
    for t, u in updates:
        last[t] = u
    for t, s in zip(sc["t_ns"], sc["scenario"], strict=True):
        [e] = last[int(t)].entities
        names = [o.name for o in rec.world.obstacles if o.scenario == s]
        assert e.id == "obstacles" and _meta(e)["scenario"] == str(s)
        assert _meta(e)["names"] == ",".join(names) and len(e.lines) == len(names)
        color = pal.SCENARIO_COLORS[order.index(s)]
        assert {_rgb(line.color) for line in e.lines} == {_want(color)}
        assert [x.text for x in e.texts] == names


def test_the_active_set_trail_and_pose(franze):
    path, scene, rec = franze
    robot = next(iter(rec.models))
    model = rec.models[robot]
    kinds = {f.name: f.kind for f in model.params.switching.families}
    steps = rec.steps(robot)
    changes = steps[(steps["family"] != steps["family"].shift())
                    | (steps["k"] != steps["k"].shift())]
    active = scene[f"/scene/robot/{robot}/active_set"]
    assert [t for t, _ in active] == [int(t) for t in changes["t_ns"]]
    for (_, u), (_, row) in zip(active, changes.iterrows(), strict=True):
        [e] = u.entities
        assert _meta(e)["family"] == row["family"] and _meta(e)["index"] == str(row["k"])
        assert _rgb(e.lines[0].color) == _want(pal.FAMILY_KIND_COLORS[kinds[row["family"]]])
        assert e.lines[0].thickness > 1.0 and e.lines[0].color.a == 1.0
    st = rec.states(robot)
    trail = scene[f"/scene/robot/{robot}/trail"]
    times = [t for t, _ in trail]
    assert np.all(np.diff(times[:-1]) >= TRAIL_PERIOD_NS) and times[-1] == int(st["t_ns"].max())
    n = [int(_meta(u.entities[0])["samples"]) for _, u in trail]
    assert n == sorted(n) and n[-1] == len(st)
    last = trail[-1][1].entities[0].lines[0].points
    assert (last[-1].x, last[-1].y) == pytest.approx(tuple(st[["x", "y"]].to_numpy()[-1]))
    poses = scene[f"/robot/{robot}/pose"]
    i = len(st) // 2
    q = poses[i][1].pose.orientation
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(math.atan2(st["vy"].iloc[i],
                                                                st["vx"].iloc[i]))


def test_vpc_discs_safety_circles_landmarks_goal(vpc):
    _, scene, rec = vpc
    robot = next(iter(rec.models))
    p = rec.models[robot].params
    assert isinstance(p, VpcParams)
    [(_, world)] = scene["/scene/world"]
    ents = {e.id: e for e in world.entities}
    assert {"environment", "start", "goal", f"landmark/{robot}",
            f"goal_camera/{robot}"} <= set(ents)
    L = np.asarray(p.landmark).reshape(-1, 3)
    got = [(s.pose.position.x, s.pose.position.y) for s in ents[f"landmark/{robot}"].spheres]
    np.testing.assert_allclose(got, L[:, :2])
    arrow = ents[f"goal_camera/{robot}"].arrows[0]
    g = np.asarray(p.goal_camera).ravel()
    assert (arrow.pose.position.x, arrow.pose.position.y) == pytest.approx(tuple(g[:2]))
    q = arrow.pose.orientation
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(g[2])
    [(_, obs)] = scene["/scene/obstacles"]
    [e] = obs.entities
    [d] = rec.world.discs
    c = np.asarray(d.center)[:2]
    radii = sorted(float(np.mean([math.hypot(q.x - c[0], q.y - c[1]) for q in line.points]))
                   for line in e.lines)
    assert radii == pytest.approx(sorted([d.radius, d.safety_radius]), rel=1e-6)
    assert {_rgb(line.color) for line in e.lines} == {_want(pal.DISC_COLOR),
                                                       _want(pal.SAFETY_COLOR)}


def test_vpc_pose_uses_theta_r_and_the_prediction_is_drawn(vpc):
    _, scene, rec = vpc
    robot = next(iter(rec.models))
    st = rec.states(robot)
    poses = scene[f"/robot/{robot}/pose"]
    assert len(poses) == len(st)
    yaw = [2 * math.atan2(x.pose.orientation.z, x.pose.orientation.w) for _, x in poses]
    theta = st["theta_r"].to_numpy()
    assert np.ptp(theta) > 0.1  # the robot turns: a constant identity pose would fail
    np.testing.assert_allclose(np.unwrap(yaw), np.unwrap(theta), atol=1e-9)
    preds = rec.prediction_messages[robot]
    drawn = scene[f"/scene/robot/{robot}/prediction"]
    assert [t for t, _ in drawn] == [int(m.t_ns) for m in preds]
    X = np.asarray(preds[5].states)[:, :2]
    pts = [(q.x, q.y) for q in drawn[5][1].entities[0].lines[0].points]
    np.testing.assert_allclose(pts, X)
    steps = [m for m in iter_messages(str(ROOT / "recordings" / "vpc2020-omega1.mcap")).messages
             if isinstance(m, ControllerStep)]
    assert steps and f"/scene/robot/{robot}/active_set" not in scene  # the VPC claims no set


def test_metadata_records_have_unique_names_and_still_map_the_channels(franze, tmp_path):
    path, _, _ = franze
    with open(path, "rb") as f:
        names = [m.name for m in make_reader(f).iter_metadata()]
    assert len(names) == len(set(names)) and "oatrace" in names
    assert sum(n.startswith("oatrace.channel/") for n in names) > 5
    rerun = pytest.importorskip("rerun_cli", reason="the rerun CLI (the `viewer` extra)")
    from oatrace.record._webserve import rerun_cli

    assert rerun
    res = subprocess.run([rerun_cli(), "mcap", "convert", str(path), "-d", "metadata",
                          "-o", str(tmp_path / "meta.rrd")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "appears in multiple" not in res.stdout + res.stderr  # rerun's duplicate-key warning
