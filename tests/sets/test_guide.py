import numpy as np
import pytest

from oatrace.core import DesignError
from oatrace.sets import Polytope
from oatrace.sets.geometry import distance_to_polygon, polygon_2d
from oatrace.sets.guide import (
    advance_on_path,
    blocking_obstacles,
    corridor_path,
    furthest_on_path,
    guide_path,
    path_length,
)

ENV = (np.zeros(2), 8 * np.ones(2))


def _clearance(path, ob, n=200):
    """Smallest distance [m] from the polyline (N, 2) to the obstacle, sampled n per segment."""
    V = polygon_2d(ob.H, ob.g)
    pts = [a + t * (b - a) for a, b in zip(path[:-1], path[1:], strict=True)
           for t in np.linspace(0, 1, n)]  # fmt: skip
    return min(distance_to_polygon(V, p)[0] for p in pts)


def test_guide_path_goes_around_the_obstacle():
    box = Polytope.box([3.0, 3.0], [5.0, 5.0])
    path = guide_path(np.array([1.0, 1.0]), np.array([7.0, 7.0]), [box], np.zeros(2),
                      8 * np.ones(2), clearance=0.3, margin=0.1)  # fmt: skip
    assert np.allclose(path[0], [1, 1]) and np.allclose(path[-1], [7, 7]) and len(path) == 3
    blocker = box.inflate(0.3)
    assert not any(blocker.blocks_segment(a, b) for a, b in zip(path[:-1], path[1:], strict=True))
    assert path_length(path) > np.hypot(6, 6)
    wall = Polytope.box([3.0, -1.0], [5.0, 9.0])
    msg = (r"^no free corridor of width 0.6 m from start \(1.00, 1.00\) to goal "
           r"\(7.00, 7.00\): blocked by wall$")  # fmt: skip
    with pytest.raises(DesignError, match=msg):
        guide_path(np.array([1.0, 1.0]), np.array([7.0, 7.0]), [wall], *ENV, clearance=0.3,
                   margin=0.1, names=["wall"])  # fmt: skip


def test_a_start_in_a_narrow_gap_leaves_through_it_with_the_largest_margin():
    # the 1.4 m gap of issue 16: 0.8 m for the centre of a robot of radius 0.3 m
    west, east = Polytope.box([1.0, 1.0], [3.3, 5.0]), Polytope.box([4.7, 1.0], [7.0, 5.0])
    start, goal = np.array([4.0, 2.5]), np.array([1.5, 6.8])
    path = guide_path(start, goal, [west, east], *ENV, clearance=0.3, margin=1.0)
    assert np.allclose(path[0], start) and np.allclose(path[-1], goal)
    # margins 1.0 and 0.5 do not fit in the gap (0.7 m to each box); 0.25 does and is kept
    clear = min(_clearance(path, ob) for ob in (west, east))
    assert 0.3 + 0.25 - 1e-6 <= clear < 0.3 + 0.5
    assert path_length(path) < 8.0  # up through the gap and over the west box, not around


def test_the_corridor_graph_agrees_with_a_grid_flood_fill():
    from scipy import ndimage

    from oatrace.sets.guide import _segment_polygon_distance

    rng = np.random.default_rng(2)
    r, h = 0.3, 0.025
    xs = np.arange(0.0, 8.0 + 1e-9, h)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel()], axis=1)
    connected = blocked = 0
    for _ in range(8):
        obs = []
        for _ in range(int(rng.integers(5, 10))):
            c, w = rng.uniform(1, 7, 2), rng.uniform(0.3, 2.5, 2)
            obs.append(Polytope.box(c - w / 2, c + w / 2))
        free = np.all((pts >= r) & (pts <= 8 - r), axis=1)
        for ob in obs:
            q = pts[free]
            d = _segment_polygon_distance(q, q, polygon_2d(ob.H, ob.g))  # points as segments
            free[np.flatnonzero(free)] = d >= r
        label = ndimage.label(free.reshape(X.shape))[0].ravel()
        for _ in range(3):
            i, j = rng.choice(np.flatnonzero(free), 2)
            path = corridor_path(pts[i], pts[j], obs, *ENV, r, 0.0)
            assert (path is not None) == (label[i] == label[j])
            if path is None:
                blocked += 1
                assert blocking_obstacles(pts[i], pts[j], obs, *ENV, r)
            else:
                connected += 1
                assert min(_clearance(path, ob, 20) for ob in obs) >= r - 1e-6
    assert connected and blocked


