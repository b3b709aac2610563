"""Every committed recording, served by ``oatrace view --web`` and read in headless Chromium.

For each recording: serve it, load the page (``renderer=webgl``), wait until the viewer
has loaded it fully (its time line ends where the recording ends), fail on a panic, put
the time cursor at the end of the run, take a screenshot (``build/browser/<name>.png``)
and look at its pixels: the map is not blank; the environment box is found and, read as a
y-up map in metres, the recorded trajectory, start and goal lie under drawn pixels; the
obstacles of the scenario in force (not the others) and the sets are drawn in their
palette colours; the time-series panels have curves. Five unicycles (defoort): every
robot's trajectory under drawn pixels of the y-up map, the discs in their colour (not
mirrored), each robot in its own colour on the map and in the plots. The manipulator
(li2005): the 3-D view is the main panel (the wide left column, the 2-D map of the
platform's path heading the narrow right one) and shows the balls, the desired path, the
arm, platform and end effector and the paths in their colours; the clearance and
sigma_min panels have curves. The seconds each page took to load
are written to ``build/browser/load_times.json`` (measured, never asserted).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.browser import _viewer as V
from tests.browser._served import Served
from tests.browser.conftest import OUT

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[2]
RECORDINGS = sorted(p.stem for p in (ROOT / "recordings").glob("*.mcap"))
# The families with a single robot on a 2-D y-up map of the environment (obstacles per
# scenario, sets or image features) get the map checks below; the multi-robot view
# (defoort) and the 3-D manipulator view (li2005) get their own checks at the end.
PIXEL_FAMILIES = ("settheoretic-lti", "settheoretic-switching", "vpc")


def _family(name: str) -> str:
    from oatrace.record.reader import load

    return str(load(str(ROOT / "recordings" / f"{name}.mcap")).meta.get("controller"))


PIXEL_CHECKED = [r for r in RECORDINGS if _family(r) in PIXEL_FAMILIES]
pixels = pytest.mark.parametrize("shot", PIXEL_CHECKED, indirect=True)


def _pal() -> Any:
    from oatrace.trace import palette

    return palette


@dataclass
class Shot:
    name: str
    img: np.ndarray
    load_s: float
    state: V.ViewerState
    rec: Any  # oatrace.record.reader.Recording

    @property
    def width(self) -> int:
        return int(self.img.shape[1])

    def map_region(self) -> tuple[slice, slice]:
        h, w = self.img.shape[:2]
        return slice(45, h - 40), slice(0, int(0.58 * w))

    def right_region(self) -> tuple[slice, slice]:
        h, w = self.img.shape[:2]
        return slice(45, h - 40), slice(int(0.62 * w), w)

    def count(self, mask: np.ndarray, region: tuple[slice, slice]) -> int:
        return int(mask[region].sum())


def _save(name: str, png: bytes, load_s: float) -> None:
    (OUT / f"{name}.png").write_bytes(png)
    small = V.rgb(png)
    from PIL import Image

    # the README's screenshots (docs/viewer/): half size, 128 colours, a few tens of kB
    im = Image.fromarray(small).resize((960, 600), Image.Resampling.LANCZOS)
    im.quantize(colors=128, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(
        OUT / f"{name}-small.png", optimize=True)
    times = OUT / "load_times.json"
    data = json.loads(times.read_text()) if times.exists() else {}
    data[name] = round(load_s, 1)
    times.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


@pytest.fixture(scope="module", params=RECORDINGS)
def shot(request, browser) -> Shot:
    from oatrace.record.reader import load

    name = request.param
    rec = load(str(ROOT / "recordings" / f"{name}.mcap"))
    served = Served(str(ROOT / "recordings" / f"{name}.mcap"), "--web", "--port", "0")
    context = browser.new_context(viewport=V.VIEWPORT)
    try:
        page = context.new_page()
        load_s = V.load(page, served.url)
        st = V.to_the_end(page)
        png = page.screenshot()
        msg = V.panicked(page)
        assert msg is None, f"the viewer panicked: {msg}"
    finally:
        context.close()
        code, out = served.stop()
        served.kill()
    assert code == 0 and out.rstrip().endswith("stopped"), (code, out)
    _save(name, png, load_s)
    return Shot(name, V.rgb(png), load_s, st, rec)


def _states(rec: Any) -> Any:
    robot = next(iter(rec.models))
    return rec.states(robot)


def test_the_recording_loads_fully_and_the_cursor_is_at_the_end(shot):
    if not shot.rec.models:  # an offline artefact (sets, no samples): loaded, no time axis
        assert shot.state.recordings == 1 and shot.state.loading == 0
        return
    st = _states(shot.rec)
    assert shot.state.recordings == 1 and shot.state.loading == 0
    assert shot.state.t_max_ns == int(st["t_ns"].max())  # every sample arrived
    assert shot.state.t_now_ns is not None and shot.state.t_now_ns >= 0.95 * shot.state.t_max_ns


def _map(shot: Shot) -> V.MapPixels:
    pal = _pal()
    w = shot.rec.world
    box = V.frame(shot.img, pal.rgba255(pal.ENVIRONMENT_COLOR), shot.map_region())
    return V.MapPixels(box, (float(w.lower[0]), float(w.lower[1])),
                       (float(w.upper[0]), float(w.upper[1])))


def _along(px: np.ndarray, step: float) -> np.ndarray:
    """Points of the pixel path ``px`` at least ``step`` px apart (the first one kept)."""
    kept = [px[0]]
    for p in px[1:]:
        if np.linalg.norm(p - kept[-1]) >= step:
            kept.append(p)
    return np.asarray(kept)


@pixels
def test_the_map_is_not_blank_and_is_read_y_up_in_metres(shot):
    pal = _pal()
    to_px = _map(shot)
    left, top, right, bottom = to_px.box_px
    inside = shot.img[top + 3:bottom - 2, left + 3:right - 2]
    assert (inside.min(axis=-1) < 235).mean() > 0.01, "the map is blank"
    # the trajectory (the trail, black) lies under the recorded positions
    st = _states(shot.rec)
    mx, mn = shot.img.max(axis=-1).astype(int), shot.img.min(axis=-1).astype(int)
    dark = (mx < 90) & (mx - mn < 40)  # black-ish, not the dark blue of dense sets
    world = shot.rec.world
    px = _along(to_px(st[["x", "y"]].to_numpy()), step=8.0)
    # the robot, the goal marker and its label cover the trail near them
    covered = [to_px(world.goal[:2])[0], to_px(st[["x", "y"]].to_numpy()[-1])[0]]
    seen = np.all([np.linalg.norm(px - c, axis=1) > 25 for c in covered], axis=0)
    on = V.hits(dark, px[seen], radius=4)
    assert seen.sum() >= 5 and on.mean() >= 0.9, \
        f"{(~on).sum()} of {len(on)} trajectory samples are not drawn"
    # start and goal markers where a y-up map in metres puts them
    goal = V.near(shot.img, pal.rgba255(pal.GOAL_COLOR), 40)
    assert V.hits(goal, to_px(world.goal[:2]), radius=9).all(), "no goal marker at the goal"
    assert V.hits(dark, to_px(world.start[:2]), radius=9).all(), "no start marker at the start"
    mirrored = np.array([[world.goal[0], world.lower[1] + world.upper[1] - world.goal[1]]])
    if abs(mirrored[0, 1] - world.goal[1]) > 0.2 * (world.upper[1] - world.lower[1]):
        assert not V.hits(goal, to_px(mirrored), radius=4).any(), "the map is mirrored"


@pixels
def test_obstacles_of_the_scenario_in_force_in_their_colours(shot):
    pal = _pal()
    world = shot.rec.world
    region = shot.map_region()
    if world.discs:
        for color in (pal.DISC_COLOR, pal.SAFETY_COLOR):
            assert shot.count(V.near(shot.img, pal.rgba255(color), 35), region) > 150, color
        return
    sc = shot.rec.scenarios()
    now = shot.state.t_now_ns
    in_force = int(sc["scenario"][sc["t_ns"] <= now].iloc[-1]) if len(sc) else world.scenarios[0]
    order = list(world.scenarios)
    # the goal marker and the robot on it blend into purples: not obstacles, left out
    to_px = _map(shot)
    yy, xx = np.mgrid[:shot.img.shape[0], :shot.img.shape[1]]
    markers = np.zeros(shot.img.shape[:2], bool)
    for c in (to_px(world.goal[:2])[0], to_px(_states(shot.rec)[["x", "y"]].to_numpy()[-1])[0]):
        markers |= np.hypot(xx - c[0], yy - c[1]) <= 25
    for s in order:
        color = pal.rgba255(pal.SCENARIO_COLORS[order.index(s) % len(pal.SCENARIO_COLORS)])
        n = shot.count(V.near(shot.img, color, 30) & ~markers, region)
        if s == in_force:
            assert n > 150, f"obstacles of scenario {s} (in force) not drawn: {n} px"
        else:
            assert n < 40, f"obstacles of scenario {s} drawn while {in_force} is in force: {n}"


@pixels
def test_sets_and_features_in_their_palette_colours(shot):
    pal = _pal()
    model = next(iter(shot.rec.models.values()))
    if not shot.rec.sets:  # the VPC: the image plane (top of the right column)
        h = shot.img.shape[0]
        plane = (slice(45, int(0.3 * h)), shot.right_region()[1])
        for kind in ("desired", "current"):
            n = shot.count(V.near(shot.img, pal.rgba255(pal.FEATURE_COLORS[kind]), 35), plane)
            assert n > 40, f"{kind} features not drawn in the image plane: {n} px"
        return
    sw = getattr(model.params, "switching", None)
    kinds = {f.name: f.kind for f in sw.families} if sw is not None else {}
    region = shot.map_region()
    for kind in {kinds.get(f) for f in shot.rec.sets}:
        color = pal.rgba255(pal.family_color(kind))
        n = shot.count(V.hue_like(shot.img, color), region)
        assert n > 300, f"sets of kind {kind} not drawn in {pal.family_color(kind)}: {n} px"
    # the active set: opaque, in its family's kind colour
    steps = shot.rec.steps(next(iter(shot.rec.models)))
    last = steps[steps["t_ns"] <= shot.state.t_now_ns].iloc[-1]
    color = pal.rgba255(pal.family_color(kinds.get(str(last["family"]))))
    assert shot.count(V.near(shot.img, color, 25), region) > 40, "the active set is not drawn"


@pixels
def test_time_series_panels_have_curves(shot):
    pal = _pal()
    region = shot.right_region()
    for color, least in ((pal.SERIES_COLORS[0], 300), (pal.SERIES_COLORS[1], 150)):
        n = shot.count(V.near(shot.img, pal.rgba255(color), 30), region)
        assert n > least, f"no curve of {color} in the time-series panels: {n} px"


# -- the multi-robot view (defoort) and the 3-D manipulator view (li2005) ---------------------

DEFOORT = [r for r in RECORDINGS if _family(r) == "defoort"]
LI2005 = [r for r in RECORDINGS if _family(r) == "li2005"]
defoort = pytest.mark.parametrize("shot", DEFOORT, indirect=True)
li2005 = pytest.mark.parametrize("shot", LI2005, indirect=True)


def _until_now(shot: Shot, robot: str) -> np.ndarray:
    """(n, 2) positions [m] of ``robot`` up to the time cursor."""
    st = shot.rec.states(robot)
    return st[st["t_ns"] <= shot.state.t_now_ns][["x", "y"]].to_numpy()


@defoort
def test_defoort_map_is_y_up_with_every_robots_trajectory_drawn(shot):
    pal = _pal()
    to_px = _map(shot)
    mx, mn = shot.img.max(axis=-1).astype(int), shot.img.min(axis=-1).astype(int)
    dark = (mx < 90) & (mx - mn < 40)
    ends = np.vstack([to_px(_until_now(shot, r)[-1]) for r in shot.rec.models])
    for robot in shot.rec.models:
        px = _along(to_px(_until_now(shot, robot)), step=8.0)
        # the robots' discs, circles and links cover the trails near where they are now
        seen = np.min(np.linalg.norm(px[:, None] - ends[None], axis=-1), axis=1) > 60
        on = V.hits(dark, px[seen], radius=4)
        assert seen.sum() >= 10 and on.mean() >= 0.9, \
            f"{robot}: {(~on).sum()} of {len(on)} trajectory samples are not drawn"
    # disc obstacles in their palette colour where a y-up map puts them, not mirrored
    world = shot.rec.world
    disc = V.near(shot.img, pal.rgba255(pal.DISC_COLOR), 35)
    t = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    ring = np.column_stack([np.cos(t), np.sin(t)])
    centers = np.array([d.center[:2] for d in world.discs])
    mirrored_free = 0
    for d in world.discs:
        c = np.asarray(d.center[:2], float)
        on = V.hits(disc, to_px(c + d.radius * ring), radius=3)
        assert on.mean() >= 0.8, f"disc {d.name} not drawn in {pal.DISC_COLOR}: {on.mean():.2f}"
        m = np.array([c[0], world.lower[1] + world.upper[1] - c[1]])
        if np.min(np.linalg.norm(centers - m, axis=1)) > 3 * d.radius:
            mirrored_free += 1
            assert not V.hits(disc, to_px(m), radius=4).any() and \
                V.hits(disc, to_px(m + d.radius * ring), radius=3).mean() < 0.3, \
                f"disc {d.name} is drawn mirrored (y down)"
    assert mirrored_free >= 1, "no disc whose mirror image is free: y-up not checked"


@defoort
def test_defoort_robots_have_distinct_colours_on_the_map_and_in_the_plots(shot):
    from oatrace.record.rerun_views.defoort import robot_color

    to_px = _map(shot)
    robots = list(shot.rec.models)
    colors = [robot_color(i) for i in range(len(robots))]
    assert len(set(colors)) == len(robots)
    for i, robot in enumerate(robots):
        mask = V.near(shot.img, colors[i], 30)
        own = V.hits(mask, to_px(_until_now(shot, robot)[-1]), radius=8)
        assert own.all(), f"{robot} is not drawn in its colour {colors[i]} where it is"
        n = shot.count(mask, shot.right_region())
        assert n > 100, f"no curve of {robot} in its colour in the time-series panels: {n} px"


def _panel_3d(shot: Shot) -> tuple[slice, slice]:
    """The 3-D panel: the main panel, the left column (2/3 of the width), below its title."""
    h, w = shot.img.shape[:2]
    return slice(70, h - 40), slice(0, int(0.64 * w))


def _li2005_right(shot: Shot) -> tuple[slice, slice]:
    """The right column of the li2005 layout (1/3 of the width)."""
    h, w = shot.img.shape[:2]
    return slice(45, h - 40), slice(int(0.68 * w), w)


@li2005
def test_li2005_3d_view_is_the_main_panel_with_balls_arm_and_paths(shot):
    pal = _pal()
    region = _panel_3d(shot)
    inside = shot.img[region]
    assert (inside.min(axis=-1) < 200).mean() > 0.02, "the 3-D view is blank"
    # the solid balls are shaded: their colour's hue, darker or lighter; a large panel
    # draws them large (as the small top-right panel of before, they covered < 1,000 px)
    balls = shot.count(V.hue_like(shot.img, pal.rgba255(pal.OBSTACLE_COLOR)), region)
    assert balls > 8000, f"balls not drawn large in {pal.OBSTACLE_COLOR} in the 3-D view: " \
        f"{balls} px"
    for name, color, tol, least in (
        ("desired path", pal.GOAL_COLOR, 45, 150),
        ("arm, platform and end effector", pal.ROBOT_COLOR, 40, 1500),
    ):
        n = shot.count(V.near(shot.img, pal.rgba255(color), tol), region)
        assert n > least, f"{name} not drawn in {color} in the 3-D view: {n} px"
    mx, mn = shot.img.max(axis=-1).astype(int), shot.img.min(axis=-1).astype(int)
    dark = (mx < 70) & (mx - mn < 30)
    assert shot.count(dark, region) > 400, \
        "no end-effector or platform path (black) in the 3-D view"
    # the 2-D map of the platform's path heads the narrow right column
    h, w = shot.img.shape[:2]
    left, top, right, bottom = V.frame(shot.img, pal.rgba255(pal.ENVIRONMENT_COLOR),
                                       (slice(45, int(0.25 * h)), _li2005_right(shot)[1]),
                                       run=60)
    assert left > 0.66 * w and bottom < 0.25 * h, (left, top, right, bottom)


@li2005
def test_li2005_time_series_panels_have_curves(shot):
    pal = _pal()
    h = shot.img.shape[0]
    # the clearance and sigma_min panels, below the map and the inputs
    below = (slice(int(0.41 * h), int(0.78 * h)), _li2005_right(shot)[1])
    for color, least in ((pal.SERIES_COLORS[0], 300), (pal.SERIES_COLORS[1], 150)):
        n = shot.count(V.near(shot.img, pal.rgba255(color), 30), below)
        assert n > least, f"no curve of {color} in the time-series panels: {n} px"
