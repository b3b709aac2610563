"""Seeded scene generators (`oatrace.sim.scenes`) and the ``oatrace scene`` command."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from oatrace.cli.app import app
from oatrace.core import ConfigError
from oatrace.sets import Polytope
from oatrace.sets.guide import guide_path
from oatrace.sim import parse_experiment
from oatrace.sim.scenes import FAMILY_NAMES, box_distance, corridor_connected, generate

runner = CliRunner()


@pytest.mark.parametrize("family", FAMILY_NAMES)
def test_scenes_load_and_are_seeded(family: str) -> None:
    texts = [generate(family, s) for s in range(6)]
    for s, text in enumerate(texts):
        cfg = parse_experiment(text, origin=f"{family}-{s}")
        assert cfg.controller == family
        assert cfg.seed == s
    assert generate(family, 3) == texts[3]
    assert len(set(texts)) == len(texts)


def test_switching_scene_has_two_scenarios_and_a_schedule() -> None:
    cfg = parse_experiment(generate("settheoretic-switching", 4))
    assert cfg.world.scenarios == (1, 2)
    assert {o.scenario for o in cfg.world.obstacles} == {1, 2}
    (t1, s1), (t2, s2) = cfg.spec.schedule
    assert (s1, s2) == (2, 1) and 0 < t1 < t2 < cfg.sim.duration_s


def _boxes(cfg, scenario: int | None = None) -> list[np.ndarray]:
    out = []
    for o in cfg.world.obstacles:
        if scenario is None or o.scenario == scenario:
            V = o.polytope.vertices_2d()
            out.append(np.array([V[:, 0].min(), V[:, 0].max(), V[:, 1].min(), V[:, 1].max()]))
    return out


@pytest.mark.parametrize("seed", range(20))
def test_lti_corridor_is_found_by_the_guide_planner(seed: int) -> None:
    cfg = parse_experiment(generate("settheoretic-lti", seed))
    w = cfg.world
    r = w.robot_radius
    start, goal = w.start[:2], w.goal[:2]
    boxes = _boxes(cfg)
    for p in (start, goal):
        assert min(box_distance(p, b) for b in boxes) >= r + 0.5
        assert np.all(p - w.env_lo >= r + 0.5) and np.all(w.env_hi - p >= r + 0.5)
    assert corridor_connected(start, goal, boxes, w.env_lo, w.env_hi, 3 * r)
    path = guide_path(start, goal, [Polytope(H=o.H, g=o.g) for o in w.obstacles],
                      w.env_lo, w.env_hi, r, 1.0)
    assert np.allclose(path[0], start) and np.allclose(path[-1], goal)


@pytest.mark.parametrize("seed", range(5))
def test_switching_corridors_hold_in_both_scenarios(seed: int) -> None:
    cfg = parse_experiment(generate("settheoretic-switching", seed))
    w = cfg.world
    for k in w.scenarios:
        obs = [o for o in w.obstacles if o.scenario == k]
        assert corridor_connected(w.start[:2], w.goal[:2], _boxes(cfg, k), w.env_lo, w.env_hi,
                                  3 * w.robot_radius)
        path = guide_path(w.start[:2], w.goal[:2], [o.polytope for o in obs], w.env_lo,
                          w.env_hi, w.robot_radius, 1.0)
        assert len(path) >= 2


def test_flood_fill_sees_a_closed_wall() -> None:
    lo, hi = np.zeros(2), np.array([10.0, 10.0])
    wall = [np.array([4.0, 5.0, 0.0, 10.0])]
    assert not corridor_connected(np.array([1.0, 5.0]), np.array([9.0, 5.0]), wall, lo, hi, 0.9)
    gap = [np.array([4.0, 5.0, 0.0, 7.0])]  # 3 m gap at the top: open at 0.9, shut at 1.6
    assert corridor_connected(np.array([1.0, 5.0]), np.array([9.0, 5.0]), gap, lo, hi, 0.9)
    assert not corridor_connected(np.array([1.0, 5.0]), np.array([9.0, 5.0]), gap, lo, hi, 1.6)


def test_unknown_family_knob_and_impossible_scene_are_one_line() -> None:
    with pytest.raises(ConfigError, match="no scene generator for family 'foo'"):
        generate("foo", 0)
    with pytest.raises(ConfigError, match="unknown knob 'n_box' \\(did you mean 'n_boxes'\\?\\)"):
        generate("settheoretic-lti", 0, n_box=2)
    with pytest.raises(ConfigError, match="no scene with a free corridor"):
        generate("settheoretic-lti", 0, env=(4.0, 4.0), max_attempts=5)


def test_cli_prints_and_writes_the_scene(tmp_path: Path) -> None:
    r = runner.invoke(app, ["scene", "vpc", "--seed", "2"])
    assert r.exit_code == 0 and r.stdout == generate("vpc", 2)
    out = tmp_path / "s.toml"
    r = runner.invoke(app, ["scene", "settheoretic-lti", "--seed", "2", "--out", str(out)])
    assert r.exit_code == 0 and out.read_text() == generate("settheoretic-lti", 2)
    r = runner.invoke(app, ["scene", "nope", "--seed", "2"])
    assert r.exit_code == 2
    assert r.stderr.strip().splitlines() == [
        "error: no scene generator for family 'nope'; known: settheoretic-lti, "
        "settheoretic-switching, vpc"
    ]


def test_generated_lti_scene_runs_and_certifies_or_refuses(tmp_path: Path) -> None:
    """A small generated scene through ``oatrace run``: every certificate holds (and
    ``oatrace check`` exits 0), or the run stops with one ``error:`` line (exit 2). The
    scene is test_scenes_ci's second LTI case (seed 1, its SMALL knobs), run only here."""
    pytest.importorskip("cvxpy")
    toml = tmp_path / "scene.toml"
    toml.write_text(generate("settheoretic-lti", 1, env=(12.0, 12.0), n_boxes=1,
                             duration_s=150.0, hold_s=5.0))
    out = tmp_path / "scene.mcap"
    r = runner.invoke(app, ["run", str(toml), "--out", str(out), "--no-rrd"])
    if r.exit_code == 2:
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
        assert "Traceback" not in r.output
        return
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    assert r.exit_code == 0, r.stdout
    assert runner.invoke(app, ["check", str(out)]).exit_code == 0


@pytest.mark.parametrize("seed", range(5))
def test_vpc_disc_lies_near_the_line_and_keeps_start_and_goal_clear(seed: int) -> None:
    cfg = parse_experiment(generate("vpc", seed))
    w, delta_c = cfg.world, cfg.controller_params["delta_c"]
    (disc,) = w.obstacles
    s, g = w.start[:2], w.goal_camera[:2]
    for p in (s, g):
        assert np.hypot(*(p - disc.center)) >= delta_c + 0.3
    d = (g - s) / np.hypot(*(g - s))
    off = abs(d[0] * (disc.center - s)[1] - d[1] * (disc.center - s)[0])
    assert off <= 0.3 + 0.01
    assert np.allclose(w.landmark[:, 0], 8.5)