def test_a_blocked_start_names_the_obstacles_that_enclose_it():
    ring = [Polytope.box([2, 2], [6, 2.5]), Polytope.box([2, 5.5], [6, 6]),
            Polytope.box([2, 2], [2.5, 6]), Polytope.box([5.5, 2.4], [6, 6]),
            Polytope.box([7, 7], [7.5, 7.5])]  # fmt: skip
    names = ["south", "north", "west", "east", "far"]
    with pytest.raises(DesignError, match=r"blocked by south, north, west, east$"):
        guide_path(np.array([4.0, 4.0]), np.array([1.0, 7.0]), ring, *ENV, clearance=0.3,
                   margin=1.0, names=names)  # fmt: skip
    # two boxes from wall to wall, 0.2 m apart: one chain (0.2 < the robot's diameter)
    row = [Polytope.box([0, 3], [4.1, 4]), Polytope.box([4.3, 3], [8, 4])]
    assert blocking_obstacles(np.array([1.0, 1.0]), np.array([7.0, 7.0]), row, *ENV, 0.3) == (0, 1)


def test_a_start_or_goal_too_close_to_an_obstacle_is_refused_by_its_distance():
    box = Polytope.box([3.0, 3.0], [5.0, 5.0])
    with pytest.raises(DesignError, match=r"^the goal \(2.90, 4.00\) is 0.10 m from box, closer "
                                          r"than the clearance 0.2 m$"):  # fmt: skip
        guide_path(np.array([6.5, 1.5]), np.array([2.9, 4.0]), [box], *ENV, clearance=0.2,
                   margin=1.0, names=["box"])  # fmt: skip
    with pytest.raises(DesignError, match=r"^the start \(4.00, 4.00\) lies inside box$"):
        guide_path(np.array([4.0, 4.0]), np.array([1.0, 1.0]), [box], *ENV, clearance=0.2,
                   margin=1.0, names=["box"])  # fmt: skip


def test_points_on_path_inside_a_disc():
    path = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])  # goal first
    p, s = furthest_on_path(path, np.zeros(2), np.eye(2), 2.0)
    assert np.allclose(p, [2.0, 0.0]) and s == pytest.approx(2.0)
    # a disc around (4, 2) of radius 1 meets only the second segment, 1 m to 3 m along it
    p, s = furthest_on_path(path, np.array([4.0, 2.0]), np.eye(2), 1.0)
    assert np.allclose(p, [4.0, 3.0]) and s == pytest.approx(7.0)
    p, s = advance_on_path(path, 0.0, np.zeros(2), np.eye(2), 2.0, step=0.5)
    assert np.allclose(p, [2.0, 0.0]) and s == pytest.approx(2.0)
    with pytest.raises(DesignError):
        advance_on_path(path, 0.0, np.array([4.0, 2.0]), np.eye(2), 1.0)
    with pytest.raises(DesignError):
        furthest_on_path(path, np.array([9.0, 9.0]), np.eye(2), 1.0)


def test_the_widest_route_is_preferred_to_a_corner_path_that_hugs_a_box():
    """Generated scene settheoretic-lti seed 8: the corner path's middle edge passes 0.02 m
    beyond the radius from box1 (its RPI set there was infeasible); the guide path is the
    corridor path that keeps radius + 1 m from every box (the margin)."""
    from oatrace.sets.guide import _corner_path, path_clearance

    boxes = [Polytope.box([9.01, 19.12], [12.26, 21.05]),
             Polytope.box([10.05, 14.38], [12.4, 16.21]),
             Polytope.box([4.7, 17.36], [7.39, 20.47])]
    lo, hi = np.zeros(2), np.array([25.0, 30.0])
    start, goal = np.array([17.56, 28.69]), np.array([3.73, 11.5])
    corner = _corner_path(start, goal, boxes, lo, hi, 0.3, 1.0)
    assert corner is not None and path_clearance(corner, boxes, lo, hi) < 0.35
    path = guide_path(start, goal, boxes, lo, hi, clearance=0.3, margin=1.0)
    assert path_clearance(path, boxes, lo, hi) >= 1.3 - 1e-9
    assert np.array_equal(path[0], start) and np.array_equal(path[-1], goal)


def test_a_corner_path_that_keeps_the_margin_is_kept():
    """One box across the line, far from the walls: the corner path keeps radius + margin, so
    it is the guide path (the committed lti-single design rests on this)."""
    from oatrace.sets.guide import _corner_path, path_clearance

    box = [Polytope.box([3.0, 3.0], [5.0, 5.0])]
    start, goal = np.array([7.0, 1.0]), np.array([1.0, 7.0])
    lo, hi = np.zeros(2), np.array([10.0, 10.0])
    corner = _corner_path(start, goal, box, lo, hi, 0.3, 1.0)
    assert corner is not None and path_clearance(corner, box, lo, hi) >= 1.3
    assert np.array_equal(guide_path(start, goal, box, lo, hi, clearance=0.3, margin=1.0),
                          corner)
