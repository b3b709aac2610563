import doctest

import numpy as np

from oatrace.sets import geometry
from oatrace.sets.geometry import Ellipsoid, Polytope, ellipse_2d, polygon_2d


def test_doctests():
    assert doctest.testmod(geometry).failed == 0


def test_box_clip_and_loop_points():
    # a half-plane x <= 2 clipped to the box [0, 4]^2 is the rectangle [0, 2] x [0, 4]
    v = polygon_2d(np.array([[1.0, 0.0]]), np.array([2.0]), np.zeros(2), 4 * np.ones(2))
    assert sorted(map(tuple, np.round(v, 12))) == [(0, 0), (0, 4), (2, 0), (2, 4)]
    loop = ellipse_2d(np.zeros(2), np.eye(2), n=8, closed=False)
    strip = ellipse_2d(np.zeros(2), np.eye(2), n=8)
    assert not np.allclose(loop[0], loop[-1]) and np.allclose(strip[0], strip[-1])
    assert ellipse_2d(np.zeros(2), np.zeros((2, 2))) is None


def test_ellipsoid_level_and_halfspace_slack():
    e = Ellipsoid(np.array([1.0, 0.0]), np.diag([4.0, 1.0]))
    assert e.level(np.array([3.0, 0.0])) == 1.0 and e.contains(np.array([2.0, 0.5]))
    assert np.allclose(e.levels(np.array([[1.0, 1.0], [-1.0, 0.0]])), [1.0, 1.0])
    # x <= 4 leaves 4 - 1 - 2 = 1 m; y <= 0.5 is cut by the ellipse (0.5 - 1 = -0.5)
    rows = np.array([[1.0, 0.0, 4.0], [0.0, 1.0, 0.5]])
    assert np.allclose(e.halfspace_slack(rows), [1.0, -0.5])


def test_polytope_inflate_margins_and_segments():
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    big = box.inflate(0.5)
    assert big.contains([1.4, -0.4]) and not box.contains([1.4, -0.4])
    m = box.face_margins(np.array([3.0, 0.5]), 0.5)
    assert m.max() == 1.5 and int(np.argmax(m)) == 0  # face x <= 1, 2 m away, minus r
    assert box.blocks_segment(np.array([-1.0, 0.5]), np.array([2.0, 0.5]))
    assert not box.blocks_segment(np.array([-1.0, 1.0]), np.array([2.0, 1.0]))  # along a face
    assert not box.blocks_segment(np.array([-1.0, 2.0]), np.array([2.0, 2.0]))
