"""Seeded scene generators: a random, valid experiment TOML per controller family (issue 16).

``generate(family, seed, **knobs)`` draws every random value from
``numpy.random.default_rng(seed)`` alone, so the same family, seed and knobs give the same
text byte for byte. The model and controller tables are those of the reference experiments
(``experiments/lti-single.toml``, ``franze2015-lti.toml``, ``vpc2020-omega2.toml``); the scene
(obstacles, start, goal, schedule, landmark) is drawn:

- ``settheoretic-lti``: 1-4 axis-aligned boxes, a random start and goal at least
  ``radius + 0.5`` m (and at least the corridor clearance) from every box and wall, and a
  free corridor GUARANTEED by a grid flood fill: start and goal are connected on the map
  whose boxes and walls are inflated by the robot radius plus one robot diameter;
- ``settheoretic-switching``: the same for two scenarios O1, O2 with their own boxes (fewer,
  in a smaller environment: the switching design is expensive), boxes of a scenario far
  enough apart for the rings of the obstacle families, the graph O1 <-> O2 and a schedule
  O1 -> O2 -> O1 with random switching times;
- ``vpc``: the reference start and goal camera with random offsets, the 4-point square
  landmark on the wall in front of the goal camera at a random place, one disc obstacle
  near the straight start -> goal line (radius and safety circle as in the reference).

A scene that cannot be drawn within ``max_attempts`` raises `ConfigError` (one line).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import numpy as np

from oatrace.core import ConfigError, FloatArray
from oatrace.sim.experiment import _did_you_mean

FAMILY_NAMES = ("settheoretic-lti", "settheoretic-switching", "vpc")
"""The families `generate` knows."""

GRID = 0.1
"""Cell size of the corridor flood fill [m]."""

_LTI_MODEL = """\
[model]
kind = "double_integrator"
dt = 0.5          # T [s] (as experiments/lti-single.toml)
a_max = 0.5       # |ax|, |ay| <= 0.5 m/s^2
v_max = 0.4       # |vx|, |vy| <= 0.4 m/s
w_bound = 0.005   # ||w||_2 <= 0.005 on (x, y, vx, vy)
"""

_LTI_CONTROLLER = """\
[controller]
alpha = 1.0
beta = 0.01
lam = 0.99
terminal_lam = 0.95
saturation_tol = {saturation_tol}
position_weight = 10.0
shrink = 0.8
max_sets = {max_sets}
R_u = [[1.0, 0.0], [0.0, 1.0]]
"""


def generate(family: str, seed: int, **knobs: Any) -> str:
    """A complete experiment TOML of ``family`` drawn from ``default_rng(seed)``.

    family: one of `FAMILY_NAMES`; seed >= 0 (also the experiment's run seed); knobs: the
    keyword arguments of `lti_scene`, `switching_scene` or `vpc_scene`. An unknown family,
    an unknown knob or a scene that cannot be drawn raises `ConfigError` (one line).
    """
    makers: dict[str, Callable[..., str]] = {
        "settheoretic-lti": lti_scene,
        "settheoretic-switching": switching_scene,
        "vpc": vpc_scene,
    }
    if family not in makers:
        raise ConfigError(f"no scene generator for family {family!r}; known: "
                          f"{', '.join(FAMILY_NAMES)}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f"the scene seed must be a non-negative integer, got {seed!r}")
    maker = makers[family]
    known = [k for k in inspect.signature(maker).parameters if k != "seed"]
    for k in knobs:
        if k not in known:
            raise ConfigError(f"scene {family}: unknown knob {k!r}{_did_you_mean(k, known)}")
    return maker(seed, **knobs)


# --------------------------------------------------------------------------- geometry


def box_distance(p: FloatArray, box: FloatArray) -> float:
    """Distance [m] of point p (2,) to box [x_lo, x_hi, y_lo, y_hi] (0 inside)."""
    dx = max(box[0] - p[0], 0.0, p[0] - box[1])
    dy = max(box[2] - p[1], 0.0, p[1] - box[3])
    return float(np.hypot(dx, dy))


def _box_gap(a: FloatArray, b: FloatArray) -> float:
    """Distance [m] between two boxes (0 when they overlap)."""
    dx = max(a[0] - b[1], 0.0, b[0] - a[1])
    dy = max(a[2] - b[3], 0.0, b[2] - a[3])
    return float(np.hypot(dx, dy))


def corridor_connected(
    start: FloatArray, goal: FloatArray, boxes: list[FloatArray],
    env_lo: FloatArray, env_hi: FloatArray, inflate: float,
) -> bool:
    """Whether start and goal (2,) [m] are connected by a 4-connected flood fill on a grid of
    `GRID` m cells whose centres keep more than ``inflate`` [m] from every box and wall."""
    from scipy.ndimage import label

    xs = np.arange(env_lo[0] + GRID / 2, env_hi[0], GRID)
    ys = np.arange(env_lo[1] + GRID / 2, env_hi[1], GRID)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    free = ((X - env_lo[0] > inflate) & (env_hi[0] - X > inflate)
            & (Y - env_lo[1] > inflate) & (env_hi[1] - Y > inflate))
    for b in boxes:
        dx = np.maximum(np.maximum(b[0] - X, 0.0), X - b[1])
        dy = np.maximum(np.maximum(b[2] - Y, 0.0), Y - b[3])
        free &= np.hypot(dx, dy) > inflate
    labels, _ = label(free)

    def cell(p: FloatArray) -> int:
        i = int(np.clip((p[0] - env_lo[0]) // GRID, 0, xs.size - 1))
        j = int(np.clip((p[1] - env_lo[1]) // GRID, 0, ys.size - 1))
        return int(labels[i, j])

    at_start, at_goal = cell(start), cell(goal)
    return at_start != 0 and at_start == at_goal


def _fmt(x: float) -> str:
    """A TOML float rounded to 0.01: ``25.0``, ``0.3``, ``-1.25``."""
    s = f"{round(float(x), 2) + 0.0:.2f}".rstrip("0")
    return s + "0" if s.endswith(".") else s


def _vec(v: Any) -> str:
    return "[" + ", ".join(_fmt(x) for x in v) + "]"


def _draw_box(rng: np.random.Generator, lo: FloatArray, hi: FloatArray,
              size: tuple[float, float], centre: FloatArray | None = None) -> FloatArray:
    """A box [x_lo, x_hi, y_lo, y_hi] [m] with sides uniform in ``size``, its centre
    uniform in the environment (or ``centre``), clipped to it, rounded to 0.01 m."""
    w, h = rng.uniform(size[0], size[1], 2)
    c = rng.uniform(lo, hi) if centre is None else centre
    b = np.array([c[0] - w / 2, c[0] + w / 2, c[1] - h / 2, c[1] + h / 2])
    b[:2] = np.clip(b[:2], lo[0], hi[0])
    b[2:] = np.clip(b[2:], lo[1], hi[1])
    return np.round(b, 2)


def _draw_points(rng: np.random.Generator, lo: FloatArray, hi: FloatArray, keep: float,
                 min_distance: float) -> tuple[FloatArray, FloatArray]:
    """Start and goal (2,) [m] uniform in the box shrunk by ``keep``, at least
    ``min_distance`` apart (redrawn a bounded number of times, then the last draw)."""
    for _ in range(100):
        s, g = np.round(rng.uniform(lo + keep, hi - keep, (2, 2)), 2)
        if np.hypot(*(s - g)) >= min_distance:
            break
    return s, g


def _scenario_boxes(
    rng: np.random.Generator, lo: FloatArray, hi: FloatArray, start: FloatArray,
    goal: FloatArray, n: int, size: tuple[float, float], keep: float, inflate: float,
    block_line: bool, box_gap: float = 0.0, wall_gap: float = 0.0,
) -> list[FloatArray] | None:
    """n boxes keeping ``keep`` m from start and goal (and ``box_gap`` m from each other,
    ``wall_gap`` m from the walls) with a free corridor of clearance ``inflate``; the
    first one across the start -> goal line when ``block_line``. None if this draw fails."""
    boxes: list[FloatArray] = []
    for k in range(n):
        centre = None
        if k == 0 and block_line:
            f = rng.uniform(0.35, 0.65)
            centre = start + f * (goal - start)
        b = _draw_box(rng, lo, hi, size, centre)
        if min(box_distance(start, b), box_distance(goal, b)) < keep:
            return None
        if any(_box_gap(b, o) < box_gap for o in boxes):
            return None
        if wall_gap > 0 and (min(b[0] - lo[0], hi[0] - b[1], b[2] - lo[1], hi[1] - b[3])
                             < wall_gap):
            return None
        boxes.append(b)
    if not corridor_connected(start, goal, boxes, lo, hi, inflate):
        return None
    return boxes


# --------------------------------------------------------------------------- families


def lti_scene(
    seed: int,
    *,
    env: tuple[float, float] = (25.0, 30.0),
    n_boxes: int | None = None,
    box_size: tuple[float, float] = (1.0, 4.0),
    radius: float = 0.3,
    min_distance: float | None = None,
    block_line: bool = True,
    max_sets: int = 600,
    saturation_tol: float = 1e-2,
    duration_s: float = 400.0,
    hold_s: float = 60.0,
    max_attempts: int = 200,
) -> str:
    """A ``settheoretic-lti`` scene (model and controller of ``lti-single.toml``).

    env: environment box [0, env[0]] x [0, env[1]] [m]; n_boxes: number of boxes (None:
    uniform in 1..4); box_size: side lengths uniform in this range [m]; radius: robot
    radius [m]; min_distance: least start-goal distance [m] (None: half the environment's
    diagonal); block_line: the first box sits across the straight start -> goal line (so the
    path must bend); max_sets, saturation_tol: `SetTheoreticConfig` values; duration_s,
    hold_s: ``[sim]`` [s]; max_attempts: draws before giving up (ConfigError).

    Guarantees: start and goal keep at least max(radius + 0.5, 3 radius) + `GRID` m from every
    box and wall, and are connected on the grid where boxes and walls are inflated by
    3 radius (the radius plus one diameter of clearance).
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.zeros(2), np.asarray(env, dtype=float)
    inflate = 3.0 * radius
    keep = max(radius + 0.5, inflate) + GRID
    min_d = 0.5 * float(np.hypot(*hi)) if min_distance is None else min_distance
    for _ in range(max_attempts):
        n = int(rng.integers(1, 5)) if n_boxes is None else n_boxes
        start, goal = _draw_points(rng, lo, hi, keep, min_d)
        boxes = _scenario_boxes(rng, lo, hi, start, goal, n, box_size, keep, inflate,
                                block_line)
        if boxes is not None:
            break
    else:
        raise ConfigError(f"scene settheoretic-lti seed {seed}: no scene with a free corridor "
                          f"of width {2 * inflate:g} m in {max_attempts} draws (fewer or "
                          "smaller boxes, or a larger environment)")
    obstacles = "\n".join(
        f'[[world.obstacles]]\nname = "box{i + 1}"\nscenario = 0\nbox = {_vec(b)}\n'
        for i, b in enumerate(boxes)
    )
    return f"""\
# Generated scene (oatrace.sim.scenes, settheoretic-lti, seed {seed}): {len(boxes)} random
# box(es), random start and goal; model and controller as experiments/lti-single.toml.
# Free corridor: start and goal connected with clearance {inflate:g} m from boxes and walls.

[experiment]
name = "scene-lti-{seed}"
description = "Generated scene: settheoretic-lti, seed {seed}, {len(boxes)} box(es)"
controller = "settheoretic-lti"
seed = {seed}

{_LTI_MODEL}
[world]
env_lo = {_vec(lo)}
env_hi = {_vec(hi)}
start = {_vec([*start, 0, 0])}
goal = {_vec([*goal, 0, 0])}
robot_radius = {_fmt(radius)}

{obstacles}
{_LTI_CONTROLLER.format(saturation_tol=saturation_tol, max_sets=max_sets)}
[sim]
duration_s = {_fmt(duration_s)}
hold_s = {_fmt(hold_s)}
disturbance = "uniform_ball"
"""


def switching_scene(
    seed: int,
    *,
    env: tuple[float, float] = (14.0, 14.0),
    n_boxes: tuple[int, int] = (1, 2),
    box_size: tuple[float, float] = (1.0, 2.5),
    radius: float = 0.3,
    ring_offset: float = 0.8,
    min_distance: float | None = None,
    max_sets: int = 600,
    saturation_tol: float = 3e-2,
    duration_s: float = 200.0,
    hold_s: float = 20.0,
    max_attempts: int = 400,
) -> str:
    """A ``settheoretic-switching`` scene (model, controller, families and graph of
    ``franze2015-lti.toml``) with two scenarios O1, O2.

    env: environment box [0, env[0]] x [0, env[1]] [m]; n_boxes: boxes per scenario, uniform
    in this range (inclusive); box_size: side lengths [m]; radius: robot radius [m];
    ring_offset: the obstacle families' loop distance [m]; boxes of one scenario keep
    2 (ring_offset + 2 radius) m from each other and ring_offset + 2 radius m from the walls
    so the rings fit; min_distance: least start-goal distance [m] (None: half the diagonal);
    max_sets, saturation_tol: the scenario families' `SetTheoreticConfig` values;
    duration_s, hold_s: ``[sim]`` [s]; the schedule O1 -> O2 -> O1 switches at times uniform
    in [0.1, 0.3] and [0.4, 0.6] x duration_s; max_attempts: draws before ConfigError.

    Each scenario gets the LTI guarantees (clearances, flood-filled corridor); start and goal
    keep them from the boxes of both scenarios.
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.zeros(2), np.asarray(env, dtype=float)
    inflate = 3.0 * radius
    keep = max(radius + 0.5, inflate) + GRID
    min_d = 0.5 * float(np.hypot(*hi)) if min_distance is None else min_distance
    ring = ring_offset + 2.0 * radius
    scen: list[list[FloatArray]] = []
    for _ in range(max_attempts):
        start, goal = _draw_points(rng, lo, hi, keep, min_d)
        scen = []
        for k in range(2):
            n = int(rng.integers(n_boxes[0], n_boxes[1] + 1))
            boxes = _scenario_boxes(rng, lo, hi, start, goal, n, box_size, keep, inflate,
                                    block_line=(k == 0), box_gap=2 * ring, wall_gap=ring)
            if boxes is None:
                break
            scen.append(boxes)
        if len(scen) == 2:
            break
    else:
        raise ConfigError(f"scene settheoretic-switching seed {seed}: no scenario pair with "
                          f"free corridors of width {2 * inflate:g} m in {max_attempts} draws")
    t1 = round(float(rng.uniform(0.1, 0.3)) * duration_s, 1)
    t2 = round(float(rng.uniform(0.4, 0.6)) * duration_s, 1)
    obstacles = "\n".join(
        f'[[world.obstacles]]\nname = "Ob{k + 1}_{i + 1}"\nscenario = {k + 1}\nbox = {_vec(b)}\n'
        for k, boxes in enumerate(scen) for i, b in enumerate(boxes)
    )
    return f"""\
# Generated scene (oatrace.sim.scenes, settheoretic-switching, seed {seed}): scenarios
# O1 ({len(scen[0])} box(es)) and O2 ({len(scen[1])}), schedule O1 -> O2 ({_fmt(t1)} s) -> O1
# ({_fmt(t2)} s); model, controller, families and graph as experiments/franze2015-lti.toml.

[experiment]
name = "scene-switching-{seed}"
description = "Generated scene: settheoretic-switching, seed {seed}, O1 -> O2 -> O1"
controller = "settheoretic-switching"
seed = {seed}

{_LTI_MODEL}
[world]
env_lo = {_vec(lo)}
env_hi = {_vec(hi)}
start = {_vec([*start, 0, 0])}
goal = {_vec([*goal, 0, 0])}
robot_radius = {_fmt(radius)}
scenarios = [1, 2]

{obstacles}
{_LTI_CONTROLLER.format(saturation_tol=saturation_tol, max_sets=max_sets)}
[families]
ring_offset = {_fmt(ring_offset)}
workers = 1

[families.obstacle]
saturation_tol = 0.1
shrink = 0.9
min_segment_sets = 4

[switching]
graph = [[1, 2], [2, 1]]
schedule = [{{ t = {_fmt(t1)}, scenario = 2 }}, {{ t = {_fmt(t2)}, scenario = 1 }}]
assumption2 = "defer"

[sim]
duration_s = {_fmt(duration_s)}
hold_s = {_fmt(hold_s)}
disturbance = "uniform_ball"
"""


def vpc_scene(
    seed: int,
    *,
    start_offset: float = 0.3,
    heading_offset: float = 0.05,
    goal_offset: float = 0.3,
    goal_heading_offset: float = 0.05,
    wall_x: float = 8.5,
    landmark_offset: float = 0.2,
    landmark_side: float = 0.5,
    disc_along: tuple[float, float] = (0.4, 0.65),
    disc_offset: float = 0.3,
    disc_radius: float = 1.0,
    delta_c: float = 1.4,
    solver: str = "ipopt",
    duration_s: float = 70.0,
    max_attempts: int = 200,
) -> str:
    """A ``vpc`` scene (model and controller Omega_2 of ``vpc2020-omega2.toml``).

    Start (x, y) = (0, 0) + uniform offsets in +-start_offset [m], theta_r = theta_p = 0 +-
    heading_offset [rad]; goal camera (6.5, 0, 0) + offsets in +-goal_offset [m] and
    +-goal_heading_offset [rad]; landmark: a vertical square of side landmark_side [m] on the
    wall x = wall_x [m], centred at the goal camera's y + uniform +-landmark_offset [m] and at
    height 0.5 + uniform +-landmark_offset / 2 [m]; disc: centre at a fraction uniform in
    disc_along of the start -> goal line, moved perpendicular to it by +-disc_offset [m],
    radius disc_radius [m] with safety circle delta_c [m]; start and goal camera keep
    delta_c + 0.3 m from the centre (redrawn otherwise, max_attempts draws); solver:
    ``ipopt`` or ``slsqp``; duration_s: ``[sim]`` [s].
    """
    rng = np.random.default_rng(seed)
    for _ in range(max_attempts):
        sxy = rng.uniform(-start_offset, start_offset, 2)
        sth = rng.uniform(-heading_offset, heading_offset)
        gxy = np.array([6.5, 0.0]) + rng.uniform(-goal_offset, goal_offset, 2)
        gth = rng.uniform(-goal_heading_offset, goal_heading_offset)
        ly = gxy[1] + rng.uniform(-landmark_offset, landmark_offset)
        lz = 0.5 + rng.uniform(-landmark_offset, landmark_offset) / 2
        f = rng.uniform(*disc_along)
        d = gxy - sxy
        normal = np.array([-d[1], d[0]]) / np.hypot(*d)
        c = sxy + f * d + rng.uniform(-disc_offset, disc_offset) * normal
        if min(np.hypot(*(sxy - c)), np.hypot(*(gxy - c))) >= delta_c + 0.3:
            break
    else:
        raise ConfigError(f"scene vpc seed {seed}: no disc placement keeping start and goal "
                          f"{delta_c + 0.3:g} m from its centre in {max_attempts} draws")
    h = landmark_side / 2
    lm = ", ".join(_vec(p) for p in (
        [wall_x, ly - h, lz - h], [wall_x, ly + h, lz - h],
        [wall_x, ly + h, lz + h], [wall_x, ly - h, lz + h],
    ))
    return f"""\
# Generated scene (oatrace.sim.scenes, vpc, seed {seed}): random start, goal camera,
# landmark and disc; model and controller as experiments/vpc2020-omega2.toml (Omega_2).

[experiment]
name = "scene-vpc-{seed}"
description = "Generated scene: vpc Omega_2, seed {seed}"
controller = "vpc"
seed = {seed}

[model]
kind = "pan_camera_robot"
dt = 0.5
delta_rp = 0.1
focal = 1.0
camera_height = 0.5
v_max = 0.4
omega_r_max = 0.1
omega_p_max = 0.1

[world]
landmark = [{lm}]
start = [{_fmt(sxy[0])}, {_fmt(sxy[1])}, {sth:.3f}, {sth:.3f}]
goal_camera = [{_fmt(gxy[0])}, {_fmt(gxy[1])}, {gth:.3f}]
env_lo = [-1.0, -3.0]
env_hi = {_vec([wall_x + 1.0, 3.0])}

[[world.obstacles]]
name = "obstacle"
center = {_vec(np.round(c, 2))}
radius = {_fmt(disc_radius)}

[controller]
N_p = 15
N_c = 15
N_r = 5
terminal = true
obstacle = true
improve = false
delta_tc = 0.01
delta_c = {_fmt(delta_c)}
relax = 10.0
solver = "{solver}"
retry_cold = true

[check]
converge_tol = 0.005
stuck_window_s = 10.0
stuck_progress = 0.01

[sim]
duration_s = {_fmt(duration_s)}
hold_s = 5.0
disturbance = "none"
"""


__all__ = ["FAMILY_NAMES", "corridor_connected", "generate", "lti_scene", "switching_scene",
           "vpc_scene"]
